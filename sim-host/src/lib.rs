//! microvalue sim-host: the Panda reach simulation, data collection and evaluation.
//!
//! * [`panda`]: the Panda's modified-DH kinematics, limits and inverse kinematics;
//! * [`arm`]: the rapier3d multibody built from the same table, with joint servos;
//! * [`scenario`]: single-goal reach and multi-goal region layouts;
//! * [`env`](mod@env): the gym-like environment (`reset`, `step`, state save / restore);
//! * [`controller`]: the `Controller` interface and the behaviour policies;
//! * [`collect`]: datasets from behaviour policies, parallel and thread-count independent;
//! * [`evaluate`]: success rates with confidence intervals;
//! * [`wvf_controller`]: a trained World Value Function as a controller;
//! * [`model_controller`]: a model blob as a controller, through the runtime's controllers;
//! * [`train_wvf`]: `microvalue train wvf`;
//! * [`sweep`]: `microvalue sweep`, success against dataset size per offline learner;
//! * [`dvf`]: the Diffusion Value Function's commands, controller and measurements.
//! * [`pil`]: processor in the loop, the controller as Cortex-M4 firmware in qemu.
#![deny(missing_docs)]

pub mod arm;
pub mod collect;
pub mod controller;
pub mod dvf;
pub mod env;
pub mod evaluate;
pub mod model_controller;
pub mod panda;
pub mod pil;
pub mod plot;
pub mod scenario;
pub mod sweep;
pub mod train_wvf;
pub mod wvf_controller;
