//! Lowering a [`Graph`] to runtime ops in one quantisation [`Mode`].
//!
//! * `f32`: every tensor an f32 buffer, every Dense an f32 layer.
//! * `w8`: the same buffers, int8 weights per output channel
//!   (`docs/method.md#per-channel-weights`).
//!   With a [`Calibration`], weights are rounded against the layer's calibration
//!   inputs ([`quantise_weights_compensated`]) rather than to nearest: same
//!   scales, same int8 range, same kernels, smaller output error.
//! * `w8a8`: every Dense between hidden tensors runs integer-only between int8
//!   buffers whose scale and zero point come from calibration; a ReLU after it
//!   is fused into the output clamp, and consecutive integer layers pass int8
//!   buffers straight on; weights are rounded as in `w8`. The float ops
//!   (LayerNorm, Mish, Add, the timestep embedding) read f32, so the lowering
//!   inserts `Quantize` / `Dequantize` where a tensor changes domain; Mish on a
//!   tensor an integer layer wrote, which a Dense reads next, is a table
//!   (`Lookup`) into the quantisation calibrated for that Dense's input. A
//!   network's input and output layers keep f32 outputs: at the output, one
//!   int8 scale over all Q heads (or noise components) would leave about 255
//!   levels for values whose action-to-action differences are a small fraction
//!   of their range. Such a layer whose input is int8 already (the Q head after
//!   an integer hidden layer) accumulates in integers and scales to f32
//!   (`W8A8ToF32`: the same int8 values and weights as dequantising first,
//!   with an exact sum); one with an f32 input keeps int8 weights on f32
//!   activations (`W8`). At the input, one int8 scale over the raw features
//!   (a noisy 3-D position, a state and a goal) is the largest single error,
//!   and keeping it in f32 costs only a layer with few inputs. A Dense whose output is added into a residual stream (the second
//!   layer of a DVF denoiser block) keeps them too: its int8 output's rounding
//!   would go straight into the stream, and it is the larger of the two integer
//!   layers' errors (`docs/quantisation.md#what-stays-f32-and-why`).

use std::collections::BTreeMap;

use microvalue_model::dense::DenseLayer;
use microvalue_runtime::format::Activation;

use crate::blob::NetworkBuilder;
use crate::graph::{Graph, Layer, TensorId};
use crate::quantise::{
    activation_table, integer_dense_w8a8, quantise_weights, quantise_weights_compensated,
    ActivationQuant, InputMoments, WeightRounding,
};
use crate::ExportError;

/// How dense layers are stored and computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// f32 weights and activations: the reference.
    F32,
    /// int8 weights per output channel, f32 activations.
    W8,
    /// int8 weights and activations (integer-only hidden layers).
    W8A8,
}

impl Mode {
    /// The mode's name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Mode::F32 => "f32",
            Mode::W8 => "w8",
            Mode::W8A8 => "w8a8",
        }
    }
}

impl std::str::FromStr for Mode {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        match text {
            "f32" => Ok(Mode::F32),
            "w8" => Ok(Mode::W8),
            "w8a8" => Ok(Mode::W8A8),
            other => Err(format!("unknown mode {other:?}: use f32, w8 or w8a8")),
        }
    }
}

/// What calibration inputs showed, per Dense layer (by position in the graph's
/// layers): the value ranges `(min, max)` of its input and of its output after
/// any ReLU, for `w8a8`'s activation quantisation, and its inputs' second
/// moments, for rounding its weights (both int8 modes).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Calibration {
    rounding: WeightRounding,
    ranges: BTreeMap<usize, [(f32, f32); 2]>,
    moments: BTreeMap<usize, InputMoments>,
}

impl Calibration {
    /// Nothing observed yet; weights will be rounded as `rounding` says.
    pub fn new(rounding: WeightRounding) -> Self {
        Calibration {
            rounding,
            ..Calibration::default()
        }
    }

