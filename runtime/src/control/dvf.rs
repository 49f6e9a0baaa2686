//! The DVF controller: for every action, N futures of the occupancy model from
//! the K-step DDIM sampler, `Q(s, a) = mean r(x) / (1 - gamma)` (plus the
//! exploration bonus), and the first arg-max.
//!
//! The condition carries the goal of the behaviour whose occupancy is sampled
//! (as the trainer's controller acts): for a goal objective that goal; for a
//! task, the blob's `behaviour_goals` regions of the task's set nearest the
//! achieved goal in turn (their centres), keeping the best Q per action (generalised
//! policy improvement over those behaviours). A model without `uses_goal` is
//! asked once, with the goal hidden.

use crate::control::noise::NoiseRng;
use crate::control::sampler::ddim_step;
use crate::control::{
    achieved_goal, action_at, check_goal, check_input, corrupt, Action, Controller, Objective,
};
use crate::error::{Error, Result};
use crate::format::{
    ControllerDesc, DvfDesc, SchedulePair, MAX_ACTIONS, MAX_ACTION_DIM, MAX_CONTEXT, MAX_GOAL_DIM,
    MAX_OBSERVATION_DIM, MAX_REGIONS, MAX_SAMPLES,
};
use crate::model::Model;
use crate::network::{Executor, Network};
use crate::point::{distance, Point};
use crate::task::{RegionSet, TaskExpr, MAX_REGIONS as TASK_REGIONS};

/// Most values of an observation history (`L + 1` observations).
const HISTORY: usize = (MAX_CONTEXT + 1) * MAX_OBSERVATION_DIM;
/// Most values of a raw condition: the history, an action, the goal and its flag.
const CONDITION: usize = HISTORY + MAX_ACTION_DIM + MAX_GOAL_DIM + 1;

/// Which reward values a sampled future `x` (a point of goal space).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum DvfReward {
    /// Goal: `-||x - g||`. Task: minus the distance to the nearest centre of
    /// the task's regions.
    #[default]
    Dense,
    /// Goal: 0 within the blob's `success_distance` of `g`, else -1. Task: 1
    /// inside a region of the task's set, else 0.
    Sparse,
    /// Goal only: the blob's learned reward network `r(x, g)`.
    Learned,
}

/// The reward of one control step, resolved from the objective.
#[derive(Debug, Clone, Copy)]
enum Valuation {
    GoalDistance(Point),
    GoalReached(Point),
    NearestRegion(RegionSet),
    InRegions(RegionSet),
    Learned(Point),
}

/// The networks of a DVF, found once.
#[derive(Clone, Copy)]
struct DvfNetworks<'m, 'a> {
    condition: Network<'m, 'a>,
    timestep: Network<'m, 'a>,
    denoiser: Network<'m, 'a>,
    reward: Option<Network<'m, 'a>>,
}

impl<'m, 'a> DvfNetworks<'m, 'a> {
    fn of(model: &'m Model<'a>) -> Result<(Self, &'m DvfDesc<'a>)> {
        let ControllerDesc::Dvf(desc) = model.controller() else {
            return Err(Error::ControllerMismatch);
        };
        let networks = DvfNetworks {
            condition: model.network(desc.condition)?,
            timestep: model.network(desc.timestep)?,
            denoiser: model.network(desc.denoiser)?,
            reward: match desc.reward {
                "" => None,
                name => Some(model.network(name)?),
            },
        };
        Ok((networks, desc))
    }

    /// Width `h` of the first layer's parts.
    fn hidden(&self) -> usize {
        self.denoiser.input_len(1).unwrap_or(0)
    }

    /// Arena bytes: the four networks side by side, then the cached
    /// timestep parts (`K x h` f32).
    fn scratch_lens(&self, steps: usize) -> [usize; 5] {
        [
            self.condition.scratch_len(),
            self.timestep.scratch_len(),
            self.denoiser.scratch_len(),
            self.reward.map_or(0, |r| r.scratch_len()),
            steps * self.hidden() * 4,
        ]
    }
}

