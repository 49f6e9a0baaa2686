//! A network as the exporter sees it: f32 tensors and layers that update them,
//! one description for two readers. [`Graph::forward`] evaluates it in f32 on
//! the host (calibration taps activations there), and [`crate::lower`] turns it
//! into runtime ops in each quantisation mode.
//!
//! Layers update tensors in place, as the runtime's ops do, so a graph maps to a
//! few scratch buffers; a [`Layer::Copy`] keeps a value that an in-place layer
//! would destroy (the residual input of a pre-norm block).

use microvalue_model::dense::DenseLayer;
use microvalue_model::int8_grid::round_to_grid;

/// Index of a tensor of a [`Graph`].
pub type TensorId = usize;

/// One step of a graph.
#[derive(Debug, Clone, PartialEq)]
pub enum Layer {
    /// `output = W input + b`, then `max(., 0)` when `relu`.
    Dense {
        /// Tensor read.
        input: TensorId,
        /// Tensor written (distinct from `input`).
        output: TensorId,
        /// Weights `[outputs][inputs]` and bias.
        affine: DenseLayer,
        /// A ReLU follows (fused into the output clamp in `w8a8`).
        relu: bool,
    },
    /// Mish in place.
    Mish(TensorId),
    /// Layer normalisation in place.
    LayerNorm {
        /// The tensor.
        tensor: TensorId,
        /// Gain per element.
        gain: Vec<f32>,
        /// Bias per element.
        bias: Vec<f32>,
        /// Added to the variance.
        epsilon: f32,
    },
    /// `output += input`.
    Add {
        /// Tensor read.
        input: TensorId,
        /// Tensor updated.
        output: TensorId,
    },
    /// The sinusoidal embedding of the scalar in `input` (length 1).
    TimestepEmbedding {
        /// Tensor of length 1.
        input: TensorId,
        /// Tensor of even length.
        output: TensorId,
        /// Longest period.
        max_period: f32,
    },
    /// `to = from`.
    Copy {
        /// Tensor read.
        from: TensorId,
        /// Tensor written.
        to: TensorId,
    },
}

/// A network input: a tensor the caller writes through `(raw - offset) * scale`.
#[derive(Debug, Clone, PartialEq)]
pub struct GraphInput {
    /// The tensor.
    pub tensor: TensorId,
    /// `(offset, scale)` per element, or none.
    pub normalisation: Option<(Vec<f32>, Vec<f32>)>,
}

/// A network: named tensors and the layers that compute them.
#[derive(Debug, Clone, PartialEq)]
pub struct Graph {
    /// The network's name in the blob.
    pub name: String,
    /// Length of every tensor.
    pub lens: Vec<usize>,
    /// Inputs, in port order.
    pub inputs: Vec<GraphInput>,
    /// Outputs, in port order.
    pub outputs: Vec<TensorId>,
    /// Layers, in execution order.
    pub layers: Vec<Layer>,
}

/// What a Dense layer saw during [`Graph::forward`].
pub struct DenseTap<'a> {
    /// Position of the layer in [`Graph::layers`].
    pub layer: usize,
    /// Its input.
    pub input: &'a [f32],
    /// Its output (after the ReLU, if any).
    pub output: &'a [f32],
}

impl Graph {
    /// An empty graph called `name`.
    pub fn new(name: &str) -> Self {
        Graph {
            name: name.to_owned(),
            lens: Vec::new(),
            inputs: Vec::new(),
            outputs: Vec::new(),
            layers: Vec::new(),
        }
    }

    /// Adds a tensor of `len` elements.
    pub fn tensor(&mut self, len: usize) -> TensorId {
        self.lens.push(len);
        self.lens.len() - 1
    }

    /// Adds an input tensor of `len` elements with its normalisation.
    pub fn input(&mut self, len: usize, normalisation: Option<(Vec<f32>, Vec<f32>)>) -> TensorId {
        let tensor = self.tensor(len);
        self.inputs.push(GraphInput {
            tensor,
            normalisation,
        });
        tensor
    }

    /// Adds a Dense layer writing a new tensor, which it returns.
    pub fn dense(&mut self, input: TensorId, affine: &DenseLayer, relu: bool) -> TensorId {
        let output = self.tensor(affine.outputs);
        self.layers.push(Layer::Dense {
            input,
            output,
            affine: affine.clone(),
            relu,
        });
        output
    }

    /// Whether `tensor` is an output of the graph.
    pub fn is_output(&self, tensor: TensorId) -> bool {
        self.outputs.contains(&tensor)
    }

    /// Whether `tensor` is added into another tensor (a residual branch's output).
    pub fn is_residual_branch(&self, tensor: TensorId) -> bool {
        self.layers
            .iter()
            .any(|layer| matches!(layer, Layer::Add { input, .. } if *input == tensor))
    }

    /// Whether `tensor` is one of the network's inputs.
    pub fn is_input(&self, tensor: TensorId) -> bool {
        self.inputs.iter().any(|port| port.tensor == tensor)
    }

    /// The same graph with every dense layer's weights rounded to `bits` bits
    /// ([`round_to_grid`]).
    pub fn with_rounded_weights(&self, bits: u32) -> Graph {
        let mut graph = self.clone();
        for layer in &mut graph.layers {
            if let Layer::Dense { affine, .. } = layer {
                affine.weight = round_to_grid(&affine.weight, affine.inputs, bits);
            }
        }
        graph
    }

