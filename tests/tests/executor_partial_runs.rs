//! Running part of an op sequence and then the rest, with buffers kept in
//! the arena between calls, gives what a whole run gives: the basis for
//! caching the condition-only part of a denoiser's first layer.

use microvalue_export::golden::mixed_model;
use microvalue_runtime::{Executor, Model, Network};

const X: [f32; 7] = [0.3, -0.2, 0.9, 1.1, -1.4, 0.0, 0.5];

fn outputs(executor: &Executor<'_, '_, '_>) -> Vec<Vec<u8>> {
    let count = executor.network().output_count();
    (0..count)
        .map(|port| executor.output_bytes(port).unwrap().to_vec())
        .collect()
}

/// Sets the observation `X` and timestep `t` of `mix-f32`.
fn set_inputs(executor: &mut Executor<'_, '_, '_>, t: f32) {
    executor.set_input(0, &X).unwrap();
    executor.set_input(1, &[t]).unwrap();
}

/// Outputs of a whole run in a fresh arena.
fn whole_run(network: Network<'_, '_>, t: f32) -> Vec<Vec<u8>> {
    let mut scratch = vec![0u8; network.scratch_len()];
    let mut executor = network.executor(&mut scratch).unwrap();
    set_inputs(&mut executor, t);
    executor.run().unwrap();
    outputs(&executor)
}

#[test]
fn split_run_equals_whole_run() {
    let blob = mixed_model().unwrap().blob;
    let model = Model::from_bytes(&blob).unwrap();
    let network = model.network("mix-f32").unwrap();
    let mut scratch = vec![0u8; network.scratch_len()];
    let mut split = network.executor(&mut scratch).unwrap();
    set_inputs(&mut split, 24.0);
    split.run_ops(0..5).unwrap();
    split.run_ops(5..network.op_count()).unwrap();
    assert_eq!(outputs(&split), whole_run(network, 24.0));
}

/// In `mix-f32` ops 0..3 read only the observation and op 3 embeds the
/// timestep: after a change of `t`, running from op 3 reuses the cached
/// observation part and equals a fresh whole run.
#[test]
fn cached_prefix_is_reused_after_an_input_change() {
    let blob = mixed_model().unwrap().blob;
    let model = Model::from_bytes(&blob).unwrap();
    let network = model.network("mix-f32").unwrap();
    let mut scratch = vec![0u8; network.scratch_len()];
    let mut cached = network.executor(&mut scratch).unwrap();
    set_inputs(&mut cached, 99.0);
    cached.run().unwrap();
    let first = outputs(&cached);
    cached.set_input(1, &[49.0]).unwrap();
    cached.run_ops(3..network.op_count()).unwrap();
    assert_eq!(outputs(&cached), whole_run(network, 49.0));
    assert_ne!(outputs(&cached), first, "the timestep must matter");
}
