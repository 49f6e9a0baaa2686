//! `microvalue export`: a trained checkpoint as a model blob, with its report and
//! golden vectors.
use std::path::PathBuf;

use super::write_atomically;
use clap::Args;
use microvalue_export::goals::DEFAULT_GOALS;
use microvalue_export::quantise::WeightRounding;
use microvalue_export::source::Source;
use microvalue_export::vectors::vectors_path;
use microvalue_export::{export, ExportOptions, Mode, PRECISION_SWEEP_BITS};
use microvalue_model::dataset::Dataset;

/// Options of `microvalue export`.
#[derive(Args, Debug)]
pub struct ExportArgs {
    /// Checkpoint directory of `microvalue train wvf` (dqn, bcq) or `train dvf`.
    #[arg(long)]
    checkpoint: PathBuf,
    /// f32 (reference), w8 (int8 weights) or w8a8 (int8 weights and activations).
    #[arg(long, value_parser = clap::value_parser!(Mode))]
    mode: Mode,
    /// The training dataset: even-numbered episodes calibrate w8a8 activations (required for
    /// w8a8) and the rounding of int8 weights (w8, w8a8: rounded so that the layers' outputs
    /// on them move least; without it, to nearest), odd-numbered ones are the report's
    /// held-out states, and a DVF takes its regions from it. Without it the report uses
    /// states drawn from the checkpoint's normaliser.
    #[arg(long)]
    calibration: Option<PathBuf>,
    /// How int8 weights are rounded given --calibration: compensated (each weight's rounding
    /// error spread over the weights not yet rounded, as the layer's calibration inputs
    /// correlate: about half the output error of nearest) or nearest (the method's rule, as
    /// TFLite's converter rounds). Same scales, format and kernels either way.
    #[arg(long, default_value = "compensated", value_parser = clap::value_parser!(WeightRounding))]
    weight_rounding: WeightRounding,
    /// Blob file to write (and BLOB.golden.json beside it).
    #[arg(long)]
    out: PathBuf,
    /// WVF regions models: goals in the blob's goal set (1 per region by default, for the
    /// Cortex-M4 budget of 1 M instructions per step).
    #[arg(long, default_value_t = DEFAULT_GOALS)]
    goals: usize,
    /// DVF: samples per action N.
    #[arg(long, default_value_t = 8)]
    samples: u8,
    /// DVF: behaviour goals a task is valued under, the task's regions nearest the tool
    /// (1: the nearest only, the cheapest; more adds one sampling pass per goal).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..))]
    behaviour_goals: u8,
    /// DVF: fixed DDIM sampler steps K (1 to 8).
    #[arg(long, default_value_t = 4)]
    sampler_steps: usize,
    /// DVF: weight of the exploration bonus (0: off).
    #[arg(long, default_value_t = 0.0)]
    explore: f32,
    /// DVF: also write the checkpoint's learned reward network, so that `act`, `eval` and the
    /// firmware can value futures with `--reward learned` (reach goals). Off by default: the
    /// dense and sparse rewards need no network, and it costs flash (about 18 KB in f32).
    #[arg(long)]
    learned_reward: bool,
    /// Most states for calibration, and most for the report.
    #[arg(long, default_value_t = 2000)]
    probes: usize,
    /// Also measure how many weight bits the model's decisions need: how often f32 blobs whose
    /// weights are rounded to 8, 10, 12, 14 and 16 bits (per channel, to nearest; whatever
    /// --mode and --weight-rounding say) with f32 activations choose the f32 blob's action
    /// (five more blobs decide every agreement state beside the exported one).
    #[arg(long)]
    precision_sweep: bool,
    /// Print the report as one JSON object.
    #[arg(long)]
    json: bool,
}

/// Runs `microvalue export`.
pub fn run(args: &ExportArgs) -> anyhow::Result<()> {
    let source = Source::load(&args.checkpoint)?;
    let dataset = match &args.calibration {
        Some(path) => Some(Dataset::read(path)?),
        None => None,
    };
    let options = ExportOptions {
        mode: args.mode,
        goals: args.goals,
        samples: args.samples,
        behaviour_goals: args.behaviour_goals,
        sampler_steps: args.sampler_steps,
        explore: args.explore,
        learned_reward: args.learned_reward,
        probes: args.probes,
        rounding: args.weight_rounding,
        precision_bits: if args.precision_sweep {
            PRECISION_SWEEP_BITS.to_vec()
        } else {
            Vec::new()
        },
        ..ExportOptions::default()
    };
    let exported = export(&source, dataset.as_ref(), &options)?;
    write_atomically(&args.out, &exported.blob)?;
    let vectors = vectors_path(&args.out);
    write_atomically(&vectors, exported.golden.to_json().as_bytes())?;
    if args.json {
        println!("{}", serde_json::to_string(&exported.report)?);
    } else {
        println!("{}", exported.report);
        println!("wrote {} and {}", args.out.display(), vectors.display());
    }
    Ok(())
}
