//! Multilayer perceptrons in burn, the WVF learners' networks.
//!
//! An [`Mlp`] computes `y = W_n relu(... relu(W_1 x + b_1) ...) + b_n`, as its f32 twin
//! `microvalue_model`'s [`DenseNetwork`] does. The twin is what controllers evaluate and what
//! the exporter quantises, so a trained network leaves burn through [`Mlp::to_dense`] and never
//! needs burn again.
use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor};
use serde::{Deserialize, Serialize};

use crate::weight_grid::WeightGrid;
use microvalue_model::dense::{DenseLayer, DenseNetwork};

/// Layer sizes of an MLP.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct MlpShape {
    /// Input width.
    pub input: usize,
    /// Hidden widths, in order (ReLU after each).
    pub hidden: Vec<usize>,
    /// Output width (no activation).
    pub output: usize,
}

impl MlpShape {
    /// Widths of every layer boundary: input, hidden..., output.
    pub fn widths(&self) -> Vec<usize> {
        let mut widths = Vec::with_capacity(self.hidden.len() + 2);
        widths.push(self.input);
        widths.extend(&self.hidden);
        widths.push(self.output);
        widths
    }

    /// Multiply-accumulates of one forward pass.
    pub fn macs(&self) -> usize {
        self.widths().windows(2).map(|w| w[0] * w[1]).sum()
    }
}

/// A trainable MLP with ReLU hidden layers.
#[derive(Module, Debug)]
pub struct Mlp {
    layers: Vec<Linear>,
}

impl Mlp {
    /// A freshly initialised network (burn's default Kaiming-uniform initialisation, drawn from
    /// the device's seeded generator).
    pub fn new(shape: &MlpShape, device: &Device) -> Self {
        let layers = shape
            .widths()
            .windows(2)
            .map(|w| LinearConfig::new(w[0], w[1]).init(device))
            .collect();
        Mlp { layers }
    }

    /// Forward pass over a batch `[batch, input]`, giving `[batch, output]`.
    pub fn forward(&self, input: Tensor<2>) -> Tensor<2> {
        self.forward_on(input, WeightGrid::Float)
    }

    /// [`forward`](Self::forward) with the weights of `grid`.
    pub fn forward_on(&self, input: Tensor<2>, grid: WeightGrid) -> Tensor<2> {
        let last = self.layers.len() - 1;
        let mut x = input;
        for (i, layer) in self.layers.iter().enumerate() {
            x = grid.linear(layer, x);
            if i < last {
                x = relu(x);
            }
        }
        x
    }

    /// The weights as plain f32 layers.
    pub fn to_dense(&self) -> DenseNetwork {
        self.to_dense_on(WeightGrid::Float)
    }

    /// The weights as plain f32 layers, as `grid` stores them.
    pub fn to_dense_on(&self, grid: WeightGrid) -> DenseNetwork {
        let layers = self
            .layers
            .iter()
            .map(|layer| {
                let weight = layer.weight.val();
                let [inputs, outputs] = weight.dims();
                // burn stores [in, out]; dense layers are row-major [out][in] so a row is one
                // output's dot product, the layout the runtime's kernels read.
                let weight: Vec<f32> = weight
                    .transpose()
                    .into_data()
                    .convert::<f32>()
                    .try_into_vec::<f32>()
                    .expect("f32 tensor data");
                let bias: Vec<f32> = match &layer.bias {
                    Some(b) => b
                        .val()
                        .into_data()
                        .convert::<f32>()
                        .try_into_vec::<f32>()
                        .expect("f32 tensor data"),
                    None => vec![0.0; outputs],
                };
                DenseLayer {
                    inputs,
                    outputs,
                    weight: grid.stored(weight, inputs),
                    bias,
                }
            })
            .collect();
        DenseNetwork { layers }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::TensorData;

    #[test]
    fn dense_twin_matches_burn_forward() {
        let device = Device::flex();
        device.seed(7);
        let shape = MlpShape {
            input: 5,
            hidden: vec![8, 7],
            output: 3,
        };
        let mlp = Mlp::new(&shape, &device);
        let x: Vec<f32> = (0..10).map(|i| (i as f32 * 0.37).sin()).collect();
        let burn_out: Vec<f32> = mlp
            .forward(Tensor::from_data(
                TensorData::new(x.clone(), [2, 5]),
                &device,
            ))
            .into_data()
            .try_into_vec::<f32>()
            .unwrap();
        let dense = mlp.to_dense();
        for row in 0..2 {
            let y = dense.forward(&x[row * 5..row * 5 + 5]);
            for (a, b) in y.iter().zip(&burn_out[row * 3..row * 3 + 3]) {
                // Same f32 arithmetic in a different summation order: a few ulps apart.
                assert!((a - b).abs() < 1e-5, "{a} vs {b}");
            }
        }
        assert_eq!(shape.macs(), 5 * 8 + 8 * 7 + 7 * 3);
    }

    #[test]
    fn mismatched_layers_are_rejected() {
        let layer = |i, o| DenseLayer {
            inputs: i,
            outputs: o,
            weight: vec![0.0; i * o],
            bias: vec![0.0; o],
        };
        assert!(DenseNetwork::new(vec![layer(3, 4), layer(5, 2)]).is_err());
        assert!(DenseNetwork::new(vec![layer(3, 4), layer(4, 2)]).is_ok());
        assert!(DenseNetwork::new(vec![]).is_err());
    }
}
