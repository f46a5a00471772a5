//! The paper's grid worlds for Python: the trainer's own environments, which `phaserl.envs`
//! wraps as Gymnasium environments.

use numpy::PyArray1;
use phaserl_trainer::envs::{Action, ActionSpace, Environment, NamedSetting};
use phaserl_trainer::experiments::run::EnvSpec;
use pyo3::prelude::*;
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

use crate::errors;

/// What a step returns: `(observation, reward, terminated, truncated, phase)`.
type Transition<'py> = (Bound<'py, PyArray1<f32>>, f32, bool, bool, f32);

/// Freeway On-Ramp or Flying with Wind: the trainer's environment, stepped from Python.
#[pyclass(module = "phaserl", unsendable)]
pub struct GridWorld {
    env: Box<dyn Environment + Send>,
    actions: usize,
    spec: EnvSpec,
    start: Option<(i32, i32)>,
    frames: usize,
}

#[pymethods]
impl GridWorld {
    /// `kind` is `freeway` (with `setting`) or `wind` (with `p_wind` and `directions`).
    /// Episodes start at `start` (x, y), or in random free cells. `seed` seeds the environment
    /// until a reset gives one, and `frames` stacks that many observations.
    #[new]
    #[pyo3(signature = (kind, *, setting="8:8,pi:0", p_wind=0.6, directions=8, start=None, seed=0, frames=1))]
    fn new(
        kind: &str,
        setting: &str,
        p_wind: f32,
        directions: u32,
        start: Option<(i32, i32)>,
        seed: u64,
        frames: usize,
    ) -> PyResult<Self> {
        let spec = match kind {
            "freeway" => EnvSpec::Freeway {
                setting: NamedSetting::parse(setting).map_err(errors::trainer)?,
            },
            "wind" => EnvSpec::Wind { p_wind, directions },
            other => {
                return Err(pyo3::exceptions::PyValueError::new_err(format!(
                    "unknown grid world {other:?}: freeway or wind"
                )));
            }
        };
        let frames = frames.max(1);
        let env = spec.build(start, seed, frames).map_err(errors::trainer)?;
        let ActionSpace::Discrete(actions) = env.action_space() else {
            return Err(errors::trainer(phaserl_trainer::Error::Usage(
                "a grid world with continuous actions".into(),
            )));
        };
        Ok(GridWorld {
            env,
            actions,
            spec,
            start,
            frames,
        })
    }

    /// Observation values per step.
    #[getter]
    fn observation_dim(&self) -> usize {
        self.env.observation_dim()
    }

    /// Discrete actions.
    #[getter]
    fn actions(&self) -> usize {
        self.actions
    }

    /// The grid as text, the top row first: `A` the agent, `#` an obstacle, `1` and `2` the
    /// goals, `.` a free cell (the trainer's own picture of its state).
    fn text_frame(&self) -> Option<String> {
        self.env.text_frame()
    }

    /// Starts an episode: `(observation, phase)`. With `seed`, the world starts afresh (its
    /// clock at 0, its random source seeded), as `phaserl eval --seed` builds it. Without one,
    /// the world goes on: the clock keeps running across episodes, as in the paper's worlds
    /// and in training.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, f32)> {
        if let Some(s) = seed {
            self.env = self
                .spec
                .build(self.start, s, self.frames)
                .map_err(errors::trainer)?;
        }
        self.env.reset(seed);
        Ok((
            PyArray1::from_slice(py, self.env.observation()),
            self.env.phase(),
        ))
    }

    /// Applies `action`: `(observation, reward, terminated, truncated, phase)`.
    fn step<'py>(&mut self, py: Python<'py>, action: usize) -> PyResult<Transition<'py>> {
        if action >= self.actions {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "action {action} is outside 0..{}",
                self.actions
            )));
        }
        let s = self.env.step(Action::Discrete(action));
        Ok((
            PyArray1::from_slice(py, self.env.observation()),
            s.reward,
            s.terminated,
            s.truncated,
            self.env.phase(),
        ))
    }
}

/// The first `count` actions of `phaserl eval --random --seed SEED` on a task with `actions`
/// discrete actions, in the order it draws them. The uniform random policy's own generator, so
/// that a Python loop can drive a Gymnasium environment through the same episodes.
#[pyfunction]
pub fn random_actions(seed: u64, actions: usize, count: usize) -> PyResult<Vec<usize>> {
    if actions == 0 {
        return Err(pyo3::exceptions::PyValueError::new_err(
            "actions must be at least 1",
        ));
    }
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    Ok((0..count).map(|_| rng.random_range(0..actions)).collect())
}