    /// Whether every dense layer's weights are on the `bits`-bit grid already
    /// ([`round_to_grid`] leaves them as they are), as a checkpoint trained
    /// with `--int8-steps` stores them for 8 bits.
    pub fn weights_on_grid(&self, bits: u32) -> bool {
        self.layers.iter().all(|layer| match layer {
            Layer::Dense { affine, .. } => {
                round_to_grid(&affine.weight, affine.inputs, bits) == affine.weight
            }
            _ => true,
        })
    }

    /// Multiply-accumulates of one pass.
    pub fn macs(&self) -> usize {
        let dense = |layer: &Layer| match layer {
            Layer::Dense { affine, .. } => affine.macs(),
            _ => 0,
        };
        self.layers.iter().map(dense).sum()
    }

    /// Runs the graph in f32 on raw `inputs` (one slice per input, before
    /// normalisation), calling `tap` after every Dense layer, and returns the outputs.
    ///
    /// # Panics
    /// If an input has the wrong length (the exporter builds every input itself).
    pub fn forward(&self, inputs: &[&[f32]], mut tap: impl FnMut(DenseTap<'_>)) -> Vec<Vec<f32>> {
        let mut values: Vec<Vec<f32>> = self.lens.iter().map(|&len| vec![0.0; len]).collect();
        for (port, raw) in self.inputs.iter().zip(inputs) {
            assert_eq!(raw.len(), self.lens[port.tensor], "input of {}", self.name);
            values[port.tensor] = match &port.normalisation {
                Some((offset, scale)) => raw
                    .iter()
                    .zip(offset.iter().zip(scale))
                    .map(|(x, (o, s))| (x - o) * s)
                    .collect(),
                None => raw.to_vec(),
            };
        }
        for (index, layer) in self.layers.iter().enumerate() {
            match layer {
                Layer::Dense {
                    input,
                    output,
                    affine,
                    relu,
                } => {
                    let mut y = affine.apply(&values[*input]);
                    if *relu {
                        y.iter_mut().for_each(|v| *v = v.max(0.0));
                    }
                    tap(DenseTap {
                        layer: index,
                        input: &values[*input],
                        output: &y,
                    });
                    values[*output] = y;
                }
                Layer::Mish(t) => values[*t]
                    .iter_mut()
                    .for_each(|v| *v = microvalue_model::dvf::dense::mish(*v)),
                Layer::LayerNorm {
                    tensor,
                    gain,
                    bias,
                    epsilon,
                } => {
                    let norm = microvalue_model::dvf::dense::Norm {
                        gamma: gain.clone(),
                        beta: bias.clone(),
                        epsilon: *epsilon,
                    };
                    norm.apply(&mut values[*tensor]);
                }
                Layer::Add { input, output } => {
                    let x = values[*input].clone();
                    values[*output].iter_mut().zip(x).for_each(|(y, x)| *y += x);
                }
                Layer::TimestepEmbedding {
                    input,
                    output,
                    max_period,
                } => {
                    let t = values[*input][0];
                    let half = self.lens[*output] / 2;
                    let freq = |i: usize| (-max_period.ln() * i as f32 / half as f32).exp();
                    let sin = (0..half).map(|i| (t * freq(i)).sin());
                    let cos = (0..half).map(|i| (t * freq(i)).cos());
                    values[*output] = sin.chain(cos).collect();
                }
                Layer::Copy { from, to } => values[*to] = values[*from].clone(),
            }
        }
        self.outputs.iter().map(|&t| values[t].clone()).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn affine(inputs: usize, outputs: usize, first: f32) -> DenseLayer {
        DenseLayer {
            inputs,
            outputs,
            weight: (0..inputs * outputs)
                .map(|i| first + 0.137 * i as f32)
                .collect(),
            bias: (0..outputs).map(|i| 0.01 * i as f32).collect(),
        }
    }

    /// Every dense layer's weights move onto the grid (2 bits: minus the row's
    /// largest magnitude, 0 or plus it); biases and every other layer stay.
    #[test]
    fn rounding_the_weights_changes_every_dense_layer_and_nothing_else() {
        let mut graph = Graph::new("g");
        let x = graph.input(3, Some((vec![0.5; 3], vec![2.0; 3])));
        let h = graph.dense(x, &affine(3, 4, -0.8), true);
        graph.layers.push(Layer::LayerNorm {
            tensor: h,
            gain: vec![1.5; 4],
            bias: vec![0.1; 4],
            epsilon: 1e-5,
        });
        let y = graph.dense(h, &affine(4, 2, 0.3), false);
        graph.outputs.push(y);
        let rounded = graph.with_rounded_weights(2);
        assert_eq!(rounded.inputs, graph.inputs);
        assert_eq!(rounded.layers[1], graph.layers[1], "the LayerNorm");
        let mut dense_layers = 0;
        for (new, old) in rounded.layers.iter().zip(&graph.layers) {
            let (Layer::Dense { affine: new, .. }, Layer::Dense { affine: old, .. }) = (new, old)
            else {
                continue;
            };
            dense_layers += 1;
            assert_eq!(new.bias, old.bias);
            assert_ne!(new.weight, old.weight);
            for (new, old) in new
                .weight
                .chunks(old.inputs)
                .zip(old.weight.chunks(old.inputs))
            {
                let largest = old.iter().fold(0.0f32, |m, w| m.max(w.abs()));
                assert!(
                    new.iter().all(|w| [0.0, largest].contains(&w.abs())),
                    "{new:?}"
                );
            }
        }
        assert_eq!(dense_layers, 2);
    }
}
