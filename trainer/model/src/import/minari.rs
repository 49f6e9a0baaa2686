//! Reading a Minari dataset in its HDF5 storage: `data/main_data.hdf5` with one group per
//! episode (`episode_<id>`) holding `observations` (T + 1 rows; for a goal-conditioned
//! environment a group of `observation`, `achieved_goal` and `desired_goal`), `actions`,
//! `rewards`, `terminations` and `truncations` (T rows each), and `data/metadata.json`
//! beside it with the observation and action spaces. HDF5 is read by the C library, which
//! `hdf5-metno`'s `static` feature compiles from source.
use std::ops::Range;
use std::path::{Path, PathBuf};

use super::{bad, columns, Logged, LoggedEpisode};
use crate::Result;

/// Where the goals come from when the observations are no dict of goals.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MinariGoals {
    /// The achieved goal as observation columns: phi(s_{t+1}) = `observations[t + 1][r]`.
    pub achieved_in_observation: Option<Range<usize>>,
    /// The desired goal as observation columns: `observations[0][r]`.
    pub desired_in_observation: Option<Range<usize>>,
}

/// What `metadata.json` says that an import can use.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MinariMetadata {
    /// `dataset_id`, e.g. `point/reach-v0`.
    pub dataset_id: Option<String>,
    /// `algorithm_name`: the behaviour that collected the data.
    pub algorithm: Option<String>,
    /// Bounds of the `desired_goal` space.
    pub goal_bounds: Option<(Vec<f32>, Vec<f32>)>,
    /// Bounds of the action space (a `Box`).
    pub action_bounds: Option<(Vec<f32>, Vec<f32>)>,
}

/// The HDF5 file and the metadata file of the dataset at `path`: a dataset directory, its
/// `data` directory, or `main_data.hdf5` itself.
fn files(path: &Path) -> Result<(PathBuf, PathBuf)> {
    let data = if path.is_file() {
        path.to_path_buf()
    } else if path.join("data/main_data.hdf5").is_file() {
        path.join("data/main_data.hdf5")
    } else {
        path.join("main_data.hdf5")
    };
    if !data.is_file() {
        return Err(bad(
            "main_data.hdf5",
            format!(
                "{}: no Minari dataset here (neither it nor data/main_data.hdf5 exists)",
                path.display()
            ),
        ));
    }
    let metadata = data.with_file_name("metadata.json");
    Ok((data, metadata))
}

/// How many times its stored bytes a dataset may inflate to (compressed flags and constant
/// goals inflate most), beyond [`ALWAYS_READABLE`]: a damaged file that declares a huge shape
/// over little storage is refused before anything is allocated.
const INFLATION_LIMIT: u64 = 1024;

/// Bytes any dataset may declare whatever its storage.
const ALWAYS_READABLE: u64 = 1 << 20;

/// `key` of `group`, once its declared size is plausible for what the file stores.
fn dataset(group: &hdf5::Group, key: &str, value_bytes: u64) -> Result<hdf5::Dataset> {
    let path = path_of(group, key);
    let dataset = group
        .dataset(key)
        .map_err(|_| bad(&path, "missing from the episode"))?;
    let shape = dataset.shape();
    let declared = shape
        .iter()
        .try_fold(value_bytes, |bytes, &n| bytes.checked_mul(n as u64));
    let stored = dataset.storage_size();
    match declared {
        Some(bytes)
            if bytes
                <= stored
                    .saturating_mul(INFLATION_LIMIT)
                    .saturating_add(ALWAYS_READABLE) =>
        {
            Ok(dataset)
        }
        _ => Err(bad(
            &path,
            format!("declares shape {shape:?} over {stored} stored bytes: a damaged file"),
        )),
    }
}

/// A float array `key` of `group` with its shape.
fn floats(group: &hdf5::Group, key: &str) -> Result<(Vec<f32>, Vec<usize>)> {
    let dataset = dataset(group, key, 4)?;
    let dtype = dataset
        .dtype()
        .and_then(|t| t.to_descriptor())
        .map_err(|e| bad(&path_of(group, key), format!("unreadable type: {e}")))?;
    if !matches!(dtype, hdf5::types::TypeDescriptor::Float(_)) {
        return Err(bad(
            &path_of(group, key),
            format!("holds {dtype} values; a float array is needed"),
        ));
    }
    let values = dataset
        .read_raw::<f32>()
        .map_err(|e| bad(&path_of(group, key), format!("cannot be read: {e}")))?;
    Ok((values, dataset.shape()))
}

