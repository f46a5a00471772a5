//! What more than one test module builds headers from.

use phaserl_export::Provenance;

/// The provenance every test file carries: no environment, no training.
pub fn provenance() -> Provenance<'static> {
    Provenance {
        environment: "test",
        algorithm: "none",
        seed: 7,
        training_steps: 11,
        trainer_version: "0",
    }
}
