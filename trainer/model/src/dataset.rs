//! Dataset format v1: episodes of robot interaction collected by a behaviour policy.
//!
//! The sim-host writes these files; the trainer only reads them, so the trainer
//! never depends on the simulator. The byte layout is specified in `FORMAT.md`
//! beside this file.
use std::io::Read as _;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::{ModelError, Result};

/// Current dataset format version.
pub const FORMAT_VERSION: u32 = 1;

/// Dimension of an observation: TCP position (3) and TCP linear velocity (3).
pub const OBS_DIM: usize = 6;
/// Dimension of an achieved / desired goal: a TCP position in the world frame.
pub const GOAL_DIM: usize = 3;
/// Dimension of a continuous action.
pub const ACTION_DIM: usize = 3;
/// Number of revolute joints of the Panda.
pub const JOINTS: usize = 7;

/// A whole dataset: metadata and episodes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Dataset {
    /// How the data was produced.
    pub meta: DatasetMeta,
    /// The episodes, in collection order.
    pub episodes: Vec<Episode>,
}

/// How a dataset was produced.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DatasetMeta {
    /// Scenario name, e.g. `reach` or `regions4`.
    pub scenario: String,
    /// Behaviour policy name, e.g. `noisy`, `random`, `mixed`.
    pub behaviour: String,
    /// Seed the collection was started from.
    pub seed: u64,
    /// Target regions of a multi-goal scenario (empty for single-goal reach).
    pub regions: Vec<Region>,
    /// Goal range, world frame: (min, max) corners.
    pub goal_range: ([f32; GOAL_DIM], [f32; GOAL_DIM]),
    /// Success distance in metres (0.05).
    pub success_distance: f32,
    /// Most actions in an episode before truncation (50).
    pub max_episode_steps: u32,
    /// TCP displacement per unit action in metres (0.05).
    pub action_scale: f32,
    /// The discrete action table the `action_index` fields refer to.
    pub action_table: Vec<[f32; ACTION_DIM]>,
}

/// A spherical target region of a multi-goal scenario.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Region {
    /// Single-letter name used in task expressions (`A`, `B`, ...).
    pub name: char,
    /// Centre in the world frame.
    pub centre: [f32; GOAL_DIM],
    /// Radius in metres.
    pub radius: f32,
}

/// One episode: `steps.len()` actions and the observation after the last one.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Episode {
    /// The goal the behaviour was given (reach) or the centre of the region it aimed at.
    pub desired_goal: [f32; GOAL_DIM],
    /// One record per action.
    pub steps: Vec<Step>,
    /// Observation after the last action.
    pub final_observation: [f32; OBS_DIM],
    /// Joint angles after the last action.
    pub final_joint_positions: [f32; JOINTS],
    /// True when the episode ended in an absorbing state (success / region entered).
    pub terminated: bool,
    /// True when the episode was cut by the time limit.
    pub truncated: bool,
    /// Index into `DatasetMeta::regions` of the region the episode ended in, if any.
    pub region_entered: Option<u8>,
}

/// One transition's data at time t.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Step {
    /// Observation s_t.
    pub observation: [f32; OBS_DIM],
    /// Joint angles at t (enough, with velocities, to restore the simulator).
    pub joint_positions: [f32; JOINTS],
    /// Joint velocities at t.
    pub joint_velocities: [f32; JOINTS],
    /// The continuous action a_t that was executed, in [-1, 1]^3.
    pub action: [f32; ACTION_DIM],
    /// Index of the nearest entry of the action table.
    pub action_index: u8,
    /// Sparse reward r_t for the episode's desired goal (-1 or 0).
    pub reward: f32,
    /// Achieved goal after the action: phi(s_{t+1}).
    pub achieved_goal: [f32; GOAL_DIM],
}

/// The eight bytes every dataset file starts with.
pub const MAGIC: [u8; 8] = *b"MVDATA\r\n";
/// Bytes before the payload: magic, version, payload length, payload CRC-32.
pub const HEADER_LEN: usize = 8 + 4 + 8 + 4;

