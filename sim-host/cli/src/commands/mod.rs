//! Subcommands of `microvalue`, one module each, and the options they share.
use clap::Args;
use microvalue_sim::policy::BehaviourKind;
use microvalue_sim::scenario::Scenario;

pub mod act;
pub mod collect;
pub mod convert;
pub mod demo;
pub mod dvf_eval;
pub mod dvf_measure;
pub mod eval;
pub mod export;
pub mod import;
pub mod inspect;
pub mod planar;
pub mod sweep;
pub mod train_dvf;
pub mod train_wvf;

/// Writes `bytes` to `path` atomically ([`microvalue_model::atomic_file::write`]), with the
/// path in the error.
pub fn write_atomically(path: &std::path::Path, bytes: &[u8]) -> anyhow::Result<()> {
    use anyhow::Context as _;
    microvalue_model::atomic_file::write(path, bytes)
        .with_context(|| format!("writing {}", path.display()))
}

/// The largest model blob the commands read. A blob is meant for a microcontroller's flash,
/// a few MiB on the largest Cortex-M parts; the bound keeps a wrong path (a dataset, a disk
/// image) from being read into memory whole before it is refused.
pub const MAX_BLOB_BYTES: u64 = 4 << 20;

/// The bytes of the model blob at `path`, refused without reading it when the file is larger
/// than [`MAX_BLOB_BYTES`]. The runtime validates the bytes themselves.
pub fn read_blob(path: &std::path::Path) -> anyhow::Result<Vec<u8>> {
    use std::io::Read as _;
    let file = std::fs::File::open(path).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    let size = file
        .metadata()
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?
        .len();
    let too_large = |size: u64| {
        anyhow::anyhow!(
            "{}: {size} bytes, more than the {MAX_BLOB_BYTES} a model blob may have (blobs are \
             meant for microcontroller flash)",
            path.display()
        )
    };
    if size > MAX_BLOB_BYTES {
        return Err(too_large(size));
    }
    let mut bytes = Vec::with_capacity(size as usize);
    // Bounded again: the file may grow between the size check and the read.
    file.take(MAX_BLOB_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    if bytes.len() as u64 > MAX_BLOB_BYTES {
        return Err(too_large(bytes.len() as u64));
    }
    Ok(bytes)
}

/// The scenario options shared by subcommands that run the simulation.
#[derive(Args, Debug, Clone)]
pub struct ScenarioArgs {
    /// Scenario: `reach` (Panda-Gym reach) or `regions4` (4 target regions A-D).
    #[arg(long, default_value = "reach")]
    pub scenario: String,
    /// Seed of the region layout of a multi-goal scenario.
    #[arg(long, default_value_t = 0)]
    pub layout_seed: u64,
}

impl ScenarioArgs {
    /// The scenario these options name.
    pub fn scenario(&self) -> anyhow::Result<Scenario> {
        Ok(Scenario::by_name(&self.scenario, self.layout_seed)?)
    }
}

/// How a DVF blob values sampled futures (`eval --model`, `act`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum RewardArg {
    /// Reach: `-||x - g||`; regions: minus the distance to the nearest region of the task.
    Dense,
    /// Reach: 0 within 5 cm of the goal, else -1; regions: the task's region indicator.
    Sparse,
    /// The learned reward network (reach): a checkpoint's, or a blob's exported with
    /// `export --learned-reward`.
    Learned,
}

impl From<RewardArg> for microvalue_runtime::control::DvfReward {
    fn from(arg: RewardArg) -> Self {
        match arg {
            RewardArg::Dense => Self::Dense,
            RewardArg::Sparse => Self::Sparse,
            RewardArg::Learned => Self::Learned,
        }
    }
}

/// Parses a built-in controller's name (`--controller`), listing the names when it is none.
pub fn controller_kind(name: &str) -> Result<BehaviourKind, String> {
    BehaviourKind::by_name(name).ok_or_else(|| {
        let names: Vec<_> = BehaviourKind::ALL.iter().map(|kind| kind.name()).collect();
        format!("no controller '{name}': one of {}", names.join(", "))
    })
}
