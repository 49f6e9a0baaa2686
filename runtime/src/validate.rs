//! Load-time checks: after [`validate_payload`] accepts a payload, every op of
//! every network can run on the buffers it names without a failed look-up, a
//! length mismatch or an integer overflow.

use crate::error::{Capacity, Error, Invalid, Result, Section};
use crate::format::{
    BufferDesc, ControllerDesc, DenseLayer, DvfDesc, Element, Head, InputDesc, Metadata,
    NetworkDesc, Op, Payload, Region, SchedulePair, WvfDesc,
};
use crate::kernels::{f32s, i32s};
use crate::layout::Layout;
use crate::network::OpDecoder;

type Check = core::result::Result<(), Invalid>;

/// Checks everything a payload promises; on success returns the scratch bytes
/// the largest network needs.
pub(crate) fn validate_payload(payload: &Payload<'_>) -> Result<usize> {
    in_section(Section::Metadata, metadata(&payload.metadata))?;
    in_section(Section::Schedule, schedule(&payload.schedule))?;
    let meta = &payload.metadata;
    in_section(Section::Actions, points(payload.actions, meta.action_dim))?;
    in_section(Section::Goals, points(payload.goals, meta.goal_dim))?;
    in_section(Section::Regions, regions(&payload.regions, meta.goal_dim))?;
    if payload.networks.is_empty() {
        return Err(invalid(Section::Payload, Invalid::Empty));
    }
    let mut scratch = 0;
    for (index, network) in payload.networks.iter().enumerate() {
        let index = index as u8;
        let duplicate = payload
            .networks
            .iter()
            .take(usize::from(index))
            .any(|earlier| earlier.name == network.name);
        if duplicate {
            return Err(invalid(Section::Network(index), Invalid::DuplicateName));
        }
        scratch = scratch.max(network_desc(index, network)?);
    }
    in_section(Section::Controller, controller(payload))?;
    Ok(scratch)
}

fn invalid(section: Section, reason: Invalid) -> Error {
    Error::Invalid { section, reason }
}

fn in_section(section: Section, check: Check) -> Result<()> {
    check.map_err(|reason| invalid(section, reason))
}

/// `found` within the range of `capacity`, else [`Invalid::OutsideCapacity`].
fn capacity(capacity: Capacity, found: usize) -> Check {
    let (min, max) = capacity.range();
    ensure(
        (min..=max).contains(&found),
        Invalid::OutsideCapacity {
            capacity,
            found: u32::try_from(found).unwrap_or(u32::MAX),
        },
    )
}

fn ensure(condition: bool, reason: Invalid) -> Check {
    if condition {
        Ok(())
    } else {
        Err(reason)
    }
}

fn expect_len(bytes: &[u8], expected: usize) -> Check {
    ensure(
        bytes.len() == expected,
        Invalid::LengthMismatch {
            expected,
            found: bytes.len(),
        },
    )
}

fn finite_f32s(bytes: &[u8], expected_len: usize) -> Check {
    expect_len(
        bytes,
        expected_len.checked_mul(4).ok_or(Invalid::OutOfRange)?,
    )?;
    ensure(f32s(bytes).all(f32::is_finite), Invalid::BadValue)
}

fn metadata(meta: &Metadata<'_>) -> Check {
    ensure(
        meta.gamma.is_finite() && meta.gamma > 0.0 && meta.gamma < 1.0,
        Invalid::BadValue,
    )?;
    ensure(
        meta.success_distance.is_finite() && meta.success_distance > 0.0,
        Invalid::BadValue,
    )?;
    if !meta.goal_in_observation.is_empty() {
        same_len(usize::from(meta.goal_dim), meta.goal_in_observation.len())?;
    }
    let inside = |&i: &u8| u16::from(i) < meta.observation_dim;
    ensure(
        meta.goal_in_observation.iter().all(inside),
        Invalid::BadValue,
    )
}

