//! `phaserl.train`: the trainer's DQN, DDPG and TD3 driving a Gymnasium environment step by
//! step. The Python side (`phaserl/training.py`) wraps the environment in an adapter that hands
//! over float32 observations and the phase. This side is the trainer's `Environment` over
//! that adapter, and the hyperparameters as keyword arguments.

use std::cell::RefCell;
use std::path::PathBuf;
use std::rc::Rc;

use numpy::{PyArray1, PyReadonlyArray1};
use phaserl_export::Variant;
use phaserl_trainer::algos::EpisodeRecord;
use phaserl_trainer::algos::actor_critic::{ActorCriticConfig, Learner};
use phaserl_trainer::algos::ddpg::CriticAction;
use phaserl_trainer::algos::dqn::DqnConfig;
use phaserl_trainer::algos::noise::Exploration;
use phaserl_trainer::envs::{Action, ActionSpace, Environment, Step};
use phaserl_trainer::experiments::custom::{self, CustomSpec, Learning};
use phaserl_trainer::experiments::run::RunFolder;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

use crate::errors;

/// The first Python exception of a run (from the environment, the phase or the callback). The
/// run stops at the next step, and this exception, not a summary of it, reaches the caller.
type Failure = Rc<RefCell<Option<PyErr>>>;

/// The trainer's view of the Python adapter: `reset(seed) -> (obs, phase)` and
/// `step(action) -> (obs, reward, terminated, truncated, phase)`, obs float32.
struct GymEnv<'py> {
    adapter: Bound<'py, PyAny>,
    space: ActionSpace,
    obs: Vec<f32>,
    phase: f32,
    failure: Failure,
}

impl<'py> GymEnv<'py> {
    fn new(adapter: Bound<'py, PyAny>, failure: Failure) -> PyResult<Self> {
        let dim: usize = adapter.getattr("observation_dim")?.extract()?;
        let actions: Option<usize> = adapter.getattr("actions")?.extract()?;
        let space = match actions {
            Some(n) => ActionSpace::Discrete(n),
            None => ActionSpace::Continuous {
                low: adapter.getattr("low")?.extract()?,
                high: adapter.getattr("high")?.extract()?,
            },
        };
        Ok(GymEnv {
            adapter,
            space,
            obs: vec![0.0; dim],
            phase: 0.0,
            failure,
        })
    }

    fn fail(&mut self, e: PyErr) {
        self.failure.borrow_mut().get_or_insert(e);
    }

    /// Takes the observation and phase from the adapter's answer.
    fn take(&mut self, obs: &Bound<'py, PyAny>, phase: f32) -> PyResult<()> {
        let obs: PyReadonlyArray1<'py, f32> = obs.extract()?;
        let obs = obs.as_array();
        if obs.len() != self.obs.len() {
            return Err(PyValueError::new_err(format!(
                "the environment gave {} observation values, its observation space has {}",
                obs.len(),
                self.obs.len()
            )));
        }
        self.obs
            .iter_mut()
            .zip(obs.iter())
            .for_each(|(o, &v)| *o = v);
        self.phase = phase;
        Ok(())
    }

    fn try_step(&mut self, action: Action<'_>) -> PyResult<Step> {
        let py = self.adapter.py();
        py.check_signals()?;
        let action = match action {
            Action::Discrete(i) => i.into_pyobject(py)?.into_any(),
            Action::Continuous(v) => PyArray1::from_slice(py, v).into_any(),
        };
        let answer = self.adapter.call_method1("step", (action,))?;
        let (obs, reward, terminated, truncated, phase): (Bound<'py, PyAny>, f32, bool, bool, f32) =
            answer.extract()?;
        self.take(&obs, phase)?;
        Ok(Step {
            reward,
            terminated,
            truncated,
        })
    }
}

impl Environment for GymEnv<'_> {
    fn observation_dim(&self) -> usize {
        self.obs.len()
    }

    fn action_space(&self) -> ActionSpace {
        self.space.clone()
    }

