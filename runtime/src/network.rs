//! Running a network: a [`Network`] handle from a loaded model and an
//! [`Executor`] that runs its ops in a caller-owned scratch arena.
//!
//! The arena keeps its buffers between calls, so a caller can run part of the
//! op sequence once (for example the condition-only part of a first layer) and
//! then the rest many times with [`Executor::run_ops`].

use core::ops::Range;

use crate::error::{Error, Result, Section};
use crate::format::{DenseLayer, Element, InputDesc, NetworkDesc, Op};
use crate::kernels::{self, f32s, W8A8Params, W8A8Weights};
use crate::layout::Layout;

/// Decodes the op sequence of a network one op at a time.
pub(crate) struct OpDecoder<'a> {
    rest: &'a [u8],
    remaining: u16,
}

impl<'a> OpDecoder<'a> {
    pub(crate) fn new(network: &NetworkDesc<'a>) -> Self {
        OpDecoder {
            rest: network.ops,
            remaining: network.op_count,
        }
    }

    /// Whether every op was decoded and no byte is left over.
    pub(crate) fn is_exhausted(&self) -> bool {
        self.remaining == 0 && self.rest.is_empty()
    }
}

impl<'a> Iterator for OpDecoder<'a> {
    type Item = core::result::Result<Op<'a>, postcard::Error>;

    fn next(&mut self) -> Option<Self::Item> {
        self.remaining = self.remaining.checked_sub(1)?;
        Some(postcard::take_from_bytes(self.rest).map(|(op, rest)| {
            self.rest = rest;
            op
        }))
    }
}

/// A network of a loaded [`crate::Model`], found by name.
#[derive(Debug, Clone, Copy)]
pub struct Network<'m, 'a> {
    desc: &'m NetworkDesc<'a>,
    index: u8,
}

impl<'m, 'a> Network<'m, 'a> {
    pub(crate) fn new(desc: &'m NetworkDesc<'a>, index: u8) -> Self {
        Network { desc, index }
    }

    /// The network's name.
    pub fn name(&self) -> &'a str {
        self.desc.name
    }

    /// Number of inputs.
    pub fn input_count(&self) -> usize {
        self.desc.inputs.len()
    }

    /// Number of outputs.
    pub fn output_count(&self) -> usize {
        self.desc.outputs.len()
    }

    /// Number of ops in the op sequence.
    pub fn op_count(&self) -> usize {
        usize::from(self.desc.op_count)
    }

    /// Length (elements) of input `index`.
    pub fn input_len(&self, index: usize) -> Result<usize> {
        let input = self.input(index)?;
        Ok(self.buffer_len(input.buffer))
    }

    /// Length (elements) of output `index`.
    pub fn output_len(&self, index: usize) -> Result<usize> {
        Ok(self.buffer_len(self.output_buffer(index)?))
    }

    /// Bytes of scratch arena [`Network::executor`] needs.
    pub fn scratch_len(&self) -> usize {
        Layout::of(&self.desc.buffers).total()
    }

    /// An executor working in `scratch`, which it clears.
    pub fn executor<'s>(&self, scratch: &'s mut [u8]) -> Result<Executor<'m, 'a, 's>> {
        let layout = Layout::of(&self.desc.buffers);
        let needed = layout.total();
        let available = scratch.len();
        let arena = scratch
            .get_mut(..needed)
            .ok_or(Error::ScratchTooSmall { needed, available })?;
        arena.fill(0);
        Ok(Executor {
            network: *self,
            layout,
            arena,
        })
    }

    fn input(&self, index: usize) -> Result<&'m InputDesc<'a>> {
        self.desc.inputs.get(index).ok_or(Error::NoSuchPort {
            index,
            count: self.input_count(),
        })
    }

    fn output_buffer(&self, index: usize) -> Result<u8> {
        self.desc
            .outputs
            .get(index)
            .copied()
            .ok_or(Error::NoSuchPort {
                index,
                count: self.output_count(),
            })
    }

    fn buffer_len(&self, id: u8) -> usize {
        self.desc
            .buffers
            .get(usize::from(id))
            .map_or(0, |b| usize::from(b.len))
    }

    fn element(&self, id: u8) -> Result<Element> {
        self.desc
            .buffers
            .get(usize::from(id))
            .map(|b| b.element)
            .ok_or(self.corrupt())
    }

    /// The error for a state validation rules out (the blob changed under us).
    fn corrupt(&self) -> Error {
        Error::Malformed {
            section: Section::Network(self.index),
        }
    }
}

