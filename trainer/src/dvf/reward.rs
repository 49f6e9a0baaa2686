//! Rewards on reached positions `r(x)`: analytic ones (goal distance, sparse goal, the region
//! indicator of a task) and the learned reward model `r_psi(x, g)`.
use crate::dataset::{Region, GOAL_DIM};
use crate::dvf::model::DvfModel;

/// A reward on a reached position in the world frame.
#[derive(Clone, Debug, PartialEq)]
pub enum Reward {
    /// Dense reach reward `-||x - g||` (metres).
    GoalDistance {
        /// The goal.
        goal: [f32; GOAL_DIM],
    },
    /// Sparse reach reward: 0 within `radius` of the goal, -1 elsewhere.
    GoalReached {
        /// The goal.
        goal: [f32; GOAL_DIM],
        /// Success distance (0.05 m).
        radius: f32,
    },
    /// Indicator of the task's region set: 1 inside any region of the set, 0 elsewhere.
    ///
    /// A task expression denotes a set of regions (`{A,B} & {B,C}` = `{B}`, `!A` = every
    /// region but A); regions are absorbing, so its indicator is the reward of "ending in a
    /// region that satisfies the task".
    InRegions {
        /// The regions of the task's set.
        regions: Vec<Region>,
    },
    /// The learned reward model `r_psi(x, g)` for goal `g`.
    Learned {
        /// The goal the reward model is asked about.
        goal: [f32; GOAL_DIM],
    },
}

fn distance(a: [f32; GOAL_DIM], b: [f32; GOAL_DIM]) -> f32 {
    a.iter()
        .zip(&b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f32>()
        .sqrt()
}

impl Reward {
    /// `r(x)` for a world-frame position; `model` supplies the learned reward model.
    pub fn at(&self, x: [f32; GOAL_DIM], model: &DvfModel) -> f32 {
        match self {
            Reward::GoalDistance { goal } => -distance(x, *goal),
            Reward::GoalReached { goal, radius } => {
                if distance(x, *goal) < *radius {
                    0.0
                } else {
                    -1.0
                }
            }
            Reward::InRegions { regions } => {
                if regions.iter().any(|r| distance(x, r.centre) < r.radius) {
                    1.0
                } else {
                    0.0
                }
            }
            Reward::Learned { goal } => {
                let n = &model.normaliser;
                model
                    .reward
                    .reward(n.position_to_unit(x), n.position_to_unit(*goal))
            }
        }
    }
}