    /// Adds one case of layer `layer`'s `input` and `output`.
    pub fn observe(&mut self, layer: usize, input: &[f32], output: &[f32]) {
        let entry = self
            .ranges
            .entry(layer)
            .or_insert([(f32::INFINITY, f32::NEG_INFINITY); 2]);
        for (range, values) in entry.iter_mut().zip([input, output]) {
            for &v in values {
                range.0 = range.0.min(v);
                range.1 = range.1.max(v);
            }
        }
        if self.rounding == WeightRounding::Compensated {
            self.moments
                .entry(layer)
                .or_insert_with(|| InputMoments::new(input.len()))
                .observe(input);
        }
    }

    fn quant(&self, layer: usize, which: usize) -> Option<ActivationQuant> {
        let (min, max) = self.ranges.get(&layer)?[which];
        (min <= max).then(|| ActivationQuant::from_range(min, max))
    }

    /// Layer `layer`'s weights in int8: compensated rounding where it saw
    /// inputs and that rounding was asked for, round to nearest elsewhere.
    fn weights(&self, layer: usize, affine: &DenseLayer) -> (Vec<i8>, Vec<f32>) {
        match self.moments.get(&layer) {
            Some(moments) => quantise_weights_compensated(&affine.weight, affine.inputs, moments),
            None => quantise_weights(&affine.weight, affine.inputs),
        }
    }
}

/// Where a tensor's current value lives during lowering.
#[derive(Debug, Clone, Copy, Default)]
struct Place {
    /// Its f32 buffer, if it has one.
    f32_buffer: Option<u8>,
    /// Whether the f32 buffer holds the current value.
    f32_current: bool,
    /// An int8 buffer holding the current value, with its quantisation.
    int8_buffer: Option<(u8, ActivationQuant)>,
}

struct Lowering<'g> {
    graph: &'g Graph,
    calibration: Option<&'g Calibration>,
    network: NetworkBuilder,
    places: Vec<Place>,
}

/// The graph as a network of runtime ops in `mode`; `w8a8` needs a
/// `calibration`, `w8` rounds its weights to nearest without one.
pub fn lower(
    graph: &Graph,
    mode: Mode,
    calibration: Option<&Calibration>,
) -> Result<NetworkBuilder, ExportError> {
    let mut lowering = Lowering {
        graph,
        calibration,
        network: NetworkBuilder::new(&graph.name),
        places: vec![Place::default(); graph.lens.len()],
    };
    for port in &graph.inputs {
        let buffer = lowering.f32_buffer(port.tensor)?;
        lowering.places[port.tensor].f32_current = true;
        let normalisation = port
            .normalisation
            .as_ref()
            .map(|(offset, scale)| (offset.as_slice(), scale.as_slice()));
        lowering.network.input(buffer, normalisation);
    }
    for (index, layer) in graph.layers.iter().enumerate() {
        match (mode, layer) {
            (Mode::W8A8, Layer::Dense { input, output, .. })
                if !graph.is_input(*input)
                    && !graph.is_output(*output)
                    && !graph.is_residual_branch(*output) =>
            {
                let calibration = calibration.ok_or(ExportError::NoCalibration)?;
                lowering.integer_dense(index, layer, calibration)?;
            }
            _ => lowering.float_layer(mode, index, layer)?,
        }
    }
    for &tensor in &graph.outputs {
        let buffer = lowering.current_f32(tensor)?;
        lowering.network.output(buffer);
    }
    Ok(lowering.network)
}

fn len16(len: usize) -> Result<u16, ExportError> {
    u16::try_from(len).map_err(|_| ExportError::TooLarge {
        what: "tensor length",
        value: len,
    })
}

