//! Trained models as [`Policy`](microvalue_sim::policy::Policy)s of the simulation:
//! a World Value Function checkpoint ([`wvf`]), a Diffusion Value Function checkpoint ([`dvf`])
//! and a model blob through the runtime's controllers ([`blob`]).
pub mod blob;
pub mod dvf;
pub mod wvf;