/// A bool array `key` of `group` (HDF5's enum bool, as h5py writes it, or 0/1 integers).
fn flags(group: &hdf5::Group, key: &str) -> Result<Vec<bool>> {
    let values = dataset(group, key, 1)?
        .read_raw::<u8>()
        .map_err(|e| bad(&path_of(group, key), format!("is not a flag array: {e}")))?;
    values
        .iter()
        .enumerate()
        .map(|(i, &v)| match v {
            0 | 1 => Ok(v == 1),
            _ => Err(bad(
                &path_of(group, key),
                format!("row {i} is neither 0 nor 1"),
            )),
        })
        .collect()
}

fn path_of(group: &hdf5::Group, key: &str) -> String {
    format!("{}/{key}", group.name().trim_start_matches('/'))
}

/// Rows and row width of `shape`, which must be `(rows, width)` or `(rows,)`.
fn rows_and_width(key: &str, shape: &[usize]) -> Result<(usize, usize)> {
    match shape {
        [rows] => Ok((*rows, 1)),
        [rows, width] => Ok((*rows, *width)),
        _ => Err(bad(
            key,
            format!("has shape {shape:?}; one row per step is needed"),
        )),
    }
}

/// A float array with `rows` rows; returns its values and width.
fn rows(group: &hdf5::Group, key: &str, rows: usize) -> Result<(Vec<f32>, usize)> {
    let (values, shape) = floats(group, key)?;
    let (found, width) = rows_and_width(&path_of(group, key), &shape)?;
    if found != rows {
        return Err(bad(
            &path_of(group, key),
            format!("has {found} rows where {rows} are needed"),
        ));
    }
    Ok((values, width))
}

/// One episode group.
fn episode(
    group: &hdf5::Group,
    goals: &MinariGoals,
) -> Result<(LoggedEpisode, (usize, usize, usize))> {
    let terminations = flags(group, "terminations")?;
    let truncations = flags(group, "truncations")?;
    let t = terminations.len();
    if t == 0 {
        return Err(bad(
            &path_of(group, "terminations"),
            "the episode has no steps",
        ));
    }
    if truncations.len() != t {
        return Err(bad(
            &path_of(group, "truncations"),
            format!("has {} rows where terminations has {t}", truncations.len()),
        ));
    }
    let (actions, a) = rows(group, "actions", t)?;
    let (rewards, r) = rows(group, "rewards", t)?;
    if r != 1 {
        return Err(bad(&path_of(group, "rewards"), "needs one reward per step"));
    }
    let dict = group.group("observations").is_ok();
    let observation_key = if dict {
        "observations/observation"
    } else {
        "observations"
    };
    let (observations, o) = rows(group, observation_key, t + 1)?;
    let from_dict =
        goals.achieved_in_observation.is_none() && goals.desired_in_observation.is_none();
    let (achieved, desired, g) = if dict && from_dict {
        let (achieved, g) = rows(group, "observations/achieved_goal", t + 1)?;
        let (desired, g_desired) = rows(group, "observations/desired_goal", t + 1)?;
        if g_desired != g || g == 0 {
            return Err(bad(
                &path_of(group, "observations/desired_goal"),
                format!("rows of {g_desired} where achieved_goal has {g}"),
            ));
        }
        (achieved, desired, g)
    } else {
        let need = |range: &Option<Range<usize>>, option: &str| match range {
            None if dict => Err(bad(
                option,
                "needed with the other goal's columns: name both, or neither to read the \
                 observation dict's goals",
            )),
            None => Err(bad(
                option,
                format!(
                    "{}: the observations are flat and hold no goals; name the goal's columns \
                     (below {o})",
                    path_of(group, "observations")
                ),
            )),
            Some(r) if r.is_empty() || r.end > o => Err(bad(
                option,
                format!("columns {r:?} are not inside the observation's {o}"),
            )),
            Some(r) => Ok(r.clone()),
        };
        let achieved_range = need(&goals.achieved_in_observation, "--achieved-in-observation")?;
        let desired_range = need(&goals.desired_in_observation, "--desired-in-observation")?;
        if achieved_range.len() != desired_range.len() {
            return Err(bad(
                "--desired-in-observation",
                "needs as many columns as --achieved-in-observation",
            ));
        }
        let g = achieved_range.len();
        (
            columns(&observations, o, &achieved_range),
            columns(&observations, o, &desired_range),
            g,
        )
    };
    if let Some(step) = (0..t - 1).find(|&i| terminations[i] || truncations[i]) {
        return Err(bad(
            &path_of(group, "terminations"),
            format!("the episode ends at step {step}, before its last"),
        ));
    }
    let (terminated, truncated) = (
        terminations[t - 1],
        truncations[t - 1] && !terminations[t - 1],
    );
    if !terminated && !truncated {
        return Err(bad(
            &path_of(group, "terminations"),
            "the episode has no end: its last step is neither terminated nor truncated",
        ));
    }
    Ok((
        LoggedEpisode {
            observations,
            actions,
            rewards,
            achieved_goals: achieved[g..].to_vec(),
            desired_goals: desired[..t * g].to_vec(),
            terminated,
            truncated,
        },
        (o, g, a),
    ))
}

