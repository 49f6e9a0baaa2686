//! `microvalue.PandaSim`: the rapier Panda simulation of `microvalue_sim`, the one the
//! command line collects and evaluates in, stepped by `microvalue.envs`' Gymnasium
//! environments.
use microvalue_runtime::task::TaskExpr;
use microvalue_sim::env::{EnvConfig, Observation, ReachEnv, RewardKind, Step};
use microvalue_sim::scenario::{self, Scenario};
use numpy::ndarray::Array2;
use numpy::{
    AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArrayLikeDyn, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::error::refused;

/// The Panda reach simulation of a scenario: `"reach"` (a fresh goal in the goal range each
/// episode, success within `success_distance` of it) or `"regions4"` (four target regions
/// A-D laid out by `layout_seed`; entering any region ends the episode, entering the
/// episode's target region, or with a task one it accepts, is a success).
///
/// `PandaSim(scenario="reach", *, reward="sparse", max_episode_steps=50, layout_seed=0)`.
/// `reward` is `"sparse"` (-1 until success, then 0) or `"dense"` (minus the distance to the
/// goal, or to the nearest region the task accepts). After `max_episode_steps` actions a step
/// is truncated; `None` never truncates.
///
/// Observations are dicts of float32 arrays: `observation` (TCP position and linear
/// velocity, 6), `achieved_goal` (the TCP position, 3) and `desired_goal` (the goal or the
/// centre of the target region, 3). The same seed and actions give the same trajectory bit
/// for bit.
#[pyclass(module = "microvalue._microvalue")]
pub struct PandaSim {
    env: ReachEnv,
}

/// `observation` as the dict Python sees.
fn observation_dict<'py>(
    py: Python<'py>,
    observation: &Observation,
) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    dict.set_item(
        "observation",
        PyArray1::from_slice(py, &observation.observation),
    )?;
    dict.set_item(
        "achieved_goal",
        PyArray1::from_slice(py, &observation.achieved_goal),
    )?;
    dict.set_item(
        "desired_goal",
        PyArray1::from_slice(py, &observation.desired_goal),
    )?;
    Ok(dict)
}

impl PandaSim {
    fn region_count(&self) -> usize {
        self.env.scenario().region_list().len()
    }
}

#[pymethods]
impl PandaSim {
    #[new]
    #[pyo3(signature = (scenario = "reach", *, reward = "sparse", max_episode_steps = Some(50), layout_seed = 0))]
    fn new(
        scenario: &str,
        reward: &str,
        max_episode_steps: Option<u32>,
        layout_seed: u64,
    ) -> PyResult<Self> {
        let scenario = Scenario::by_name(scenario, layout_seed).map_err(refused)?;
        let reward = match reward {
            "sparse" => RewardKind::Sparse,
            "dense" => RewardKind::Dense,
            other => {
                return Err(refused(format!(
                    "reward {other:?}: expected \"sparse\" or \"dense\""
                )))
            }
        };
        if max_episode_steps == Some(0) {
            return Err(refused("max_episode_steps must be at least 1 (or None)"));
        }
        let config = EnvConfig {
            reward,
            max_episode_steps: max_episode_steps.unwrap_or(u32::MAX),
            ..EnvConfig::default()
        };
        Ok(Self {
            env: ReachEnv::new(config, scenario),
        })
    }