fn schedule(pairs: &[SchedulePair]) -> Check {
    let ordered = |p: &SchedulePair| {
        p.abar_t.is_finite()
            && p.abar_prev.is_finite()
            && p.abar_t > 0.0
            && p.abar_t <= p.abar_prev
            && p.abar_prev <= 1.0
    };
    ensure(pairs.iter().all(ordered), Invalid::BadValue)?;
    for pair in pairs {
        capacity(Capacity::Timestep, usize::from(pair.timestep))?;
    }
    let mut steps = pairs.iter().zip(pairs.iter().skip(1));
    ensure(
        steps.all(|(a, b)| a.timestep > b.timestep),
        Invalid::BadValue,
    )
}

/// A table of `dim`-long f32 points; a table with `dim` 0 must be empty.
fn points(bytes: &[u8], dim: u16) -> Check {
    let row = usize::from(dim) * 4;
    if row == 0 {
        return expect_len(bytes, 0);
    }
    ensure(
        bytes.len().is_multiple_of(row),
        Invalid::LengthMismatch {
            expected: bytes.len() / row * row,
            found: bytes.len(),
        },
    )?;
    finite_f32s(bytes, bytes.len() / 4)
}

fn regions(regions: &[Region], goal_dim: u16) -> Check {
    for (i, region) in regions.iter().enumerate() {
        ensure(region.name.is_ascii_alphabetic(), Invalid::BadValue)?;
        same_len(usize::from(goal_dim), region.centre.len())?;
        ensure(
            region.centre.iter().all(|c| c.is_finite())
                && region.radius.is_finite()
                && region.radius > 0.0,
            Invalid::BadValue,
        )?;
        let duplicate = regions.iter().take(i).any(|r| r.name == region.name);
        ensure(!duplicate, Invalid::DuplicateName)?;
    }
    Ok(())
}

/// Checks one network; returns its scratch bytes.
fn network_desc(index: u8, network: &NetworkDesc<'_>) -> Result<usize> {
    let section = Section::Network(index);
    let buffers = &network.buffers;
    in_section(section, ensure(!network.name.is_empty(), Invalid::Empty))?;
    for buffer in buffers {
        in_section(section, buffer_desc(buffer))?;
    }
    for (i, input) in network.inputs.iter().enumerate() {
        in_section(section, input_desc(buffers, input))?;
        let repeated = network
            .inputs
            .iter()
            .take(i)
            .any(|earlier| earlier.buffer == input.buffer);
        if repeated {
            let reason = Invalid::Aliasing {
                buffer: input.buffer,
            };
            return Err(invalid(section, reason));
        }
    }
    for &output in &network.outputs {
        in_section(section, buffer(buffers, output).map(|_| ()))?;
    }
    let mut decoder = OpDecoder::new(network);
    for op_index in 0..network.op_count {
        let section = Section::Op {
            network: index,
            op: op_index,
        };
        match decoder.next() {
            Some(Ok(op)) => in_section(section, op_desc(buffers, &op))?,
            _ => return Err(Error::Malformed { section }),
        }
    }
    if !decoder.is_exhausted() {
        return Err(Error::Malformed { section });
    }
    Ok(Layout::of(buffers).total())
}

fn buffer_desc(buffer: &BufferDesc) -> Check {
    ensure(buffer.len > 0, Invalid::Empty)?;
    match buffer.element {
        Element::F32 => Ok(()),
        Element::I8 { scale, .. } => ensure(scale.is_finite() && scale > 0.0, Invalid::BadValue),
    }
}

fn input_desc(buffers: &[BufferDesc], input: &InputDesc<'_>) -> Check {
    let len = f32_buffer(buffers, input.buffer)?;
    if input.offset.is_empty() && input.scale.is_empty() {
        return Ok(());
    }
    finite_f32s(input.offset, len)?;
    finite_f32s(input.scale, len)
}

fn buffer(buffers: &[BufferDesc], id: u8) -> core::result::Result<BufferDesc, Invalid> {
    buffers
        .get(usize::from(id))
        .copied()
        .ok_or(Invalid::NoSuchBuffer { buffer: id })
}

/// The length of an f32 buffer.
fn f32_buffer(buffers: &[BufferDesc], id: u8) -> core::result::Result<usize, Invalid> {
    match buffer(buffers, id)? {
        BufferDesc {
            len,
            element: Element::F32,
        } => Ok(usize::from(len)),
        _ => Err(Invalid::WrongElementType { buffer: id }),
    }
}

