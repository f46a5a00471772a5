//! The phaserl trainer: batched phase-functioned networks with backward passes on faer, the
//! policy files they export, and the `phaserl` command line.
//!
//! The trainer reuses the runtime's phase function and evaluates exported policies through the
//! runtime, so what it reports is what a device computes.

pub mod algos;
#[cfg(feature = "cli")]
pub mod cli;
pub mod envs;
mod error;
pub mod experiments;
pub mod files;
pub mod import;
pub mod nn;

pub use error::{Error, Result};
