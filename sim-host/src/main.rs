//! The `microvalue` command line.
use clap::{Parser, Subcommand};

/// microvalue: learn value functions from robot logs, run them on microcontrollers.
#[derive(Parser)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Train a model offline from a dataset.
    #[command(subcommand)]
    Train(Train),
}

#[derive(Subcommand)]
enum Train {
    /// A World Value Function (offline DQN, discrete BCQ or continuous BCQ).
    Wvf(microvalue_sim::train_wvf::TrainWvfArgs),
}

fn main() -> anyhow::Result<()> {
    match Cli::parse().command {
        Command::Train(Train::Wvf(args)) => microvalue_sim::train_wvf::run(&args),
    }
}
