//! Controllers: choosing an action of the blob's action table from an
//! observation and an objective (a goal, or a task expression over regions).
//!
//! * [`WvfController`]: World Value Functions, `Q(s, a) = max over goals` of
//!   the task's Boolean composition of the heads, optionally restricted to
//!   what discrete BCQ's behaviour model allows.
//! * [`DvfController`]: Diffusion Value Functions, `Q(s, a)` from N futures of
//!   the occupancy model drawn with the fixed K-step DDIM sampler, valued by an
//!   analytic or learned reward.
//!
//! * [`BlobController`]: whichever of the two the blob's controller section names.
//!
//! Both are built from a loaded [`Model`] whose controller section names
//! their networks (`FORMAT.md`, "Controllers") and a caller-owned scratch
//! buffer of [`required_scratch`] bytes. They allocate nothing, keep fixed
//! capacities ([`crate::format`]'s `MAX_*` constants), never panic, and fail
//! only with a typed [`Error`] on bad input.
//!
//! ```
//! use microvalue_runtime::control::{required_scratch, Controller, Objective, WvfController};
//! use microvalue_runtime::Model;
//! # fn act(blob: &[u8]) -> microvalue_runtime::Result<()> {
//! let model = Model::from_bytes(blob)?;
//! let mut scratch = [0u8; 4096];
//! let needed = required_scratch(&model)?;
//! let mut controller = WvfController::new(&model, &mut scratch[..needed])?;
//! let observation = [0.1, 0.0, 0.2, 0.0, 0.0, 0.0];
//! let action = controller.act(&observation, Objective::Goal(&[0.0, 0.1, 0.1]), 0)?;
//! assert!(action.index < model.actions().len());
//! # Ok(())
//! # }
//! ```

mod blob;
mod dvf;
mod noise;
mod sampler;
mod wvf;

pub use blob::BlobController;
pub use dvf::{DvfController, DvfReward};
pub use noise::NoiseRng;
pub use wvf::WvfController;

use crate::error::{Error, Result, Section};
use crate::format::ControllerDesc;
use crate::model::Model;
use crate::point::Point;
use crate::task::TaskExpr;

/// What the controller is asked to achieve.
#[derive(Debug, Clone, Copy)]
pub enum Objective<'t> {
    /// Reach this point of goal space (`goal_dim` values).
    Goal(&'t [f32]),
    /// End in a region that satisfies this task expression.
    Task(&'t TaskExpr),
}

/// The chosen action.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Action {
    /// Index in the blob's action table.
    pub index: usize,
    /// The action table's entry (`action_dim` values).
    pub vector: Point,
    /// The value the choice maximised (`Q(s, a)` of the objective).
    pub value: f32,
}

/// A controller that acts on one observation at a time.
pub trait Controller {
    /// Forgets the past (call at the start of an episode).
    fn reset(&mut self);

    /// The action for `observation` (`observation_dim` values) and
    /// `objective`; `seed` seeds any sampling (a DVF's noise), so one call is
    /// a pure function of the model, the observations since [`Controller::reset`],
    /// the objective and the seed.
    fn act(&mut self, observation: &[f32], objective: Objective<'_>, seed: u64) -> Result<Action>;
}

/// Bytes of scratch the controller named by the model's controller section needs.
pub fn required_scratch(model: &Model<'_>) -> Result<usize> {
    match model.controller() {
        ControllerDesc::None => Err(Error::ControllerMismatch),
        ControllerDesc::Wvf(_) => WvfController::required_scratch(model),
        ControllerDesc::Dvf(_) => DvfController::required_scratch(model),
    }
}

/// The error for a state that load-time validation rules out.
fn corrupt() -> Error {
    Error::Malformed {
        section: Section::Controller,
    }
}

/// The first maximum of `values` with its index (`None` when empty).
fn first_argmax(values: impl Iterator<Item = f32>) -> Option<(usize, f32)> {
    values
        .enumerate()
        .fold(None, |best, (index, value)| match best {
            Some((_, top)) if top >= value => best,
            _ => Some((index, value)),
        })
}

/// The action at `index` of the model's table.
fn action_at(model: &Model<'_>, index: usize, value: f32) -> Result<Action> {
    let vector = model.actions().point(index).ok_or_else(corrupt)?;
    Ok(Action {
        index,
        vector,
        value,
    })
}

/// Fails unless `values` has `expected` entries, all finite.
fn check_input(values: &[f32], expected: usize) -> Result<()> {
    if values.len() != expected {
        return Err(Error::WrongLength {
            expected,
            found: values.len(),
        });
    }
    match values.iter().position(|v| !v.is_finite()) {
        Some(position) => Err(Error::NonFiniteInput { position }),
        None => Ok(()),
    }
}

/// Fails unless `goal` is a finite point of the model's goal space.
fn check_goal(model: &Model<'_>, goal: &[f32]) -> Result<()> {
    check_input(goal, usize::from(model.metadata().goal_dim))
}

/// The achieved goal inside `observation` (checked to have the model's width): the
/// components the metadata's `goal_in_observation` names.
fn achieved_goal(model: &Model<'_>, observation: &[f32]) -> Result<Point> {
    let indices = &model.metadata().goal_in_observation;
    let mut point = Point::zeros(indices.len()).ok_or_else(corrupt)?;
    for (slot, &i) in point.iter_mut().zip(indices.iter()) {
        *slot = *observation.get(usize::from(i)).ok_or_else(corrupt)?;
    }
    Ok(point)
}
