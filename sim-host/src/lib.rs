//! microvalue-sim: the Panda reach simulation, data collection and evaluation.
//!
//! * [`panda`]: the Panda's modified-DH kinematics, limits and inverse kinematics;
//! * [`arm`]: the rapier3d multibody built from the same table, with joint servos;
//! * [`scenario`]: single-goal reach and multi-goal region layouts;
//! * [`env`](mod@env): the gym-like environment (`reset`, `step`, state save / restore);
//! * [`planar`]: a second task of other widths, a puck reaching goals in the plane;
//! * [`policy`]: the `Policy` interface the evaluator drives and the behaviour policies;
//! * [`collect`]: datasets from behaviour policies, parallel and thread-count independent;
//! * [`evaluate`]: success rates with confidence intervals.
//!
//! A library of typed arguments: it parses no command line and starts no process. The
//! `microvalue` command line (`sim-host/cli`) drives it, and adapts trained models and model
//! blobs to its `Policy` interface.
#![deny(missing_docs)]

pub mod arm;
pub mod collect;
pub mod env;
pub mod evaluate;
pub mod panda;
pub mod planar;
pub mod policy;
pub mod scenario;
