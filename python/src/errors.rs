//! The runtime's and the trainer's typed errors as Python exceptions, with their messages.

use pyo3::PyErr;
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyOSError, PyValueError};

create_exception!(
    phaserl,
    PolicyError,
    PyException,
    "The runtime refused a policy file or an input."
);
create_exception!(
    phaserl,
    PolicyFileError,
    PolicyError,
    "A policy file or episode log that is not valid (truncated, corrupted, an unknown version, an encoding this build lacks)."
);
create_exception!(
    phaserl,
    PolicyInputError,
    PolicyError,
    "An input the policy cannot act on: NaN or infinite values, the wrong width, a phase where the policy computes its own."
);
create_exception!(
    phaserl,
    UnsupportedModelError,
    PyValueError,
    "A model from another framework (ONNX, Stable-Baselines3) that phaserl cannot import: an unsupported operator or layer, a non-float type, a dynamic shape."
);
create_exception!(
    phaserl,
    TrainingError,
    PyException,
    "Training stopped: a setting that does not fit the environment, or a write that failed."
);

create_exception!(
    phaserl,
    EnvironmentFailure,
    TrainingError,
    "The environment failed during training: it raised, or gave a NaN or wrongly shaped observation. The message names the step; the original exception is the cause. The run's last checkpoint is left as it was."
);

/// A runtime error as the exception a caller would catch.
pub fn runtime(e: phaserl_runtime::Error) -> PyErr {
    use phaserl_runtime::Error as E;
    match e {
        E::File(_)
        | E::Encoding(_)
        | E::Estimator
        | E::ControlPoints(_)
        | E::TableSamples(_)
        | E::LogPolicy { .. }
        | E::LogShape => PolicyFileError::new_err(e.to_string()),
        _ => PolicyInputError::new_err(e.to_string()),
    }
}

/// A trainer error: runtime and file errors as [`runtime`] maps them, I/O as `OSError`, a
/// setting that makes no sense as `ValueError`, the rest as `TrainingError`.
pub fn trainer(e: phaserl_trainer::Error) -> PyErr {
    use phaserl_trainer::Error as E;
    match e {
        E::Runtime(r) => runtime(r),
        E::File { .. } | E::Export(_) => PolicyFileError::new_err(e.to_string()),
        E::Io { .. } => PyOSError::new_err(e.to_string()),
        E::Import { .. } => UnsupportedModelError::new_err(e.to_string()),
        E::Usage(m) | E::Mismatch(m) => PyValueError::new_err(m),
        E::RunExists { .. } => PyValueError::new_err(format!("{e}: pass force=True to replace it")),
        _ => TrainingError::new_err(e.to_string()),
    }
}

/// An input the caller got wrong, in the runtime's words where it has them.
pub fn input(message: impl Into<String>) -> PyErr {
    PolicyInputError::new_err(message.into())
}
