//! The `microvalue` command line.
use clap::{Parser, Subcommand};

mod cli;

/// microvalue: learn value functions from robot logs, run them on microcontrollers.
#[derive(Parser)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// One subcommand per module of `cli/` (and `train` per learner).
#[derive(Subcommand)]
enum Command {
    /// Collect a dataset by running a behaviour policy in the Panda simulation.
    Collect(cli::collect::CollectArgs),
    /// Evaluate a controller in the Panda simulation: success rate, return, length.
    Eval(cli::eval::EvalArgs),
    /// Train a model offline from a dataset.
    #[command(subcommand)]
    Train(Train),
}

/// The offline learners.
#[derive(Subcommand)]
enum Train {
    /// A World Value Function (offline DQN, discrete BCQ or continuous BCQ).
    Wvf(microvalue_sim::train_wvf::TrainWvfArgs),
}

fn main() -> anyhow::Result<()> {
    match Cli::parse().command {
        Command::Collect(args) => cli::collect::run(&args),
        Command::Eval(args) => cli::eval::run(&args),
        Command::Train(Train::Wvf(args)) => microvalue_sim::train_wvf::run(&args),
    }
}
