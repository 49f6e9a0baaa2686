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
    /// Train the last N steps of every World Value Function and of the DVF with their weights
    /// on the int8 grid the blobs store (`train wvf --int8-steps`; part of the training steps,
    /// not added to them), so the w8 blobs' weights are the checkpoints' (0: float throughout).
    #[arg(long, default_value_t = 0, value_name = "N")]
    int8_steps: u64,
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
    /// Evaluation episodes per controller and task, in process.
    pub eval_episodes: u64,
    /// Evaluation episodes of each blob with the firmware in the loop (first task only).
    pub pil_episodes: u64,
    /// Modes whose blobs run in the loop (each blob is built into its own firmware).
    pub pil_modes: Vec<String>,
    /// Scenarios whose blobs run in the loop.
    pub pil_scenarios: Vec<String>,
    /// Dataset sizes (transitions) of the data-size sweep on reach.
    pub sweep_sizes: Vec<usize>,
    /// Training steps of each sweep run.
    pub sweep_steps: u64,
    /// Evaluation episodes of each sweep run.
    pub sweep_eval_episodes: u64,
    /// First evaluation seed.
    pub eval_seed: u64,
    /// The last this many training steps of every model are on the int8 grid.
    pub int8_steps: u64,
}

impl Plan {
    fn new(args: &DemoArgs) -> Self {
        if args.quick {
            Plan {
                collect_episodes: 400,
                wvf_steps: 1_500,
                dvf_steps: 600,
                eval_episodes: 60,
                pil_episodes: 3,
                pil_modes: vec!["w8a8".into()],
                pil_scenarios: vec!["reach".into()],
                sweep_sizes: vec![300, 1_000, 3_000],
                sweep_steps: 500,
                sweep_eval_episodes: 30,
                eval_seed: args.eval_seed,
                int8_steps: args.int8_steps,
            }
        } else {
            Plan {
                collect_episodes: 4_000,
                wvf_steps: 10_000,
                // Fewer steps leave the DVF under-trained: its hardest regions4 task and its
                // w8 blob's agreement with f32 improve up to this many (`docs/dvf.md`).
                dvf_steps: 16_000,
                eval_episodes: 500,
                pil_episodes: 30,
                pil_modes: MODES.map(String::from).to_vec(),
                pil_scenarios: vec!["reach".into(), "regions4".into()],
                sweep_sizes: vec![1_000, 3_000, 10_000, 30_000],
                sweep_steps: 4_000,
                sweep_eval_episodes: 100,
                eval_seed: args.eval_seed,
                int8_steps: args.int8_steps,
            }
        }
    }
}

/// Quantisation modes every model is exported in.
const MODES: [&str; 3] = ["f32", "w8", "w8a8"];

/// The regions4 tasks every controller is evaluated on: the base tasks and the compositions.
pub const REGION_TASKS: [&str; 8] = ["A", "B", "C", "D", "A|B", "{A,B}&{B,C}", "!A", "(A|B)&!C"];

/// A scenario of the demo and its tasks (`None`: reach's own goal).
fn scenarios() -> [(&'static str, Vec<Option<&'static str>>); 2] {
    [
        ("reach", vec![None]),
        ("regions4", REGION_TASKS.iter().copied().map(Some).collect()),
    ]
}

/// A controller and the subcommand that evaluates it (`eval`, or `dvf eval` for the DVF
/// checkpoint); both take `--episodes`, `--seed` and `--json`.
#[derive(Clone, Debug)]
struct ControllerUnderTest {
    /// Name in the report.
    label: String,
    /// The evaluating subcommand with the options that select the controller.
    args: Vec<String>,
    /// The option that names a regions task.
    task_flag: &'static str,
}

impl ControllerUnderTest {
    /// One of `microvalue eval`'s controllers on `scenario`.
    fn eval(label: &str, scenario: &str, selector: [&str; 2]) -> Self {
        ControllerUnderTest {
            label: label.into(),
            args: ["eval", "--scenario", scenario, selector[0], selector[1]]
                .map(String::from)
                .to_vec(),
            task_flag: "--task",
        }
    }
}

