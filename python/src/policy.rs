//! `phaserl.Policy` and `phaserl.replay`: a policy file through the runtime.

use std::path::PathBuf;

use numpy::{
    IntoPyArray, PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArray,
    PyUntypedArrayMethods,
};
use phaserl_export::{Head, Variant};
use phaserl_runtime::{Action, Decision, Observation, Policy as RuntimePolicy, SliceWorkspace};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyBytes, PyDict};

use crate::errors;

self_cell::self_cell!(
    /// The file's bytes and the runtime's policy over them, checked once at load.
    struct Loaded {
        owner: Vec<u8>,
        #[covariant]
        dependent: RuntimePolicy,
    }
);

/// A policy file loaded into the runtime: the same code, and so the same bits, as `phaserl act`
/// and the firmware.
#[pyclass(module = "phaserl", frozen)]
pub struct Policy {
    loaded: Loaded,
}

/// A batch's answers: every row's outputs, and the action indices (Q policies) or the action
/// values (actors), row after row.
type Batch = (Vec<f32>, Vec<i64>, Vec<f32>);

/// What `step` returns: `(outputs, action, new_state)`.
type Stepped<'py> = (
    Bound<'py, PyArray1<f32>>,
    Py<PyAny>,
    Bound<'py, PyArray1<f32>>,
);

/// A 1-D float32 observation: a NumPy array read in place when it is contiguous, or the values
/// of a list or tuple.
enum Values<'py> {
    Array(PyReadonlyArray1<'py, f32>),
    Owned(Vec<f32>),
}

impl Values<'_> {
    fn to_slice(&self) -> std::borrow::Cow<'_, [f32]> {
        match self {
            Values::Array(a) => match a.as_slice() {
                Ok(s) => s.into(),
                Err(_) => a.as_array().to_vec().into(),
            },
            Values::Owned(v) => v.as_slice().into(),
        }
    }
}

/// `obj` as float32 values: a 1-D float32 array, or a sequence of numbers. An array of another
/// dtype or shape is refused rather than converted, because converting float64 to float32
/// rounds, and the runtime's answers are defined on the float32 values.
fn values<'py>(obj: &Bound<'py, PyAny>, what: &str) -> PyResult<Values<'py>> {
    if let Ok(a) = obj.cast::<PyUntypedArray>() {
        if a.ndim() != 1 {
            return Err(errors::input(format!(
                "{what} must be one-dimensional, not of shape {:?}",
                a.shape()
            )));
        }
        return match obj.extract::<PyReadonlyArray1<'py, f32>>() {
            Ok(r) => Ok(Values::Array(r)),
            Err(_) => Err(PyTypeError::new_err(format!(
                "{what} must be float32, not {}: convert it with .astype(numpy.float32) (the \
                 runtime computes in float32, and the conversion rounds)",
                a.dtype()
            ))),
        };
    }
    obj.extract::<Vec<f32>>().map(Values::Owned).map_err(|_| {
        PyTypeError::new_err(format!(
            "{what} must be a float32 NumPy array or a sequence of numbers"
        ))
    })
}

/// A decision as Python values: the outputs (float32 array) and the action (an int, or a
/// float32 array).
fn decision_to_py<'py>(
    py: Python<'py>,
    outputs: &[f32],
    action: &Action<'_>,
) -> PyResult<(Bound<'py, PyArray1<f32>>, Py<PyAny>)> {
    let outputs = PyArray1::from_slice(py, outputs);
    let action = match action {
        Action::Discrete(i) => i.into_pyobject(py)?.into_any().unbind(),
        Action::Continuous(v) => PyArray1::from_slice(py, v).into_any().unbind(),
    };
    Ok((outputs, action))
}

impl Policy {
    fn runtime(&self) -> &RuntimePolicy<'_> {
        self.loaded.borrow_dependent()
    }

    fn workspace_memory(&self) -> Vec<f32> {
        vec![0.0; 2 * self.runtime().required_capacity()]
    }

    fn variant(&self) -> Variant {
        self.runtime().file().header().variant
    }

    /// The phase to act at: the caller's, or the estimator's for a policy that carries one.
    fn phase_for(&self, obs: &[f32], phase: Option<f32>) -> PyResult<f32> {
        match (self.runtime().estimator().map_err(errors::runtime)?, phase) {
            (Some(mut e), None) => e.phase(obs).map_err(errors::runtime),
            (Some(_), Some(_)) => Err(errors::input(
                "this policy computes its phase with its estimator: leave out phase",
            )),
            (None, Some(p)) => Ok(p),
            (None, None) if self.variant() == Variant::NoPhase => Ok(0.0),
            (None, None) => Err(errors::input(format!(
                "this {} policy reads a phase: give phase= (radians)",
                self.variant().name()
            ))),
        }
    }

    fn refuse_recurrent(&self) -> PyResult<()> {
        if self.runtime().is_recurrent() {
            return Err(errors::input(
                "a recurrent policy keeps a hidden state: use step(obs, phase, state), starting \
                 from initial_state()",
            ));
        }
        Ok(())
    }
}

