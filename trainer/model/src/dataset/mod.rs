//! Dataset format v2: episodes of goal-reaching interaction logged by a behaviour policy, of
//! any observation, goal and action width (the widths, names and units are in the file).
//!
//! `microvalue collect` and `microvalue import` write these files; the learners only read
//! them, so the trainer never depends on the simulator or on a logging format. The byte
//! layout is specified in `FORMAT.md` beside this file; version 1 files (the Panda's fixed
//! widths, [`v1`]) are read as version 2.
use std::io::Read as _;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::{ModelError, Result};

pub(crate) mod npz;
mod v1;

pub use npz::Columns;

/// Current dataset format version.
pub const FORMAT_VERSION: u32 = 2;

/// A whole dataset: metadata and episodes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Dataset {
    /// How the data was produced and what its numbers mean.
    pub meta: DatasetMeta,
    /// The episodes, in collection order.
    pub episodes: Vec<Episode>,
}

/// One coordinate of an observation, goal, action or state: what it is and its unit.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Dimension {
    /// Name, e.g. `tcp.x`.
    pub name: String,
    /// Unit, e.g. `m`, `m/s`, `rad`; empty when the number has none.
    pub unit: String,
}

impl Dimension {
    /// A dimension called `name` measured in `unit`.
    pub fn new(name: impl Into<String>, unit: impl Into<String>) -> Self {
        Dimension {
            name: name.into(),
            unit: unit.into(),
        }
    }
}

/// The coordinates of every vector of the dataset; their counts are the widths.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Dimensions {
    /// Observation s_t.
    pub observation: Vec<Dimension>,
    /// Achieved and desired goals (goal space).
    pub goal: Vec<Dimension>,
    /// Continuous action a_t.
    pub action: Vec<Dimension>,
    /// Simulator state for restores; empty when the data has none.
    pub state: Vec<Dimension>,
}

impl Dimensions {
    /// The Panda reach task's dimensions: what `microvalue collect` writes and what every
    /// version-1 file holds. The observation is the TCP's position and linear velocity in
    /// the world frame, the goal a TCP position, the action a TCP displacement in units of
    /// the task's action scale, the state the 7 joints' angles then rates.
    pub fn panda() -> Self {
        let axes = ["x", "y", "z"];
        let joints = 1..=7;
        Dimensions {
            observation: axes
                .iter()
                .map(|a| Dimension::new(format!("tcp.{a}"), "m"))
                .chain(
                    axes.iter()
                        .map(|a| Dimension::new(format!("tcp.v{a}"), "m/s")),
                )
                .collect(),
            goal: axes.iter().map(|a| Dimension::new(*a, "m")).collect(),
            action: axes
                .iter()
                .map(|a| Dimension::new(format!("d{a}"), ""))
                .collect(),
            state: joints
                .clone()
                .map(|j| Dimension::new(format!("joint{j}.angle"), "rad"))
                .chain(joints.map(|j| Dimension::new(format!("joint{j}.rate"), "rad/s")))
                .collect(),
        }
    }
}

/// How a dataset was produced and what its numbers mean.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DatasetMeta {
    /// Scenario or environment name, e.g. `reach`, `regions4`, `PointMaze_UMaze-v3`.
    pub scenario: String,
    /// Behaviour policy name, e.g. `noisy`, `random`, `mixed`.
    pub behaviour: String,
    /// Seed the collection was started from (0 when unknown).
    pub seed: u64,
    /// Names, units and so widths of every vector.
    pub dimensions: Dimensions,
    /// Where the achieved goal sits inside the observation: `goal[i] = observation[idx[i]]`,
    /// so a controller can compute phi(s) from what it observes. `None` when the goal is no
    /// selection of the observation.
    pub goal_in_observation: Option<Vec<u16>>,
    /// The discrete action table the `action_index` fields refer to, one row of the action's
    /// width per entry.
    pub action_table: Vec<Vec<f32>>,
    /// Named target regions of a multi-goal task (empty for single-goal reaching).
    pub regions: Vec<Region>,
    /// Goal-space bounds: (min, max) corners.
    pub goal_range: (Vec<f32>, Vec<f32>),
    /// A goal is reached when the achieved goal is closer than this (goal units).
    pub success_distance: f32,
    /// Most actions in an episode before truncation.
    pub max_episode_steps: u32,
    /// How far one step moves the achieved goal at most, per unit of action along a goal
    /// axis (goal units; the Panda's 0.05 m). Learners derive horizons from it.
    pub goal_step: f32,
}

