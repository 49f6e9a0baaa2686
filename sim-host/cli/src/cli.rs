//! The `microvalue` command line: its subcommands and how a run of it ends.
use std::ffi::OsString;

use clap::{Parser, Subcommand};

use crate::commands;

/// microvalue: learn value functions from robot logs, run them on microcontrollers.
#[derive(Parser)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// One subcommand per module of `commands` (and `train` per learner).
#[derive(Subcommand)]
enum Command {
    /// Collect a dataset by running a behaviour policy in the Panda simulation.
    Collect(commands::collect::CollectArgs),
    /// Import logged data of any goal-reaching robot (.npz with D4RL-style keys, Minari) as a dataset.
    Import(commands::import::ImportArgs),
    /// Convert an existing dataset: its transitions as a NumPy .npz with D4RL-style keys.
    Convert(commands::convert::ConvertArgs),
    /// Evaluate a controller in the Panda simulation: success rate, return, length.
    Eval(commands::eval::EvalArgs),
    /// The planar puck task (observation 4, goal 2, 9 actions): collect its data, evaluate a
    /// blob trained on it in process or as firmware in qemu.
    #[command(subcommand)]
    Planar(commands::planar::Planar),
    /// The main job: collect, train, evaluate every controller, write a report.
    Demo(commands::demo::DemoArgs),
    /// Train a model offline from a dataset.
    #[command(subcommand)]
    Train(Train),
    /// Success rate against dataset size for each offline WVF learner (table and plot).
    ///
    /// The defaults train 60 runs (reach, 5 sizes x 4 learners x 3 seeds, 4,000 steps each) and
    /// evaluate each on 200 episodes: the longest command after `demo`. A sweep started again
    /// with the same options skips finished runs and resumes a half-trained one.
    Sweep(commands::sweep::SweepArgs),
    /// Measure and evaluate a trained Diffusion Value Function.
    #[command(subcommand)]
    Dvf(Dvf),
    /// Export a trained checkpoint as a model blob (f32, w8 or w8a8) with a report.
    Export(commands::export::ExportArgs),
    /// Describe a model blob: header, networks, sizes, scratch, sampler, controller.
    Inspect(commands::inspect::InspectArgs),
    /// Act with a model blob: one JSON observation per stdin line, one JSON action per line.
    ///
    /// Each input line is one request, of the blob's widths (`inspect` shows them):
    /// `{"observation": [x, y, z, vx, vy, vz], "goal": [gx, gy, gz]}` for a Panda reach, or `{"observation": [...], "task": "A|B"}` for a region expression
    /// (`A`, `A|B`, `A&!C`, `{A,B}&{B,C}`), with an optional `"seed"` (a DVF's sampler noise;
    /// default: the step number since the last reset) and `"reset": true` (start a new episode
    /// first: a DVF remembers its last observations). Each answer is one line, `{"index": 9,
    /// "action": [0.0, -1.0, -1.0], "value": -3.13}` (the action table's entry, its vector and
    /// its value), or `{"error": "..."}` for a line that cannot be acted on (not UTF-8, empty,
    /// over 1 MiB, not a request, or refused by the model); then the next line is read. Every
    /// line gets exactly one answer, and a line over the bound is not held in memory.
    ///
    /// Example: echo '{"observation":[0,0,0.1,0,0,0],"task":"A|B"}' | microvalue act --model
    /// bcq-regions4-w8a8.mvb
    Act(commands::act::ActArgs),
}

/// The offline learners.
#[derive(Subcommand)]
enum Train {
    /// A World Value Function (offline DQN, discrete BCQ or continuous BCQ).
    Wvf(commands::train_wvf::TrainWvfArgs),
    /// A Diffusion Value Function (occupancy denoiser and reward model).
    Dvf(commands::train_dvf::TrainDvfArgs),
}

/// What `dvf` does with a trained model.
#[derive(Subcommand)]
enum Dvf {
    /// Occupancy quality and value accuracy against simulator rollouts, per sampler.
    ///
    /// Writes a markdown table (energy distance per sampler; Spearman and relative RMSE of Q
    /// per sampler, N and reward, dense and sparse), a CSV of every probe's values and a PNG of
    /// sampled beside rollout futures. The table's `exact (independent)` rows value each probe
    /// from N futures drawn independently from the rollouts' own occupancy: what an exact
    /// model sampled independently would score, i.e. what N independent samples cost. Its
    /// `exact (Latin hypercube)` rows draw them on an N-point Latin hypercube over (rollout,
    /// offset quantile): an exact model whose N futures are stratified (the samplers stratify
    /// the three coordinates of their initial noise instead).
    Measure(commands::dvf_measure::MeasureArgs),
    /// Success rates of the DVF controller on unseen episodes, every task from one model.
    Eval(commands::dvf_eval::EvalArgs),
}

/// Runs the command line `args` (the program name first) and returns its exit status.
/// `program` is the command line that runs `microvalue` (a program and its first arguments),
/// which `demo` starts its steps with; `None` is this process's executable. The Python
/// package passes its interpreter and module, since its process is Python's.
///
/// An error is one line on stderr (the causes joined by `: `) and exit status 1, whatever
/// `RUST_BACKTRACE` says; `--help` and a bad option print clap's text and give its status.
pub fn main(args: Vec<OsString>, program: Option<Vec<OsString>>) -> u8 {
    let cli = match Cli::try_parse_from(args) {
        Ok(cli) => cli,
        Err(e) => {
            let _ = e.print();
            return u8::try_from(e.exit_code()).unwrap_or(2);
        }
    };
    let program = match program {
        Some(program) => program,
        None => match std::env::current_exe() {
            Ok(exe) => vec![exe.into_os_string()],
            Err(e) => {
                eprintln!("Error: locating the microvalue executable: {e}");
                return 1;
            }
        },
    };
    match run(cli.command, &program) {
        Ok(()) => 0,
        Err(error) => {
            eprintln!("Error: {error:#}");
            1
        }
    }
}

fn run(command: Command, program: &[OsString]) -> anyhow::Result<()> {
    match command {
        Command::Collect(args) => commands::collect::run(&args),
        Command::Import(args) => commands::import::run(&args),
        Command::Convert(args) => commands::convert::run(&args),
        Command::Eval(args) => commands::eval::run(&args),
        Command::Planar(command) => commands::planar::run(&command),
        Command::Demo(args) => commands::demo::run(&args, program),
        Command::Train(Train::Wvf(args)) => commands::train_wvf::run(&args),
        Command::Train(Train::Dvf(args)) => commands::train_dvf::run(&args),
        Command::Sweep(args) => commands::sweep::run(&args),
        Command::Dvf(Dvf::Measure(args)) => commands::dvf_measure::run(&args),
        Command::Dvf(Dvf::Eval(args)) => commands::dvf_eval::run(&args).map(|_| ()),
        Command::Export(args) => commands::export::run(&args),
        Command::Inspect(args) => commands::inspect::run(&args),
        Command::Act(args) => commands::act::run(&args),
    }
}