/// The length of an int8 buffer.
fn i8_buffer(buffers: &[BufferDesc], id: u8) -> core::result::Result<usize, Invalid> {
    match buffer(buffers, id)? {
        BufferDesc {
            len,
            element: Element::I8 { .. },
        } => Ok(usize::from(len)),
        _ => Err(Invalid::WrongElementType { buffer: id }),
    }
}

fn distinct(a: u8, b: u8) -> Check {
    ensure(a != b, Invalid::Aliasing { buffer: a })
}

fn same_len(expected: usize, found: usize) -> Check {
    ensure(
        expected == found,
        Invalid::LengthMismatch { expected, found },
    )
}

fn op_desc(buffers: &[BufferDesc], op: &Op<'_>) -> Check {
    match op {
        Op::Dense {
            input,
            output,
            layer,
        } => {
            distinct(*input, *output)?;
            dense(buffers, *input, *output, layer)
        }
        Op::Activation { buffer, .. } => f32_buffer(buffers, *buffer).map(|_| ()),
        Op::LayerNorm {
            buffer,
            gain,
            bias,
            epsilon,
        } => {
            let len = f32_buffer(buffers, *buffer)?;
            finite_f32s(gain, len)?;
            finite_f32s(bias, len)?;
            ensure(epsilon.is_finite() && *epsilon > 0.0, Invalid::BadValue)
        }
        Op::Add { input, output } => {
            distinct(*input, *output)?;
            same_len(f32_buffer(buffers, *output)?, f32_buffer(buffers, *input)?)
        }
        Op::Concat {
            first,
            second,
            output,
        } => {
            distinct(*first, *output)?;
            distinct(*second, *output)?;
            let joined = f32_buffer(buffers, *first)? + f32_buffer(buffers, *second)?;
            same_len(joined, f32_buffer(buffers, *output)?)
        }
        Op::TimestepEmbedding {
            input,
            output,
            max_period,
        } => {
            distinct(*input, *output)?;
            same_len(1, f32_buffer(buffers, *input)?)?;
            let len = f32_buffer(buffers, *output)?;
            ensure(
                len % 2 == 0,
                Invalid::LengthMismatch {
                    expected: len + 1,
                    found: len,
                },
            )?;
            ensure(
                max_period.is_finite() && *max_period > 1.0,
                Invalid::BadValue,
            )
        }
        Op::Quantize { input, output } => {
            same_len(i8_buffer(buffers, *output)?, f32_buffer(buffers, *input)?)
        }
        Op::Dequantize { input, output } => {
            same_len(f32_buffer(buffers, *output)?, i8_buffer(buffers, *input)?)
        }
        Op::Lookup {
            input,
            output,
            table,
        } => {
            distinct(*input, *output)?;
            same_len(i8_buffer(buffers, *output)?, i8_buffer(buffers, *input)?)?;
            expect_len(table, 256)
        }
        Op::Copy { input, output } => {
            distinct(*input, *output)?;
            let (from, to) = (buffer(buffers, *input)?, buffer(buffers, *output)?);
            same_len(usize::from(from.len), usize::from(to.len))?;
            ensure(
                from.element == to.element,
                Invalid::WrongElementType { buffer: *output },
            )
        }
    }
}

/// Largest magnitude of `w (x - zero_point)` for int8 `x`, `zero_point` and
/// weights in [-127, 127].
const MAX_W8A8_PRODUCT: i64 = 127 * 255;

/// Elements of an `n_out x n_in` weight matrix (more than a 32-bit `usize` holds
/// cannot be in a blob a 32-bit target could load).
fn matrix_len(n_in: usize, n_out: usize) -> core::result::Result<usize, Invalid> {
    n_in.checked_mul(n_out).ok_or(Invalid::OutOfRange)
}

/// A weight is in [-127, 127].
fn weight_in_range(w: &u8) -> bool {
    *w as i8 != i8::MIN
}

/// int8 weights with an f32 scale and bias per output channel.
fn scaled_int8(n_in: usize, n_out: usize, (weights, scales, bias): (&[u8], &[u8], &[u8])) -> Check {
    expect_len(weights, matrix_len(n_in, n_out)?)?;
    ensure(weights.iter().all(weight_in_range), Invalid::OutOfRange)?;
    finite_f32s(scales, n_out)?;
    finite_f32s(bias, n_out)
}

