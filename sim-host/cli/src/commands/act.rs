//! `microvalue act`: a model blob as a line-oriented JSON controller on stdin/stdout.
//!
//! Each input line is one JSON object:
//!
//! ```json
//! {"observation": [x, y, z, vx, vy, vz], "goal": [gx, gy, gz]}
//! {"observation": [...], "task": "A|B", "seed": 7, "reset": true}
//! ```
//!
//! with the blob's widths (`inspect` shows them; the Panda's above), `goal` (reach) or `task` (a region expression), an optional `seed` for a DVF's
//! sampler (default: the number of the step since the last reset) and an optional `reset`
//! that starts a new episode first (a DVF remembers the last observations). Each answer is one
//! line, `{"index": 4, "action": [-1.0, 0.0, 1.0], "value": -3.2}`, or `{"error": "..."}`
//! for a line that cannot be acted on: not UTF-8, empty, longer than [`MAX_LINE`] bytes, not
//! a request, or one the model rejects. Every line gets exactly one answer, so a client that
//! counts answers never blocks, and the process carries on with the next line. A line longer
//! than the bound is skipped to its end without being held in memory.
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

/// The longest request line, in bytes, without its newline. A request is a few hundred bytes;
/// the bound keeps a runaway client from growing the server's memory.
pub const MAX_LINE: usize = 1 << 20;

/// At most this many characters of a rejected input are quoted in its error line.
const QUOTE_CHARS: usize = 40;

/// The start of `text`, for an error line.
fn quote(text: &str) -> String {
    let mut chars = text.chars();
    let head: String = chars.by_ref().take(QUOTE_CHARS).collect();
    if chars.next().is_some() {
        format!("{head:?}...")
    } else {
        format!("{head:?}")
    }
}

/// One line of input as read by [`read_line`].
#[derive(Debug, PartialEq, Eq)]
enum Line {
    /// The line's bytes (in the buffer), without the newline.
    Whole,
    /// A line of this many bytes, more than the bound, skipped.
    TooLong(usize),
}

/// Reads the next line into `buf` (cleared first), keeping at most `max` bytes of it; `None`
/// at the end of input. The newline, and a carriage return before it, are not kept.
fn read_line(
    input: &mut impl BufRead,
    buf: &mut Vec<u8>,
    max: usize,
) -> std::io::Result<Option<Line>> {
    buf.clear();
    let mut length = 0usize;
    let mut any = false;
    loop {
        let available = match input.fill_buf() {
            Ok(bytes) => bytes,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        };
        if available.is_empty() {
            break;
        }
        any = true;
        let (chunk, done) = match available.iter().position(|&b| b == b'\n') {
            Some(end) => (&available[..end], Some(end + 1)),
            None => (available, None),
        };
        if length + chunk.len() <= max {
            buf.extend_from_slice(chunk);
        }
        length += chunk.len();
        let used = done.unwrap_or(chunk.len());
        input.consume(used);
        if done.is_some() {
            break;
        }
    }
    if !any {
        return Ok(None);
    }
    if length > max {
        buf.clear();
        return Ok(Some(Line::TooLong(length)));
    }
    if buf.last() == Some(&b'\r') {
        buf.pop();
    }
    Ok(Some(Line::Whole))
}

/// One request line.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Request {
    observation: Vec<f32>,
    goal: Option<Vec<f32>>,
    task: Option<String>,
    seed: Option<u64>,
    #[serde(default)]
    reset: bool,
}

