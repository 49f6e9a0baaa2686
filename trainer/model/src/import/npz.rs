//! Reading an `.npz` archive with D4RL-style keys (`numpy.savez` or `savez_compressed`):
//! one row per transition, episodes concatenated and ended by `terminals` or `timeouts`.
use std::collections::BTreeMap;
use std::io::Read as _;
use std::ops::Range;
use std::path::Path;

use super::npy::{self, Array, Elements};
use super::{bad, columns, Logged, LoggedEpisode};
use crate::{ModelError, Result};

/// Where the goals come from when the archive has no goal arrays.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NpzGoals {
    /// The achieved goal as observation columns: `achieved_goals[i] = next_observations[i][r]`.
    pub achieved_in_observation: Option<Range<usize>>,
    /// The desired goal as observation columns: `desired_goals[i] = observations[i][r]`.
    pub desired_in_observation: Option<Range<usize>>,
}

/// The archive members the import reads; every other member (`infos/...`) is left unread.
const KEYS: [&str; 8] = [
    "observations",
    "next_observations",
    "actions",
    "rewards",
    "terminals",
    "timeouts",
    "achieved_goals",
    "desired_goals",
];

/// The most bytes reserved ahead for a member: its size comes from the archive's header, which
/// a damaged file can set to anything, so memory grows only with the bytes actually inflated.
const RESERVE_LIMIT: u64 = 1 << 28;

/// The arrays of an archive that the import reads, by key (the member name without `.npy`).
fn read_members(path: &Path) -> Result<BTreeMap<String, Vec<u8>>> {
    let file = std::fs::File::open(path).map_err(|e| ModelError::io("reading", path, e))?;
    let mut archive = zip::ZipArchive::new(file).map_err(|e| {
        bad(
            "archive",
            format!("{}: not a readable .npz (zip): {e}", path.display()),
        )
    })?;
    let mut members = BTreeMap::new();
    for i in 0..archive.len() {
        let member = archive
            .by_index(i)
            .map_err(|e| bad("archive", format!("member {i}: {e}")))?;
        let Some(key) = member
            .name()
            .strip_suffix(".npy")
            .filter(|key| KEYS.contains(key))
            .map(str::to_owned)
        else {
            continue;
        };
        let declared = member.size();
        let reserve = usize::try_from(declared.min(RESERVE_LIMIT)).unwrap_or(0);
        let mut bytes = Vec::with_capacity(reserve);
        // Never more than the header declares: a member that inflates past it is damaged.
        member
            .take(declared.saturating_add(1))
            .read_to_end(&mut bytes)
            .map_err(|e| bad(&key, format!("cannot be read from the archive: {e}")))?;
        if bytes.len() as u64 != declared {
            return Err(bad(
                &key,
                format!(
                    "inflates to {} bytes where the archive declares {declared}",
                    bytes.len()
                ),
            ));
        }
        members.insert(key, bytes);
    }
    Ok(members)
}

/// A float array of `rows` rows; `width` is checked when given.
fn floats(
    members: &BTreeMap<String, Vec<u8>>,
    key: &str,
    rows: Option<usize>,
) -> Result<(Vec<f32>, usize)> {
    let bytes = members
        .get(key)
        .ok_or_else(|| bad(key, "missing from the archive"))?;
    let array = npy::decode(key, bytes)?;
    let width = check_rows(key, &array, rows)?;
    match array.elements {
        Elements::Float(values) => Ok((values, width)),
        _ => Err(bad(
            key,
            format!("holds {} values; a float array is needed", array.kind()),
        )),
    }
}

/// Rows match `rows` (the observations'); returns the row width.
fn check_rows(key: &str, array: &Array, rows: Option<usize>) -> Result<usize> {
    if array.shape.is_empty() || array.shape.len() > 2 {
        return Err(bad(
            key,
            format!(
                "has shape {:?}; one row per transition is needed",
                array.shape
            ),
        ));
    }
    if let Some(n) = rows {
        if array.rows() != n {
            return Err(bad(
                key,
                format!("has {} rows where observations has {n}", array.rows()),
            ));
        }
    }
    Ok(array.width())
}