    /// Starts an episode drawn from `seed` (an unsigned 64-bit integer) and returns its first
    /// observation. Reach: the neutral pose and a goal uniform in the goal range. Regions: a
    /// target region drawn uniformly and a start at rest, uniform in the goal range outside
    /// every region.
    fn reset<'py>(&mut self, py: Python<'py>, seed: u64) -> PyResult<Bound<'py, PyDict>> {
        let env = &mut self.env;
        let observation = py.detach(|| env.reset(seed));
        observation_dict(py, &observation)
    }

    /// Moves the TCP by `action` (3 numbers in [-1, 1], clipped; NaN counts as 0) times
    /// 0.05 m for one control period. Returns `(observation, reward, terminated, truncated,
    /// info)`; `info` holds `is_success` (bool), `distance` (from the TCP to the desired
    /// goal, m) and `region_entered` (the name of the region the TCP is in, or None).
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: PyArrayLikeDyn<'py, f32, AllowTypeChange>,
    ) -> PyResult<(Bound<'py, PyDict>, f32, bool, bool, Bound<'py, PyDict>)> {
        if action.shape() != [3] {
            return Err(refused(format!(
                "an action is 3 numbers (TCP displacement x, y, z); got shape {:?}",
                action.shape()
            )));
        }
        let values: Vec<f32> = action.as_array().iter().copied().collect();
        let action: [f32; 3] = std::array::from_fn(|k| values[k]);
        let env = &mut self.env;
        let step: Step = py.detach(|| env.step(action));
        let info = PyDict::new(py);
        info.set_item("is_success", step.info.is_success)?;
        info.set_item("distance", step.info.distance)?;
        let entered = step.info.region_entered.map(|r| {
            self.env.scenario().region_list()[usize::from(r)]
                .name
                .to_string()
        });
        info.set_item("region_entered", entered)?;
        Ok((
            observation_dict(py, &step.observation)?,
            step.reward,
            step.terminated,
            step.truncated,
            info,
        ))
    }

    /// Sets the task of a multi-goal scenario, a region expression such as `"A|B"` or
    /// `"A&!C"`: entering any region it accepts is then a success, and the dense reward is
    /// minus the distance to the nearest of them. `None` goes back to the episode's target
    /// region alone. A task that does not parse, names a region the scenario lacks or
    /// accepts none raises `MicrovalueError`, as does any task in reach.
    #[pyo3(signature = (task))]
    fn set_task(&mut self, task: Option<&str>) -> PyResult<()> {
        let Some(text) = task else {
            self.env.set_task(None);
            return Ok(());
        };
        let task = TaskExpr::parse(text).map_err(|e| refused(format!("task {text:?}: {e}")))?;
        self.env.scenario().check_task(&task).map_err(refused)?;
        self.env.set_task(Some(task));
        Ok(())
    }

    /// The task in its canonical text, or None.
    #[getter]
    fn task(&self) -> Option<String> {
        self.env.task().map(ToString::to_string)
    }

    /// Indices of the regions whose entry is a success now: the task's, or without one the
    /// episode's target region (none in reach, or before the first reset).
    #[getter]
    fn accepted_regions(&self) -> Vec<usize> {
        let accepted = self.env.accepted_regions();
        (0..self.region_count())
            .filter(|&i| accepted.contains(i))
            .collect()
    }

    /// The scenario's name (`"reach"`, `"regions4"`).
    #[getter]
    fn scenario(&self) -> String {
        self.env.scenario().name()
    }

    /// The reward shape, `"sparse"` or `"dense"`.
    #[getter]
    fn reward(&self) -> &'static str {
        match self.env.config().reward {
            RewardKind::Sparse => "sparse",
            RewardKind::Dense => "dense",
        }
    }

    /// Actions after which a step is truncated, or None.
    #[getter]
    fn max_episode_steps(&self) -> Option<u32> {
        Some(self.env.config().max_episode_steps).filter(|&n| n != u32::MAX)
    }

    /// Distance to the goal that counts as reached in reach, m.
    #[getter]
    fn success_distance(&self) -> f32 {
        self.env.config().success_distance
    }

    /// TCP displacement per unit action, m.
    #[getter]
    fn action_scale(&self) -> f32 {
        self.env.config().action_scale
    }

    /// The goal range `(low, high)`, its corners (float32, 3 each): where reach's goals,
    /// the region centres and the regions' starts are drawn.
    #[getter]
    fn goal_range<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<f32>>) {
        (
            PyArray1::from_slice(py, &scenario::GOAL_MIN),
            PyArray1::from_slice(py, &scenario::GOAL_MAX),
        )
    }

    /// The regions' names (`"A"`, `"B"`, ...; empty in reach).
    #[getter]
    fn region_names(&self) -> Vec<String> {
        let regions = self.env.scenario().region_list();
        regions.iter().map(|r| r.name.to_string()).collect()
    }

    /// The regions' centres, one row each (float32, shape `(regions, 3)`).
    #[getter]
    fn region_centres<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        let regions = self.env.scenario().region_list();
        let flat: Vec<f32> = regions
            .iter()
            .flat_map(|r| r.centre.iter().copied())
            .collect();
        Array2::from_shape_vec((regions.len(), 3), flat)
            .expect("a region's centre is a point of the 3-d goal space")
            .into_pyarray(py)
    }

    /// The regions' radii, m (float32).
    #[getter]
    fn region_radii<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        let regions = self.env.scenario().region_list();
        PyArray1::from_iter(py, regions.iter().map(|r| r.radius))
    }

    fn __repr__(&self) -> String {
        let task = self
            .task()
            .map_or_else(String::new, |t| format!(", task {t:?}"));
        format!(
            "PandaSim({:?}, {} reward{task})",
            self.scenario(),
            self.reward()
        )
    }
}

/// Adds `PandaSim` to the module.
pub fn register(module: &Bound<'_, PyModule>) -> PyResult<()> {
    module.add_class::<PandaSim>()
}
