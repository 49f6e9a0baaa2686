//! Rewards on reached positions `r(x)`: analytic ones (goal distance, sparse goal, the region
//! indicator of a task) and the learned reward model `r_psi(x, g)`.
use microvalue_runtime::task::TaskExpr;

use crate::dataset::Region;

/// A reward on a reached point of goal space.
#[derive(Clone, Debug, PartialEq)]
pub enum Reward {
    /// Dense reach reward `-||x - g||` (metres).
    GoalDistance {
        /// The goal.
        goal: Vec<f32>,
    },
    /// Sparse reach reward: 0 within `radius` of the goal, -1 elsewhere.
    GoalReached {
        /// The goal.
        goal: Vec<f32>,
        /// Success distance (the data's; 0.05 m for the Panda).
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
    /// Dense region reward: minus the distance to the nearest centre of the task's regions
    /// (the simulator's dense reward for a task); shapes the choice where the indicator of
    /// every sampled future is 0.
    NearestRegion {
        /// The regions of the task's set.
        regions: Vec<Region>,
    },
    /// The learned reward model `r_psi(x, g)` for goal `g`.
    Learned {
        /// The goal the reward model is asked about.
        goal: Vec<f32>,
    },
}

/// The regions of `task`'s set over the scenario's `regions`, in scenario order.
pub fn task_regions(task: &TaskExpr, regions: &[Region]) -> Vec<Region> {
    let set = task.regions(regions.len());
    regions
        .iter()
        .enumerate()
        .filter(|(i, _)| set.contains(*i))
        .map(|(_, r)| r.clone())
        .collect()
}

/// The centres of `task`'s regions nearest `position` first, at most `count` of them: the
/// behaviour goals a DVF controller values a task under. Squared distances in the runtime's
/// operations and order; ties keep scenario order.
///
/// Why the nearest and not every region (`docs/method.md#dvf-acting`): valuing a task under
/// its nearest region alone costs a third of valuing a three-region task under all of them, and
/// acts better: the far behaviours' values are the least accurate, and the maximum over them
/// picks their over-estimates.
pub fn behaviour_goals(
    task: &TaskExpr,
    regions: &[Region],
    position: &[f32],
    count: usize,
) -> Vec<Vec<f32>> {
    let squared = |c: &[f32]| {
        c.iter()
            .zip(position)
            .map(|(c, p)| (c - p) * (c - p))
            .fold(0.0, |sum, v| sum + v)
    };
    let mut members: Vec<(f32, Vec<f32>)> = task_regions(task, regions)
        .iter()
        .map(|r| (squared(&r.centre), r.centre.clone()))
        .collect();
    members.sort_by(|a, b| a.0.total_cmp(&b.0));
    members.into_iter().take(count).map(|(_, c)| c).collect()
}

fn distance(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f32>()
        .sqrt()
}

impl Reward {
    /// The region indicator of `task` over the scenario's `regions` (set semantics: the task's
    /// region set, `!` relative to the scenario's regions).
    pub fn for_task(task: &TaskExpr, regions: &[Region]) -> Self {
        Reward::InRegions {
            regions: task_regions(task, regions),
        }
    }

    /// The dense [`Reward::NearestRegion`] reward of `task`.
    pub fn nearest_region_of_task(task: &TaskExpr, regions: &[Region]) -> Self {
        Reward::NearestRegion {
            regions: task_regions(task, regions),
        }
    }

    /// `r(x)` for a goal-space point; `learned(x, goal)` is the learned reward model's
    /// value (`DvfModel::learned_reward`), asked only by [`Reward::Learned`].
    pub fn at(&self, x: &[f32], learned: &dyn Fn(&[f32], &[f32]) -> f32) -> f32 {
        match self {
            Reward::GoalDistance { goal } => -distance(x, goal),
            Reward::GoalReached { goal, radius } => {
                if distance(x, goal) < *radius {
                    0.0
                } else {
                    -1.0
                }
            }
            Reward::InRegions { regions } => {
                if regions.iter().any(|r| distance(x, &r.centre) < r.radius) {
                    1.0
                } else {
                    0.0
                }
            }
            Reward::NearestRegion { regions } => -regions
                .iter()
                .map(|r| distance(x, &r.centre))
                .fold(f32::INFINITY, f32::min),
            Reward::Learned { goal } => learned(x, goal),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn regions() -> Vec<Region> {
        ['A', 'B', 'C', 'D']
            .iter()
            .enumerate()
            .map(|(i, &name)| Region {
                name,
                centre: vec![0.2 * i as f32, 0.0, 0.1],
                radius: 0.05,
            })
            .collect()
    }

    fn indicator(task: &str, x: [f32; 3]) -> bool {
        match Reward::for_task(&task.parse().unwrap(), &regions()) {
            Reward::InRegions { regions } => {
                regions.iter().any(|r| distance(&x, &r.centre) < r.radius)
            }
            _ => unreachable!("for_task gives a region indicator"),
        }
    }

    #[test]
    fn task_indicators_follow_the_set_semantics() {
        let in_region = |i: usize| [0.2 * i as f32 + 0.01, 0.0, 0.1];
        let free = [0.1, 0.3, 0.1];
        // (task, which of A..D and free space it rewards)
        let cases: [(&str, [bool; 5]); 5] = [
            ("A", [true, false, false, false, false]),
            ("A|B", [true, true, false, false, false]),
            ("{A,B}&{B,C}", [false, true, false, false, false]),
            ("!A", [false, true, true, true, false]),
            ("(A|B)&!C", [true, true, false, false, false]),
        ];
        for (task, want) in cases {
            for (i, &rewarded) in want.iter().take(4).enumerate() {
                assert_eq!(
                    indicator(task, in_region(i)),
                    rewarded,
                    "{task} in region {i}"
                );
            }
            // Free space is never a success: regions are where episodes end.
            assert_eq!(indicator(task, free), want[4], "{task} in free space");
        }
    }
}