    fn reset(&mut self, seed: Option<u64>) {
        let answer = self
            .adapter
            .call_method1("reset", (seed,))
            .and_then(|a| a.extract::<(Bound<'_, PyAny>, f32)>());
        if let Err(e) = answer.and_then(|(obs, phase)| self.take(&obs, phase)) {
            self.fail(e);
        }
    }

    fn observation(&self) -> &[f32] {
        &self.obs
    }

    fn phase(&self) -> f32 {
        self.phase
    }

    fn step(&mut self, action: Action<'_>) -> Step {
        self.try_step(action).unwrap_or_else(|e| {
            self.fail(e);
            // Never used: the loop stops on the failure before it reads this step.
            Step {
                reward: 0.0,
                terminated: true,
                truncated: false,
            }
        })
    }

    fn take_error(&mut self) -> Option<phaserl_trainer::Error> {
        self.failure
            .borrow()
            .is_some()
            .then(|| phaserl_trainer::Error::Environment("the Python side raised".into()))
    }
}

/// Sets `*slot` from `hyper[key]` when the caller gave it, and marks the key as used.
fn set<'py, T: FromPyObjectOwned<'py>>(
    hyper: &Bound<'py, PyDict>,
    used: &mut Vec<&'static str>,
    key: &'static str,
    slot: &mut T,
) -> PyResult<()> {
    used.push(key);
    if let Some(v) = hyper.get_item(key)? {
        *slot = v
            .extract()
            .map_err(|e| PyTypeError::new_err(format!("{key}: {}", Into::<PyErr>::into(e))))?;
    }
    Ok(())
}

/// Refuses keyword arguments that name no hyperparameter of this learner.
fn refuse_unknown(hyper: &Bound<'_, PyDict>, used: &[&str], algo: &str) -> PyResult<()> {
    for k in hyper.keys() {
        let k: String = k.extract()?;
        if !used.contains(&k.as_str()) {
            return Err(PyTypeError::new_err(format!(
                "{algo} has no hyperparameter {k:?}; it takes {}",
                used.join(", ")
            )));
        }
    }
    Ok(())
}

fn dqn_config(hyper: &Bound<'_, PyDict>) -> PyResult<DqnConfig> {
    let mut c = DqnConfig::default();
    let mut used = Vec::new();
    set(hyper, &mut used, "hidden", &mut c.hidden)?;
    set(hyper, &mut used, "lr", &mut c.lr)?;
    set(hyper, &mut used, "gamma", &mut c.gamma)?;
    set(hyper, &mut used, "batch", &mut c.batch)?;
    set(hyper, &mut used, "replay", &mut c.replay)?;
    set(hyper, &mut used, "learning_starts", &mut c.learning_starts)?;
    set(hyper, &mut used, "target_period", &mut c.target_period)?;
    set(hyper, &mut used, "epsilon_start", &mut c.epsilon_start)?;
    set(hyper, &mut used, "epsilon_end", &mut c.epsilon_end)?;
    set(hyper, &mut used, "epsilon_decay", &mut c.epsilon_decay)?;
    set(hyper, &mut used, "huber", &mut c.huber)?;
    set(
        hyper,
        &mut used,
        "updates_per_step",
        &mut c.updates_per_step,
    )?;
    refuse_unknown(hyper, &used, "dqn")?;
    Ok(c)
}

fn actor_critic_config(learner: Learner, hyper: &Bound<'_, PyDict>) -> PyResult<ActorCriticConfig> {
    let mut c = ActorCriticConfig::of(learner);
    let mut used = Vec::new();
    set(hyper, &mut used, "batch", &mut c.batch)?;
    set(hyper, &mut used, "replay", &mut c.replay)?;
    set(hyper, &mut used, "learning_starts", &mut c.learning_starts)?;
    let n = &mut c.nets;
    set(hyper, &mut used, "hidden", &mut n.hidden)?;
    set(hyper, &mut used, "gamma", &mut n.gamma)?;
    set(hyper, &mut used, "tau", &mut n.tau)?;
    set(hyper, &mut used, "actor_lr", &mut n.actor_lr)?;
    set(hyper, &mut used, "critic_lr", &mut n.critic_lr)?;
    set(hyper, &mut used, "policy_delay", &mut n.policy_delay)?;
    set(hyper, &mut used, "target_noise", &mut n.target_noise)?;
    set(
        hyper,
        &mut used,
        "target_noise_clip",
        &mut n.target_noise_clip,
    )?;
    let mut critic_action: Option<String> = None;
    set(hyper, &mut used, "critic_action", &mut critic_action)?;
    if let Some(name) = critic_action {
        n.critic_action = CriticAction::named(&name).ok_or_else(|| {
            PyValueError::new_err(format!("critic_action {name:?}: first-layer or input"))
        })?;
    }
    let mut sigma: Option<f32> = None;
    set(hyper, &mut used, "noise_sigma", &mut sigma)?;
    if let Some(s) = sigma {
        match &mut c.exploration {
            Exploration::OrnsteinUhlenbeck { sigma, .. } | Exploration::Gaussian { sigma } => {
                *sigma = s;
            }
        }
    }
    refuse_unknown(hyper, &used, learner.name())?;
    Ok(c)
}

fn episode_dict<'py>(py: Python<'py>, e: &EpisodeRecord) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("episode", e.index)?;
    d.set_item("env_step", e.env_step)?;
    d.set_item("start_phase", e.start_phase)?;
    d.set_item("steps", e.steps)?;
    d.set_item("return", e.ret)?;
    Ok(d)
}