/// Acts with the blob's Diffusion Value Function (`ControllerDesc::Dvf`).
///
/// The condition part of the denoiser's first layer is computed once per
/// action and the timestep part once per sampler step, and both are reused
/// across the N samples and K steps ([`DvfController::set_reuse`] turns that
/// off to measure what it saves). The initial noise is a Latin hypercube from
/// [`NoiseRng`] ([`NoiseRng::fill_latin_hypercube`]).
pub struct DvfController<'m, 'a, 's> {
    model: &'m Model<'a>,
    desc: &'m DvfDesc<'a>,
    networks: DvfNetworks<'m, 'a>,
    reward: DvfReward,
    reuse: bool,
    explore: f32,
    history: [f32; HISTORY],
    history_len: usize,
    scratch: &'s mut [u8],
}

impl<'m, 'a, 's> DvfController<'m, 'a, 's> {
    /// The controller of `model` valuing futures with `reward`, working in
    /// `scratch` (at least [`DvfController::required_scratch`] bytes).
    pub fn new(model: &'m Model<'a>, scratch: &'s mut [u8], reward: DvfReward) -> Result<Self> {
        let (networks, desc) = DvfNetworks::of(model)?;
        if reward == DvfReward::Learned && networks.reward.is_none() {
            return Err(Error::UnsupportedObjective);
        }
        let needed = Self::required_scratch(model)?;
        if scratch.len() < needed {
            return Err(Error::ScratchTooSmall {
                needed,
                available: scratch.len(),
            });
        }
        Ok(DvfController {
            model,
            desc,
            networks,
            reward,
            reuse: true,
            explore: desc.explore,
            history: [0.0; HISTORY],
            history_len: 0,
            scratch,
        })
    }

    /// Bytes of scratch the controller of `model` needs: every network's
    /// arena and the `K x h` cached timestep parts.
    pub fn required_scratch(model: &Model<'_>) -> Result<usize> {
        let (networks, _) = DvfNetworks::of(model)?;
        Ok(networks.scratch_lens(model.schedule().len()).iter().sum())
    }

    /// Whether the condition and timestep parts are computed once and reused
    /// (the default) or recomputed for every denoiser pass (same results,
    /// for the benchmark).
    pub fn set_reuse(&mut self, reuse: bool) {
        self.reuse = reuse;
    }

    /// Values futures with `reward` from now on; the blob's learned reward
    /// without a reward network is refused ([`Error::UnsupportedObjective`])
    /// and leaves the reward as it was.
    pub fn set_reward(&mut self, reward: DvfReward) -> Result<()> {
        if reward == DvfReward::Learned && self.networks.reward.is_none() {
            return Err(Error::UnsupportedObjective);
        }
        self.reward = reward;
        Ok(())
    }

    /// Sets the weight of the exploration bonus `mean ||x - position||`
    /// (the blob's `explore` by default; 0 turns it off). A non-finite weight
    /// is refused and leaves the weight as it was.
    pub fn set_explore(&mut self, weight: f32) -> Result<()> {
        if !weight.is_finite() {
            return Err(Error::NonFiniteInput { position: 0 });
        }
        self.explore = weight;
        Ok(())
    }

    /// `Q(s, a)` for every action (`values` has one entry per action), with
    /// the exploration bonus; for a task with a goal-conditioned model, the
    /// maximum over the behaviour goals of the task's regions. `history` holds
    /// the last observations, oldest first and the current one last,
    /// `observation_dim` values each: 1 to `L + 1` of them (a shorter history
    /// is padded with its oldest observation, as at the start of an episode;
    /// a longer one is cut).
    pub fn q_values(
        &mut self,
        history: &[f32],
        objective: Objective<'_>,
        seed: u64,
        values: &mut [f32],
    ) -> Result<()> {
        values.fill(f32::NEG_INFINITY);
        self.each_goal(history, objective, seed, values.len(), |goal_values| {
            for (slot, value) in values.iter_mut().zip(goal_values) {
                *slot = slot.max(*value);
            }
        })
    }

