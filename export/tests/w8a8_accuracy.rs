//! A layer quantised by `quantise_dense_w8a8` and run by the runtime stays
//! within the error its three roundings allow of the f32 layer.

use microvalue_export::blob::{BlobBuilder, BlobMetadata, NetworkBuilder};
use microvalue_export::quantise::{quantise_dense_w8a8, ActivationQuant};
use microvalue_runtime::format::Op;
use microvalue_runtime::Model;

#[test]
fn integer_layer_tracks_the_float_layer() {
    const N_IN: usize = 19;
    const N_OUT: usize = 11;
    let weights: Vec<f32> = (0..N_IN * N_OUT)
        .map(|k| ((k * 37 % 101) as f32 / 50.0 - 1.0) * 0.3)
        .collect();
    let bias: Vec<f32> = (0..N_OUT).map(|j| j as f32 * 0.05 - 0.2).collect();
    let input = ActivationQuant::from_range(-2.0, 2.0);
    let output = ActivationQuant::from_range(-6.0, 6.0);
    let layer = quantise_dense_w8a8(&weights, &bias, input, output, false);

    let mut net = NetworkBuilder::new("layer");
    let x = net.f32_buffer(N_IN as u16).unwrap();
    let qx = net
        .i8_buffer(N_IN as u16, input.scale, input.zero_point)
        .unwrap();
    let qy = net
        .i8_buffer(N_OUT as u16, output.scale, output.zero_point)
        .unwrap();
    net.input(x, None).output(qy);
    net.op(&Op::Quantize {
        input: x,
        output: qx,
    })
    .unwrap();
    net.dense_w8a8(qx, qy, &layer).unwrap();
    let metadata = BlobMetadata {
        gamma: 0.9,
        observation_dim: N_IN as u16,
        action_dim: 3,
        goal_dim: 3,
        goal_in_observation: Vec::new(),
        success_distance: 0.05,
        producer: "accuracy test".to_owned(),
        dataset_digest: [0; 32],
    };
    let blob = BlobBuilder::new(metadata).network(net).build().unwrap();
    let model = Model::from_bytes(&blob).unwrap();
    let network = model.network("layer").unwrap();
    let mut scratch = vec![0u8; network.scratch_len()];
    let mut executor = network.executor(&mut scratch).unwrap();

    for case in 0..20 {
        let xs: Vec<f32> = (0..N_IN)
            .map(|i| (((i + 3 * case) * 53 % 97) as f32 / 48.0 - 1.0) * 1.9)
            .collect();
        executor.set_input(0, &xs).unwrap();
        executor.run().unwrap();
        let mut got = [0.0f32; N_OUT];
        executor.read_output(0, &mut got).unwrap();
        for j in 0..N_OUT {
            let row = &weights[j * N_IN..(j + 1) * N_IN];
            let exact: f64 = f64::from(bias[j])
                + row
                    .iter()
                    .zip(&xs)
                    .map(|(&w, &x)| f64::from(w) * f64::from(x))
                    .sum::<f64>();
            // Input rounding (half a step times sum |w|), weight rounding (half
            // a weight step times sum |x|), bias rounding, and the output step.
            let weight_step = row.iter().fold(0.0f32, |m, w| m.max(w.abs())) / 127.0;
            let sum_w: f32 = row.iter().map(|w| w.abs()).sum();
            let sum_x: f32 = xs.iter().map(|x| x.abs()).sum();
            let bound = 0.5 * input.scale * sum_w
                + 0.5 * weight_step * (sum_x + N_IN as f32 * 0.5 * input.scale)
                + 0.5 * input.scale * weight_step
                + output.scale;
            let error = (f64::from(got[j]) - exact).abs();
            assert!(
                error <= f64::from(bound),
                "case {case}, output {j}: error {error} > {bound}"
            );
        }
    }
}

/// A Mish table run by `Lookup` gives, for every int8 input, exactly what the
/// runtime's own ops give: dequantise, Mish in f32, quantise.
#[test]
fn mish_table_equals_the_float_ops_for_every_input() {
    use microvalue_export::quantise::activation_table;
    use microvalue_runtime::format::Activation;

    let input = ActivationQuant::from_range(-3.0, 5.0);
    let output = ActivationQuant::from_range(-0.31, 5.0);
    let table = activation_table(Activation::Mish, input, output);
    let build = |name: &str, by_table: bool| {
        let mut net = NetworkBuilder::new(name);
        let x = net.f32_buffer(256).unwrap();
        let qx = net.i8_buffer(256, input.scale, input.zero_point).unwrap();
        let qy = net.i8_buffer(256, output.scale, output.zero_point).unwrap();
        net.input(x, None).output(qy);
        net.op(&Op::Quantize {
            input: x,
            output: qx,
        })
        .unwrap();
        if by_table {
            net.lookup(qx, qy, &table).unwrap();
        } else {
            let f = net.f32_buffer(256).unwrap();
            net.op(&Op::Dequantize {
                input: qx,
                output: f,
            })
            .unwrap();
            net.activation(f, Activation::Mish).unwrap();
            net.op(&Op::Quantize {
                input: f,
                output: qy,
            })
            .unwrap();
        }
        net
    };
    let metadata = BlobMetadata {
        gamma: 0.9,
        observation_dim: 3,
        action_dim: 3,
        goal_dim: 3,
        goal_in_observation: Vec::new(),
        success_distance: 0.05,
        producer: "table test".to_owned(),
        dataset_digest: [0; 32],
    };
    let blob = BlobBuilder::new(metadata)
        .network(build("table", true))
        .network(build("float", false))
        .build()
        .unwrap();
    let model = Model::from_bytes(&blob).unwrap();
    // Every int8 input once: the values the input quantisation stands for.
    let xs: Vec<f32> = (-128..=127).map(|q| input.dequantize(q)).collect();
    let outputs: Vec<Vec<u8>> = ["table", "float"]
        .iter()
        .map(|name| {
            let network = model.network(name).unwrap();
            let mut scratch = vec![0u8; network.scratch_len()];
            let mut executor = network.executor(&mut scratch).unwrap();
            executor.set_input(0, &xs).unwrap();
            executor.run().unwrap();
            executor.output_bytes(0).unwrap().to_vec()
        })
        .collect();
    assert_eq!(outputs[0], outputs[1]);
}