/// What defines a run besides the hyperparameters (the keyword arguments of `phaserl.train`).
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
pub struct Run {
    name: String,
    algo: String,
    variant: String,
    k: Option<usize>,
    steps: u64,
    seed: u64,
    out: Option<PathBuf>,
    force: bool,
    threads: usize,
}

/// Trains on the adapter's environment; returns `(policy bytes, episodes)`. `run.out`, when
/// given, is claimed first (refused if it holds a run, unless `run.force`) and gets `log.csv` as
/// it grows and `policy.phrl` at the end.
#[pyfunction]
#[pyo3(signature = (adapter, run, hyper, callback=None))]
pub fn train<'py>(
    py: Python<'py>,
    adapter: Bound<'py, PyAny>,
    run: Run,
    hyper: Bound<'py, PyDict>,
    callback: Option<Bound<'py, PyAny>>,
) -> PyResult<(Bound<'py, PyBytes>, Vec<Bound<'py, PyDict>>)> {
    let Run {
        name,
        algo,
        variant,
        k,
        steps,
        seed,
        out,
        force,
        threads,
    } = run;
    let (name, algo, variant) = (name.as_str(), algo.as_str(), variant.as_str());
    let variant = variant
        .parse::<Variant>()
        .and_then(|v| v.with_control_points(k))
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let learning = match algo {
        "dqn" => Learning::Dqn(dqn_config(&hyper)?),
        "ddpg" => Learning::ActorCritic(actor_critic_config(Learner::Ddpg, &hyper)?),
        "td3" => Learning::ActorCritic(actor_critic_config(Learner::Td3, &hyper)?),
        other => {
            return Err(PyValueError::new_err(format!(
                "unknown algo {other:?}: dqn, ddpg or td3"
            )));
        }
    };
    if steps == 0 {
        return Err(PyValueError::new_err("steps must be at least 1"));
    }
    let spec = CustomSpec {
        environment: name,
        variant,
        seed,
        steps,
        learning,
        threads: threads.max(1),
    };
    let _claim = out
        .as_deref()
        .map(|d| RunFolder::claim(d, false, force))
        .transpose()
        .map_err(errors::trainer)?;
    let failure: Failure = Rc::default();
    let mut env = GymEnv::new(adapter, failure.clone())?;
    let mut episodes = Vec::new();
    let result = custom::train(&mut env, &spec, out.as_deref(), |e| {
        let d = match episode_dict(py, e) {
            Ok(d) => d,
            Err(err) => return env_fail(&failure, err),
        };
        if let Some(cb) = &callback
            && let Err(err) = cb.call1((d.clone(),))
        {
            env_fail(&failure, err);
        }
        episodes.push(d);
    });
    if let Some(e) = failure.borrow_mut().take() {
        return Err(e);
    }
    let finished = result.map_err(errors::trainer)?;
    Ok((PyBytes::new(py, &finished.policy), episodes))
}

fn env_fail(failure: &Failure, e: PyErr) {
    failure.borrow_mut().get_or_insert(e);
}