    /// The action after the observations in `history` (as in
    /// [`DvfController::q_values`]): the first with the strictly largest Q
    /// over the behaviour goals of `objective`, goal by goal nearest first
    /// (the trainer's rule). The controller's own history is neither read nor
    /// changed, so a caller that keeps the history itself (the C ABI) acts as
    /// [`Controller::act`] does.
    pub fn act_after(
        &mut self,
        history: &[f32],
        objective: Objective<'_>,
        seed: u64,
    ) -> Result<Action> {
        let actions = self.model.actions().len();
        let mut best = None::<(usize, f32)>;
        self.each_goal(history, objective, seed, actions, |goal_values| {
            for (index, &value) in goal_values.iter().enumerate() {
                if best.is_none_or(|(_, top)| value > top) {
                    best = Some((index, value));
                }
            }
        })?;
        let (index, value) = best.ok_or_else(corrupt)?;
        action_at(self.model, index, value)
    }

    /// Calls `visit` with the Q of every action (`actions` of them, checked
    /// against the table) under each behaviour goal of `objective`.
    fn each_goal(
        &mut self,
        history: &[f32],
        objective: Objective<'_>,
        seed: u64,
        actions: usize,
        mut visit: impl FnMut(&[f32]),
    ) -> Result<()> {
        let table = self.model.actions().len();
        if actions != table {
            return Err(Error::WrongLength {
                expected: table,
                found: actions,
            });
        }
        let valuation = self.valuation(objective)?;
        let mut raw = [0.0f32; CONDITION];
        let here = self.condition_history(history, &mut raw)?;
        let mut values = [0.0f32; MAX_ACTIONS];
        let values = values.get_mut(..actions).ok_or_else(corrupt)?;
        match (objective, self.desc.uses_goal) {
            (Objective::Task(task), true) => {
                let mut nearest = [(0.0f32, here); MAX_REGIONS];
                let count = self.nearest_task_regions(task, &here, &mut nearest);
                // A task none of whose regions the blob has gives no behaviour to value.
                if count == 0 {
                    return Err(Error::UnsupportedObjective);
                }
                let goals = count.min(usize::from(self.desc.behaviour_goals));
                for (_, centre) in nearest.iter().take(goals) {
                    self.set_goal(&mut raw, Some(centre))?;
                    self.goal_values(&mut raw, &here, valuation, seed, values)?;
                    visit(values);
                }
            }
            (objective, uses_goal) => {
                let goal = match objective {
                    Objective::Goal(goal) if uses_goal => Some(goal),
                    _ => None,
                };
                self.set_goal(&mut raw, goal)?;
                self.goal_values(&mut raw, &here, valuation, seed, values)?;
                visit(values);
            }
        }
        Ok(())
    }

    /// `Q(s, a)` for every action of the raw condition `raw` (history and goal
    /// in place), with the exploration bonus around `here`.
    fn goal_values(
        &mut self,
        raw: &mut [f32],
        here: &[f32],
        valuation: Valuation,
        seed: u64,
        values: &mut [f32],
    ) -> Result<()> {
        let samples = usize::from(self.desc.samples);
        let goal_dim = usize::from(self.model.metadata().goal_dim);
        let mut noise = [Point::zeros(goal_dim).ok_or_else(corrupt)?; MAX_SAMPLES];
        let noise = noise.get_mut(..samples).ok_or_else(corrupt)?;
        NoiseRng::new(seed).fill_latin_hypercube(noise);
        let gamma = self.model.metadata().gamma;
        let (explore, reuse) = (self.explore, self.reuse);
        let mut passes = Passes::open(self.model, self.desc, self.networks, self.scratch)?;
        if reuse {
            passes.cache_timesteps()?;
        }
        for (action, slot) in values.iter_mut().enumerate() {
            let condition = passes.condition_of(raw, action)?;
            if reuse {
                passes.run_condition(condition)?;
            }
            let (mut reward_sum, mut bonus_sum) = (0.0f32, 0.0f32);
            for x_t in noise.iter() {
                let unit = passes.sample(*x_t, condition, reuse)?;
                let x = passes.to_world(unit);
                reward_sum += passes.reward(valuation, &x)?;
                if explore != 0.0 {
                    bonus_sum += distance(&x, here);
                }
            }
            let n = samples as f32;
            let mut q = reward_sum / n / (1.0 - gamma);
            if explore != 0.0 {
                q += explore * (bonus_sum / n);
            }
            *slot = q;
        }
        Ok(())
    }

