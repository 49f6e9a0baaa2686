//! The demo's unit of work: one run of a `microvalue` subcommand with a known output,
//! skipped when an earlier demo run already finished it (so a killed demo resumes).
use std::ffi::OsString;
use std::fs;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::Instant;

use crate::commands::write_atomically;
use anyhow::{bail, Context};

/// One subcommand run.
#[derive(Clone, Debug)]
pub struct Job {
    /// Short unique name; also the name of its marker file.
    pub name: String,
    /// Arguments after `microvalue`.
    pub args: Vec<String>,
    /// Where the subcommand's stdout goes, for jobs whose result is what they print
    /// (`eval --json`); `None` lets it through to the terminal.
    pub stdout_to: Option<PathBuf>,
}

impl Job {
    /// A job whose output the subcommand writes itself (a dataset, a checkpoint, a blob).
    pub fn writes(name: impl Into<String>, args: &[&str]) -> Self {
        Job {
            name: name.into(),
            args: args.iter().map(|a| a.to_string()).collect(),
            stdout_to: None,
        }
    }

    /// A job whose printed JSON is its result, kept in `file`.
    pub fn prints(name: impl Into<String>, args: &[&str], file: PathBuf) -> Self {
        Job {
            stdout_to: Some(file),
            ..Self::writes(name, args)
        }
    }
}

impl Job {
    /// The command as one would type it in a POSIX shell.
    pub fn command_line(&self) -> String {
        let quoted = self.args.iter().map(|arg| {
            let plain = arg
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "-_./=,:".contains(c));
            if plain {
                arg.clone()
            } else {
                format!("'{}'", arg.replace('\'', "'\\''"))
            }
        });
        std::iter::once("microvalue".to_string())
            .chain(quoted)
            .collect::<Vec<_>>()
            .join(" ")
    }
}

/// Runs jobs in order with the command line `program` that runs `microvalue` (its executable,
/// or an interpreter and its arguments), keeping a marker per finished job under `markers`.
pub struct Runner {
    program: Vec<OsString>,
    markers: PathBuf,
}

impl Runner {
    /// A runner whose markers live in `markers` (created); `program` is not empty.
    pub fn new(program: Vec<OsString>, markers: PathBuf) -> anyhow::Result<Self> {
        if program.is_empty() {
            bail!("no program to run the jobs with");
        }
        fs::create_dir_all(&markers).with_context(|| format!("creating {}", markers.display()))?;
        Ok(Runner { program, markers })
    }

    fn marker(&self, job: &Job) -> PathBuf {
        self.markers.join(format!("{}.done", job.name))
    }

    /// The seconds an earlier run of `job` took, if it finished.
    fn finished(&self, job: &Job) -> Option<f64> {
        fs::read_to_string(self.marker(job))
            .ok()?
            .trim()
            .parse()
            .ok()
    }

    /// Runs `job` unless an earlier run finished it; returns its wall-clock seconds, kept in
    /// its marker so that a resumed demo still reports them.
    pub fn run(&self, job: &Job, position: usize, total: usize) -> anyhow::Result<f64> {
        if let Some(seconds) = self.finished(job) {
            eprintln!("[{position}/{total}] {} (done earlier)", job.name);
            return Ok(seconds);
        }
        eprintln!("[{position}/{total}] {}: {}", job.name, job.command_line());
        let start = Instant::now();
        let mut command = Command::new(&self.program[0]);
        command.args(&self.program[1..]);
        crate::child::dies_with_parent(&mut command);
        command.args(&job.args).stdin(Stdio::null());
        let output = match &job.stdout_to {
            Some(_) => command.stderr(Stdio::inherit()).output(),
            None => command.status().map(|status| std::process::Output {
                status,
                stdout: Vec::new(),
                stderr: Vec::new(),
            }),
        }
        .with_context(|| format!("starting {}", self.program[0].to_string_lossy()))?;
        if !output.status.success() {
            bail!(
                "job {} failed ({}): {}",
                job.name,
                output.status,
                job.command_line()
            );
        }
        if let Some(file) = &job.stdout_to {
            write_atomically(file, &output.stdout)?;
        }
        let seconds = start.elapsed().as_secs_f64();
        write_atomically(&self.marker(job), format!("{seconds:.3}\n").as_bytes())?;
        Ok(seconds)
    }
}
