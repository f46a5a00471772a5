/// Everything the trainer and its command line can fail with.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The command line or a configuration asks for something that does not make sense.
    #[error("{0}")]
    Usage(String),
    /// The runtime refused an input (a policy file, an observation, a phase).
    #[error(transparent)]
    Runtime(#[from] phaserl_runtime::Error),
    /// A policy file could not be written or read.
    #[error("policy file: {0}")]
    Export(#[from] phaserl_export::Error),
    /// A model from another framework (ONNX, Stable-Baselines3) cannot be imported: which file,
    /// and one line naming what in it (a node and its operator, a tensor, a key) is refused.
    #[error("{path}: {what}")]
    Import {
        /// The model file.
        path: String,
        /// What is refused, and why.
        what: String,
    },
    /// A policy file or episode log that was read is not valid: which file, and why.
    #[error("{path}: {source}")]
    File {
        /// The file.
        path: String,
        /// What is wrong with it.
        source: phaserl_export::Error,
    },
    /// A training checkpoint could not be written, read, or does not fit the run.
    #[error("checkpoint: {0}")]
    Checkpoint(String),
    /// A user's own environment failed in a reset or a step (a Python exception, say); the run
    /// stops with it.
    #[error("environment: {0}")]
    Environment(String),
    /// MuJoCo could not load a model or allocate its data.
    #[error("MuJoCo: {0}")]
    Simulator(String),
    /// A file operation failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// What went wrong.
        source: std::io::Error,
    },
    /// Parts that do not fit together: a policy and an environment of different widths or
    /// action spaces, a learner and a task of the wrong kind, a network too big for the format.
    #[error("{0}")]
    Mismatch(String),
    /// A replay that does not reproduce its log, from the step named on.
    #[error("replay differs from the log at step {step}")]
    Replay {
        /// The first step that differs.
        step: u64,
    },
    /// A helper thread could not be started or did not finish.
    #[error("thread: {0}")]
    Thread(String),
    /// A JSON value could not be written or read.
    #[error("JSON: {0}")]
    Json(#[from] serde_json::Error),
    /// A run folder's CSV file (`log.csv`, `eval.csv`) is not what a run writes.
    #[error("{path}: {what}")]
    Csv {
        /// The file.
        path: String,
        /// What is wrong, and on which line.
        what: String,
    },
    /// A curve or profile could not be drawn.
    #[error("{path}: {what}")]
    Plot {
        /// The PNG.
        path: String,
        /// What the plotting library said.
        what: String,
    },
    /// A run folder that already holds another run's files, and was neither resumed nor
    /// replaced.
    #[error("{path} already holds a run ({files})")]
    RunExists {
        /// The folder.
        path: String,
        /// The files in it, comma-separated.
        files: String,
    },
    /// A locomotion run whose networks read the self-generated phase, with nothing to make its
    /// phase estimator from.
    #[error(
        "the {variant} variant reads the self-generated phase, and the run has no phase \
         estimator: it needs the estimator's thresholds, a trained np agent to derive them from, \
         or the fine-tuning protocol"
    )]
    NoEstimator {
        /// The variant.
        variant: &'static str,
    },
    /// A progress bar's template did not parse (a bug, not a user's mistake).
    #[error("progress bar: {0}")]
    Template(String),
}

impl Error {
    /// The `map_err` of a file operation on `path`: its I/O error, with the path.
    pub fn io(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> Error + use<> {
        let path = path.display().to_string();
        move |source| Error::Io { path, source }
    }
}

/// The trainer's result type.
pub type Result<T> = std::result::Result<T, Error>;
