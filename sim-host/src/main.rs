//! The `microvalue` command line.
use clap::{Parser, Subcommand};
use microvalue_sim::dvf;

/// microvalue: learn value functions from robot logs, run them on microcontrollers.
#[derive(Parser)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Train a model on a dataset.
    #[command(subcommand)]
    Train(Train),
}

#[derive(Subcommand)]
enum Train {
    /// Diffusion Value Function (occupancy denoiser and reward model).
    Dvf(dvf::train_cmd::TrainDvfArgs),
}

fn main() -> anyhow::Result<()> {
    match Cli::parse().command {
        Command::Train(Train::Dvf(args)) => dvf::train_cmd::run(&args),
    }
}