/// One evaluation job and what it measures.
#[derive(Clone, Debug, Serialize)]
pub struct Evaluation {
    /// Controller name in the report.
    pub controller: String,
    /// File holding `microvalue eval --json`'s output.
    pub file: PathBuf,
}

/// One exported blob and its report.
#[derive(Clone, Debug, Serialize)]
pub struct Export {
    /// Model name in the report.
    pub model: String,
    /// Scenario name.
    pub scenario: String,
    /// Quantisation mode.
    pub mode: String,
    /// File holding `microvalue export --json`'s report.
    pub file: PathBuf,
}

fn path_arg(path: &Path) -> String {
    path.display().to_string()
}

/// A trained model of one scenario: its name, checkpoint and how `export` takes it.
struct Trained {
    label: &'static str,
    name: &'static str,
    checkpoint: PathBuf,
    export_options: &'static [&'static str],
}

/// The demo's jobs, built scenario by scenario.
struct JobPlan<'a> {
    out: &'a Path,
    plan: &'a Plan,
    jobs: Vec<Job>,
    evaluations: Vec<Evaluation>,
    exports: Vec<Export>,
}

impl<'a> JobPlan<'a> {
    fn new(out: &'a Path, plan: &'a Plan) -> Self {
        let mut this = JobPlan {
            out,
            plan,
            jobs: Vec::new(),
            evaluations: Vec::new(),
            exports: Vec::new(),
        };
        for (scenario, tasks) in scenarios() {
            this.scenario(scenario, &tasks);
        }
        this.sweep();
        this
    }

    fn writes(&mut self, name: String, args: &[&str]) {
        self.jobs.push(Job::writes(name, args));
    }

    /// A training job: `args`, and the int8 steps when there are any (so that a float demo's
    /// command lines, and the checkpoints they resume, are as they were).
    fn trains(&mut self, name: String, args: &[&str]) {
        let int8_steps = self.plan.int8_steps.to_string();
        let mut args = args.to_vec();
        if self.plan.int8_steps > 0 {
            args.extend(["--int8-steps", &int8_steps]);
        }
        self.writes(name, &args);
    }

    fn scenario(&mut self, scenario: &str, tasks: &[Option<&str>]) {
        let n = |v: u64| v.to_string();
        let data = path_arg(&self.out.join(format!("{scenario}.mvd")));
        self.writes(
            format!("collect-{scenario}"),
            &[
                "collect",
                "--scenario",
                scenario,
                "--policy",
                "noisy",
                "--episodes",
                &n(self.plan.collect_episodes),
                "--seed",
                "1",
                "--out",
                &data,
            ],
        );
        let mut controllers = vec![
            ControllerUnderTest::eval("oracle", scenario, ["--controller", "oracle"]),
            ControllerUnderTest::eval("noisy behaviour", scenario, ["--controller", "noisy"]),
        ];
        let trained = self.train(scenario, &data);
        for model in &trained {
            let checkpoint = path_arg(&model.checkpoint);
            controllers.push(if model.name == "dvf" {
                ControllerUnderTest {
                    label: format!("{} (f32 checkpoint)", model.label),
                    args: [
                        "dvf",
                        "eval",
                        "--device",
                        "--checkpoint",
                        &checkpoint,
                        "--data",
                        &data,
                    ]
                    .map(String::from)
                    .to_vec(),
                    task_flag: "--tasks",
                }
            } else {
                ControllerUnderTest::eval(
                    &format!("{} (f32 checkpoint)", model.label),
                    scenario,
                    ["--checkpoint", &checkpoint],
                )
            });
        }
        let mut in_the_loop = Vec::new();
        for model in &trained {
            for mode in MODES {
                let blob = self.export(scenario, &data, model, mode);
                let label = format!("{} {mode} blob", model.label);
                controllers.push(ControllerUnderTest::eval(
                    &label,
                    scenario,
                    ["--model", &blob],
                ));
                if self.plan.pil_modes.iter().any(|m| m == mode)
                    && self.plan.pil_scenarios.iter().any(|s| s == scenario)
                {
                    let mut pil = ControllerUnderTest::eval(
                        &format!("{label}, Cortex-M4 in the loop"),
                        scenario,
                        ["--model", &blob],
                    );
                    pil.args.push("--pil".into());
                    in_the_loop.push(pil);
                }
            }
        }
        for (t, task) in tasks.iter().enumerate() {
            for (c, controller) in controllers.iter().enumerate() {
                let name = format!("eval-{scenario}-task{t}-controller{c}");
                self.evaluate(&name, controller, *task, self.plan.eval_episodes);
            }
        }
        for (c, controller) in in_the_loop.iter().enumerate() {
            let name = format!("pil-{scenario}-task0-controller{c}");
            self.evaluate(&name, controller, tasks[0], self.plan.pil_episodes);
        }
    }