fn dense(buffers: &[BufferDesc], input: u8, output: u8, layer: &DenseLayer<'_>) -> Check {
    match layer {
        DenseLayer::F32 { weights, bias } => {
            let (n_in, n_out) = (f32_buffer(buffers, input)?, f32_buffer(buffers, output)?);
            finite_f32s(weights, matrix_len(n_in, n_out)?)?;
            finite_f32s(bias, n_out)
        }
        DenseLayer::W8 {
            weights,
            scales,
            bias,
        } => {
            let (n_in, n_out) = (f32_buffer(buffers, input)?, f32_buffer(buffers, output)?);
            scaled_int8(n_in, n_out, (weights, scales, bias))
        }
        DenseLayer::W8A8 {
            weights,
            bias,
            multipliers,
            shifts,
            activation_min,
            activation_max,
        } => {
            let (n_in, n_out) = (i8_buffer(buffers, input)?, i8_buffer(buffers, output)?);
            expect_len(weights, matrix_len(n_in, n_out)?)?;
            ensure(weights.iter().all(weight_in_range), Invalid::OutOfRange)?;
            expect_len(bias, 4 * n_out)?;
            expect_len(multipliers, 4 * n_out)?;
            expect_len(shifts, n_out)?;
            ensure(i32s(multipliers).all(|m| m >= 0), Invalid::OutOfRange)?;
            let shift_in_range = |&s: &u8| (-31..=30).contains(&(s as i8));
            ensure(shifts.iter().all(shift_in_range), Invalid::OutOfRange)?;
            ensure(activation_min <= activation_max, Invalid::OutOfRange)?;
            let largest_sum = MAX_W8A8_PRODUCT * n_in as i64;
            let fits = |b: i32| i64::from(b).abs() + largest_sum <= i64::from(i32::MAX);
            ensure(i32s(bias).all(fits), Invalid::AccumulatorOverflow)
        }
        DenseLayer::W8A8ToF32 {
            weights,
            scales,
            bias,
        } => {
            let (n_in, n_out) = (i8_buffer(buffers, input)?, f32_buffer(buffers, output)?);
            scaled_int8(n_in, n_out, (weights, scales, bias))?;
            let largest_sum = MAX_W8A8_PRODUCT * n_in as i64;
            ensure(
                largest_sum <= i64::from(i32::MAX),
                Invalid::AccumulatorOverflow,
            )
        }
    }
}

/// The controller's roles: named networks exist and their ports fit the
/// model's dimensions; the acting parameters are in range.
fn controller(payload: &Payload<'_>) -> Check {
    match &payload.controller {
        ControllerDesc::None => Ok(()),
        ControllerDesc::Wvf(wvf) => wvf_desc(payload, wvf),
        ControllerDesc::Dvf(dvf) => dvf_desc(payload, dvf),
    }
}

/// What every controller relies on: bounded widths, an achieved goal found in
/// the observation, and a bounded, non-empty action table.
fn controller_dims(payload: &Payload<'_>) -> core::result::Result<Dims, Invalid> {
    let meta = &payload.metadata;
    let dims = Dims {
        observation: usize::from(meta.observation_dim),
        goal: usize::from(meta.goal_dim),
        actions: 0,
    };
    capacity(Capacity::ObservationDim, dims.observation)?;
    capacity(Capacity::GoalDim, dims.goal)?;
    capacity(Capacity::ActionDim, usize::from(meta.action_dim))?;
    same_len(dims.goal, meta.goal_in_observation.len())?;
    let row = usize::from(meta.action_dim) * 4;
    let actions = payload.actions.len().checked_div(row).unwrap_or(0);
    ensure(actions > 0, Invalid::Empty)?;
    capacity(Capacity::Actions, actions)?;
    Ok(Dims { actions, ..dims })
}

/// The widths a controller's networks are checked against.
struct Dims {
    observation: usize,
    goal: usize,
    actions: usize,
}

/// The network called `name`.
fn named<'p, 'a>(
    payload: &'p Payload<'a>,
    name: &str,
) -> core::result::Result<&'p NetworkDesc<'a>, Invalid> {
    payload
        .networks
        .iter()
        .find(|network| network.name == name)
        .ok_or(Invalid::NoSuchNetwork)
}

