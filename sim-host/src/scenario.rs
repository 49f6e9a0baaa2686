//! Scenarios: single-goal reach and multi-goal region layouts (`docs/method.md`).
use microvalue_model::dataset::Region;
use microvalue_runtime::task::{TaskExpr, MAX_REGIONS};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Goal range, world frame: lower corner.
pub const GOAL_MIN: [f32; 3] = [-0.15, -0.15, 0.0];
/// Goal range, world frame: upper corner.
pub const GOAL_MAX: [f32; 3] = [0.15, 0.15, 0.3];

/// Where goals come from and how episodes start.
#[derive(Clone, Debug, PartialEq)]
pub enum Scenario {
    /// Panda-Gym reach: start at the neutral pose, a fresh random goal each episode.
    Reach,
    /// Fixed target regions; episodes start at a random point outside all of them,
    /// and entering any region ends the episode.
    Regions(Vec<Region>),
}

/// Why a region layout could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    /// More regions than task expressions can name.
    #[error("{0} regions requested; task expressions name at most {MAX_REGIONS} (A-Z)")]
    TooManyRegions(usize),
    /// Rejection sampling found no layout with the requested separation.
    #[error("could not place {count} regions at least {separation} m apart in the goal range")]
    NoLayout {
        /// Regions requested.
        count: usize,
        /// Separation requested, metres.
        separation: f32,
    },
    /// The name given on the command line is not a scenario.
    #[error("unknown scenario {0:?}: expected `reach` or `regions4`")]
    Unknown(String),
}

impl Scenario {
    /// `count` regions of `radius`, centres uniform in the goal range and at least
    /// `separation` apart, named `A`, `B`, ...; the same `seed` gives the same layout.
    pub fn regions(
        count: usize,
        radius: f32,
        separation: f32,
        seed: u64,
    ) -> Result<Self, ScenarioError> {
        if count > MAX_REGIONS {
            return Err(ScenarioError::TooManyRegions(count));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        for _attempt in 0..100 {
            let mut centres: Vec<[f32; 3]> = Vec::with_capacity(count);
            for _try in 0..1000 {
                if centres.len() == count {
                    break;
                }
                let c = uniform_in_goal_range(&mut rng);
                if centres.iter().all(|o| distance(o, &c) >= separation) {
                    centres.push(c);
                }
            }
            if centres.len() == count {
                let regions = centres
                    .into_iter()
                    .enumerate()
                    .map(|(i, centre)| Region {
                        name: char::from(b'A' + i as u8),
                        centre: centre.to_vec(),
                        radius,
                    })
                    .collect();
                return Ok(Self::Regions(regions));
            }
        }
        Err(ScenarioError::NoLayout { count, separation })
    }

    /// The default multi-goal suite: 4 regions of radius 0.05 m at least 0.12 m apart.
    pub fn regions4(seed: u64) -> Self {
        Self::regions(4, 0.05, 0.12, seed).expect("four regions fit the goal range")
    }

    /// A scenario by its command-line name (`reach`, `regions4`); `seed` fixes a region layout.
    pub fn by_name(name: &str, seed: u64) -> Result<Self, ScenarioError> {
        match name {
            "reach" => Ok(Self::Reach),
            "regions4" => Ok(Self::regions4(seed)),
            other => Err(ScenarioError::Unknown(other.to_owned())),
        }
    }

    /// The scenario's name as recorded in datasets.
    pub fn name(&self) -> String {
        match self {
            Self::Reach => "reach".to_owned(),
            Self::Regions(regions) => format!("regions{}", regions.len()),
        }
    }

    /// The target regions (empty for reach).
    pub fn region_list(&self) -> &[Region] {
        match self {
            Self::Reach => &[],
            Self::Regions(regions) => regions,
        }
    }

    /// Why `task` cannot be this scenario's task, if it cannot: reach has no regions, and a
    /// task over regions must name only the scenario's and accept at least one of them.
    pub fn check_task(&self, task: &TaskExpr) -> Result<(), String> {
        let count = self.region_list().len();
        let name = self.name();
        if count == 0 {
            return Err(format!(
                "task {task}: scenario {name} has one goal per episode and no regions"
            ));
        }
        let last = char::from(b'A' + count as u8 - 1);
        let unknown = task.mentioned().bits() >> count;
        if unknown != 0 {
            let first = char::from(b'A' + (count as u32 + unknown.trailing_zeros()) as u8);
            return Err(format!(
                "task {task} names region {first}, but scenario {name} has regions A-{last}"
            ));
        }
        if task.regions(count).is_empty() {
            return Err(format!(
                "task {task} accepts none of scenario {name}'s regions A-{last}"
            ));
        }
        Ok(())
    }

    /// Index of the region containing `point`, if any.
    pub fn region_at(&self, point: &[f32; 3]) -> Option<u8> {
        self.region_list()
            .iter()
            .position(|r| distance(&r.centre, point) < r.radius)
            .map(|i| i as u8)
    }
}

/// A point drawn uniformly from the goal range.
pub fn uniform_in_goal_range(rng: &mut impl Rng) -> [f32; 3] {
    std::array::from_fn(|k| rng.random_range(GOAL_MIN[k]..GOAL_MAX[k]))
}

/// Euclidean distance between two goal-space points.
pub fn distance(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f32>()
        .sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn regions4_layout_respects_separation_and_range() {
        for seed in 0..50 {
            let Scenario::Regions(regions) = Scenario::regions4(seed) else {
                unreachable!()
            };
            assert_eq!(regions.len(), 4);
            for (i, a) in regions.iter().enumerate() {
                assert_eq!(a.name, char::from(b'A' + i as u8));
                assert_eq!(a.radius, 0.05);
                for k in 0..3 {
                    assert!(a.centre[k] >= GOAL_MIN[k] && a.centre[k] <= GOAL_MAX[k]);
                }
                for b in &regions[i + 1..] {
                    assert!(distance(&a.centre, &b.centre) >= 0.12);
                }
            }
        }
        assert_eq!(Scenario::regions4(3), Scenario::regions4(3));
        assert_ne!(Scenario::regions4(3), Scenario::regions4(4));
    }

    #[test]
    fn impossible_layouts_are_errors() {
        assert!(matches!(
            Scenario::regions(27, 0.05, 0.0, 0),
            Err(ScenarioError::TooManyRegions(27))
        ));
        assert!(matches!(
            Scenario::regions(20, 0.05, 0.3, 0),
            Err(ScenarioError::NoLayout { .. })
        ));
        assert!(Scenario::by_name("maze", 0).is_err());
    }
}