    /// Jobs training the World Value Functions and the DVF on `data`.
    fn train(&mut self, scenario: &str, data: &str) -> Vec<Trained> {
        let steps = |s: u64| s.to_string();
        let mut trained = Vec::new();
        for (algo, label) in [("dqn", "WVF-DQN"), ("bcq", "WVF-BCQ")] {
            let checkpoint = self.out.join(format!("wvf-{algo}-{scenario}"));
            self.trains(
                format!("train-wvf-{algo}-{scenario}"),
                &[
                    "train",
                    "wvf",
                    "--algo",
                    algo,
                    "--data",
                    data,
                    "--out",
                    &path_arg(&checkpoint),
                    "--steps",
                    &steps(self.plan.wvf_steps),
                    "--seed",
                    "1",
                    "--resume",
                ],
            );
            trained.push(Trained {
                label,
                name: algo,
                checkpoint,
                export_options: &[],
            });
        }
        // The DVF in its Cortex-M4 configuration (`dvf::device::DEVICE`: N = 2, K = 2).
        let checkpoint = self.out.join(format!("dvf-{scenario}"));
        self.trains(
            format!("train-dvf-{scenario}"),
            &[
                "train",
                "dvf",
                "--device",
                "--data",
                data,
                "--out",
                &path_arg(&checkpoint),
                "--steps",
                &steps(self.plan.dvf_steps),
                "--seed",
                "1",
                "--resume",
            ],
        );
        trained.push(Trained {
            label: "DVF",
            name: "dvf",
            checkpoint,
            export_options: &["--samples", "2", "--sampler-steps", "2"],
        });
        trained
    }

    /// A job exporting `model` in `mode`; returns the blob's path.
    fn export(&mut self, scenario: &str, data: &str, model: &Trained, mode: &str) -> String {
        let name = format!("export-{}-{scenario}-{mode}", model.name);
        let blob = path_arg(
            &self
                .out
                .join("blobs")
                .join(format!("{}-{scenario}-{mode}.mvb", model.name)),
        );
        let file = self.out.join("exports").join(format!("{name}.json"));
        let mut args: Vec<&str> = vec!["export", "--json", "--mode", mode, "--calibration", data];
        let checkpoint = path_arg(&model.checkpoint);
        args.extend(["--checkpoint", &checkpoint, "--out", &blob]);
        args.extend(model.export_options);
        self.jobs.push(Job::prints(name, &args, file.clone()));
        self.exports.push(Export {
            model: model.label.into(),
            scenario: scenario.into(),
            mode: mode.into(),
            file,
        });
        blob
    }

