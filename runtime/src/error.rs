/// Why the runtime refused to load a policy or to act.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The policy bytes are not a valid policy file.
    #[error("policy file: {0}")]
    File(#[from] phaserl_export::Error),
    /// The phase is NaN or infinite.
    #[error("phase is not a finite number")]
    NonFinitePhase,
    /// An observation entry is NaN or infinite.
    #[error("observation entry {index} is not a finite number")]
    NonFiniteObservation {
        /// The offending entry.
        index: usize,
    },
    /// The observation has the wrong number of entries.
    #[error("observation has {got} entries, the policy expects {expected}")]
    ObservationLength {
        /// Entries the policy expects.
        expected: usize,
        /// Entries given.
        got: usize,
    },
    /// The policy needs wider activation buffers than the workspace has.
    #[error("policy needs activation buffers of {needed} values, the workspace holds {capacity}")]
    Capacity {
        /// Width the policy needs.
        needed: usize,
        /// Width the workspace has.
        capacity: usize,
    },
    /// A recurrent policy needs a hidden state of `needed` values; the one given holds
    /// `capacity` (a feed-forward call gives none).
    #[error("policy keeps {needed} hidden-state values, the state given holds {capacity}")]
    StateCapacity {
        /// Values the policy keeps.
        needed: usize,
        /// Values the given state holds.
        capacity: usize,
    },
    /// The network produced NaN or infinity (its weights overflowed on this input).
    #[error("network output is not finite")]
    NonFiniteOutput,
    /// A phase function needs between 4 and 64 control points.
    #[error("a phase function needs 4 to 64 control points, not {0}")]
    ControlPoints(usize),
    /// A phase table needs between 2 and 1024 samples.
    #[error("a phase table needs 2 to 1024 samples, not {0}")]
    TableSamples(usize),
    /// A log made by another policy file (its checksum differs).
    #[error("the log was made by policy {logged:#010x}, the policy given is {loaded:#010x}")]
    LogPolicy {
        /// The checksum the log names.
        logged: u32,
        /// The checksum of the policy given.
        loaded: u32,
    },
    /// Phase-estimator parameters that make no sense (odd or too few phases, thresholds not
    /// finite or not increasing).
    #[error("invalid phase-estimator parameters")]
    Estimator,
    /// A log whose observation or output widths are not the policy's.
    #[error("the log's observation or output widths differ from the policy's")]
    LogShape,
    /// The policy is not of the kind asked for (for example a Q policy used as an actor).
    #[error("policy is a {found} policy, not a {wanted} policy")]
    WrongHead {
        /// The head in the file.
        found: &'static str,
        /// The head the caller asked for.
        wanted: &'static str,
    },
    /// The file stores its weights in an encoding this build leaves out (the runtime's `f32`,
    /// `f16` and `i8` features).
    #[error("this runtime was built without {0}-weight support")]
    Encoding(&'static str),
}

/// This crate's result type.
pub type Result<T> = core::result::Result<T, Error>;