    /// The futures (world frame) of `action` after `history` (as in
    /// [`DvfController::q_values`]) under the behaviour heading for `goal`
    /// (world frame; `None`, or a model without `uses_goal`: hidden) from the
    /// caller's initial noise: one future per entry of `noise`, in the unit
    /// cube's coordinates.
    pub fn sample_futures(
        &mut self,
        history: &[f32],
        action: usize,
        goal: Option<&[f32]>,
        noise: &[Point],
        futures: &mut [Point],
    ) -> Result<()> {
        if futures.len() != noise.len() {
            return Err(Error::WrongLength {
                expected: noise.len(),
                found: futures.len(),
            });
        }
        let actions = self.model.actions().len();
        if action >= actions {
            return Err(Error::WrongLength {
                expected: actions,
                found: action,
            });
        }
        let goal_dim = usize::from(self.model.metadata().goal_dim);
        for (index, x) in noise.iter().enumerate() {
            check_input(x, goal_dim).map_err(|error| match error {
                Error::NonFiniteInput { position } => Error::NonFiniteInput {
                    position: index * goal_dim + position,
                },
                other => other,
            })?;
        }
        if let Some(goal) = goal {
            check_goal(self.model, goal)?;
        }
        let mut raw = [0.0f32; CONDITION];
        self.condition_history(history, &mut raw)?;
        self.set_goal(&mut raw, goal.filter(|_| self.desc.uses_goal))?;
        let reuse = self.reuse;
        let mut passes = Passes::open(self.model, self.desc, self.networks, self.scratch)?;
        if reuse {
            passes.cache_timesteps()?;
        }
        let condition = passes.condition_of(&mut raw, action)?;
        if reuse {
            passes.run_condition(condition)?;
        }
        for (x_t, future) in noise.iter().zip(futures.iter_mut()) {
            let unit = passes.sample(*x_t, condition, reuse)?;
            *future = passes.to_world(unit);
        }
        Ok(())
    }

    /// The centres of the blob's regions in `task`'s set, nearest to `here`
    /// first (squared distance; ties keep region order), in `out`; returns
    /// how many.
    fn nearest_task_regions(
        &self,
        task: &TaskExpr,
        here: &[f32],
        out: &mut [(f32, Point); MAX_REGIONS],
    ) -> usize {
        let set = task.regions(TASK_REGIONS);
        let members = self
            .model
            .regions()
            .iter()
            .filter(|region| set.contains(usize::from(region.name.wrapping_sub(b'A'))));
        let mut count = 0usize;
        for (region, slot) in members.zip(out.iter_mut()) {
            let Some(centre) = Point::from_slice(&region.centre) else {
                continue;
            };
            let squares = centre.iter().zip(here).map(|(c, h)| (c - h) * (c - h));
            *slot = (squares.fold(0.0, |sum, v| sum + v), centre);
            count += 1;
        }
        // Insertion sort: stable (ties keep region order), at most MAX_REGIONS
        // entries, and the distances are finite (checked inputs and regions).
        for i in 1..count {
            let mut j = i;
            while let (Some(before), Some(after)) = (out.get(j.wrapping_sub(1)), out.get(j)) {
                if after.0 >= before.0 {
                    break;
                }
                out.swap(j - 1, j);
                j -= 1;
            }
        }
        count
    }