/// The answer to one request line.
fn answer(
    controller: &mut dyn Controller,
    goal_dim: usize,
    line: &str,
    step: &mut u64,
) -> serde_json::Value {
    let request: Request = match serde_json::from_str(line) {
        Ok(request) => request,
        Err(e) => return serde_json::json!({ "error": format!("not a request: {e}") }),
    };
    let task = match (&request.goal, &request.task) {
        (Some(_), None) => None,
        (None, Some(text)) => match TaskExpr::parse(text) {
            Ok(task) => Some(task),
            Err(e) => return serde_json::json!({ "error": format!("task {}: {e}", quote(text)) }),
        },
        _ => return serde_json::json!({ "error": "give exactly one of `goal` and `task`" }),
    };
    let objective = match (&task, request.goal.as_deref()) {
        (Some(task), _) => Objective::Task(task),
        (None, Some(goal)) if goal.len() == goal_dim => Objective::Goal(goal),
        (None, Some(goal)) => {
            let found = goal.len();
            return serde_json::json!({
                "error": format!("the goal has {found} numbers, the model needs {goal_dim}")
            });
        }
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
            serde_json::json!({ "index": action.index, "action": &*action.vector, "value": action.value })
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
    let blob = super::read_blob(&args.model)?;
    let model = Model::from_bytes(&blob)
        .map_err(|e| anyhow::anyhow!("{path}: not a valid model blob: {e}"))?;
    let reward: DvfReward = args.reward.into();
    let goal_dim = usize::from(model.metadata().goal_dim);
    with_controller(&model, reward, |controller| {
        let mut input = std::io::stdin().lock();
        let mut out = std::io::stdout().lock();
        let mut step = 0;
        let mut buf = Vec::new();
        while let Some(line) = read_line(&mut input, &mut buf, MAX_LINE)
            .map_err(|e| ExportError::io(Path::new("stdin"), e))?
        {
            let reply = match (line, std::str::from_utf8(&buf)) {
                (Line::TooLong(n), _) => serde_json::json!({
                    "error": format!("the line has {n} bytes, more than the {MAX_LINE} allowed")
                }),
                (Line::Whole, Err(e)) => serde_json::json!({
                    "error": format!(
                        "the line is not UTF-8 (invalid byte at {}); it starts {}",
                        e.valid_up_to(),
                        quote(&String::from_utf8_lossy(&buf))
                    )
                }),
                (Line::Whole, Ok(text)) if text.trim().is_empty() => {
                    serde_json::json!({ "error": "empty line: expected a JSON request" })
                }
                (Line::Whole, Ok(text)) => answer(controller, goal_dim, text, &mut step),
            };
            writeln!(out, "{reply}")
                .and_then(|()| out.flush())
                .map_err(|e| ExportError::io(Path::new("stdout"), e))?;
        }
        Ok(())
    })?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lines(input: &[u8], max: usize) -> Vec<(Line, Vec<u8>)> {
        let mut reader = std::io::BufReader::with_capacity(4, input);
        let mut buf = Vec::new();
        let mut out = Vec::new();
        while let Some(line) = read_line(&mut reader, &mut buf, max).unwrap() {
            out.push((line, buf.clone()));
        }
        out
    }

    #[test]
    fn lines_are_split_at_newlines_across_buffer_refills() {
        let got = lines(b"abcdefgh\r\n\nxyz", 100);
        assert_eq!(
            got,
            vec![
                (Line::Whole, b"abcdefgh".to_vec()),
                (Line::Whole, vec![]),
                (Line::Whole, b"xyz".to_vec())
            ]
        );
    }

    #[test]
    fn a_line_over_the_bound_is_skipped_and_the_next_one_read() {
        let got = lines(b"0123456789\nok\n", 5);
        assert_eq!(
            got,
            vec![(Line::TooLong(10), vec![]), (Line::Whole, b"ok".to_vec())]
        );
    }

    #[test]
    fn a_line_at_the_bound_is_whole() {
        assert_eq!(lines(b"01234\n", 5), vec![(Line::Whole, b"01234".to_vec())]);
    }

    #[test]
    fn quotes_are_cut_after_a_prefix() {
        assert_eq!(quote("ab"), "\"ab\"");
        let long = "x".repeat(100);
        assert_eq!(quote(&long), format!("{:?}...", "x".repeat(QUOTE_CHARS)));
    }
}
