//! The WVF controller: `pi(s) = argmax_a max_{g in G} Q(s, g, a)` over the
//! task's composition of the heads, each goal among the actions discrete BCQ
//! allows towards it.

use crate::control::{
    achieved_goal, action_at, check_goal, check_input, corrupt, first_argmax, Action, Controller,
    Objective,
};
use crate::error::{Error, Result};
use crate::format::{
    ControllerDesc, Head, WvfDesc, MAX_ACTIONS, MAX_GOAL_DIM, MAX_OBSERVATION_DIM,
};
use crate::model::Model;
use crate::network::{Network, OutputValues};
use crate::task::TaskAlgebra;

/// Acts with the blob's World Value Function (`ControllerDesc::Wvf`).
///
/// For a goal, the value of action `a` is the `Reach` head of `q` at that
/// goal. For a task, it is the maximum over the blob's goal table of the
/// task's composition of the heads (`|` max, `&` min, `!A` = `SUP + INF - A`).
/// With a goal-conditioned behaviour network, each goal counts only the
/// actions with `exp(logit - max logit) >= tau` towards it.
pub struct WvfController<'m, 'a, 's> {
    model: &'m Model<'a>,
    desc: &'m WvfDesc<'a>,
    q: Network<'m, 'a>,
    behaviour: Option<Network<'m, 'a>>,
    scratch: &'s mut [u8],
}

impl<'m, 'a, 's> WvfController<'m, 'a, 's> {
    /// The controller of `model`, working in `scratch` (at least
    /// [`WvfController::required_scratch`] bytes).
    pub fn new(model: &'m Model<'a>, scratch: &'s mut [u8]) -> Result<Self> {
        let ControllerDesc::Wvf(desc) = model.controller() else {
            return Err(Error::ControllerMismatch);
        };
        let q = model.network(desc.q)?;
        let behaviour = match desc.behaviour {
            "" => None,
            name => Some(model.network(name)?),
        };
        let needed = Self::required_scratch(model)?;
        if scratch.len() < needed {
            return Err(Error::ScratchTooSmall {
                needed,
                available: scratch.len(),
            });
        }
        Ok(WvfController {
            model,
            desc,
            q,
            behaviour,
            scratch,
        })
    }

    /// The model the controller acts with.
    pub fn model(&self) -> &'m Model<'a> {
        self.model
    }

    /// Bytes of scratch the controller of `model` needs: its networks run one
    /// after another in the same arena.
    pub fn required_scratch(model: &Model<'_>) -> Result<usize> {
        let ControllerDesc::Wvf(desc) = model.controller() else {
            return Err(Error::ControllerMismatch);
        };
        let q = model.network(desc.q)?.scratch_len();
        let behaviour = match desc.behaviour {
            "" => 0,
            name => model.network(name)?.scratch_len(),
        };
        Ok(q.max(behaviour))
    }

