//! Multilayer perceptrons: the burn module that trains, and its plain f32 twin that acts.
//!
//! Both compute `y = W_n relu(... relu(W_1 x + b_1) ...) + b_n`. The f32 twin
//! ([`DenseNetwork`]) is what controllers evaluate and what the exporter quantises, so a trained
//! network leaves burn through [`Mlp::to_dense`] and never needs burn again.
use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor};
use serde::{Deserialize, Serialize};

use crate::int8_grid::WeightGrid;
use crate::{Result, TrainerError};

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

/// One fully connected layer in plain f32: `y = W x + b`, `W` row-major `[outputs][inputs]`
/// (a row is one output's dot product). Every plain network of the trainer is made of these:
/// the WVFs' MLPs here, the DVF's denoiser and reward model (`dvf::denoiser`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DenseLayer {
    /// Input width.
    pub inputs: usize,
    /// Output width.
    pub outputs: usize,
    /// Weights, row-major `[outputs][inputs]`.
    pub weight: Vec<f32>,
    /// Biases, `[outputs]` (all zero for a layer trained without bias).
    pub bias: Vec<f32>,
}

impl DenseLayer {
    /// `y = W x + b`.
    pub fn apply(&self, x: &[f32]) -> Vec<f32> {
        let mut y = self.bias.clone();
        self.accumulate(x, &mut y);
        y
    }

    /// `y += W x` (no bias).
    pub fn accumulate(&self, x: &[f32], y: &mut [f32]) {
        for (row, out) in self.weight.chunks_exact(self.inputs).zip(y.iter_mut()) {
            *out += row.iter().zip(x).map(|(w, v)| w * v).sum::<f32>();
        }
    }

    /// Multiply-accumulates of one application.
    pub fn macs(&self) -> usize {
        self.inputs * self.outputs
    }

    fn forward_into(&self, x: &[f32], y: &mut Vec<f32>) {
        y.clear();
        y.extend(
            self.weight
                .chunks_exact(self.inputs)
                .zip(&self.bias)
                .map(|(row, b)| row.iter().zip(x).map(|(w, v)| w * v).sum::<f32>() + b),
        );
    }
}

/// An MLP in plain f32 (ReLU between layers, none after the last), for acting and export.
#[derive(Clone, Debug, PartialEq)]
pub struct DenseNetwork {
    /// The layers, input first.
    pub layers: Vec<DenseLayer>,
}

impl DenseNetwork {
    /// Builds a network from layers, checking that consecutive widths agree.
    pub fn new(layers: Vec<DenseLayer>) -> Result<Self> {
        if layers.is_empty() {
            return Err(TrainerError::BadConfig(
                "a network needs at least one layer".into(),
            ));
        }
        for (i, layer) in layers.iter().enumerate() {
            if layer.weight.len() != layer.inputs * layer.outputs
                || layer.bias.len() != layer.outputs
            {
                return Err(TrainerError::BadConfig(format!(
                    "layer {i}: {} weights and {} biases for {}x{}",
                    layer.weight.len(),
                    layer.bias.len(),
                    layer.outputs,
                    layer.inputs
                )));
            }
            if i > 0 && layers[i - 1].outputs != layer.inputs {
                return Err(TrainerError::BadConfig(format!(
                    "layer {i} takes {} inputs but layer {} gives {}",
                    layer.inputs,
                    i - 1,
                    layers[i - 1].outputs
                )));
            }
        }
        Ok(DenseNetwork { layers })
    }

    /// Input width.
    pub fn inputs(&self) -> usize {
        self.layers[0].inputs
    }

    /// Output width.
    pub fn outputs(&self) -> usize {
        self.layers[self.layers.len() - 1].outputs
    }

    /// Forward pass of one input vector.
    ///
    /// # Panics
    /// If `x.len()` is not [`inputs`](Self::inputs).
    pub fn forward(&self, x: &[f32]) -> Vec<f32> {
        assert_eq!(x.len(), self.inputs(), "network input width");
        let mut current = x.to_vec();
        let mut next = Vec::new();
        let last = self.layers.len() - 1;
        for (i, layer) in self.layers.iter().enumerate() {
            layer.forward_into(&current, &mut next);
            if i < last {
                next.iter_mut().for_each(|v| *v = v.max(0.0));
            }
            std::mem::swap(&mut current, &mut next);
        }
        current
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