    /// Writes the goal part of the raw condition: `goal` in network units and
    /// the flag 1, or zeros when it is hidden.
    fn set_goal(&self, condition: &mut [f32], goal: Option<&[f32]>) -> Result<()> {
        let meta = self.model.metadata();
        let (dim, goal_dim) = (
            usize::from(meta.observation_dim),
            usize::from(meta.goal_dim),
        );
        let at = dim * (usize::from(self.desc.context) + 1) + usize::from(meta.action_dim);
        let slot = condition.get_mut(at..=at + goal_dim).ok_or_else(corrupt)?;
        let (values, flag) = slot.split_at_mut_checked(goal_dim).ok_or_else(corrupt)?;
        let bounds = self.desc.position_low.iter().zip(&self.desc.position_high);
        match goal {
            Some(goal) => {
                for ((slot, p), (l, h)) in values.iter_mut().zip(goal).zip(bounds) {
                    // The trainer's `position_to_unit`, in the same operations.
                    *slot = 2.0 * (p - l) / (h - l) - 1.0;
                }
                flag.fill(1.0);
            }
            None => slot.fill(0.0),
        }
        Ok(())
    }

    /// The reward of `objective`, checked against what the model has.
    fn valuation(&self, objective: Objective<'_>) -> Result<Valuation> {
        Ok(match (objective, self.reward) {
            (Objective::Goal(goal), reward) => {
                check_goal(self.model, goal)?;
                let goal = Point::from_slice(goal).ok_or_else(corrupt)?;
                match reward {
                    DvfReward::Dense => Valuation::GoalDistance(goal),
                    DvfReward::Sparse => Valuation::GoalReached(goal),
                    DvfReward::Learned => Valuation::Learned(goal),
                }
            }
            (Objective::Task(task), DvfReward::Dense) => {
                Valuation::NearestRegion(task.regions(TASK_REGIONS))
            }
            (Objective::Task(task), DvfReward::Sparse) => {
                Valuation::InRegions(task.regions(TASK_REGIONS))
            }
            (Objective::Task(_), DvfReward::Learned) => return Err(Error::UnsupportedObjective),
        })
    }

    /// Writes the history part of the raw condition, `[s_t, (action), s_{t-1},
    /// .., s_{t-L}]` with a gap for the action, and returns the current achieved goal.
    fn condition_history(&self, history: &[f32], condition: &mut [f32]) -> Result<Point> {
        let meta = self.model.metadata();
        let dim = usize::from(meta.observation_dim);
        let count = history.len() / dim.max(1);
        if count == 0 || !history.len().is_multiple_of(dim.max(1)) {
            return Err(Error::WrongLength {
                expected: dim * (count + 1),
                found: history.len(),
            });
        }
        if let Some(position) = history.iter().position(|v| !v.is_finite()) {
            return Err(Error::NonFiniteInput { position });
        }
        let observation = |back: usize| {
            let index = (count - 1).saturating_sub(back);
            history.chunks_exact(dim).nth(index).ok_or_else(corrupt)
        };
        let current = observation(0)?;
        let (now, rest) = condition.split_at_mut_checked(dim).ok_or_else(corrupt)?;
        now.copy_from_slice(current);
        let past = rest
            .get_mut(usize::from(meta.action_dim)..)
            .ok_or_else(corrupt)?;
        for (back, slot) in (1..=usize::from(self.desc.context)).zip(past.chunks_exact_mut(dim)) {
            slot.copy_from_slice(observation(back)?);
        }
        achieved_goal(self.model, current)
    }
}