/// A spherical target region of a multi-goal task.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Region {
    /// Single-letter name used in task expressions (`A`, `B`, ...).
    pub name: char,
    /// Centre in goal space.
    pub centre: Vec<f32>,
    /// Radius in goal units.
    pub radius: f32,
}

/// One episode: `steps.len()` actions and the observation after the last one.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Episode {
    /// The goal the behaviour was given, or the centre of the region it aimed at.
    pub desired_goal: Vec<f32>,
    /// One record per action.
    pub steps: Vec<Step>,
    /// Observation after the last action.
    pub final_observation: Vec<f32>,
    /// Simulator state after the last action; empty when the data has no state or none
    /// was logged at the end.
    pub final_state: Vec<f32>,
    /// True when the episode ended in an absorbing state (success / region entered).
    pub terminated: bool,
    /// True when the episode was cut by the time limit (or the log ended).
    pub truncated: bool,
    /// Index into `DatasetMeta::regions` of the region the episode ended in, if any.
    pub region_entered: Option<u8>,
}

/// One transition's data at time t.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Step {
    /// Observation s_t.
    pub observation: Vec<f32>,
    /// Simulator state at t (empty when the data has none).
    pub state: Vec<f32>,
    /// The continuous action a_t that was executed.
    pub action: Vec<f32>,
    /// Index of the action table's entry nearest to `action`.
    pub action_index: u16,
    /// Reward r_t for the episode's desired goal.
    pub reward: f32,
    /// Achieved goal after the action: phi(s_{t+1}).
    pub achieved_goal: Vec<f32>,
}

/// The eight bytes every dataset file starts with.
pub const MAGIC: [u8; 8] = *b"MVDATA\r\n";
/// Bytes before the payload: magic, version, payload length, payload CRC-32.
pub const HEADER_LEN: usize = 8 + 4 + 8 + 4;

impl DatasetMeta {
    /// Width of an observation.
    pub fn observation_dim(&self) -> usize {
        self.dimensions.observation.len()
    }

    /// Width of a goal.
    pub fn goal_dim(&self) -> usize {
        self.dimensions.goal.len()
    }

    /// Width of a continuous action.
    pub fn action_dim(&self) -> usize {
        self.dimensions.action.len()
    }

    /// Width of the simulator state (0: none).
    pub fn state_dim(&self) -> usize {
        self.dimensions.state.len()
    }

    /// The achieved goal phi(s) of an observation, when the goal is a selection of it.
    pub fn achieved_goal_of(&self, observation: &[f32]) -> Option<Vec<f32>> {
        let indices = self.goal_in_observation.as_ref()?;
        Some(
            indices
                .iter()
                .map(|&i| observation[usize::from(i)])
                .collect(),
        )
    }

    /// Where the achieved goal lies in an observation, for `user` (a learner whose networks
    /// read the goal against the observation); an error naming `user` for data whose goal
    /// is not a selection of the observation.
    pub fn goal_indices(&self, user: &str) -> Result<Vec<usize>> {
        let indices = self.goal_in_observation.as_ref().ok_or_else(|| {
            ModelError::BadDataset(format!(
                "{user} need the achieved goal inside the observation, and this dataset ({}) \
                 does not say where it is (goal_in_observation; `microvalue import \
                 --goal-in-observation`)",
                self.scenario
            ))
        })?;
        Ok(indices.iter().map(|&i| usize::from(i)).collect())
    }

    /// Refuses data whose widths differ from `(observation, goal, action)`, naming `user`
    /// (the learner or model that needs them) in the error.
    pub fn require_widths(&self, user: &str, widths: (usize, usize, usize)) -> Result<()> {
        let found = (self.observation_dim(), self.goal_dim(), self.action_dim());
        if found == widths {
            return Ok(());
        }
        Err(ModelError::BadDataset(format!(
            "{user} takes observations of {} numbers, goals of {} and actions of {}; this \
             dataset ({}) has {}, {} and {}",
            widths.0, widths.1, widths.2, self.scenario, found.0, found.1, found.2
        )))
    }
}

