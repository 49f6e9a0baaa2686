//! The Diffusion Value Function on the command line and in the loop: `microvalue train dvf`.
pub mod train_cmd;