impl Controller for DvfController<'_, '_, '_> {
    /// Forgets the observation history.
    fn reset(&mut self) {
        self.history_len = 0;
    }

    /// Appends `observation` to the history (the last `L + 1` are kept) and
    /// takes the first action with the largest Q under any behaviour goal
    /// (the arg-max of [`DvfController::q_values`]).
    fn act(&mut self, observation: &[f32], objective: Objective<'_>, seed: u64) -> Result<Action> {
        let dim = usize::from(self.model.metadata().observation_dim);
        check_input(observation, dim)?;
        let keep = usize::from(self.desc.context) + 1;
        if self.history_len == keep {
            self.history.copy_within(dim..keep * dim, 0);
            self.history_len -= 1;
        }
        let start = self.history_len * dim;
        let slot = self
            .history
            .get_mut(start..start + dim)
            .ok_or_else(corrupt)?;
        slot.copy_from_slice(observation);
        self.history_len += 1;
        let history = self.history;
        let len = self.history_len * dim;
        self.act_after(history.get(..len).ok_or_else(corrupt)?, objective, seed)
    }
}

/// The executors of one control step, each in its own part of the scratch.
struct Passes<'m, 'a, 's> {
    model: &'m Model<'a>,
    desc: &'m DvfDesc<'a>,
    condition: Executor<'m, 'a, 's>,
    timestep: Executor<'m, 'a, 's>,
    denoiser: Executor<'m, 'a, 's>,
    reward: Option<Executor<'m, 'a, 's>>,
    /// `K x h` f32: the timestep part of every sampler step.
    timestep_parts: &'s mut [u8],
}

impl<'m, 'a, 's> Passes<'m, 'a, 's> {
    fn open(
        model: &'m Model<'a>,
        desc: &'m DvfDesc<'a>,
        networks: DvfNetworks<'m, 'a>,
        scratch: &'s mut [u8],
    ) -> Result<Self> {
        let [c, t, d, r, _] = networks.scratch_lens(model.schedule().len());
        let (condition, rest) = scratch.split_at_mut_checked(c).ok_or_else(corrupt)?;
        let (timestep, rest) = rest.split_at_mut_checked(t).ok_or_else(corrupt)?;
        let (denoiser, rest) = rest.split_at_mut_checked(d).ok_or_else(corrupt)?;
        let (reward, timestep_parts) = rest.split_at_mut_checked(r).ok_or_else(corrupt)?;
        Ok(Passes {
            model,
            desc,
            condition: networks.condition.executor(condition)?,
            timestep: networks.timestep.executor(timestep)?,
            denoiser: networks.denoiser.executor(denoiser)?,
            reward: match networks.reward {
                Some(network) => Some(network.executor(reward)?),
                None => None,
            },
            timestep_parts,
        })
    }

