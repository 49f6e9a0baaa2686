//! `microvalue demo`: the main job. Collects data in the simulation, trains the World Value
//! Functions (offline DQN, discrete BCQ) and the Diffusion Value Function, evaluates every
//! controller on reach and on the regions4 tasks, and writes `report.md`, `report.json` and
//! PNG plots. Each step is one run of a `microvalue` subcommand (so each is reproducible on its
//! own, and the report lists the commands); a killed demo resumes where it stopped.
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Args;
use serde::Serialize;

mod jobs;
mod report;

use jobs::{Job, Runner};

/// Options of `microvalue demo`.
#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Output directory: datasets, checkpoints, evaluations and the report.
    #[arg(long)]
    out: PathBuf,
    /// A small run (about 3 minutes): fewer episodes and training steps. For smoke tests; its
    /// numbers are not the product's.
    #[arg(long)]
    quick: bool,
    /// First seed of the evaluation episodes (collection uses seeds from 1).
    #[arg(long, default_value_t = 1_000_003)]
    eval_seed: u64,
}

/// The sizes of one demo run.
#[derive(Clone, Debug, Serialize)]
pub struct Plan {
    /// Behaviour episodes collected per scenario.
    pub collect_episodes: u64,
    /// Training steps of each World Value Function.
    pub wvf_steps: u64,
    /// Training steps of the Diffusion Value Function.
    pub dvf_steps: u64,
    /// Evaluation episodes per controller and task.
    pub eval_episodes: u64,
    /// First evaluation seed.
    pub eval_seed: u64,
}

impl Plan {
    fn new(args: &DemoArgs) -> Self {
        let (collect_episodes, wvf_steps, dvf_steps, eval_episodes) = if args.quick {
            (400, 1_500, 600, 60)
        } else {
            (4_000, 10_000, 4_000, 500)
        };
        Plan {
            collect_episodes,
            wvf_steps,
            dvf_steps,
            eval_episodes,
            eval_seed: args.eval_seed,
        }
    }
}

/// The regions4 tasks every controller is evaluated on: the base tasks and the compositions.
pub const REGION_TASKS: [&str; 8] = ["A", "B", "C", "D", "A|B", "{A,B}&{B,C}", "!A", "(A|B)&!C"];

/// A scenario of the demo and its tasks (`None`: reach's own goal).
fn scenarios() -> [(&'static str, Vec<Option<&'static str>>); 2] {
    [
        ("reach", vec![None]),
        ("regions4", REGION_TASKS.iter().copied().map(Some).collect()),
    ]
}

/// How a controller is named on `microvalue eval`'s command line.
#[derive(Clone, Debug, Serialize)]
pub struct ControllerUnderTest {
    /// Name in the report.
    pub label: String,
    /// Arguments selecting it on `microvalue eval`.
    pub args: Vec<String>,
}

/// One evaluation job and what it measures.
#[derive(Clone, Debug, Serialize)]
pub struct Evaluation {
    /// Controller name in the report.
    pub controller: String,
    /// Scenario name.
    pub scenario: String,
    /// Task text (`None` for reach).
    pub task: Option<String>,
    /// File holding `microvalue eval --json`'s output.
    pub file: PathBuf,
}

fn path_arg(path: &Path) -> String {
    path.display().to_string()
}

/// The jobs of a demo run, in order, and the evaluations among them.
fn plan_jobs(out: &Path, plan: &Plan) -> (Vec<Job>, Vec<Evaluation>) {
    let mut jobs = Vec::new();
    let mut evaluations = Vec::new();
    let n = |v: u64| v.to_string();
    for (scenario, tasks) in scenarios() {
        let data = out.join(format!("{scenario}.mvd"));
        jobs.push(Job::writes(
            format!("collect-{scenario}"),
            &[
                "collect",
                "--scenario",
                scenario,
                "--policy",
                "noisy",
                "--episodes",
                &n(plan.collect_episodes),
                "--seed",
                "1",
                "--out",
                &path_arg(&data),
            ],
        ));
        let mut controllers = vec![
            ControllerUnderTest {
                label: "oracle".into(),
                args: vec!["--controller".into(), "oracle".into()],
            },
            ControllerUnderTest {
                label: "noisy behaviour".into(),
                args: vec!["--controller".into(), "noisy".into()],
            },
        ];
        for (algo, label) in [("dqn", "WVF-DQN"), ("bcq", "WVF-BCQ")] {
            let dir = out.join(format!("wvf-{algo}-{scenario}"));
            jobs.push(Job::writes(
                format!("train-wvf-{algo}-{scenario}"),
                &[
                    "train",
                    "wvf",
                    "--algo",
                    algo,
                    "--data",
                    &path_arg(&data),
                    "--out",
                    &path_arg(&dir),
                    "--steps",
                    &n(plan.wvf_steps),
                    "--seed",
                    "1",
                    "--resume",
                ],
            ));
            controllers.push(ControllerUnderTest {
                label: format!("{label} (f32 checkpoint)"),
                args: vec!["--checkpoint".into(), path_arg(&dir)],
            });
        }
        jobs.push(Job::writes(
            format!("train-dvf-{scenario}"),
            &[
                "train",
                "dvf",
                "--data",
                &path_arg(&data),
                "--out",
                &path_arg(&out.join(format!("dvf-{scenario}"))),
                "--steps",
                &n(plan.dvf_steps),
                "--seed",
                "1",
                "--resume",
            ],
        ));
        for (t, task) in tasks.iter().enumerate() {
            for (c, controller) in controllers.iter().enumerate() {
                let name = format!("eval-{scenario}-task{t}-controller{c}");
                let file = out.join("evaluations").join(format!("{name}.json"));
                let mut args: Vec<String> = ["eval", "--scenario", scenario, "--json"]
                    .iter()
                    .map(|a| a.to_string())
                    .collect();
                args.extend(["--episodes".into(), n(plan.eval_episodes)]);
                args.extend(["--seed".into(), n(plan.eval_seed)]);
                if let Some(task) = task {
                    args.extend(["--task".into(), task.to_string()]);
                }
                args.extend(controller.args.iter().cloned());
                let args: Vec<&str> = args.iter().map(String::as_str).collect();
                jobs.push(Job::prints(name, &args, file.clone()));
                evaluations.push(Evaluation {
                    controller: controller.label.clone(),
                    scenario: scenario.into(),
                    task: task.map(str::to_string),
                    file,
                });
            }
        }
    }
    (jobs, evaluations)
}

/// Runs `microvalue demo`.
pub fn run(args: &DemoArgs) -> anyhow::Result<()> {
    let plan = Plan::new(args);
    let exe = std::env::current_exe().context("locating the microvalue executable")?;
    std::fs::create_dir_all(args.out.join("evaluations"))
        .with_context(|| format!("creating {}", args.out.display()))?;
    let runner = Runner::new(exe, args.out.join("jobs"))?;
    let (jobs, evaluations) = plan_jobs(&args.out, &plan);
    let mut timings = Vec::with_capacity(jobs.len());
    for (i, job) in jobs.iter().enumerate() {
        let seconds = runner.run(job, i + 1, jobs.len())?;
        timings.push(report::Timing {
            job: job.name.clone(),
            command: job.command_line(),
            seconds,
        });
    }
    let report = report::Report::gather(&plan, &evaluations, timings)?;
    report.write(&args.out)?;
    println!("report written to {}", args.out.join("report.md").display());
    Ok(())
}