/// The values of an output buffer as f32, int8 ones dequantised.
#[derive(Debug, Clone, Copy)]
pub(crate) struct OutputValues<'b> {
    bytes: &'b [u8],
    element: Element,
}

impl OutputValues<'_> {
    fn width(&self) -> usize {
        crate::layout::element_bytes(self.element)
    }

    /// Value `position` of the rest, read in place: a controller reading
    /// many values of one output takes the output once, then this.
    pub(crate) fn at(&self, position: usize) -> Option<f32> {
        let width = self.width();
        let start = position.checked_mul(width)?;
        let bytes = self.bytes.get(start..start.checked_add(width)?)?;
        match (self.element, bytes) {
            (Element::F32, &[a, b, c, d]) => Some(f32::from_le_bytes([a, b, c, d])),
            (Element::I8 { scale, zero_point }, &[q]) => {
                Some(scale * (i32::from(q as i8) - i32::from(zero_point)) as f32)
            }
            _ => None,
        }
    }

    /// [`OutputValues::at`], failing unless the value is finite.
    pub(crate) fn finite_at(&self, position: usize) -> Result<f32> {
        let value = self.at(position).ok_or(Error::WrongLength {
            expected: position.saturating_add(1),
            found: position,
        })?;
        if value.is_finite() {
            Ok(value)
        } else {
            Err(Error::NonFiniteOutput { position })
        }
    }
}

impl Iterator for OutputValues<'_> {
    type Item = f32;

    fn next(&mut self) -> Option<f32> {
        let value = self.at(0)?;
        self.bytes = self.bytes.get(self.width()..).unwrap_or_default();
        Some(value)
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let len = self.bytes.len() / self.width();
        (len, Some(len))
    }

    fn nth(&mut self, n: usize) -> Option<f32> {
        let skip = n.checked_mul(self.width())?;
        self.bytes = self.bytes.get(skip..)?;
        self.next()
    }
}

impl ExactSizeIterator for OutputValues<'_> {}

/// Runs a network's ops in a scratch arena.
///
/// ```
/// # use microvalue_runtime::Model;
/// let model = Model::from_bytes(include_bytes!("../firmware/golden/mixed.mvb"))?;
/// let network = model.network("mix-f32")?;
/// let mut scratch = [0u8; 512];
/// let mut executor = network.executor(&mut scratch)?;
/// executor.set_input(0, &[0.0; 7])?; // the observation
/// executor.run_ops(0..3)?; // its part only
/// for t in [99.0, 74.0, 49.0, 24.0] {
///     executor.set_input(1, &[t])?; // the timestep
///     executor.run_ops(3..network.op_count())?; // reuses ops 0..3
/// }
/// let mut y = [0.0f32; 5];
/// executor.read_output(0, &mut y)?;
/// # Ok::<(), microvalue_runtime::Error>(())
/// ```
pub struct Executor<'m, 'a, 's> {
    network: Network<'m, 'a>,
    layout: Layout,
    arena: &'s mut [u8],
}

impl<'m, 'a, 's> Executor<'m, 'a, 's> {
    /// The network this executor runs.
    pub fn network(&self) -> Network<'m, 'a> {
        self.network
    }

    /// Writes input `index`, normalised as the blob says; every value must be
    /// finite before and after normalisation.
    pub fn set_input(&mut self, index: usize, values: &[f32]) -> Result<()> {
        self.set_input_values(index, values.iter().copied())
    }