impl Policy {
    /// A policy from file bytes it takes over, checked once.
    pub(crate) fn from_owned(bytes: Vec<u8>) -> PyResult<Self> {
        let loaded =
            Loaded::try_new(bytes, |b| RuntimePolicy::from_bytes(b)).map_err(errors::runtime)?;
        Ok(Policy { loaded })
    }
}

#[pymethods]
impl Policy {
    /// Loads a policy from a path or from its bytes; the file is checked (CRC, layout, values)
    /// once, here.
    #[staticmethod]
    fn load(source: &Bound<'_, PyAny>) -> PyResult<Self> {
        let bytes = if let Ok(b) = source.cast::<PyBytes>() {
            b.as_bytes().to_vec()
        } else if let Ok(b) = source.cast::<PyByteArray>() {
            b.to_vec()
        } else if let Ok(path) = source.extract::<PathBuf>() {
            phaserl_trainer::files::policy_file::read_policy(&path).map_err(errors::trainer)?
        } else {
            return Err(PyTypeError::new_err(
                "Policy.load takes a path (str or os.PathLike) or the file's bytes",
            ));
        };
        Policy::from_owned(bytes)
    }

    /// The policy file's bytes.
    fn to_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, self.loaded.borrow_owner())
    }

    /// Writes the policy file to `path` atomically (a temporary file, then a rename).
    fn save(&self, path: PathBuf) -> PyResult<()> {
        phaserl_trainer::files::policy_file::write_atomic(&path, self.loaded.borrow_owner())
            .map_err(errors::trainer)
    }

    /// Everything in the file, as `phaserl inspect --json` prints it.
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let json = phaserl_trainer::files::describe::json(self.loaded.borrow_owner())
            .map_err(errors::trainer)?;
        py.import("json")?.call_method1("loads", (json,))
    }

    /// Observation entries the policy reads.
    #[getter]
    fn observation_dim(&self) -> usize {
        self.runtime().observation_dim()
    }

    /// Outputs per decision (Q-values, or actor outputs in [-1, 1]).
    #[getter]
    fn output_dim(&self) -> usize {
        self.runtime().output_dim()
    }

    /// Whether the policy keeps a hidden state between steps (use `step`).
    #[getter]
    fn is_recurrent(&self) -> bool {
        self.runtime().is_recurrent()
    }

    /// Whether the policy computes its own phase from the observation.
    #[getter]
    fn has_estimator(&self) -> PyResult<bool> {
        Ok(self
            .runtime()
            .estimator()
            .map_err(errors::runtime)?
            .is_some())
    }

    /// `q` (greedy over Q-values) or `actor` (continuous actions within the file's bounds).
    #[getter]
    fn head(&self) -> &'static str {
        match self.runtime().head() {
            Head::QValues => "q",
            Head::Actor => "actor",
        }
    }

    fn __repr__(&self) -> String {
        let h = self.runtime().file().header();
        format!(
            "<phaserl.Policy {} {} obs={} outputs={}>",
            h.variant.name(),
            self.head(),
            h.observation_dim,
            self.output_dim()
        )
    }

    /// `(outputs, action)` for one observation of a feed-forward policy. `phase` is in
    /// radians; leave it out for `np` policies and for policies with an estimator.
    #[pyo3(signature = (obs, phase=None))]
    fn act<'py>(
        &self,
        py: Python<'py>,
        obs: &Bound<'py, PyAny>,
        phase: Option<f32>,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, Py<PyAny>)> {
        self.refuse_recurrent()?;
        let obs = values(obs, "obs")?;
        let obs = obs.to_slice();
        let phase = self.phase_for(&obs, phase)?;
        let mut memory = self.workspace_memory();
        let mut ws = SliceWorkspace::new(&mut memory);
        let d = self
            .runtime()
            .act(&mut ws, &obs, phase)
            .map_err(errors::runtime)?;
        decision_to_py(py, d.outputs, &d.action)
    }

    /// The decisions for every row of `obs` (an `(N, D)` float32 array) at `phases` (`N`
    /// float32 radians, or None as in `act`), with the GIL released. Returns `(outputs, actions)`:
    /// an `(N, outputs)` array, and `N` action indices (int64) or an `(N, actions)` array.
    #[pyo3(signature = (obs, phases=None))]
    fn act_batch<'py>(
        &self,
        py: Python<'py>,
        obs: &Bound<'py, PyAny>,
        phases: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        self.refuse_recurrent()?;
        let arr = obs
            .cast::<PyUntypedArray>()
            .map_err(|_| PyTypeError::new_err("obs must be an (N, D) float32 NumPy array"))?;
        let obs: PyReadonlyArray2<'py, f32> = obs.extract().map_err(|_| {
            PyTypeError::new_err(format!(
                "obs must be an (N, D) float32 array, not {}-dimensional {}",
                arr.ndim(),
                arr.dtype()
            ))
        })?;
        let view = obs.as_array();
        let (n, d) = view.dim();
        let want = self.observation_dim();
        if d != want {
            return Err(errors::input(format!(
                "obs has {d} columns, the policy reads {want} observation values"
            )));
        }
        let rows: std::borrow::Cow<'_, [f32]> = match obs.as_slice() {
            Ok(s) => s.into(),
            Err(_) => view.iter().copied().collect::<Vec<_>>().into(),
        };
        let phases: Option<Vec<f32>> = match phases {
            None => None,
            Some(p) => {
                let p = values(p, "phases")?.to_slice().into_owned();
                if p.len() != n {
                    return Err(errors::input(format!(
                        "{n} observations but {} phases",
                        p.len()
                    )));
                }
                Some(p)
            }
        };
        let estimator = self.runtime().estimator().map_err(errors::runtime)?;
        match (&estimator, &phases) {
            (Some(_), Some(_)) => {
                return Err(errors::input(
                    "this policy computes its phase with its estimator: leave out phases",
                ));
            }
            (None, None) if self.variant() != Variant::NoPhase => {
                return Err(errors::input(format!(
                    "this {} policy reads a phase: give phases=",
                    self.variant().name()
                )));
            }
            _ => {}
        }
        let policy = self.runtime();
        let outputs_per = self.output_dim();
        let continuous = policy.head() == Head::Actor;
        // The work, without the GIL: the rows sorted by the weight sets their phases use, so
        // that each pass of `act_many` shares its sets, then put back in the caller's order.
        let run = || -> Result<Batch, phaserl_runtime::Error> {
            let mut row_phases = Vec::with_capacity(n);
            for (i, row) in rows.chunks(d.max(1)).take(n).enumerate() {
                row_phases.push(match (&estimator, &phases) {
                    (Some(e), _) => e.clone().phase(row)?,
                    (None, Some(p)) => p[i],
                    (None, None) => 0.0,
                });
            }
            let mut order: Vec<usize> = (0..n).collect();
            let mut sets = Vec::with_capacity(n);
            for &p in &row_phases {
                sets.push(policy.weight_sets(p)?);
            }
            order.sort_by_key(|&i| sets[i]);
            let mut sorted_rows = Vec::with_capacity(n * d);
            for &i in &order {
                sorted_rows.extend_from_slice(&rows[i * d..(i + 1) * d]);
            }
            let sorted_phases: Vec<f32> = order.iter().map(|&i| row_phases[i]).collect();
            let mut outputs = vec![0.0f32; n * outputs_per];
            let mut indices = vec![0i64; if continuous { 0 } else { n }];
            let mut actions = vec![0.0f32; if continuous { n * outputs_per } else { 0 }];
            let put = |k: usize, decision: Decision<'_>| {
                let i = order[k];
                let at = i * outputs_per..(i + 1) * outputs_per;
                outputs[at.clone()].copy_from_slice(decision.outputs);
                match decision.action {
                    Action::Discrete(a) => indices[i] = a as i64,
                    Action::Continuous(v) => actions[at].copy_from_slice(v),
                }
            };
            let mut scratch = vec![0.0f32; policy.batch_scratch_len()];
            if let Err(e) = phaserl_trainer::experiments::eval::act_many(
                policy,
                &mut scratch,
                &sorted_rows,
                &sorted_phases,
                put,
            ) {
                // The sorted order met an error; report the one `act` gives the first row
                // that has one in the caller's order.
                return Err(first_error(policy, &rows, d, &row_phases).unwrap_or(e));
            }
            Ok((outputs, indices, actions))
        };
        let (outputs, indices, actions) = py.detach(run).map_err(errors::runtime)?;
        let outputs = outputs
            .into_pyarray(py)
            .reshape([n, outputs_per])?
            .into_any();
        let actions = if continuous {
            let width = actions.len().checked_div(n).unwrap_or(0);
            actions.into_pyarray(py).reshape([n, width])?.into_any()
        } else {
            indices.into_pyarray(py).into_any()
        };
        Ok((outputs, actions))
    }

    /// A zero hidden state: where a recurrent policy starts every episode.
    fn initial_state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        PyArray1::zeros(py, self.runtime().state_len(), false)
    }

    /// One step of a recurrent policy (feed-forward ones work too): `(outputs, action,
    /// new_state)` for `obs` at `phase`, from `state` (`initial_state()` at an episode's
    /// start; it is not changed).
    #[pyo3(signature = (obs, phase=None, state=None))]
    fn step<'py>(
        &self,
        py: Python<'py>,
        obs: &Bound<'py, PyAny>,
        phase: Option<f32>,
        state: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Stepped<'py>> {
        let obs = values(obs, "obs")?;
        let obs = obs.to_slice();
        let phase = self.phase_for(&obs, phase)?;
        let len = self.runtime().state_len();
        let mut state = match state {
            None => vec![0.0f32; len],
            Some(s) => values(s, "state")?.to_slice().into_owned(),
        };
        if state.len() != len {
            return Err(errors::input(format!(
                "state has {} values, the policy keeps {len} (use initial_state())",
                state.len()
            )));
        }
        let mut memory = self.workspace_memory();
        let mut ws = SliceWorkspace::new(&mut memory);
        let d = self
            .runtime()
            .decide(&mut ws, &mut state, Observation::Values(&obs), phase)
            .map_err(errors::runtime)?;
        let (outputs, action) = decision_to_py(py, d.outputs, &d.action)?;
        Ok((outputs, action, state.into_pyarray(py)))
    }

    /// The phase the policy's estimator gives: for one observation (a float), or for a sequence
    /// of them as rows of a 2-D array (an array, the estimator's memory carried from row to row
    /// as over an episode).
    fn estimate_phase<'py>(&self, py: Python<'py>, obs: &Bound<'py, PyAny>) -> PyResult<Py<PyAny>> {
        let Some(mut estimator) = self.runtime().estimator().map_err(errors::runtime)? else {
            return Err(errors::input(
                "this policy has no phase estimator: its phase comes from the caller",
            ));
        };
        if let Ok(rows) = obs.extract::<PyReadonlyArray2<'py, f32>>() {
            let view = rows.as_array();
            let mut phases = Vec::with_capacity(view.nrows());
            for row in view.rows() {
                let row = row.to_vec();
                phases.push(estimator.phase(&row).map_err(errors::runtime)?);
            }
            return Ok(phases.into_pyarray(py).into_any().unbind());
        }
        let obs = values(obs, "obs")?;
        let phase = estimator.phase(&obs.to_slice()).map_err(errors::runtime)?;
        Ok(phase.into_pyobject(py)?.into_any().unbind())
    }
}

