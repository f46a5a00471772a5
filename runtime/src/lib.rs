#![doc = include_str!("../README.md")]
#![no_std]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

mod error;
pub mod estimator;
pub mod gru;
pub mod layers;
pub mod mlp;
pub mod phase;
pub mod policy;
pub mod replay;

pub use error::{Error, Result};
pub use estimator::PhaseEstimator;
pub use gru::RecurrentState;
pub use mlp::{Buffers, Mlp, Observation, SliceWorkspace, Workspace};
pub use phase::{ControlPoints, PhaseFunction, PhaseMixer, PhaseTable};
pub use phaserl_export as export;
pub use policy::{Action, Actor, Decision, Policy, QPolicy};
pub use replay::{Difference, Mismatch, Replay, replay};