/// The numbers of a serialised `Box` space's `low` or `high`.
fn bounds(space: &serde_json::Value) -> Option<(Vec<f32>, Vec<f32>)> {
    let corner = |key: &str| -> Option<Vec<f32>> {
        space
            .get(key)?
            .as_array()?
            .iter()
            .map(|v| v.as_f64().map(|v| v as f32))
            .collect()
    };
    Some((corner("low")?, corner("high")?))
}

/// What the metadata file says, or nothing when it is absent.
fn metadata(path: &Path) -> Result<MinariMetadata> {
    let Ok(text) = std::fs::read_to_string(path) else {
        return Ok(MinariMetadata::default());
    };
    let json: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| bad("metadata.json", format!("not JSON: {e}")))?;
    // Minari stores each space as a JSON string inside the JSON object.
    let space = |key: &str| -> Option<serde_json::Value> {
        serde_json::from_str(json.get(key)?.as_str()?).ok()
    };
    let text_of = |key: &str| json.get(key).and_then(|v| v.as_str()).map(str::to_owned);
    Ok(MinariMetadata {
        dataset_id: text_of("dataset_id"),
        algorithm: text_of("algorithm_name"),
        goal_bounds: space("observation_space")
            .and_then(|s| s.get("subspaces")?.get("desired_goal").and_then(bounds)),
        action_bounds: space("action_space").and_then(|s| bounds(&s)),
    })
}

/// Reads the Minari dataset at `path` into episodes, with what its metadata says.
pub fn read(path: &Path, goals: &MinariGoals) -> Result<(Logged, MinariMetadata)> {
    let (data, metadata_path) = files(path)?;
    let file = hdf5::File::open(&data).map_err(|e| {
        bad(
            "main_data.hdf5",
            format!("{}: not a readable HDF5 file: {e}", data.display()),
        )
    })?;
    let mut names: Vec<(u64, String)> = file
        .member_names()
        .map_err(|e| bad("main_data.hdf5", format!("cannot list its groups: {e}")))?
        .into_iter()
        .filter_map(|name| Some((name.strip_prefix("episode_")?.parse().ok()?, name)))
        .collect();
    names.sort();
    if names.is_empty() {
        return Err(bad("main_data.hdf5", "holds no episode_<id> groups"));
    }
    let mut log = Logged::default();
    for (e, (_, name)) in names.iter().enumerate() {
        let group = file
            .group(name)
            .map_err(|err| bad(name, format!("is not a group: {err}")))?;
        let (episode, widths) = episode(&group, goals)?;
        if e == 0 {
            (log.observation_dim, log.goal_dim, log.action_dim) = widths;
        } else if widths != (log.observation_dim, log.goal_dim, log.action_dim) {
            return Err(bad(name, format!(
                "observation, goal and action widths {widths:?} differ from the first episode's {:?}",
                (log.observation_dim, log.goal_dim, log.action_dim)
            )));
        }
        log.episodes.push(episode);
    }
    Ok((log, metadata(&metadata_path)?))
}
