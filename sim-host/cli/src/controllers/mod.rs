//! Trained models as [`Controller`](microvalue_sim::controller::Controller)s of the simulation:
//! a World Value Function checkpoint ([`wvf`]), a Diffusion Value Function checkpoint ([`dvf`])
//! and a model blob through the runtime's controllers ([`blob`]).
pub mod blob;
pub mod dvf;
pub mod wvf;