    /// [`Executor::set_input`] from an iterator (read twice: first checked, then written).
    pub(crate) fn set_input_values<I>(&mut self, index: usize, values: I) -> Result<()>
    where
        I: ExactSizeIterator<Item = f32> + Clone,
    {
        let input = self.network.input(index)?;
        let expected = self.network.buffer_len(input.buffer);
        if values.len() != expected {
            return Err(Error::WrongLength {
                expected,
                found: values.len(),
            });
        }
        let corrupt = self.network.corrupt();
        let bytes = self
            .layout
            .range(input.buffer)
            .and_then(|range| self.arena.get_mut(range))
            .ok_or(corrupt)?;
        let normalised = || {
            let offsets = f32s(input.offset).chain(core::iter::repeat(0.0));
            let scales = f32s(input.scale).chain(core::iter::repeat(1.0));
            values
                .clone()
                .zip(offsets.zip(scales))
                .map(|(raw, (offset, scale))| (raw, (raw - offset) * scale))
        };
        let bad = |(raw, value): (f32, f32)| !raw.is_finite() || !value.is_finite();
        if let Some((position, (raw, _))) = normalised().enumerate().find(|&(_, pair)| bad(pair)) {
            return Err(if raw.is_finite() {
                Error::InputOutOfRange { position }
            } else {
                Error::NonFiniteInput { position }
            });
        }
        kernels::write_f32s(bytes, normalised().map(|(_, value)| value));
        Ok(())
    }

