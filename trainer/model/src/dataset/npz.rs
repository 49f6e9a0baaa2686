//! The dataset as a NumPy `.npz` archive with D4RL-style keys (`FORMAT.md`), for Python tools.
use super::Dataset;
use crate::{ModelError, Result};

/// The dataset's transitions as flat row-major columns, one row per transition in episode
/// order: the arrays of the `.npz` archive (`FORMAT.md`) and of the Python package's views.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Columns {
    /// Transitions.
    pub rows: usize,
    /// s_t, `rows x observation width`.
    pub observations: Vec<f32>,
    /// s_{t+1} (an episode's last row: its final observation).
    pub next_observations: Vec<f32>,
    /// The executed continuous a_t.
    pub actions: Vec<f32>,
    /// The action table's entry nearest to a_t.
    pub action_indices: Vec<u16>,
    /// r_t.
    pub rewards: Vec<f32>,
    /// 1 on the last row of an episode that ended terminated.
    pub terminals: Vec<u8>,
    /// 1 on the last row of an episode cut by the time limit.
    pub timeouts: Vec<u8>,
    /// phi(s_{t+1}).
    pub achieved_goals: Vec<f32>,
    /// The episode's desired goal.
    pub desired_goals: Vec<f32>,
}

impl Dataset {
    /// Every transition as [`Columns`].
    pub fn columns(&self) -> Columns {
        let n = self.transitions();
        let meta = &self.meta;
        let (obs, goal, action) = (meta.observation_dim(), meta.goal_dim(), meta.action_dim());
        let mut c = Columns {
            rows: n,
            observations: Vec::with_capacity(n * obs),
            next_observations: Vec::with_capacity(n * obs),
            actions: Vec::with_capacity(n * action),
            action_indices: Vec::with_capacity(n),
            rewards: Vec::with_capacity(n),
            terminals: Vec::with_capacity(n),
            timeouts: Vec::with_capacity(n),
            achieved_goals: Vec::with_capacity(n * goal),
            desired_goals: Vec::with_capacity(n * goal),
        };
        for episode in &self.episodes {
            for (t, step) in episode.steps.iter().enumerate() {
                let last = t + 1 == episode.steps.len();
                let next = match episode.steps.get(t + 1) {
                    Some(next) => &next.observation,
                    None => &episode.final_observation,
                };
                c.observations.extend_from_slice(&step.observation);
                c.next_observations.extend_from_slice(next);
                c.actions.extend_from_slice(&step.action);
                c.action_indices.push(step.action_index);
                c.rewards.push(step.reward);
                c.terminals.push(u8::from(last && episode.terminated));
                c.timeouts.push(u8::from(last && episode.truncated));
                c.achieved_goals.extend_from_slice(&step.achieved_goal);
                c.desired_goals.extend_from_slice(&episode.desired_goal);
            }
        }
        c
    }

    /// The `.npz` archive of [`Dataset::write_npz`], in memory.
    pub fn to_npz(&self) -> Result<Vec<u8>> {
        let meta = &self.meta;
        let (obs, goal, action) = (meta.observation_dim(), meta.goal_dim(), meta.action_dim());
        let Columns {
            rows: n,
            observations,
            next_observations,
            actions,
            action_indices,
            rewards,
            terminals,
            timeouts,
            achieved_goals,
            desired_goals,
        } = self.columns();
        let f32_bytes = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
        let members = [
            npy("observations", "<f4", &[n, obs], f32_bytes(&observations)),
            npy(
                "next_observations",
                "<f4",
                &[n, obs],
                f32_bytes(&next_observations),
            ),
            npy("actions", "<f4", &[n, action], f32_bytes(&actions)),
            npy(
                "action_indices",
                "<u2",
                &[n],
                action_indices
                    .iter()
                    .flat_map(|i: &u16| i.to_le_bytes())
                    .collect(),
            ),
            npy("rewards", "<f4", &[n], f32_bytes(&rewards)),
            npy("terminals", "|b1", &[n], terminals),
            npy("timeouts", "|b1", &[n], timeouts),
            npy(
                "achieved_goals",
                "<f4",
                &[n, goal],
                f32_bytes(&achieved_goals),
            ),
            npy(
                "desired_goals",
                "<f4",
                &[n, goal],
                f32_bytes(&desired_goals),
            ),
        ];
        stored_zip(&members)
    }
}

/// One `.npy` member: its name in the archive and its bytes.
pub(crate) struct NpyMember {
    pub(crate) name: &'static str,
    pub(crate) bytes: Vec<u8>,
}

/// Encodes a C-order array as a NumPy `.npy` (format 1.0) file.
pub(crate) fn npy(name: &'static str, descr: &str, shape: &[usize], data: Vec<u8>) -> NpyMember {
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
pub(crate) fn stored_zip(members: &[NpyMember]) -> Result<Vec<u8>> {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::tests::tiny;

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