    /// `Q(s, a)` of `objective` for every action of the table: the maximum
    /// over the goals of the composed heads, each goal counting only the
    /// actions discrete BCQ's behaviour model allows towards it (`-inf` for
    /// an action allowed at no goal). `values` has one entry per action.
    pub fn q_values(
        &mut self,
        observation: &[f32],
        objective: Objective<'_>,
        values: &mut [f32],
    ) -> Result<()> {
        let dim = usize::from(self.model.metadata().observation_dim);
        check_input(observation, dim)?;
        let actions = self.model.actions().len();
        if values.len() != actions {
            return Err(Error::WrongLength {
                expected: actions,
                found: values.len(),
            });
        }
        let goals = self.model.goals();
        let (goal_count, reach) = match objective {
            Objective::Goal(goal) => {
                check_goal(self.model, goal)?;
                let reach = self.desc.heads.iter().position(|h| *h == Head::Reach);
                (1, Some(reach.ok_or(Error::UnsupportedObjective)?))
            }
            Objective::Task(_) if goals.is_empty() => return Err(Error::UnsupportedObjective),
            Objective::Task(_) => (goals.len(), None),
        };
        values.fill(f32::NEG_INFINITY);
        let mut input = [0.0f32; STATE_GOAL];
        let input = input.get_mut(..self.state_goal_len()).ok_or_else(corrupt)?;
        let achieved = achieved_goal(self.model, observation)?;
        let mut at_goal = [0.0f32; MAX_ACTIONS];
        let at_goal = at_goal.get_mut(..actions).ok_or_else(corrupt)?;
        let mut allowed = [true; MAX_ACTIONS];
        let allowed = allowed.get_mut(..actions).ok_or_else(corrupt)?;
        let heads = HeadIndex::of(&self.desc.heads);
        for g in 0..goal_count {
            let table_goal;
            let goal = match objective {
                Objective::Goal(goal) => goal,
                Objective::Task(_) => {
                    table_goal = goals.point(g).ok_or_else(corrupt)?;
                    &table_goal
                }
            };
            state_goal(observation, goal, &achieved, input);
            let mut executor = self.q.executor(self.scratch)?;
            executor.set_input(0, input)?;
            executor.run()?;
            let q = executor.output_values(0)?;
            for (action, slot) in at_goal.iter_mut().enumerate() {
                *slot = match (objective, reach) {
                    (Objective::Task(task), _) => task.evaluate(&mut HeadAlgebra {
                        q,
                        heads: &heads,
                        actions,
                        action,
                    })?,
                    (Objective::Goal(_), head) => {
                        q.finite_at(head.unwrap_or(0) * actions + action)?
                    }
                };
            }
            self.allowed_towards(input, allowed)?;
            let counted = at_goal.iter().zip(allowed.iter());
            for (slot, (&value, &ok)) in values.iter_mut().zip(counted) {
                if ok {
                    *slot = larger(*slot, value);
                }
            }
        }
        Ok(())
    }

    /// Which actions discrete BCQ's behaviour model allows at `observation`
    /// heading for `goal` (all of them without a behaviour network):
    /// `allowed` has one entry per action.
    pub fn allowed_actions(
        &mut self,
        observation: &[f32],
        goal: &[f32],
        allowed: &mut [bool],
    ) -> Result<()> {
        let dim = usize::from(self.model.metadata().observation_dim);
        check_input(observation, dim)?;
        check_goal(self.model, goal)?;
        let actions = self.model.actions().len();
        if allowed.len() != actions {
            return Err(Error::WrongLength {
                expected: actions,
                found: allowed.len(),
            });
        }
        let mut input = [0.0f32; STATE_GOAL];
        let input = input.get_mut(..self.state_goal_len()).ok_or_else(corrupt)?;
        let achieved = achieved_goal(self.model, observation)?;
        state_goal(observation, goal, &achieved, input);
        self.allowed_towards(input, allowed)
    }

    /// Width of the networks' input: `observation_dim + 2 goal_dim`.
    fn state_goal_len(&self) -> usize {
        let meta = self.model.metadata();
        usize::from(meta.observation_dim) + 2 * usize::from(meta.goal_dim)
    }

    /// [`WvfController::allowed_actions`] from the raw state-goal `input`.
    fn allowed_towards(&mut self, input: &[f32], allowed: &mut [bool]) -> Result<()> {
        let Some(behaviour) = self.behaviour else {
            allowed.fill(true);
            return Ok(());
        };
        let mut executor = behaviour.executor(self.scratch)?;
        executor.set_input(0, input)?;
        executor.run()?;
        let logits = executor.output_values(0)?;
        let mut top = f32::NEG_INFINITY;
        for action in 0..allowed.len() {
            top = larger(top, logits.finite_at(action)?);
        }
        for (action, slot) in allowed.iter_mut().enumerate() {
            let logit = logits.finite_at(action)?;
            // G(a|s,g) / max G = exp(logit - max logit), as discrete BCQ acts.
            *slot = libm::expf(logit - top) >= self.desc.tau;
        }
        Ok(())
    }
}