    /// The values of output `index` as f32 (int8 dequantised), unchecked.
    pub(crate) fn output_values(&self, index: usize) -> Result<OutputValues<'_>> {
        let id = self.network.output_buffer(index)?;
        Ok(OutputValues {
            bytes: self.buffer(id)?,
            element: self.network.element(id)?,
        })
    }

    /// Runs the whole op sequence.
    pub fn run(&mut self) -> Result<()> {
        self.run_ops(0..self.network.op_count())
    }

    /// Runs the ops in `ops` (indices into the op sequence); buffers written
    /// by earlier calls keep their values.
    pub fn run_ops(&mut self, ops: Range<usize>) -> Result<()> {
        let count = self.network.op_count();
        if ops.end > count || ops.start > ops.end {
            return Err(Error::NoSuchOps {
                end: ops.end,
                count,
            });
        }
        let decoder = OpDecoder::new(self.network.desc);
        for op in decoder.take(ops.end).skip(ops.start) {
            let op = op.map_err(|_| self.network.corrupt())?;
            self.execute(&op)?;
        }
        Ok(())
    }

    /// Reads output `index` as f32 (an int8 buffer is dequantised); fails if
    /// a value is not finite.
    pub fn read_output(&self, index: usize, out: &mut [f32]) -> Result<()> {
        let id = self.network.output_buffer(index)?;
        let expected = self.network.buffer_len(id);
        if out.len() != expected {
            return Err(Error::WrongLength {
                expected,
                found: out.len(),
            });
        }
        let bytes = self.output_bytes(index)?;
        match self.network.element(id)? {
            Element::F32 => {
                for (slot, value) in out.iter_mut().zip(f32s(bytes)) {
                    *slot = value;
                }
            }
            Element::I8 { scale, zero_point } => {
                for (slot, &q) in out.iter_mut().zip(bytes) {
                    *slot = scale * (i32::from(q as i8) - i32::from(zero_point)) as f32;
                }
            }
        }
        match out.iter().position(|v| !v.is_finite()) {
            Some(position) => Err(Error::NonFiniteOutput { position }),
            None => Ok(()),
        }
    }

    /// The raw bytes of output `index`: little-endian f32, or int8.
    pub fn output_bytes(&self, index: usize) -> Result<&[u8]> {
        let id = self.network.output_buffer(index)?;
        self.buffer(id)
    }

    fn buffer(&self, id: u8) -> Result<&[u8]> {
        self.layout
            .range(id)
            .and_then(|range| self.arena.get(range))
            .ok_or(self.network.corrupt())
    }

    fn buffer_mut(&mut self, id: u8) -> Result<&mut [u8]> {
        let corrupt = self.network.corrupt();
        self.layout
            .range(id)
            .and_then(|range| self.arena.get_mut(range))
            .ok_or(corrupt)
    }

    /// Buffer `read` shared and buffer `write` exclusive; they never overlap
    /// in the layout when they are distinct.
    fn read_write(&mut self, read: u8, write: u8) -> Result<(&[u8], &mut [u8])> {
        let corrupt = self.network.corrupt();
        let (r, w) = match (self.layout.range(read), self.layout.range(write)) {
            (Some(r), Some(w)) if read != write => (r, w),
            _ => return Err(corrupt),
        };
        let split = if r.end <= w.start {
            self.arena
                .split_at_mut_checked(w.start)
                .and_then(|(low, high)| Some((low.get(r)?, high.get_mut(..w.end - w.start)?)))
        } else {
            self.arena
                .split_at_mut_checked(r.start)
                .and_then(|(low, high)| Some((high.get(..r.end - r.start)?, low.get_mut(w)?)))
        };
        split.ok_or(corrupt)
    }

    fn execute(&mut self, op: &Op<'_>) -> Result<()> {
        let corrupt = self.network.corrupt();
        match *op {
            Op::Dense {
                input,
                output,
                ref layer,
            } => self.dense(input, output, layer),
            Op::Activation { buffer, function } => {
                kernels::activation_in_place(function, self.buffer_mut(buffer)?);
                Ok(())
            }
            Op::LayerNorm {
                buffer,
                gain,
                bias,
                epsilon,
            } => {
                kernels::layer_norm(self.buffer_mut(buffer)?, gain, bias, epsilon);
                Ok(())
            }
            Op::Add { input, output } => {
                let (x, y) = self.read_write(input, output)?;
                kernels::add_in_place(x, y);
                Ok(())
            }
            Op::Concat {
                first,
                second,
                output,
            } => {
                let (a, y) = self.read_write(first, output)?;
                let split = a.len();
                y.get_mut(..split).ok_or(corrupt)?.copy_from_slice(a);
                let (b, y) = self.read_write(second, output)?;
                let tail = y.get_mut(split..).ok_or(corrupt)?;
                if tail.len() != b.len() {
                    return Err(corrupt);
                }
                tail.copy_from_slice(b);
                Ok(())
            }
            Op::TimestepEmbedding {
                input,
                output,
                max_period,
            } => {
                let (t, y) = self.read_write(input, output)?;
                let t = f32s(t).next().unwrap_or(0.0);
                kernels::timestep_embedding(t, y, max_period);
                Ok(())
            }
            Op::Quantize { input, output } => {
                let Element::I8 { scale, zero_point } = self.network.element(output)? else {
                    return Err(corrupt);
                };
                let (x, y) = self.read_write(input, output)?;
                kernels::quantize(x, y, scale, zero_point);
                Ok(())
            }
            Op::Lookup {
                input,
                output,
                table,
            } => {
                let (x, y) = self.read_write(input, output)?;
                kernels::lookup(x, y, table);
                Ok(())
            }
            Op::Dequantize { input, output } => {
                let Element::I8 { scale, zero_point } = self.network.element(input)? else {
                    return Err(corrupt);
                };
                let (x, y) = self.read_write(input, output)?;
                kernels::dequantize(x, y, scale, zero_point);
                Ok(())
            }
            Op::Copy { input, output } => {
                let (x, y) = self.read_write(input, output)?;
                if x.len() != y.len() {
                    return Err(corrupt);
                }
                y.copy_from_slice(x);
                Ok(())
            }
        }
    }

    fn dense(&mut self, input: u8, output: u8, layer: &DenseLayer<'_>) -> Result<()> {
        let corrupt = self.network.corrupt();
        let zero_points = (self.network.element(input)?, self.network.element(output)?);
        let (x, y) = self.read_write(input, output)?;
        match *layer {
            DenseLayer::F32 { weights, bias } => kernels::dense_f32(x, y, weights, bias),
            DenseLayer::W8 {
                weights,
                scales,
                bias,
            } => kernels::dense_w8(x, y, weights, scales, bias),
            DenseLayer::W8A8 {
                weights,
                bias,
                multipliers,
                shifts,
                activation_min,
                activation_max,
            } => {
                let (
                    Element::I8 {
                        zero_point: input_zero_point,
                        ..
                    },
                    Element::I8 {
                        zero_point: output_zero_point,
                        ..
                    },
                ) = zero_points
                else {
                    return Err(corrupt);
                };
                let layer = W8A8Weights {
                    weights,
                    bias,
                    multipliers,
                    shifts,
                };
                let params = W8A8Params {
                    input_zero_point,
                    output_zero_point,
                    activation_min,
                    activation_max,
                };
                kernels::dense_w8a8(x, y, layer, params);
            }
            DenseLayer::W8A8ToF32 {
                weights,
                scales,
                bias,
            } => {
                let (Element::I8 { zero_point, .. }, Element::F32) = zero_points else {
                    return Err(corrupt);
                };
                kernels::dense_w8a8_to_f32(x, y, weights, (scales, bias), zero_point);
            }
        }
        Ok(())
    }
}
