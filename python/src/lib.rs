//! `phaserl._phaserl`: the native half of the Python package. Thin on purpose. Policies are the
//! runtime's, and the JSON description and the replay's words come from the trainer, so they
//! read as `phaserl inspect --json` and `phaserl replay` do. The grid worlds and the training
//! loops are the trainer's too. This file only converts arguments and maps errors to Python
//! exceptions.

mod env;
mod errors;
mod imports;
mod policy;
mod train;

use pyo3::prelude::*;

#[pymodule]
fn _phaserl(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("PolicyError", py.get_type::<errors::PolicyError>())?;
    m.add("PolicyFileError", py.get_type::<errors::PolicyFileError>())?;
    m.add(
        "PolicyInputError",
        py.get_type::<errors::PolicyInputError>(),
    )?;
    m.add("TrainingError", py.get_type::<errors::TrainingError>())?;
    m.add(
        "EnvironmentFailure",
        py.get_type::<errors::EnvironmentFailure>(),
    )?;
    m.add(
        "UnsupportedModelError",
        py.get_type::<errors::UnsupportedModelError>(),
    )?;
    m.add_class::<policy::Policy>()?;
    m.add_class::<env::GridWorld>()?;
    m.add_function(wrap_pyfunction!(policy::replay, m)?)?;
    m.add_function(wrap_pyfunction!(env::random_actions, m)?)?;
    m.add_function(wrap_pyfunction!(train::train, m)?)?;
    m.add_function(wrap_pyfunction!(imports::from_onnx, m)?)?;
    m.add_function(wrap_pyfunction!(imports::from_sb3, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