/// Checks the magic, version and declared payload length of a file of `total` bytes that
/// starts with `head`; returns the version, the payload's length and its CRC-32.
fn check_header(head: &[u8], total: u64) -> Result<(u32, u64, u32)> {
    if head.len() < MAGIC.len() || head[..MAGIC.len()] != MAGIC {
        return Err(ModelError::BadMagic {
            found: head[..head.len().min(MAGIC.len())].to_vec(),
        });
    }
    if head.len() < HEADER_LEN {
        return Err(ModelError::Truncated {
            expected: HEADER_LEN as u64,
            actual: total,
        });
    }
    let field = |at: usize, n: usize| &head[at..at + n];
    let version = u32::from_le_bytes(field(8, 4).try_into().expect("4 bytes"));
    if version != FORMAT_VERSION && version != v1::VERSION {
        return Err(ModelError::UnsupportedVersion { found: version });
    }
    let length = u64::from_le_bytes(field(12, 8).try_into().expect("8 bytes"));
    let crc = u32::from_le_bytes(field(20, 4).try_into().expect("4 bytes"));
    let present = total - HEADER_LEN as u64;
    if present < length {
        return Err(ModelError::Truncated {
            expected: (HEADER_LEN as u64).saturating_add(length),
            actual: total,
        });
    }
    if present > length {
        return Err(ModelError::TrailingBytes {
            extra: present - length,
        });
    }
    Ok((version, length, crc))
}

impl Dataset {
    /// Number of transitions (actions) over all episodes.
    pub fn transitions(&self) -> usize {
        self.episodes.iter().map(|e| e.steps.len()).sum()
    }

    /// Encodes the dataset as a version-2 file (see `FORMAT.md`).
    pub fn to_bytes(&self) -> Vec<u8> {
        // Serialising plain structs and vectors into a Vec cannot fail.
        let payload = postcard::to_stdvec(self).expect("postcard encodes datasets infallibly");
        let mut bytes = Vec::with_capacity(HEADER_LEN + payload.len());
        bytes.extend_from_slice(&MAGIC);
        bytes.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        bytes.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
        bytes.extend_from_slice(&payload);
        bytes
    }