/// Checks the magic, version and declared payload length of a file of `total` bytes that
/// starts with `head`; returns the payload's length and CRC-32.
fn check_header(head: &[u8], total: u64) -> Result<(u64, u32)> {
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
    if version != FORMAT_VERSION {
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
    Ok((length, crc))
}

impl Dataset {
    /// Number of transitions (actions) over all episodes.
    pub fn transitions(&self) -> usize {
        self.episodes.iter().map(|e| e.steps.len()).sum()
    }

    /// Encodes the dataset as a version-1 file (see `FORMAT.md`).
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

    /// Decodes a file written by [`Dataset::to_bytes`], checking magic, version,
    /// length and checksum before decoding.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self> {
        let (length, expected_crc) = check_header(bytes, bytes.len() as u64)?;
        let payload = &bytes[HEADER_LEN..HEADER_LEN + length as usize];
        let actual_crc = crc32fast::hash(payload);
        if actual_crc != expected_crc {
            return Err(ModelError::ChecksumMismatch {
                expected: expected_crc,
                actual: actual_crc,
            });
        }
        let dataset: Dataset = postcard::from_bytes(payload)?;
        dataset.check_finite()?;
        Ok(dataset)
    }

    /// Every number of the dataset finite, or the first that is not.
    pub fn check_finite(&self) -> Result<()> {
        fn check(place: impl Fn() -> String, field: &str, values: &[f32]) -> Result<()> {
            match values.iter().position(|v| !v.is_finite()) {
                None => Ok(()),
                Some(i) => Err(ModelError::NonFinite {
                    place: place(),
                    field: format!("{field}[{i}]"),
                    value: values[i],
                }),
            }
        }
        let meta = &self.meta;
        let metadata = || "metadata".to_string();
        check(metadata, "goal_range.min", &meta.goal_range.0)?;
        check(metadata, "goal_range.max", &meta.goal_range.1)?;
        check(metadata, "success_distance", &[meta.success_distance])?;
        check(metadata, "action_scale", &[meta.action_scale])?;
        for (i, row) in meta.action_table.iter().enumerate() {
            check(metadata, &format!("action_table[{i}]"), row)?;
        }
        for region in &meta.regions {
            check(
                metadata,
                &format!("region {} centre", region.name),
                &region.centre,
            )?;
            check(
                metadata,
                &format!("region {} radius", region.name),
                &[region.radius],
            )?;
        }
        for (e, episode) in self.episodes.iter().enumerate() {
            let place = || format!("episode {e}");
            check(place, "desired_goal", &episode.desired_goal)?;
            check(place, "final_observation", &episode.final_observation)?;
            check(
                place,
                "final_joint_positions",
                &episode.final_joint_positions,
            )?;
            for (t, step) in episode.steps.iter().enumerate() {
                let place = || format!("episode {e}, step {t}");
                check(place, "observation", &step.observation)?;
                check(place, "joint_positions", &step.joint_positions)?;
                check(place, "joint_velocities", &step.joint_velocities)?;
                check(place, "action", &step.action)?;
                check(place, "reward", &[step.reward])?;
                check(place, "achieved_goal", &step.achieved_goal)?;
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
        let io = |source| ModelError::Io {
            action: "reading",
            path: path.to_owned(),
            source,
        };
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

    /// The `.npz` archive of [`Dataset::write_npz`], in memory.
    pub fn to_npz(&self) -> Result<Vec<u8>> {
        let n = self.transitions();
        let mut observations = Vec::with_capacity(n * OBS_DIM);
        let mut next_observations = Vec::with_capacity(n * OBS_DIM);
        let mut actions = Vec::with_capacity(n * ACTION_DIM);
        let mut action_indices = Vec::with_capacity(n);
        let mut rewards = Vec::with_capacity(n);
        let mut terminals = Vec::with_capacity(n);
        let mut timeouts = Vec::with_capacity(n);
        let mut achieved_goals = Vec::with_capacity(n * GOAL_DIM);
        let mut desired_goals = Vec::with_capacity(n * GOAL_DIM);
        for episode in &self.episodes {
            for (t, step) in episode.steps.iter().enumerate() {
                let last = t + 1 == episode.steps.len();
                let next = match episode.steps.get(t + 1) {
                    Some(next) => &next.observation,
                    None => &episode.final_observation,
                };
                observations.extend_from_slice(&step.observation);
                next_observations.extend_from_slice(next);
                actions.extend_from_slice(&step.action);
                action_indices.push(step.action_index);
                rewards.push(step.reward);
                terminals.push(u8::from(last && episode.terminated));
                timeouts.push(u8::from(last && episode.truncated));
                achieved_goals.extend_from_slice(&step.achieved_goal);
                desired_goals.extend_from_slice(&episode.desired_goal);
            }
        }
        let f32_bytes = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
        let members = [
            npy(
                "observations",
                "<f4",
                &[n, OBS_DIM],
                f32_bytes(&observations),
            ),
            npy(
                "next_observations",
                "<f4",
                &[n, OBS_DIM],
                f32_bytes(&next_observations),
            ),
            npy("actions", "<f4", &[n, ACTION_DIM], f32_bytes(&actions)),
            npy("action_indices", "|u1", &[n], action_indices),
            npy("rewards", "<f4", &[n], f32_bytes(&rewards)),
            npy("terminals", "|b1", &[n], terminals),
            npy("timeouts", "|b1", &[n], timeouts),
            npy(
                "achieved_goals",
                "<f4",
                &[n, GOAL_DIM],
                f32_bytes(&achieved_goals),
            ),
            npy(
                "desired_goals",
                "<f4",
                &[n, GOAL_DIM],
                f32_bytes(&desired_goals),
            ),
        ];
        stored_zip(&members)
    }
}

/// One `.npy` member: its name in the archive and its bytes.
struct NpyMember {
    name: &'static str,
    bytes: Vec<u8>,
}

/// Encodes a C-order array as a NumPy `.npy` (format 1.0) file.
fn npy(name: &'static str, descr: &str, shape: &[usize], data: Vec<u8>) -> NpyMember {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape = match dims.as_slice() {
        [one] => format!("({one},)"),
        _ => format!("({})", dims.join(", ")),
    };
    let mut header = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
    // NumPy pads the header with spaces and a newline so the data starts on a
    // 64-byte boundary.
    let unpadded = 10 + header.len() + 1;
    header.push_str(&" ".repeat(unpadded.next_multiple_of(64) - unpadded));
    header.push('\n');
    let mut bytes = Vec::with_capacity(10 + header.len() + data.len());
    bytes.extend_from_slice(b"\x93NUMPY\x01\x00");
    bytes.extend_from_slice(&(header.len() as u16).to_le_bytes());
    bytes.extend_from_slice(header.as_bytes());
    bytes.extend_from_slice(&data);
    NpyMember { name, bytes }
}

/// A zip archive of uncompressed ("stored") members, which is what `numpy.savez` writes.
fn stored_zip(members: &[NpyMember]) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    let mut central = Vec::new();
    for member in members {
        let size = u32::try_from(member.bytes.len()).map_err(|_| ModelError::TooLargeForNpz {
            name: member.name,
            bytes: member.bytes.len() as u64,
        })?;
        let offset = u32::try_from(out.len()).map_err(|_| ModelError::TooLargeForNpz {
            name: member.name,
            bytes: out.len() as u64,
        })?;
        let file_name = format!("{}.npy", member.name);
        let crc = crc32fast::hash(&member.bytes);
        // Fields shared by the local header and the central directory entry:
        // version needed 2.0, no flags, method 0 (stored), DOS time and date 0.
        let mut common = Vec::new();
        common.extend_from_slice(&20u16.to_le_bytes());
        common.extend_from_slice(&0u16.to_le_bytes());
        common.extend_from_slice(&0u16.to_le_bytes());
        common.extend_from_slice(&0u16.to_le_bytes());
        common.extend_from_slice(&0u16.to_le_bytes());
        common.extend_from_slice(&crc.to_le_bytes());
        common.extend_from_slice(&size.to_le_bytes());
        common.extend_from_slice(&size.to_le_bytes());
        common.extend_from_slice(&(file_name.len() as u16).to_le_bytes());
        common.extend_from_slice(&0u16.to_le_bytes());

        out.extend_from_slice(&0x0403_4b50u32.to_le_bytes());
        out.extend_from_slice(&common);
        out.extend_from_slice(file_name.as_bytes());
        out.extend_from_slice(&member.bytes);

        central.extend_from_slice(&0x0201_4b50u32.to_le_bytes());
        central.extend_from_slice(&20u16.to_le_bytes()); // version made by
        central.extend_from_slice(&common);
        central.extend_from_slice(&0u16.to_le_bytes()); // comment length
        central.extend_from_slice(&0u16.to_le_bytes()); // disk number
        central.extend_from_slice(&0u16.to_le_bytes()); // internal attributes
        central.extend_from_slice(&0u32.to_le_bytes()); // external attributes
        central.extend_from_slice(&offset.to_le_bytes());
        central.extend_from_slice(file_name.as_bytes());
    }
    let central_offset = u32::try_from(out.len()).map_err(|_| ModelError::TooLargeForNpz {
        name: "archive",
        bytes: out.len() as u64,
    })?;
    let count = members.len() as u16;
    out.extend_from_slice(&central);
    out.extend_from_slice(&0x0605_4b50u32.to_le_bytes());
    out.extend_from_slice(&0u16.to_le_bytes()); // this disk
    out.extend_from_slice(&0u16.to_le_bytes()); // disk with the directory
    out.extend_from_slice(&count.to_le_bytes());
    out.extend_from_slice(&count.to_le_bytes());
    out.extend_from_slice(&(central.len() as u32).to_le_bytes());
    out.extend_from_slice(&central_offset.to_le_bytes());
    out.extend_from_slice(&0u16.to_le_bytes()); // comment length
    Ok(out)
}

/// Writes `bytes` to `path` atomically ([`crate::atomic_file::write`]).
fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    crate::atomic_file::write(path, bytes).map_err(|source| ModelError::Io {
        action: "writing",
        path: path.to_owned(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny() -> Dataset {
        let step = |t: f32| Step {
            observation: [t, 0.0, 0.5, 0.0, 0.0, 0.0],
            joint_positions: [0.0; JOINTS],
            joint_velocities: [0.0; JOINTS],
            action: [1.0, 0.0, -1.0],
            action_index: 20,
            reward: -1.0,
            achieved_goal: [t, 0.0, 0.5],
        };
        Dataset {
            meta: DatasetMeta {
                scenario: "reach".into(),
                behaviour: "noisy".into(),
                seed: 7,
                regions: vec![Region {
                    name: 'A',
                    centre: [0.0, 0.0, 0.25],
                    radius: 0.05,
                }],
                goal_range: ([-0.15, -0.15, 0.0], [0.15, 0.15, 0.3]),
                success_distance: 0.05,
                max_episode_steps: 50,
                action_scale: 0.05,
                action_table: vec![[-1.0, 0.0, 1.0]],
            },
            episodes: vec![Episode {
                desired_goal: [0.1, 0.0, 0.2],
                steps: vec![step(0.0), step(0.5)],
                final_observation: [1.0, 0.0, 0.5, 0.0, 0.0, 0.0],
                final_joint_positions: [0.0; JOINTS],
                terminated: true,
                truncated: false,
                region_entered: Some(0),
            }],
        }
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
        // magic, version 1, payload length, CRC-32 of the payload.
        assert_eq!(hex(&bytes[..8]), "4d56444154410d0a");
        assert_eq!(hex(&bytes[8..12]), "01000000");
        let length = u64::from_le_bytes(bytes[12..20].try_into().unwrap());
        assert_eq!(length as usize, bytes.len() - HEADER_LEN);
        assert_eq!(
            u32::from_le_bytes(bytes[20..24].try_into().unwrap()),
            crc32fast::hash(&bytes[HEADER_LEN..])
        );
    }

    #[test]
    fn test_emit_golden_payload() {
        // Pins the postcard layout of the v1 types: a change here is a format change.
        let bytes = tiny().to_bytes();
        assert_eq!(hex(&bytes), GOLDEN_TINY);
    }

    const GOLDEN_TINY: &str = concat!(
        "4d56444154410d0a010000006e010000000000009dbd4a11057265616368056e",
        "6f6973790701014100000000000000000000803ecdcc4c3d9a9919be9a9919be",
        "000000009a99193e9a99193e9a99993ecdcc4c3d32cdcc4c3d01000080bf0000",
        "00000000803f01cdcccc3d00000000cdcc4c3e0200000000000000000000003f",
        "0000000000000000000000000000000000000000000000000000000000000000",
        "0000000000000000000000000000000000000000000000000000000000000000",
        "000000000000803f00000000000080bf14000080bf0000000000000000000000",
        "3f0000003f000000000000003f00000000000000000000000000000000000000",
        "0000000000000000000000000000000000000000000000000000000000000000",
        "00000000000000000000000000000000000000803f00000000000080bf140000",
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
        version[8] = 2;
        assert!(matches!(
            Dataset::from_bytes(&version),
            Err(ModelError::UnsupportedVersion { found: 2 })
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

    #[test]
    fn test_npy_header_golden() {
        let member = npy("rewards", "<f4", &[2], vec![0; 8]);
        let header = "{'descr': '<f4', 'fortran_order': False, 'shape': (2,), }";
        assert_eq!(&member.bytes[..10], b"\x93NUMPY\x01\x00\x76\x00");
        assert_eq!(&member.bytes[10..10 + header.len()], header.as_bytes());
        assert_eq!(member.bytes.len(), 128 + 8);
        assert_eq!(member.bytes[127], b'\n');
    }

    #[test]
    fn test_npz_layout() {
        let npz = tiny().to_npz().unwrap();
        assert_eq!(&npz[..4], b"PK\x03\x04");
        // End of central directory: nine members.
        let eocd = &npz[npz.len() - 22..];
        assert_eq!(&eocd[..4], b"PK\x05\x06");
        assert_eq!(u16::from_le_bytes([eocd[10], eocd[11]]), 9);
        // Each member is stored uncompressed, so its .npy bytes appear verbatim.
        let find = |needle: &[u8]| npz.windows(needle.len()).position(|w| w == needle);
        let terminals = find(b"terminals.npy").unwrap();
        let timeouts = find(b"timeouts.npy").unwrap();
        // terminals: the last step of a terminated episode, data after a 128-byte header.
        let data = terminals + "terminals.npy".len() + 128;
        assert_eq!(&npz[data..data + 2], &[0, 1]);
        let data = timeouts + "timeouts.npy".len() + 128;
        assert_eq!(&npz[data..data + 2], &[0, 0]);
        assert!(find(b"'shape': (2, 6)").is_some());
    }
}
