#![doc = include_str!("../README.md")]
#![no_std]
#![forbid(unsafe_code)]

#[cfg(not(any(feature = "f32", feature = "f16", feature = "i8")))]
compile_error!("the runtime serves no weights: enable at least one of the features f32, f16, i8");

mod error;
pub mod estimator;
mod gru;
mod layers;
pub mod network;
pub mod phase;
pub mod policy;
pub mod replay;

pub use error::{Error, Result};
pub use estimator::PhaseEstimator;
pub use gru::RecurrentState;
pub use network::{Buffers, Network, Observation, SliceWorkspace, Workspace};
pub use phase::{ControlPoints, PhaseFunction, PhaseMixer, PhaseTable};
pub use phaserl_export as export;
pub use policy::{Action, Decision, Policy};
pub use replay::{Difference, Mismatch, Replay, replay};

/// The math a device runs that the trainer shares, defined once here: the phase function's
/// coefficients, the phase inputs of the input-phase variants, observation normalisation, the
/// activations, the greedy choice and the actor's action map. The trainer's batched layers call
/// these, so what it trains is what a device computes.
pub mod math {
    pub use crate::layers::activate;
    pub use crate::network::normalise;
    pub use crate::phase::{CYCLE, ControlPoints, PhaseFunction, phase_inputs};
    pub use crate::policy::{argmax, to_bounds};
}