/// The error `act` gives the first row (in order) that has one, if any does.
fn first_error(
    policy: &RuntimePolicy<'_>,
    rows: &[f32],
    d: usize,
    phases: &[f32],
) -> Option<phaserl_runtime::Error> {
    let mut memory = vec![0.0f32; 2 * policy.required_capacity()];
    let mut ws = SliceWorkspace::new(&mut memory);
    rows.chunks(d.max(1))
        .zip(phases)
        .find_map(|(row, &p)| policy.act(&mut ws, row, p).err())
}

/// Replays the episode log at `log` against `policy` bit for bit, as `phaserl replay` does: a
/// dict with `matched` (steps that agree), `exact`, `first_mismatch` (a step, or None) and
/// `difference` (what differs there, in words, or None).
#[pyfunction]
pub fn replay<'py>(py: Python<'py>, log: PathBuf, policy: &Policy) -> PyResult<Bound<'py, PyDict>> {
    let bytes = phaserl_trainer::files::policy_file::read_log(&log).map_err(errors::trainer)?;
    let parsed = phaserl_export::log::Log::parse(&bytes).map_err(|source| {
        errors::trainer(phaserl_trainer::Error::File {
            path: log.display().to_string(),
            source,
        })
    })?;
    let p = policy.runtime();
    let mut memory = policy.workspace_memory();
    let mut state = vec![0.0f32; p.state_len()];
    let r = phaserl_runtime::replay(
        p,
        &parsed,
        &mut SliceWorkspace::new(&mut memory),
        &mut state,
    )
    .map_err(errors::runtime)?;
    let out = PyDict::new(py);
    out.set_item("matched", r.matched)?;
    out.set_item("exact", r.is_exact())?;
    out.set_item("first_mismatch", r.mismatch.as_ref().map(|m| m.step))?;
    out.set_item(
        "difference",
        r.mismatch
            .as_ref()
            .map(|m| phaserl_trainer::files::replay_log::difference_text(&m.difference)),
    )?;
    Ok(out)
}
