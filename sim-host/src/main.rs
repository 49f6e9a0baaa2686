//! The `microvalue` command line.
use clap::Parser;

/// microvalue: learn value functions from robot logs, run them on microcontrollers.
#[derive(Parser)]
#[command(version, about)]
struct Cli {}

fn main() -> anyhow::Result<()> {
    let _cli = Cli::parse();
    Ok(())
}
