//! The Diffusion Value Function on the command line and in the loop: `microvalue train dvf`,
//! the DVF [`Controller`](crate::controller::Controller), `microvalue dvf measure` and
//! `microvalue dvf eval`.
pub mod controller;
pub mod eval_cmd;
pub mod measure;
pub mod train_cmd;