    fn steps(&self) -> &'m [SchedulePair] {
        self.model.schedule()
    }

    /// Runs the timestep network for every step and keeps its outputs.
    fn cache_timesteps(&mut self) -> Result<()> {
        let hidden = self.denoiser.network().input_len(2)?;
        let parts = self.timestep_parts.chunks_exact_mut(hidden * 4);
        for (step, part) in self.model.schedule().iter().zip(parts) {
            self.timestep.set_input(0, &[f32::from(step.timestep)])?;
            self.timestep.run()?;
            let values = self.timestep.output_values(0)?;
            for (position, (bytes, value)) in part.chunks_exact_mut(4).zip(values).enumerate() {
                if !value.is_finite() {
                    return Err(Error::NonFiniteOutput { position });
                }
                bytes.copy_from_slice(&value.to_le_bytes());
            }
        }
        Ok(())
    }

    /// Completes the raw condition of `action` (the history part is in place).
    fn condition_of<'c>(&self, condition: &'c mut [f32], action: usize) -> Result<&'c [f32]> {
        let dim = usize::from(self.model.metadata().observation_dim);
        let vector = self.model.actions().point(action).ok_or_else(corrupt)?;
        let slot = condition
            .get_mut(dim..dim + vector.len())
            .ok_or_else(corrupt)?;
        slot.copy_from_slice(&vector);
        let len = self.condition.network().input_len(0)?;
        condition
            .get(..len)
            .ok_or_else(corrupt)
            .map(|c| c as &[f32])
    }

    fn run_condition(&mut self, condition: &[f32]) -> Result<()> {
        self.condition.set_input(0, condition)?;
        self.condition.run()
    }

    /// One future in the unit cube from the initial noise `x_t`.
    fn sample(&mut self, mut x_t: Point, condition: &[f32], reuse: bool) -> Result<Point> {
        let hidden = self.denoiser.network().input_len(2)?;
        for (k, step) in self.steps().iter().enumerate() {
            if !reuse {
                self.run_condition(condition)?;
                self.timestep.set_input(0, &[f32::from(step.timestep)])?;
                self.timestep.run()?;
            }
            self.denoiser.set_input(0, &x_t)?;
            let parts = self.condition.output_values(0)?;
            self.denoiser
                .set_input_values(1, parts)
                .map_err(as_output_error)?;
            if reuse {
                let start = k * hidden * 4;
                let part = self
                    .timestep_parts
                    .get(start..start + hidden * 4)
                    .ok_or_else(corrupt)?;
                self.denoiser.set_input_values(2, le_f32s(part))?;
            } else {
                let parts = self.timestep.output_values(0)?;
                self.denoiser
                    .set_input_values(2, parts)
                    .map_err(as_output_error)?;
            }
            self.denoiser.run()?;
            let mut e = x_t;
            self.denoiser.read_output(0, &mut e)?;
            ddim_step(&mut x_t, &e, step, self.desc.prediction);
        }
        Ok(x_t)
    }

    /// A unit-cube point in goal space, as the trainer's normaliser maps it.
    fn to_world(&self, mut unit: Point) -> Point {
        let bounds = self.desc.position_low.iter().zip(&self.desc.position_high);
        for (u, (l, h)) in unit.iter_mut().zip(bounds) {
            *u = l + (*u + 1.0) * 0.5 * (h - l);
        }
        unit
    }

    /// `r(x)` for a future `x` in goal space.
    fn reward(&mut self, valuation: Valuation, x: &[f32]) -> Result<f32> {
        let regions = self.model.regions();
        let in_set = |set: RegionSet, name: u8| set.contains(usize::from(name.wrapping_sub(b'A')));
        Ok(match valuation {
            Valuation::GoalDistance(goal) => -distance(x, &goal),
            Valuation::GoalReached(goal) => {
                if distance(x, &goal) < self.model.metadata().success_distance {
                    0.0
                } else {
                    -1.0
                }
            }
            Valuation::InRegions(set) => {
                let inside = regions.iter().any(|r| in_set(set, r.name) && r.contains(x));
                if inside {
                    1.0
                } else {
                    0.0
                }
            }
            Valuation::NearestRegion(set) => -regions
                .iter()
                .filter(|r| in_set(set, r.name))
                .map(|r| distance(x, &r.centre))
                .fold(f32::INFINITY, f32::min),
            Valuation::Learned(goal) => {
                let network = self.reward.as_mut().ok_or(Error::UnsupportedObjective)?;
                let mut input = [0.0f32; 2 * MAX_GOAL_DIM];
                let input = input.get_mut(..x.len() + goal.len()).ok_or_else(corrupt)?;
                for (slot, value) in input.iter_mut().zip(x.iter().chain(goal.iter())) {
                    *slot = *value;
                }
                network.set_input(0, input)?;
                network.run()?;
                let mut r = [0.0f32];
                network.read_output(0, &mut r)?;
                let [r] = r;
                r
            }
        })
    }
}

/// f32 values of little-endian bytes, as an iterator the executor can check
/// and then write.
fn le_f32s(bytes: &[u8]) -> impl ExactSizeIterator<Item = f32> + Clone + '_ {
    bytes
        .chunks_exact(4)
        .map(|word| word.first_chunk().map_or(0.0, |b| f32::from_le_bytes(*b)))
}

/// A non-finite value copied from one network's output into the next
/// network's input is the first network's output error.
fn as_output_error(error: Error) -> Error {
    match error {
        Error::NonFiniteInput { position } | Error::InputOutOfRange { position } => {
            Error::NonFiniteOutput { position }
        }
        other => other,
    }
}
