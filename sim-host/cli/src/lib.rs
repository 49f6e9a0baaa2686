//! The `microvalue` command line and what only it needs: every subcommand, the trained models
//! as simulation policies, processor in the loop, and plots.
//!
//! * [`cli`]: the command line itself, for the binary and the Python package;
//! * [`child`]: child processes that die with their parent;
//! * [`commands`]: one module per subcommand (`collect`, `import`, `convert`, `train wvf`,
//!   `train dvf`, `export`, `inspect`, `act`, `eval`, `dvf eval`, `dvf measure`, `sweep`,
//!   `demo`) and the options they share;
//! * [`policies`]: checkpoints and model blobs as
//!   [`Policy`](microvalue_sim::policy::Policy)s of the simulation;
//! * [`pil`]: processor in the loop, a controller as Cortex-M4 firmware in qemu;
//! * [`plot`]: the PNG charts of the reports.
//!
//! The simulation itself (Panda, scenarios, behaviours, collection, evaluation) is the library
//! `microvalue-sim`, which parses no command line and starts no process.
#![deny(missing_docs)]

pub mod child;
pub mod cli;
pub mod commands;
pub mod pil;
pub mod plot;
pub mod policies;
