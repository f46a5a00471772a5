//! The phaserl workspace in one import, for the cross-crate tests and examples.
//!
//! - [`export`]: the policy file format.
//! - [`runtime`]: the `no_std` math a device runs.
//! - [`trainer`]: learning, environments, experiments and the `phaserl` command.

pub use phaserl_export as export;
pub use phaserl_runtime as runtime;
pub use phaserl_trainer as trainer;
