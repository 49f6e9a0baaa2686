//! `microvalue inspect`: what a model blob holds.
use std::path::PathBuf;

use clap::Args;
use microvalue_export::inspect::BlobSummary;

/// Options of `microvalue inspect`.
#[derive(Args, Debug)]
pub struct InspectArgs {
    /// The model blob.
    blob: PathBuf,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

/// Runs `microvalue inspect`: a blob that does not load is one line on stderr and exit code 1.
pub fn run(args: &InspectArgs) -> anyhow::Result<()> {
    let path = args.blob.display();
    let bytes = super::read_blob(&args.blob)?;
    let summary = BlobSummary::of(&bytes)
        .map_err(|e| anyhow::anyhow!("{path}: not a valid model blob: {e}"))?;
    if args.json {
        println!("{}", serde_json::to_string(&summary)?);
    } else {
        println!("{summary}");
    }
    Ok(())
}
