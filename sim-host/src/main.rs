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

/// One subcommand per module of `cli/`.
#[derive(Subcommand)]
enum Command {
    /// Collect a dataset by running a behaviour policy in the Panda simulation.
    Collect(cli::collect::CollectArgs),
    /// Evaluate a controller in the Panda simulation: success rate, return, length.
    Eval(cli::eval::EvalArgs),
}

fn main() -> anyhow::Result<()> {
    match Cli::parse().command {
        Command::Collect(args) => cli::collect::run(&args),
        Command::Eval(args) => cli::eval::run(&args),
    }
}