/// Checks that `network` has at least `inputs.len()` inputs and
/// `outputs.len()` outputs of those lengths (the leading ports).
fn ports(network: &NetworkDesc<'_>, inputs: &[usize], outputs: &[usize]) -> Check {
    let count = |needed: usize, found: usize| {
        ensure(found >= needed, Invalid::MissingPort { needed, found })
    };
    count(inputs.len(), network.inputs.len())?;
    count(outputs.len(), network.outputs.len())?;
    let len = |id: u8| buffer(&network.buffers, id).map(|b| usize::from(b.len));
    for (input, &expected) in network.inputs.iter().zip(inputs) {
        same_len(expected, len(input.buffer)?)?;
    }
    for (&output, &expected) in network.outputs.iter().zip(outputs) {
        same_len(expected, len(output)?)?;
    }
    Ok(())
}

fn wvf_desc(payload: &Payload<'_>, wvf: &WvfDesc<'_>) -> Check {
    let dims = controller_dims(payload)?;
    let (actions, state_goal) = (dims.actions, dims.observation + 2 * dims.goal);
    ensure(!wvf.heads.is_empty(), Invalid::Empty)?;
    for (i, head) in wvf.heads.iter().enumerate() {
        if let Head::Region(name) = head {
            ensure(name.is_ascii_uppercase(), Invalid::BadValue)?;
        }
        ensure(
            !wvf.heads.iter().take(i).any(|h| h == head),
            Invalid::DuplicateName,
        )?;
    }
    let goals = payload.goals.len() / (dims.goal * 4);
    capacity(Capacity::Goals, goals)?;
    let values = wvf.heads.len() * actions;
    ports(named(payload, wvf.q)?, &[state_goal], &[values])?;
    if !wvf.behaviour.is_empty() {
        ensure(wvf.behaviour != wvf.q, Invalid::DuplicateName)?;
        ports(named(payload, wvf.behaviour)?, &[state_goal], &[actions])?;
    }
    ensure((0.0..=1.0).contains(&wvf.tau), Invalid::BadValue)
}

fn dvf_desc(payload: &Payload<'_>, dvf: &DvfDesc<'_>) -> Check {
    let Dims {
        observation, goal, ..
    } = controller_dims(payload)?;
    let steps = payload.schedule.len();
    ensure(steps > 0, Invalid::Empty)?;
    let samples = usize::from(dvf.samples);
    capacity(Capacity::Samples, samples)?;
    capacity(Capacity::BehaviourGoals, usize::from(dvf.behaviour_goals))?;
    let context = usize::from(dvf.context);
    capacity(Capacity::Context, context)?;
    let names = [dvf.condition, dvf.timestep, dvf.denoiser, dvf.reward];
    for (i, name) in names.iter().enumerate() {
        let repeated = names.iter().take(i).any(|earlier| earlier == name);
        ensure(!repeated || name.is_empty(), Invalid::DuplicateName)?;
    }
    let denoiser = named(payload, dvf.denoiser)?;
    let hidden = denoiser
        .inputs
        .get(1)
        .and_then(|input| buffer(&denoiser.buffers, input.buffer).ok())
        .map_or(0, |b| usize::from(b.len));
    ports(denoiser, &[goal, hidden, hidden], &[goal])?;
    // The goal and its flag follow the states and the action.
    let action = usize::from(payload.metadata.action_dim);
    let condition_len = observation * (context + 1) + action + goal + 1;
    ports(named(payload, dvf.condition)?, &[condition_len], &[hidden])?;
    ports(named(payload, dvf.timestep)?, &[1], &[hidden])?;
    if !dvf.reward.is_empty() {
        ports(named(payload, dvf.reward)?, &[2 * goal], &[1])?;
    }
    same_len(goal, dvf.position_low.len())?;
    same_len(goal, dvf.position_high.len())?;
    let bounds = dvf.position_low.iter().zip(&dvf.position_high);
    let ordered = |(low, high): (&f32, &f32)| low.is_finite() && high.is_finite() && low < high;
    ensure(bounds.clone().all(ordered), Invalid::BadValue)?;
    ensure(dvf.explore.is_finite(), Invalid::BadValue)
}