/// A flag per row: bool, or integers / floats that are 0 or 1.
fn flags(members: &BTreeMap<String, Vec<u8>>, key: &str, rows: usize) -> Result<Vec<bool>> {
    let bytes = members
        .get(key)
        .ok_or_else(|| bad(key, "missing from the archive"))?;
    let array = npy::decode(key, bytes)?;
    if check_rows(key, &array, Some(rows))? != 1 {
        return Err(bad(key, "needs one flag per row"));
    }
    let not_flag = |row: usize| bad(key, format!("row {row} is neither 0 nor 1"));
    match array.elements {
        Elements::Bool(values) => Ok(values),
        Elements::Int(values) => values
            .iter()
            .enumerate()
            .map(|(i, &v)| {
                if v == 0 || v == 1 {
                    Ok(v == 1)
                } else {
                    Err(not_flag(i))
                }
            })
            .collect(),
        Elements::Float(values) => values
            .iter()
            .enumerate()
            .map(|(i, &v)| {
                if v == 0.0 || v == 1.0 {
                    Ok(v == 1.0)
                } else {
                    Err(not_flag(i))
                }
            })
            .collect(),
    }
}

/// Reads the archive at `path` into episodes.
pub fn read(path: &Path, goals: &NpzGoals) -> Result<Logged> {
    let members = read_members(path)?;
    let (observations, o) = floats(&members, "observations", None)?;
    let n = observations.len().checked_div(o).unwrap_or(0);
    if n == 0 {
        return Err(bad("observations", "no transitions"));
    }
    let rows = Some(n);
    let (next_observations, next_o) = floats(&members, "next_observations", rows).map_err(|e| {
        match e {
        ModelError::Import { problem, .. } if problem == "missing from the archive" => bad(
            "next_observations",
            "missing from the archive: the observation after each episode's last action is needed",
        ),
        other => other,
    }
    })?;
    if next_o != o {
        return Err(bad(
            "next_observations",
            format!("rows of {next_o} numbers where observations has {o}"),
        ));
    }
    let (actions, a) = floats(&members, "actions", rows)?;
    let (rewards, r) = floats(&members, "rewards", rows)?;
    if r != 1 {
        return Err(bad("rewards", "needs one reward per row"));
    }
    let terminals = flags(&members, "terminals", n)?;
    let timeouts = flags(&members, "timeouts", n)?;
    let in_observation = |key: &str,
                          range: &Option<Range<usize>>,
                          source: &[f32]|
     -> Result<Option<(Vec<f32>, usize)>> {
        let Some(range) = range else { return Ok(None) };
        if range.is_empty() || range.end > o {
            return Err(bad(
                key,
                format!("columns {range:?} are not inside the observation's {o}"),
            ));
        }
        Ok(Some((columns(source, o, range), range.len())))
    };
    let (achieved, g) = match in_observation(
        "--achieved-in-observation",
        &goals.achieved_in_observation,
        &next_observations,
    )? {
        Some(found) => found,
        None => floats(&members, "achieved_goals", rows)?,
    };
    let (desired, g_desired) = match in_observation(
        "--desired-in-observation",
        &goals.desired_in_observation,
        &observations,
    )? {
        Some(found) => found,
        None => floats(&members, "desired_goals", rows)?,
    };
    if g_desired != g || g == 0 {
        return Err(bad(
            "desired_goals",
            format!("rows of {g_desired} numbers where the achieved goals have {g}"),
        ));
    }
    let mut episodes = Vec::new();
    let mut start = 0;
    for row in 0..n {
        if !(terminals[row] || timeouts[row]) {
            continue;
        }
        let e = episodes.len();
        // Rows that join two logged episodes without a flag between them would train on a
        // transition that never happened; inside an episode each row starts where the last ended.
        // A number that is not finite is refused later, by name, not reported as a break here.
        let same = |a: &f32, b: &f32| a == b || !(a.is_finite() && b.is_finite());
        if let Some(i) = (start..row).find(|&i| {
            let next = &next_observations[i * o..(i + 1) * o];
            !next
                .iter()
                .zip(&observations[(i + 1) * o..(i + 2) * o])
                .all(|(a, b)| same(a, b))
        }) {
            return Err(bad(
                "next_observations",
                format!(
                    "episode {e}, step {}: row {i} differs from observations row {}: two \
                     episodes without a terminal or timeout between them?",
                    i - start,
                    i + 1
                ),
            ));
        }
        let mut episode_observations = observations[start * o..(row + 1) * o].to_vec();
        episode_observations.extend_from_slice(&next_observations[row * o..(row + 1) * o]);
        episodes.push(LoggedEpisode {
            observations: episode_observations,
            actions: actions[start * a..(row + 1) * a].to_vec(),
            rewards: rewards[start..=row].to_vec(),
            achieved_goals: achieved[start * g..(row + 1) * g].to_vec(),
            desired_goals: desired[start * g..(row + 1) * g].to_vec(),
            terminated: terminals[row],
            truncated: timeouts[row] && !terminals[row],
        });
        start = row + 1;
    }
    if start < n {
        return Err(bad(
            "terminals",
            format!(
                "episode {} (rows {start}..{n}) has no end: no terminal or timeout on its last row",
                episodes.len()
            ),
        ));
    }
    Ok(Logged {
        observation_dim: o,
        goal_dim: g,
        action_dim: a,
        episodes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::npz::{npy, stored_zip, NpyMember};
    use crate::dataset::tests::tiny;
    use crate::import::{build, ActionTable, ImportOptions};

    fn options() -> ImportOptions {
        ImportOptions {
            scenario: "reach".into(),
            behaviour: "noisy".into(),
            action_table: ActionTable::Grid(3),
            action_bounds: None,
            success_distance: 0.05,
            goal_range: None,
            goal_step: None,
            goal_in_observation: None,
            split_goal_changes: false,
        }
    }

    /// The members of tiny()'s archive, by key.
    fn members() -> Vec<NpyMember> {
        let archive = tiny().to_npz().unwrap();
        let dir = scratch();
        let path = dir.join("tiny.npz");
        std::fs::write(&path, archive).unwrap();
        let members = read_members(&path).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        members
            .into_iter()
            .map(|(name, bytes)| NpyMember {
                name: Box::leak(name.into_boxed_str()),
                bytes,
            })
            .collect()
    }

    fn scratch() -> std::path::PathBuf {
        use std::sync::atomic::{AtomicUsize, Ordering};
        static NEXT: AtomicUsize = AtomicUsize::new(0);
        let dir = std::env::temp_dir().join(format!(
            "microvalue-import-{}-{}",
            std::process::id(),
            NEXT.fetch_add(1, Ordering::Relaxed)
        ));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    /// The error of importing the archive of `members`.
    fn import_error(members: &[NpyMember]) -> String {
        let dir = scratch();
        let path = dir.join("bad.npz");
        std::fs::write(&path, stored_zip(members).unwrap()).unwrap();
        let result = read(&path, &NpzGoals::default()).and_then(|log| build(&log, &options()));
        std::fs::remove_dir_all(&dir).unwrap();
        result.unwrap_err().to_string()
    }

    fn f32_member(name: &'static str, shape: &[usize], values: &[f32]) -> NpyMember {
        npy(
            name,
            "<f4",
            shape,
            values.iter().flat_map(|v| v.to_le_bytes()).collect(),
        )
    }

    fn replace(mut members: Vec<NpyMember>, member: NpyMember) -> Vec<NpyMember> {
        let at = members.iter().position(|m| m.name == member.name).unwrap();
        members[at] = member;
        members
    }

    #[test]
    fn an_exported_dataset_imports_back_with_its_numbers_and_the_goal_columns_found() {
        let mut original = tiny();
        // Physically consistent: each achieved goal is the next observation's position.
        let episode = &mut original.episodes[0];
        let next: Vec<Vec<f32>> = (0..episode.steps.len())
            .map(|t| match episode.steps.get(t + 1) {
                Some(s) => s.observation[..3].to_vec(),
                None => episode.final_observation[..3].to_vec(),
            })
            .collect();
        for (step, goal) in episode.steps.iter_mut().zip(next) {
            step.achieved_goal = goal;
        }
        let dir = scratch();
        let path = dir.join("tiny.npz");
        original.write_npz(&path).unwrap();
        let log = read(&path, &NpzGoals::default()).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        let (dataset, summary) = build(&log, &options()).unwrap();
        assert_eq!(dataset.episodes.len(), 1);
        let (a, b) = (&dataset.episodes[0], &original.episodes[0]);
        assert_eq!(a.desired_goal, b.desired_goal);
        assert_eq!(a.final_observation, b.final_observation);
        assert_eq!((a.terminated, a.truncated), (b.terminated, b.truncated));
        for (x, y) in a.steps.iter().zip(&b.steps) {
            assert_eq!(
                (&x.observation, &x.action, x.reward, &x.achieved_goal),
                (&y.observation, &y.action, y.reward, &y.achieved_goal)
            );
        }
        // [1, 0, -1] is entry 9 * 2 + 3 * 1 + 0 of {-1, 0, 1}^3, exactly.
        assert_eq!(a.steps[0].action_index, 21);
        assert_eq!(summary.mapping_error, (0.0, 0.0));
        // The achieved goal is the next observation's first three numbers.
        assert_eq!(summary.goal_in_observation, Some((vec![0, 1, 2], true)));
        assert_eq!(summary.table_entries, 27);
    }

    #[test]
    fn each_malformed_archive_gives_one_error_naming_the_key_and_episode() {
        let without = |name: &str| {
            members()
                .into_iter()
                .filter(|m| m.name != name)
                .collect::<Vec<_>>()
        };
        assert_eq!(
            import_error(&without("rewards")),
            "rewards: missing from the archive"
        );
        assert!(
            import_error(&without("next_observations")).starts_with("next_observations: missing")
        );
        let short = replace(members(), f32_member("actions", &[1, 3], &[0.0; 3]));
        assert_eq!(
            import_error(&short),
            "actions: has 1 rows where observations has 2"
        );
        let ints = replace(members(), npy("observations", "<i4", &[2, 6], vec![0; 48]));
        assert_eq!(
            import_error(&ints),
            "observations: holds int values; a float array is needed"
        );
        let text = replace(members(), npy("rewards", "<U1", &[2], vec![0; 8]));
        assert!(
            import_error(&text).starts_with("rewards: dtype \"<U1\" is not a number or bool type")
        );
        let no_end = replace(members(), npy("terminals", "|b1", &[2], vec![0, 0]));
        assert_eq!(
            import_error(&no_end),
            "terminals: episode 0 (rows 0..2) has no end: no terminal or timeout on its last row"
        );
        let mut observations: Vec<f32> = tiny().episodes[0]
            .steps
            .iter()
            .flat_map(|s| s.observation.clone())
            .collect();
        observations[8] = f32::NAN;
        let nan = replace(
            members(),
            f32_member("observations", &[2, 6], &observations),
        );
        assert_eq!(
            import_error(&nan),
            "observations: episode 0, step 1: NaN is not finite"
        );
        let flags = replace(members(), npy("timeouts", "|u1", &[2], vec![0, 2]));
        assert_eq!(import_error(&flags), "timeouts: row 1 is neither 0 nor 1");
        let mut desired = [0.1f32, 0.0, 0.2, 0.1, 0.0, 0.2];
        desired[4] = 0.3;
        let moving = replace(members(), f32_member("desired_goals", &[2, 3], &desired));
        assert_eq!(
            import_error(&moving),
            "desired_goals: episode 0: the desired goal changes at step 1 (a continuing task? \
             --split-goal-changes makes each goal's steps an episode of their own)"
        );
        let joined = replace(
            members(),
            f32_member("next_observations", &[2, 6], &[9.0; 12]),
        );
        assert!(import_error(&joined).starts_with(
            "next_observations: episode 0, step 0: row 0 differs from observations row 1"
        ));
    }

    #[test]
    fn a_continuing_log_is_split_into_one_episode_per_goal_when_asked() {
        let mut desired = [0.1f32, 0.0, 0.2, 0.1, 0.0, 0.2];
        desired[3..].copy_from_slice(&[0.3, 0.0, 0.1]);
        let moving = replace(members(), f32_member("desired_goals", &[2, 3], &desired));
        let dir = scratch();
        let path = dir.join("continuing.npz");
        std::fs::write(&path, stored_zip(&moving).unwrap()).unwrap();
        let log = read(&path, &NpzGoals::default()).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        let split = ImportOptions {
            split_goal_changes: true,
            ..options()
        };
        let (dataset, summary) = build(&log, &split).unwrap();
        assert_eq!((summary.episodes, summary.logged_episodes), (2, 1));
        assert!(summary
            .to_string()
            .contains("\n1 episodes as logged, cut at 1 goal changes\n"));
        let [first, second] = &dataset.episodes[..] else {
            panic!("{} episodes", dataset.episodes.len())
        };
        // Each goal's steps, in log order; the first is cut where the second goal begins, so
        // it ends truncated in the state the second starts from.
        assert_eq!(first.desired_goal, desired[..3]);
        assert_eq!(second.desired_goal, desired[3..]);
        assert_eq!((first.steps.len(), second.steps.len()), (1, 1));
        assert!(first.truncated && !first.terminated);
        assert_eq!(first.final_observation, second.steps[0].observation);
        let whole = tiny();
        let logged = &whole.episodes[0];
        assert_eq!(
            (second.terminated, second.truncated),
            (logged.terminated, logged.truncated)
        );
        for (step, logged) in first.steps.iter().chain(&second.steps).zip(&logged.steps) {
            assert_eq!(step.observation, logged.observation);
            assert_eq!(step.reward, logged.reward);
            assert_eq!(step.achieved_goal, logged.achieved_goal);
        }
    }

    /// The error of building `log` with `options`.
    fn build_error(log: &Logged, options: &ImportOptions) -> String {
        build(log, options).unwrap_err().to_string()
    }

    #[test]
    fn options_and_estimates_that_cannot_describe_the_data_are_refused() {
        let dir = scratch();
        let path = dir.join("tiny.npz");
        std::fs::write(&path, tiny().to_npz().unwrap()).unwrap();
        let log = read(&path, &NpzGoals::default()).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        let mut flat = log.clone();
        for ep in &mut flat.episodes {
            for goal in ep.achieved_goals.chunks_exact_mut(3) {
                goal[2] = ep.desired_goals[2];
            }
        }
        // tiny()'s goals never leave y = 0; flattened, nor z = 0.2: both get +-0.05.
        let (_, summary) = build(&flat, &options()).unwrap();
        let corners = [summary.goal_range.0, summary.goal_range.1].concat();
        for (found, expected) in corners.iter().zip([0.0, -0.05, 0.15, 0.5, 0.05, 0.25]) {
            assert!((found - expected).abs() < 1e-6, "{corners:?}");
        }
        let given = |lo: f32, hi: f32| ImportOptions {
            goal_range: Some((vec![-1.0, -1.0, lo], vec![1.0, 1.0, hi])),
            ..options()
        };
        assert!(build(&flat, &given(0.0, 1.0)).is_ok());
        assert!(
            build_error(&flat, &given(1.0, 1.0)).starts_with("--goal-range: coordinate 2: 1 .. 1")
        );
        assert!(build_error(&flat, &given(0.0, f32::INFINITY))
            .starts_with("--goal-range: coordinate 2"));
        let still = Logged {
            episodes: log
                .episodes
                .iter()
                .map(|ep| LoggedEpisode {
                    achieved_goals: ep.achieved_goals[..3].repeat(ep.rewards.len()),
                    ..ep.clone()
                })
                .collect(),
            ..log.clone()
        };
        assert!(
            build_error(&still, &given(0.0, 1.0)).starts_with("--goal-step: cannot be estimated")
        );
        let stepped = ImportOptions {
            goal_step: Some(0.0),
            ..given(0.0, 1.0)
        };
        assert_eq!(
            build_error(&still, &stepped),
            "--goal-step: 0 is not a positive step"
        );
        let no_goal = Logged {
            goal_dim: 0,
            episodes: Vec::new(),
            ..log.clone()
        };
        assert_eq!(
            build_error(&no_goal, &options()),
            "observations: no episodes"
        );
        let no_goal = Logged { goal_dim: 0, ..log };
        assert_eq!(
            build_error(&no_goal, &options()),
            "achieved_goals: rows of 0 numbers"
        );
    }

    #[test]
    fn an_action_table_file_error_names_its_line() {
        let dir = scratch();
        let path = dir.join("table.txt");
        std::fs::write(&path, "# the table\n1 0\n\n0 x\n").unwrap();
        let error = ActionTable::parse(path.to_str().unwrap())
            .unwrap_err()
            .to_string();
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(
            error.ends_with("line 4 is not a list of finite numbers"),
            "{error}"
        );
    }

    #[test]
    fn goals_can_be_named_as_observation_columns() {
        let without_goals = members()
            .into_iter()
            .filter(|m| m.name != "achieved_goals" && m.name != "desired_goals")
            .collect::<Vec<_>>();
        let dir = scratch();
        let path = dir.join("columns.npz");
        std::fs::write(&path, stored_zip(&without_goals).unwrap()).unwrap();
        assert_eq!(
            read(&path, &NpzGoals::default()).unwrap_err().to_string(),
            "achieved_goals: missing from the archive"
        );
        let goals = NpzGoals {
            achieved_in_observation: Some(0..3),
            desired_in_observation: Some(3..6),
        };
        let log = read(&path, &goals).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(log.goal_dim, 3);
        // Achieved: the next observation's position; desired: the observation's velocity part.
        assert_eq!(
            &log.episodes[0].achieved_goals[..3],
            &tiny().episodes[0].steps[1].observation[..3]
        );
        assert_eq!(log.episodes[0].desired_goals[..3], [0.0; 3]);
    }
}