    fn evaluate(
        &mut self,
        name: &str,
        controller: &ControllerUnderTest,
        task: Option<&str>,
        episodes: u64,
    ) {
        let file = self.out.join("evaluations").join(format!("{name}.json"));
        let mut args = controller.args.clone();
        args.push("--json".into());
        args.extend(["--episodes".into(), episodes.to_string()]);
        args.extend(["--seed".into(), self.plan.eval_seed.to_string()]);
        if let Some(task) = task {
            args.extend([controller.task_flag.into(), task.to_string()]);
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        self.jobs.push(Job::prints(name, &args, file.clone()));
        self.evaluations.push(Evaluation {
            controller: controller.label.clone(),
            file,
        });
    }

    /// Success against dataset size on reach (`microvalue sweep`, reduced to DQN and BCQ with
    /// one training seed; the full sweep is `docs/measurements/wvf-sweep.json`).
    fn sweep(&mut self) {
        let sizes: Vec<String> = self
            .plan
            .sweep_sizes
            .iter()
            .map(|s| s.to_string())
            .collect();
        self.writes(
            "sweep-reach".into(),
            &[
                "sweep",
                "--out",
                &path_arg(&self.out.join("sweep")),
                "--data",
                &path_arg(&self.out.join("reach.mvd")),
                "--sizes",
                &sizes.join(","),
                "--learners",
                "dqn,bcq-0.3",
                "--seeds",
                "1",
                "--steps",
                &self.plan.sweep_steps.to_string(),
                "--eval-episodes",
                &self.plan.sweep_eval_episodes.to_string(),
            ],
        );
    }
}

/// Runs `microvalue demo`, each step with the command line `program` (the `microvalue`
/// executable, or what runs it).
pub fn run(args: &DemoArgs, program: &[std::ffi::OsString]) -> anyhow::Result<()> {
    let plan = Plan::new(args);
    let fewest_steps = plan.wvf_steps.min(plan.dvf_steps);
    if plan.int8_steps > fewest_steps {
        anyhow::bail!(
            "--int8-steps {} is more than the {fewest_steps} steps the demo trains its models",
            plan.int8_steps
        );
    }
    if !plan.pil_modes.is_empty() {
        crate::pil::firmware::check_toolchain()?;
        // Every `eval --pil` job runs this one build of the serial firmware (each finds it up
        // to date): built before the first job, so a failing build stops the demo at once and
        // no job's time includes it.
        crate::pil::firmware::build_serial_firmware()?;
    }
    for dir in ["evaluations", "exports", "blobs"] {
        let dir = args.out.join(dir);
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let runner = Runner::new(program.to_vec(), args.out.join("jobs"))?;
    let JobPlan {
        jobs,
        evaluations,
        exports,
        ..
    } = JobPlan::new(&args.out, &plan);
    let mut timings = Vec::with_capacity(jobs.len());
    for (i, job) in jobs.iter().enumerate() {
        let seconds = runner.run(job, i + 1, jobs.len())?;
        timings.push(report::Timing {
            job: job.name.clone(),
            command: job.command_line(),
            seconds,
        });
    }
    let report = report::Report::gather(&plan, &evaluations, &exports, timings)?;
    report.write(&args.out)?;
    println!("report written to {}", args.out.join("report.md").display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn training_jobs(int8_steps: u64) -> Vec<Job> {
        let args = DemoArgs {
            out: PathBuf::from("out"),
            quick: false,
            eval_seed: 1_000_003,
            int8_steps,
        };
        let plan = Plan::new(&args);
        let jobs = JobPlan::new(&args.out, &plan).jobs;
        jobs.into_iter()
            .filter(|j| j.name.starts_with("train-"))
            .collect()
    }

    #[test]
    fn int8_steps_reach_every_training_job_and_only_when_asked() {
        let float = training_jobs(0);
        assert_eq!(float.len(), 6, "DQN, BCQ and the DVF on each scenario");
        assert!(float
            .iter()
            .all(|j| !j.args.iter().any(|a| a == "--int8-steps")));
        for job in training_jobs(2000) {
            let at = job.args.iter().position(|a| a == "--int8-steps");
            let at = at.unwrap_or_else(|| panic!("{}: {:?}", job.name, job.args));
            assert_eq!(job.args[at + 1], "2000", "{}", job.name);
        }
    }
}
