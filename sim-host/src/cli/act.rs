//! `microvalue act`: a model blob as a line-oriented JSON controller on stdin/stdout.
//!
//! Each input line is one JSON object:
//!
//! ```json
//! {"observation": [x, y, z, vx, vy, vz], "goal": [gx, gy, gz]}
//! {"observation": [...], "task": "A|B", "seed": 7, "reset": true}
//! ```
//!
//! with `goal` (reach) or `task` (a region expression), an optional `seed` for a DVF's
//! sampler (default: the number of the step since the last reset) and an optional `reset`
//! that starts a new episode first (a DVF remembers the last observations). Each answer is one
//! line, `{"index": 4, "action": [-1.0, 0.0, 1.0], "value": -3.2}`, or `{"error": "..."}`
//! for a line that cannot be acted on; the process carries on with the next line.
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};

use clap::Args;
use microvalue_export::acting::with_controller;
use microvalue_export::ExportError;
use microvalue_runtime::control::{Controller, DvfReward, Objective};
use microvalue_runtime::task::TaskExpr;
use microvalue_runtime::{Error, Model};
use serde::Deserialize;

use super::RewardArg;

/// Options of `microvalue act`.
#[derive(Args, Debug)]
pub struct ActArgs {
    /// The model blob (`microvalue export --out BLOB`).
    #[arg(long)]
    model: PathBuf,
    /// DVF blobs: the reward futures are valued with.
    #[arg(long, value_enum, default_value_t = RewardArg::Dense)]
    reward: RewardArg,
}

/// One request line.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Request {
    observation: Vec<f32>,
    goal: Option<[f32; 3]>,
    task: Option<String>,
    seed: Option<u64>,
    #[serde(default)]
    reset: bool,
}

/// The answer to one request line.
fn answer(controller: &mut dyn Controller, line: &str, step: &mut u64) -> serde_json::Value {
    let request: Request = match serde_json::from_str(line) {
        Ok(request) => request,
        Err(e) => return serde_json::json!({ "error": format!("not a request: {e}") }),
    };
    let task = match (&request.goal, &request.task) {
        (Some(_), None) => None,
        (None, Some(text)) => match TaskExpr::parse(text) {
            Ok(task) => Some(task),
            Err(e) => return serde_json::json!({ "error": format!("task {text:?}: {e}") }),
        },
        _ => return serde_json::json!({ "error": "give exactly one of `goal` and `task`" }),
    };
    let objective = match (&task, request.goal) {
        (Some(task), _) => Objective::Task(task),
        (None, Some(goal)) => Objective::Goal(goal),
        (None, None) => return serde_json::json!({ "error": "no objective" }),
    };
    if request.reset {
        controller.reset();
        *step = 0;
    }
    let seed = request.seed.unwrap_or(*step);
    match controller.act(&request.observation, objective, seed) {
        Ok(action) => {
            *step += 1;
            serde_json::json!({ "index": action.index, "action": action.vector, "value": action.value })
        }
        Err(Error::WrongLength { expected, found }) if found == request.observation.len() => {
            serde_json::json!({
                "error": format!("the observation has {found} numbers, the model needs {expected}")
            })
        }
        Err(e) => serde_json::json!({ "error": e.to_string() }),
    }
}

/// Runs `microvalue act` until stdin ends.
pub fn run(args: &ActArgs) -> anyhow::Result<()> {
    let path = args.model.display();
    let blob = std::fs::read(&args.model).map_err(|e| anyhow::anyhow!("{path}: {e}"))?;
    let model = Model::from_bytes(&blob)
        .map_err(|e| anyhow::anyhow!("{path}: not a valid model blob: {e}"))?;
    let reward: DvfReward = args.reward.into();
    with_controller(&model, reward, |controller| {
        let stdin = std::io::stdin();
        let mut out = std::io::stdout().lock();
        let mut step = 0;
        for line in stdin.lock().lines() {
            let line = line.map_err(|e| ExportError::io(Path::new("stdin"), e))?;
            if line.trim().is_empty() {
                continue;
            }
            let reply = answer(controller, &line, &mut step);
            writeln!(out, "{reply}")
                .and_then(|()| out.flush())
                .map_err(|e| ExportError::io(Path::new("stdout"), e))?;
        }
        Ok(())
    })?;
    Ok(())
}