    /// Decodes a version-2 file written by [`Dataset::to_bytes`] or a version-1 file,
    /// checking magic, version, length and checksum before decoding and every width and
    /// number ([`Dataset::check`]) after.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self> {
        let (version, length, expected_crc) = check_header(bytes, bytes.len() as u64)?;
        let payload = &bytes[HEADER_LEN..HEADER_LEN + length as usize];
        let actual_crc = crc32fast::hash(payload);
        if actual_crc != expected_crc {
            return Err(ModelError::ChecksumMismatch {
                expected: expected_crc,
                actual: actual_crc,
            });
        }
        let dataset = if version == v1::VERSION {
            v1::decode(payload)?
        } else {
            postcard::from_bytes(payload)?
        };
        dataset.check()?;
        Ok(dataset)
    }

    /// Every vector of the dataset of its declared width, every number finite, every index
    /// in range and every episode ended one way; or the first place where that fails.
    pub fn check(&self) -> Result<()> {
        let meta = &self.meta;
        let (obs, goal, action, state) = (
            meta.observation_dim(),
            meta.goal_dim(),
            meta.action_dim(),
            meta.state_dim(),
        );
        let metadata = || "metadata".to_string();
        let inconsistent =
            |place: String, problem: String| ModelError::Inconsistent { place, problem };
        if obs == 0 || goal == 0 {
            return Err(inconsistent(
                metadata(),
                format!(
                    "observations of {obs} numbers and goals of {goal}: both need at least one"
                ),
            ));
        }
        if let Some(indices) = &meta.goal_in_observation {
            check_width(metadata, "goal_in_observation", goal, indices.len())?;
            if let Some(&i) = indices.iter().find(|&&i| usize::from(i) >= obs) {
                return Err(inconsistent(
                    metadata(),
                    format!("goal_in_observation names observation[{i}], past its {obs} numbers"),
                ));
            }
        }
        check_vector(metadata, "goal_range.min", goal, &meta.goal_range.0)?;
        check_vector(metadata, "goal_range.max", goal, &meta.goal_range.1)?;
        check_vector(metadata, "success_distance", 1, &[meta.success_distance])?;
        check_vector(metadata, "goal_step", 1, &[meta.goal_step])?;
        for (i, row) in meta.action_table.iter().enumerate() {
            check_vector(metadata, &format!("action_table[{i}]"), action, row)?;
        }
        for region in &meta.regions {
            let field = format!("region {}", region.name);
            check_vector(metadata, &format!("{field} centre"), goal, &region.centre)?;
            check_vector(metadata, &format!("{field} radius"), 1, &[region.radius])?;
        }
        let table = meta.action_table.len();
        for (e, episode) in self.episodes.iter().enumerate() {
            let place = || format!("episode {e}");
            check_vector(place, "desired_goal", goal, &episode.desired_goal)?;
            check_vector(place, "final_observation", obs, &episode.final_observation)?;
            if !episode.final_state.is_empty() {
                check_vector(place, "final_state", state, &episode.final_state)?;
            }
            if episode.terminated == episode.truncated {
                let problem = if episode.terminated {
                    "both terminated and truncated"
                } else {
                    "neither terminated nor truncated: an episode needs an end"
                };
                return Err(inconsistent(place(), problem.to_string()));
            }
            if let Some(region) = episode.region_entered {
                if usize::from(region) >= meta.regions.len() {
                    return Err(inconsistent(
                        place(),
                        format!(
                            "region_entered {region}, but the dataset names {} regions",
                            meta.regions.len()
                        ),
                    ));
                }
            }
            for (t, step) in episode.steps.iter().enumerate() {
                let place = || format!("episode {e}, step {t}");
                check_vector(place, "observation", obs, &step.observation)?;
                check_vector(place, "state", state, &step.state)?;
                check_vector(place, "action", action, &step.action)?;
                check_vector(place, "reward", 1, &[step.reward])?;
                check_vector(place, "achieved_goal", goal, &step.achieved_goal)?;
                if usize::from(step.action_index) >= table.max(1) {
                    return Err(inconsistent(
                        place(),
                        format!(
                            "action_index {} is past the action table's {table} entries",
                            step.action_index
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Writes the dataset to `path` atomically: a reader sees the old file or the
    /// complete new one, never a partial write.
    pub fn write(&self, path: &Path) -> Result<()> {
        write_atomically(path, &self.to_bytes())
    }

    /// Reads and checks a dataset file. The header is checked against the file's size before
    /// the payload is read, so a file that is not a dataset is refused without reading it whole.
    pub fn read(path: &Path) -> Result<Self> {
        let io = |source| ModelError::io("reading", path, source);
        let in_file = |source| ModelError::InFile {
            path: path.to_owned(),
            source: Box::new(source),
        };
        let mut file = std::fs::File::open(path).map_err(io)?;
        let total = file.metadata().map_err(io)?.len();
        let mut head = Vec::with_capacity(HEADER_LEN);
        (&mut file)
            .take(HEADER_LEN as u64)
            .read_to_end(&mut head)
            .map_err(io)?;
        check_header(&head, total).map_err(in_file)?;
        let mut bytes = head;
        bytes.reserve_exact((total as usize).saturating_sub(HEADER_LEN));
        file.read_to_end(&mut bytes).map_err(io)?;
        Self::from_bytes(&bytes).map_err(in_file)
    }

    /// Writes the transitions as a NumPy `.npz` archive with D4RL-style keys
    /// (see `FORMAT.md`), atomically.
    pub fn write_npz(&self, path: &Path) -> Result<()> {
        write_atomically(path, &self.to_npz()?)
    }
}

/// `found` entries where the dimensions say `expected`, or an error naming the place.
fn check_width(
    place: impl Fn() -> String,
    field: &str,
    expected: usize,
    found: usize,
) -> Result<()> {
    if expected == found {
        return Ok(());
    }
    Err(ModelError::WrongWidth {
        place: place(),
        field: field.to_string(),
        expected,
        found,
    })
}

/// `values` of width `expected`, every one finite; or an error naming the place and field.
fn check_vector(
    place: impl Fn() -> String,
    field: &str,
    expected: usize,
    values: &[f32],
) -> Result<()> {
    check_width(&place, field, expected, values.len())?;
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(ModelError::NonFinite {
            place: place(),
            field: format!("{field}[{i}]"),
            value: values[i],
        }),
    }
}

/// Writes `bytes` to `path` atomically ([`crate::atomic_file::write`]).
fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    crate::atomic_file::write(path, bytes).map_err(|source| ModelError::io("writing", path, source))
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A dataset of one two-step Panda episode.
    pub(crate) fn tiny() -> Dataset {
        let step = |t: f32| Step {
            observation: vec![t, 0.0, 0.5, 0.0, 0.0, 0.0],
            state: [[0.0; 7], [0.0; 7]].concat(),
            action: vec![1.0, 0.0, -1.0],
            action_index: 0,
            reward: -1.0,
            achieved_goal: vec![t, 0.0, 0.5],
        };
        Dataset {
            meta: DatasetMeta {
                scenario: "reach".into(),
                behaviour: "noisy".into(),
                seed: 7,
                dimensions: Dimensions::panda(),
                goal_in_observation: Some(vec![0, 1, 2]),
                action_table: vec![vec![-1.0, 0.0, 1.0]],
                regions: vec![Region {
                    name: 'A',
                    centre: vec![0.0, 0.0, 0.25],
                    radius: 0.05,
                }],
                goal_range: (vec![-0.15, -0.15, 0.0], vec![0.15, 0.15, 0.3]),
                success_distance: 0.05,
                max_episode_steps: 50,
                goal_step: 0.05,
            },
            episodes: vec![Episode {
                desired_goal: vec![0.1, 0.0, 0.2],
                steps: vec![step(0.0), step(0.5)],
                final_observation: vec![1.0, 0.0, 0.5, 0.0, 0.0, 0.0],
                final_state: Vec::new(),
                terminated: true,
                truncated: false,
                region_entered: Some(0),
            }],
        }
    }

    #[test]
    fn a_vector_of_the_wrong_width_or_an_index_out_of_range_is_refused_with_its_place() {
        let mut data = tiny();
        data.episodes[0].steps[1].achieved_goal.pop();
        assert_eq!(
            Dataset::from_bytes(&data.to_bytes())
                .unwrap_err()
                .to_string(),
            "episode 0, step 1: achieved_goal has 2 numbers where the dataset's dimensions say 3"
        );
        let mut data = tiny();
        data.episodes[0].steps[0].action_index = 1;
        assert_eq!(
            Dataset::from_bytes(&data.to_bytes())
                .unwrap_err()
                .to_string(),
            "episode 0, step 0: action_index 1 is past the action table's 1 entries"
        );
        let mut data = tiny();
        data.episodes[0].terminated = false;
        assert_eq!(
            Dataset::from_bytes(&data.to_bytes())
                .unwrap_err()
                .to_string(),
            "episode 0: neither terminated nor truncated: an episode needs an end"
        );
        let mut data = tiny();
        data.meta.goal_in_observation = Some(vec![0, 1, 6]);
        assert!(matches!(
            Dataset::from_bytes(&data.to_bytes()),
            Err(ModelError::Inconsistent { .. })
        ));
        let mut data = tiny();
        data.meta.regions[0].centre.push(0.0);
        assert!(matches!(
            Dataset::from_bytes(&data.to_bytes()),
            Err(ModelError::WrongWidth {
                expected: 3,
                found: 4,
                ..
            })
        ));
    }

    #[test]
    fn a_version_1_file_reads_as_version_2_with_the_pandas_dimensions() {
        // GOLDEN_V1 is tiny() as the version-1 writer encoded it.
        let bytes = (0..GOLDEN_V1.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&GOLDEN_V1[i..i + 2], 16).unwrap())
            .collect::<Vec<u8>>();
        let read = Dataset::from_bytes(&bytes).unwrap();
        let mut expected = tiny();
        // Version 1 held the final joint angles only: no final state in version 2.
        expected.episodes[0].final_state.clear();
        assert_eq!(read, expected);
        assert_eq!(read.meta.dimensions.state.len(), 14);
        assert_eq!(
            read.meta.achieved_goal_of(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]),
            Some(vec![1.0, 2.0, 3.0])
        );
    }

    #[test]
    fn a_non_finite_number_is_refused_with_its_place_and_field() {
        let mut data = tiny();
        data.episodes[0].steps[1].observation[2] = f32::NAN;
        // The checksum covers the NaN: only the finiteness check can refuse it.
        let error = Dataset::from_bytes(&data.to_bytes()).unwrap_err();
        assert_eq!(
            error.to_string(),
            "episode 0, step 1: observation[2] is NaN; every number of a dataset must be finite"
        );
        let mut data = tiny();
        data.meta.action_table[0][1] = f32::INFINITY;
        match Dataset::from_bytes(&data.to_bytes()) {
            Err(ModelError::NonFinite { place, field, .. }) => {
                assert_eq!(
                    (place.as_str(), field.as_str()),
                    ("metadata", "action_table[0][1]")
                );
            }
            other => panic!("{other:?}"),
        }
        let mut data = tiny();
        data.episodes[0].final_observation[0] = f32::NEG_INFINITY;
        assert!(matches!(
            Dataset::from_bytes(&data.to_bytes()),
            Err(ModelError::NonFinite { .. })
        ));
    }

    #[test]
    fn a_file_whose_header_disagrees_with_its_size_is_refused_before_its_payload_is_read() {
        let dir = std::env::temp_dir().join(format!("microvalue-dataset-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("cut.mvd");
        let bytes = tiny().to_bytes();
        std::fs::write(&path, &bytes[..bytes.len() - 3]).unwrap();
        let error = Dataset::read(&path).unwrap_err();
        match &error {
            ModelError::InFile { source, .. } => {
                assert!(matches!(**source, ModelError::Truncated { .. }), "{source}");
            }
            other => panic!("{other}"),
        }
        std::fs::write(&path, b"MVDA").unwrap();
        assert!(Dataset::read(&path).is_err());
        std::fs::write(&path, &bytes).unwrap();
        assert_eq!(Dataset::read(&path).unwrap(), tiny());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    fn hex(bytes: &[u8]) -> String {
        bytes.iter().map(|b| format!("{b:02x}")).collect()
    }

    #[test]
    fn test_emit_golden_header() {
        let bytes = tiny().to_bytes();
        // magic, version 2, payload length, CRC-32 of the payload.
        assert_eq!(hex(&bytes[..8]), "4d56444154410d0a");
        assert_eq!(hex(&bytes[8..12]), "02000000");
        let length = u64::from_le_bytes(bytes[12..20].try_into().unwrap());
        assert_eq!(length as usize, bytes.len() - HEADER_LEN);
        assert_eq!(
            u32::from_le_bytes(bytes[20..24].try_into().unwrap()),
            crc32fast::hash(&bytes[HEADER_LEN..])
        );
    }

    #[test]
    fn test_emit_golden_payload() {
        // Pins the postcard layout of the v2 types: a change here is a format change.
        let bytes = tiny().to_bytes();
        assert_eq!(hex(&bytes), GOLDEN_V2);
    }

    const GOLDEN_V2: &str = concat!(
        "4d56444154410d0a02000000b00200000000000044fe881b057265616368056e",
        "6f6973790706057463702e78016d057463702e79016d057463702e7a016d0674",
        "63702e7678036d2f73067463702e7679036d2f73067463702e767a036d2f7303",
        "0178016d0179016d017a016d03026478000264790002647a000e0c6a6f696e74",
        "312e616e676c65037261640c6a6f696e74322e616e676c65037261640c6a6f69",
        "6e74332e616e676c65037261640c6a6f696e74342e616e676c65037261640c6a",
        "6f696e74352e616e676c65037261640c6a6f696e74362e616e676c6503726164",
        "0c6a6f696e74372e616e676c65037261640b6a6f696e74312e72617465057261",
        "642f730b6a6f696e74322e72617465057261642f730b6a6f696e74332e726174",
        "65057261642f730b6a6f696e74342e72617465057261642f730b6a6f696e7435",
        "2e72617465057261642f730b6a6f696e74362e72617465057261642f730b6a6f",
        "696e74372e72617465057261642f7301030001020103000080bf000000000000",
        "803f0101410300000000000000000000803ecdcc4c3d039a9919be9a9919be00",
        "000000039a99193e9a99193e9a99993ecdcc4c3d32cdcc4c3d0103cdcccc3d00",
        "000000cdcc4c3e020600000000000000000000003f0000000000000000000000",
        "000e000000000000000000000000000000000000000000000000000000000000",
        "0000000000000000000000000000000000000000000000000000030000803f00",
        "000000000080bf00000080bf0300000000000000000000003f060000003f0000",
        "00000000003f0000000000000000000000000e00000000000000000000000000",
        "0000000000000000000000000000000000000000000000000000000000000000",
        "0000000000000000000000030000803f00000000000080bf00000080bf030000",
        "003f000000000000003f060000803f000000000000003f000000000000000000",
        "0000000001000100",
    );

    const GOLDEN_V1: &str = concat!(
        "4d56444154410d0a010000006e010000000000000d092571057265616368056e",
        "6f6973790701014100000000000000000000803ecdcc4c3d9a9919be9a9919be",
        "000000009a99193e9a99193e9a99993ecdcc4c3d32cdcc4c3d01000080bf0000",
        "00000000803f01cdcccc3d00000000cdcc4c3e0200000000000000000000003f",
        "0000000000000000000000000000000000000000000000000000000000000000",
        "0000000000000000000000000000000000000000000000000000000000000000",
        "000000000000803f00000000000080bf00000080bf0000000000000000000000",
        "3f0000003f000000000000003f00000000000000000000000000000000000000",
        "0000000000000000000000000000000000000000000000000000000000000000",
        "00000000000000000000000000000000000000803f00000000000080bf000000",
        "80bf0000003f000000000000003f0000803f000000000000003f000000000000",
        "0000000000000000000000000000000000000000000000000000000000000000",
        "000001000100",
    );

    #[test]
    fn test_parse_round_trip() {
        let dataset = tiny();
        assert_eq!(Dataset::from_bytes(&dataset.to_bytes()).unwrap(), dataset);
    }

    #[test]
    fn test_parse_rejects_bad_input() {
        let good = tiny().to_bytes();
        assert!(matches!(
            Dataset::from_bytes(b"PK\x03\x04"),
            Err(ModelError::BadMagic { .. })
        ));
        let mut version = good.clone();
        version[8] = 3;
        assert!(matches!(
            Dataset::from_bytes(&version),
            Err(ModelError::UnsupportedVersion { found: 3 })
        ));
        assert!(matches!(
            Dataset::from_bytes(&good[..good.len() - 1]),
            Err(ModelError::Truncated { .. })
        ));
        assert!(matches!(
            Dataset::from_bytes(&good[..HEADER_LEN - 1]),
            Err(ModelError::Truncated { .. })
        ));
        let mut longer = good.clone();
        longer.push(0);
        assert!(matches!(
            Dataset::from_bytes(&longer),
            Err(ModelError::TrailingBytes { extra: 1 })
        ));
        let mut flipped = good.clone();
        *flipped.last_mut().unwrap() ^= 1;
        assert!(matches!(
            Dataset::from_bytes(&flipped),
            Err(ModelError::ChecksumMismatch { .. })
        ));
    }

    #[test]
    fn test_write_read_atomic() {
        let dir = std::env::temp_dir().join(format!("mv-dataset-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("tiny.mvd");
        tiny().write(&path).unwrap();
        assert_eq!(Dataset::read(&path).unwrap(), tiny());
        // No temporary file is left beside it.
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        let missing = Dataset::read(&dir.join("missing.mvd")).unwrap_err();
        assert!(missing.to_string().contains("missing.mvd"), "{missing}");
        // A file that is not a dataset: the error names the file, its source says why.
        let garbage = dir.join("garbage.mvd");
        std::fs::write(&garbage, b"garbage!garbage!garbage!garbage!").unwrap();
        match Dataset::read(&garbage).unwrap_err() {
            ModelError::InFile { path, source } => {
                assert_eq!(path, garbage);
                assert!(matches!(*source, ModelError::BadMagic { .. }), "{source}");
            }
            other => panic!("expected InFile, got {other}"),
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