impl Lowering<'_> {
    /// The tensor's f32 buffer, created on first use.
    fn f32_buffer(&mut self, tensor: TensorId) -> Result<u8, ExportError> {
        if let Some(buffer) = self.places[tensor].f32_buffer {
            return Ok(buffer);
        }
        let buffer = self.network.f32_buffer(len16(self.graph.lens[tensor])?)?;
        self.places[tensor].f32_buffer = Some(buffer);
        Ok(buffer)
    }

    /// The tensor's f32 buffer holding its current value (dequantised if it lives in int8).
    fn current_f32(&mut self, tensor: TensorId) -> Result<u8, ExportError> {
        let buffer = self.f32_buffer(tensor)?;
        let place = self.places[tensor];
        if !place.f32_current {
            let (int8, _) = place.int8_buffer.ok_or(ExportError::Internal(
                "a tensor is read before it is written",
            ))?;
            self.network
                .op(&microvalue_runtime::format::Op::Dequantize {
                    input: int8,
                    output: buffer,
                })?;
            self.places[tensor].f32_current = true;
        }
        Ok(buffer)
    }

    /// The tensor's f32 buffer, about to be written in float: the int8 copy goes stale.
    fn written_f32(&mut self, tensor: TensorId) -> Result<u8, ExportError> {
        let buffer = self.f32_buffer(tensor)?;
        self.places[tensor] = Place {
            f32_buffer: Some(buffer),
            f32_current: true,
            int8_buffer: None,
        };
        Ok(buffer)
    }

    /// The updated-in-place f32 buffer of a tensor.
    fn updated_f32(&mut self, tensor: TensorId) -> Result<u8, ExportError> {
        self.current_f32(tensor)?;
        self.written_f32(tensor)
    }

    fn float_layer(&mut self, mode: Mode, index: usize, layer: &Layer) -> Result<(), ExportError> {
        match layer {
            Layer::Dense {
                input,
                output,
                affine,
                relu,
            } => {
                let y = match (mode, self.places[*input].int8_buffer) {
                    (Mode::W8A8, Some((x, quant))) => {
                        let y = self.written_f32(*output)?;
                        let (weights, weight_scales) = self.int8_weights(index, affine);
                        let scales: Vec<f32> =
                            weight_scales.iter().map(|s| s * quant.scale).collect();
                        self.network
                            .dense_w8a8_to_f32(x, y, &weights, &scales, &affine.bias)?;
                        y
                    }
                    _ => {
                        let x = self.current_f32(*input)?;
                        let y = self.written_f32(*output)?;
                        self.float_dense(mode, index, x, y, affine)?;
                        y
                    }
                };
                if *relu {
                    self.network.activation(y, Activation::Relu)?;
                }
            }
            Layer::Mish(tensor) => {
                if !self.integer_mish(mode, index, *tensor)? {
                    let buffer = self.updated_f32(*tensor)?;
                    self.network.activation(buffer, Activation::Mish)?;
                }
            }
            Layer::LayerNorm {
                tensor,
                gain,
                bias,
                epsilon,
            } => {
                let buffer = self.updated_f32(*tensor)?;
                self.network.layer_norm(buffer, gain, bias, *epsilon)?;
            }
            Layer::Add { input, output } => {
                let x = self.current_f32(*input)?;
                let y = self.updated_f32(*output)?;
                self.network.op(&microvalue_runtime::format::Op::Add {
                    input: x,
                    output: y,
                })?;
            }
            Layer::TimestepEmbedding {
                input,
                output,
                max_period,
            } => {
                let x = self.current_f32(*input)?;
                let y = self.written_f32(*output)?;
                self.network
                    .op(&microvalue_runtime::format::Op::TimestepEmbedding {
                        input: x,
                        output: y,
                        max_period: *max_period,
                    })?;
            }
            Layer::Copy { from, to } => self.copy(*from, *to)?,
        }
        Ok(())
    }

    fn float_dense(
        &mut self,
        mode: Mode,
        index: usize,
        x: u8,
        y: u8,
        affine: &DenseLayer,
    ) -> Result<(), ExportError> {
        match mode {
            Mode::F32 => self.network.dense_f32(x, y, &affine.weight, &affine.bias)?,
            Mode::W8 | Mode::W8A8 => {
                let (weights, scales) = self.int8_weights(index, affine);
                self.network
                    .dense_w8(x, y, &weights, &scales, &affine.bias)?
            }
        };
        Ok(())
    }

    /// In `w8a8`, Mish on a tensor that lives in int8 as a table lookup into
    /// the quantisation calibrated for the Dense that is the very next layer
    /// and reads it (its calibrated input is exactly the Mish output); false
    /// (nothing emitted) where that does not apply.
    fn integer_mish(
        &mut self,
        mode: Mode,
        index: usize,
        tensor: TensorId,
    ) -> Result<bool, ExportError> {
        let (Mode::W8A8, Some((x, input_quant)), Some(calibration)) =
            (mode, self.places[tensor].int8_buffer, self.calibration)
        else {
            return Ok(false);
        };
        let reader = index + 1;
        let read_next = matches!(
            self.graph.layers.get(reader),
            Some(Layer::Dense { input, .. }) if *input == tensor
        );
        let Some(output_quant) = read_next.then(|| calibration.quant(reader, 0)).flatten() else {
            return Ok(false);
        };
        let len = len16(self.graph.lens[tensor])?;
        let y = self
            .network
            .i8_buffer(len, output_quant.scale, output_quant.zero_point)?;
        let table = activation_table(Activation::Mish, input_quant, output_quant);
        self.network.lookup(x, y, &table)?;
        self.places[tensor] = Place {
            f32_buffer: self.places[tensor].f32_buffer,
            f32_current: false,
            int8_buffer: Some((y, output_quant)),
        };
        Ok(true)
    }

    /// Layer `index`'s int8 weights and per-channel scales: rounded against
    /// its calibration inputs where there are some, to nearest otherwise.
    fn int8_weights(&self, index: usize, affine: &DenseLayer) -> (Vec<i8>, Vec<f32>) {
        match self.calibration {
            Some(calibration) => calibration.weights(index, affine),
            None => quantise_weights(&affine.weight, affine.inputs),
        }
    }

    /// `to = from`, in f32.
    fn copy(&mut self, from: TensorId, to: TensorId) -> Result<(), ExportError> {
        let input = self.current_f32(from)?;
        let output = self.written_f32(to)?;
        self.network
            .op(&microvalue_runtime::format::Op::Copy { input, output })?;
        Ok(())
    }

    fn integer_dense(
        &mut self,
        index: usize,
        layer: &Layer,
        calibration: &Calibration,
    ) -> Result<(), ExportError> {
        let Layer::Dense {
            input,
            output,
            affine,
            relu,
        } = layer
        else {
            return Err(ExportError::Internal("integer_dense of a non-Dense layer"));
        };
        let uncalibrated = || ExportError::Uncalibrated {
            network: self.graph.name.clone(),
            layer: index,
        };
        let (x_quant, x) = match self.places[*input].int8_buffer {
            Some((buffer, quant)) => (quant, buffer),
            None => {
                let quant = calibration.quant(index, 0).ok_or_else(uncalibrated)?;
                let source = self.current_f32(*input)?;
                let len = len16(self.graph.lens[*input])?;
                let buffer = self.network.i8_buffer(len, quant.scale, quant.zero_point)?;
                self.network.op(&microvalue_runtime::format::Op::Quantize {
                    input: source,
                    output: buffer,
                })?;
                self.places[*input].int8_buffer = Some((buffer, quant));
                (quant, buffer)
            }
        };
        let y_quant = calibration.quant(index, 1).ok_or_else(uncalibrated)?;
        let y = self.network.i8_buffer(
            len16(self.graph.lens[*output])?,
            y_quant.scale,
            y_quant.zero_point,
        )?;
        let weights = calibration.weights(index, affine);
        let quantised = integer_dense_w8a8(weights, &affine.bias, x_quant, y_quant, *relu);
        self.network.dense_w8a8(x, y, &quantised)?;
        self.places[*output] = Place {
            f32_buffer: self.places[*output].f32_buffer,
            f32_current: false,
            int8_buffer: Some((y, y_quant)),
        };
        Ok(())
    }
}