impl Controller for WvfController<'_, '_, '_> {
    /// A WVF has no memory: nothing to forget.
    fn reset(&mut self) {}

    /// The first arg-max of [`WvfController::q_values`]; `seed` is unused
    /// (the choice is deterministic).
    fn act(&mut self, observation: &[f32], objective: Objective<'_>, _seed: u64) -> Result<Action> {
        let actions = self.model.actions().len();
        let mut values = [0.0f32; MAX_ACTIONS];
        let values = values.get_mut(..actions).ok_or_else(corrupt)?;
        self.q_values(observation, objective, values)?;
        let (index, value) = first_argmax(values.iter().copied()).ok_or_else(corrupt)?;
        action_at(self.model, index, value)
    }
}

/// The larger of two values that are not NaN (every value here is checked
/// finite, or is the starting `-inf`): one compare, where `f32::max` is a
/// libm call on the Cortex-M4, whose FPU has no VMAXNM.
fn larger(a: f32, b: f32) -> f32 {
    if b > a {
        b
    } else {
        a
    }
}

/// The smaller of two values that are not NaN (see [`larger`]).
fn smaller(a: f32, b: f32) -> f32 {
    if b < a {
        b
    } else {
        a
    }
}

/// Most values of a state-goal input.
const STATE_GOAL: usize = MAX_OBSERVATION_DIM + 2 * MAX_GOAL_DIM;

/// The raw input of `q`: `[observation, goal, goal - achieved goal]`.
fn state_goal(observation: &[f32], goal: &[f32], achieved: &[f32], input: &mut [f32]) {
    let relative = goal.iter().zip(achieved).map(|(g, p)| g - p);
    let values = observation.iter().chain(goal).copied().chain(relative);
    for (slot, value) in input.iter_mut().zip(values) {
        *slot = value;
    }
}

/// Where the region, SUP and INF heads are among the q network's heads,
/// found once per step rather than once per value read.
struct HeadIndex {
    /// By region letter, `A` first.
    regions: [Option<usize>; 26],
    sup: Option<usize>,
    inf: Option<usize>,
}

impl HeadIndex {
    fn of(heads: &[Head]) -> Self {
        let mut index = HeadIndex {
            regions: [None; 26],
            sup: None,
            inf: None,
        };
        // Backwards, so that a head listed twice is found at its first place.
        for (position, head) in heads.iter().enumerate().rev() {
            match *head {
                Head::Region(name) => {
                    let slot = index.regions.get_mut(usize::from(name.wrapping_sub(b'A')));
                    if let Some(slot) = slot {
                        *slot = Some(position);
                    }
                }
                Head::Sup => index.sup = Some(position),
                Head::Inf => index.inf = Some(position),
                Head::Reach => {}
            }
        }
        index
    }
}

/// The WVF reading of a task for one action at one goal: leaves are the heads'
/// values, `|` max, `&` min, `!x` = `SUP + INF - x`.
struct HeadAlgebra<'e> {
    /// The q network's output, read in place.
    q: OutputValues<'e>,
    heads: &'e HeadIndex,
    actions: usize,
    action: usize,
}

impl HeadAlgebra<'_> {
    fn value(&self, head: usize) -> Result<f32> {
        self.q.finite_at(head * self.actions + self.action)
    }
}

impl TaskAlgebra for HeadAlgebra<'_> {
    type Value = Result<f32>;

    fn leaf(&mut self, region: usize) -> Result<f32> {
        match self.heads.regions.get(region).copied().flatten() {
            Some(head) => self.value(head),
            // The task module keeps region indices below 26, so this is a capital letter.
            None => Err(Error::UnknownRegion {
                name: char::from(b'A'.saturating_add(region as u8)),
            }),
        }
    }

    fn or(&mut self, a: Result<f32>, b: Result<f32>) -> Result<f32> {
        Ok(larger(a?, b?))
    }

    fn and(&mut self, a: Result<f32>, b: Result<f32>) -> Result<f32> {
        Ok(smaller(a?, b?))
    }

    fn not(&mut self, a: Result<f32>) -> Result<f32> {
        let a = a?;
        let sup = self.value(self.heads.sup.ok_or(Error::NoBounds)?)?;
        let inf = self.value(self.heads.inf.ok_or(Error::NoBounds)?)?;
        Ok((sup + inf) - a)
    }
}
