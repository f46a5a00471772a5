//! `phaserl.train`: the trainer's DQN, DDPG and TD3 driving a Gymnasium environment step by
//! step. The Python side (`phaserl/training.py`) wraps the environment in an adapter that hands
//! over float32 observations and the phase. This side is the trainer's `Environment` over
//! that adapter, and the hyperparameters as keyword arguments: those that are the CLI's
//! settings are read into the trainer's `RunSpec`, as a `config.toml` is, and the run folder
//! gets the `config.toml` that `phaserl train` would write.

use std::cell::RefCell;
use std::path::PathBuf;
use std::rc::Rc;

use numpy::{PyArray1, PyReadonlyArray1};
use phaserl_export::Variant;
use phaserl_trainer::algos::EpisodeRecord;
use phaserl_trainer::algos::actor_critic::{ActorCriticConfig, Learner};
use phaserl_trainer::algos::dqn::DqnConfig;
use phaserl_trainer::algos::noise::Exploration;
use phaserl_trainer::envs::{Action, ActionSpace, Environment, Step};
use phaserl_trainer::experiments::custom::{self, CustomSpec, Learning};
use phaserl_trainer::experiments::run::{Checkpointing, RunFolder};
use phaserl_trainer::experiments::spec::{
    ACTOR_CRITIC_SETTINGS, DQN_SETTINGS, RunSpec, actor_critic_note, dqn_note,
};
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
    /// With checkpoints: every reset the trainer leaves unseeded is seeded from this stream
    /// (the `n`th with `seed_of(base, n)`), so that an episode's start is the seed that made it.
    reset_stream: Option<u64>,
    /// Resets so far.
    resets: u64,
    /// The seed of the last reset, if it had one.
    last_seed: Option<u64>,
    /// Steps so far, which the errors name.
    steps: u64,
}

/// The `n`th reset seed of the stream `base` (SplitMix64's finaliser over `base + n`).
fn seed_of(base: u64, n: u64) -> u64 {
    let mut z = base.wrapping_add(n.wrapping_mul(0x9e37_79b9_7f4a_7c15));
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

impl<'py> GymEnv<'py> {
    fn new(
        adapter: Bound<'py, PyAny>,
        failure: Failure,
        reset_stream: Option<u64>,
    ) -> PyResult<Self> {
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
            reset_stream,
            resets: 0,
            last_seed: None,
            steps: 0,
        })
    }

    /// Records the run's first failure, as an [`errors::EnvironmentFailure`] that names the
    /// step (and the call) where the environment gave it, with the original as its cause.
    fn fail(&mut self, call: &str, e: PyErr) {
        let py = self.adapter.py();
        let named = errors::EnvironmentFailure::new_err(format!(
            "step {}: the environment's {call}: {e}",
            self.steps
        ));
        named.set_cause(py, Some(e));
        self.failure.borrow_mut().get_or_insert(named);
    }

    fn try_reset(&mut self, seed: Option<u64>) -> PyResult<()> {
        let answer = self.adapter.call_method1("reset", (seed,))?;
        let (obs, phase): (Bound<'_, PyAny>, f32) = answer.extract()?;
        self.take(&obs, phase)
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
        if let Some((i, v)) = obs.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "observation entry {i} is {v}, not a finite number"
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
        self.steps += 1;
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
        let seed = seed.or_else(|| self.reset_stream.map(|base| seed_of(base, self.resets)));
        self.resets += 1;
        self.last_seed = seed;
        if let Err(e) = self.try_reset(seed) {
            self.fail("reset", e);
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
            self.fail("step", e);
            // Never used: the loop stops on the failure before it reads this step.
            Step {
                reward: 0.0,
                terminated: true,
                truncated: false,
            }
        })
    }

    /// At an episode's start (the only place a run on a Python environment checkpoints), the
    /// environment is what `reset(seed=last_seed)` made: the state is that seed, and the
    /// counts.
    fn save_state(&self) -> phaserl_trainer::Result<Vec<u8>> {
        let seed = self.last_seed.ok_or_else(|| {
            phaserl_trainer::Error::Checkpoint("the last reset had no seed".into())
        })?;
        let mut out = Vec::with_capacity(24);
        for v in [seed, self.resets, self.steps] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        Ok(out)
    }

    /// Resets the environment with the saved seed: the episode's start again.
    fn load_state(&mut self, state: &[u8]) -> phaserl_trainer::Result<()> {
        let word = |i: usize| {
            state
                .get(8 * i..8 * i + 8)
                .map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")))
        };
        let (Some(seed), Some(resets), Some(steps), 24) = (word(0), word(1), word(2), state.len())
        else {
            return Err(phaserl_trainer::Error::Checkpoint(
                "not a Python environment's state".into(),
            ));
        };
        (self.resets, self.last_seed, self.steps) = (resets, Some(seed), steps);
        if let Err(e) = self.try_reset(Some(seed)) {
            self.fail("reset", e);
            return Err(phaserl_trainer::Error::Environment(
                "the Python side raised".into(),
            ));
        }
        Ok(())
    }

    fn take_error(&mut self) -> Option<phaserl_trainer::Error> {
        self.failure
            .borrow()
            .is_some()
            .then(|| phaserl_trainer::Error::Environment("the Python side raised".into()))
    }
}

/// Sets `*slot` from `hyper[key]` when the caller gave it, and marks the key as used.
/// DQN's keyword arguments that no setting of [`RunSpec`] holds: what the CLI fixes (its
/// `config.toml` says so in its last comment line), which Python may change.
const DQN_EXTRAS: &[&str] = &["hidden", "replay", "epsilon_start"];

/// DDPG's and TD3's keyword arguments that no setting of [`RunSpec`] holds.
const ACTOR_CRITIC_EXTRAS: &[&str] = &[
    "hidden",
    "replay",
    "policy_delay",
    "target_noise",
    "target_noise_clip",
    "noise_sigma",
];

/// Keyword arguments kept apart from the settings, by name.
type Extras<'py> = Vec<(String, Bound<'py, PyAny>)>;

/// The learner's hyperparameters from `hyper`: the ones that are settings (the CLI's flags) go
/// through a [`RunSpec`], read from them as `config.toml` is read; the extras are returned
/// apart. A keyword that is neither, for this learner, is refused.
fn settings<'py>(
    hyper: &Bound<'py, PyDict>,
    allowed: &[&str],
    extras: &[&str],
    algo: &str,
) -> PyResult<(RunSpec, Extras<'py>)> {
    let mut table = toml::Table::new();
    let mut rest = Vec::new();
    for (k, v) in hyper.iter() {
        let key: String = k.extract()?;
        if extras.contains(&key.as_str()) {
            rest.push((key, v));
            continue;
        }
        if !allowed.contains(&key.as_str()) {
            return Err(PyTypeError::new_err(format!(
                "{algo} has no hyperparameter {key:?}; it takes {}, {}",
                allowed.join(", "),
                extras.join(", ")
            )));
        }
        let value = if let Ok(b) = v.cast::<pyo3::types::PyBool>() {
            toml::Value::Boolean(b.is_true())
        } else if let Ok(i) = v.extract::<i64>() {
            toml::Value::Integer(i)
        } else if let Ok(f) = v.extract::<f64>() {
            toml::Value::Float(f)
        } else if let Ok(s) = v.extract::<String>() {
            toml::Value::String(s)
        } else {
            return Err(PyTypeError::new_err(format!(
                "{key}: a number, a string or a bool, not {}",
                v.get_type().name()?
            )));
        };
        table.insert(key, value);
    }
    let spec = RunSpec::from_table(table).map_err(|e| PyTypeError::new_err(e.to_string()))?;
    Ok((spec, rest))
}

/// `extra` into `slot`, a type error naming it if the value does not fit.
fn set_extra<'py, T: FromPyObjectOwned<'py>>(
    key: &str,
    value: &Bound<'py, PyAny>,
    slot: &mut T,
) -> PyResult<()> {
    *slot = value
        .extract()
        .map_err(|e| PyTypeError::new_err(format!("{key}: {}", Into::<PyErr>::into(e))))?;
    Ok(())
}

fn dqn_config(hyper: &Bound<'_, PyDict>, steps: u64) -> PyResult<(RunSpec, DqnConfig)> {
    let (spec, rest) = settings(hyper, DQN_SETTINGS, DQN_EXTRAS, "dqn")?;
    let mut c = DqnConfig {
        steps,
        ..DqnConfig::default()
    };
    spec.apply_dqn(&mut c);
    for (key, v) in &rest {
        match key.as_str() {
            "hidden" => set_extra(key, v, &mut c.hidden)?,
            "replay" => set_extra(key, v, &mut c.replay)?,
            _ => set_extra(key, v, &mut c.epsilon_start)?,
        }
    }
    Ok((RunSpec::of_dqn(&c), c))
}

fn actor_critic_config(
    learner: Learner,
    hyper: &Bound<'_, PyDict>,
) -> PyResult<(RunSpec, ActorCriticConfig)> {
    let (spec, rest) = settings(
        hyper,
        ACTOR_CRITIC_SETTINGS,
        ACTOR_CRITIC_EXTRAS,
        learner.name(),
    )?;
    let mut c = ActorCriticConfig::of(learner);
    spec.apply_actor_critic(&mut c)
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    for (key, v) in &rest {
        let n = &mut c.nets;
        match key.as_str() {
            "hidden" => set_extra(key, v, &mut n.hidden)?,
            "replay" => set_extra(key, v, &mut c.replay)?,
            "policy_delay" => set_extra(key, v, &mut n.policy_delay)?,
            "target_noise" => set_extra(key, v, &mut n.target_noise)?,
            "target_noise_clip" => set_extra(key, v, &mut n.target_noise_clip)?,
            _ => {
                let mut sigma = 0.0f32;
                set_extra(key, v, &mut sigma)?;
                match &mut c.exploration {
                    Exploration::OrnsteinUhlenbeck { sigma: s, .. }
                    | Exploration::Gaussian { sigma: s } => *s = sigma,
                }
            }
        }
    }
    Ok((RunSpec::of_actor_critic(&c), c))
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
    /// Steps between checkpoints (taken at the next episode start); 0 for none.
    checkpoint_every: u64,
    /// Continue from the run folder's checkpoint.
    resume: bool,
    /// Steps between greedy evaluations into `eval.csv` (at the next episode start); 0: none.
    eval_every: u64,
    /// Episodes per evaluation.
    eval_episodes: usize,
    /// Seed of each evaluation's first reset.
    eval_seed: u64,
    /// The CLI's words for the task, when it is one of phaserl's grid worlds (`env`, and
    /// `setting` or `p_wind` and `directions`); `None` for any other environment.
    task: Option<Task>,
    /// Observations the environment stacks (a grid world's `frames`; 1 otherwise).
    frames: usize,
}

/// One of phaserl's own grid worlds, as the CLI's `--env` and its settings name it.
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
pub struct Task {
    env: String,
    setting: Option<String>,
    p_wind: Option<f32>,
    directions: Option<u32>,
}

/// What `train` returns to Python: the policy's bytes, the episodes and the evaluations.
type TrainOutput<'py> = (
    Bound<'py, PyBytes>,
    Vec<Bound<'py, PyDict>>,
    Vec<Bound<'py, PyDict>>,
);

/// Trains on the adapter's environment; returns `(policy bytes, episodes, evaluations)`. `run.out`, when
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
) -> PyResult<TrainOutput<'py>> {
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
        checkpoint_every,
        resume,
        eval_every,
        eval_episodes,
        eval_seed,
        task,
        frames,
    } = run;
    if eval_every > 0 && eval_episodes == 0 {
        return Err(PyValueError::new_err("eval_episodes must be at least 1"));
    }
    if (checkpoint_every > 0 || resume) && out.is_none() {
        return Err(PyValueError::new_err(
            "checkpoint_every and resume need out=, the run folder the checkpoint lives in",
        ));
    }
    let (name, algo, variant) = (name.as_str(), algo.as_str(), variant.as_str());
    let variant = variant
        .parse::<Variant>()
        .and_then(|v| v.with_control_points(k))
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let threads = threads.max(1);
    let (settings, note, learning) = match algo {
        "dqn" => {
            let (s, c) = dqn_config(&hyper, steps)?;
            let note = dqn_note("dqn", &c, frames.max(1));
            (s, note, Learning::Dqn(c))
        }
        "ddpg" | "td3" => {
            let learner = if algo == "ddpg" {
                Learner::Ddpg
            } else {
                Learner::Td3
            };
            let (s, c) = actor_critic_config(learner, &hyper)?;
            let s = RunSpec {
                steps: Some(steps),
                threads: Some(threads),
                eval_every: Some(eval_every),
                eval_episodes: Some(eval_episodes),
                eval_seed: Some(eval_seed),
                ..s
            };
            let note = actor_critic_note(&c);
            (s, note, Learning::ActorCritic(c))
        }
        other => {
            return Err(PyValueError::new_err(format!(
                "unknown algo {other:?}: dqn, ddpg or td3"
            )));
        }
    };
    if steps == 0 {
        return Err(PyValueError::new_err("steps must be at least 1"));
    }
    // The run folder's config.toml, as `phaserl train` writes it: the CLI's words for the task
    // where it has them.
    let settings = RunSpec {
        env: Some(task.as_ref().map_or(name, |t| t.env.as_str()).into()),
        setting: task.as_ref().and_then(|t| t.setting.clone()),
        p_wind: task.as_ref().and_then(|t| t.p_wind),
        directions: task.as_ref().and_then(|t| t.directions),
        algo: Some(algo.into()),
        variant: Some(variant.name().into()),
        k: match variant {
            Variant::Functioned { control_points } => Some(usize::from(control_points)),
            _ => None,
        },
        seed: Some(seed),
        checkpoint_every: Some(checkpoint_every),
        ..settings
    };
    let spec = CustomSpec {
        environment: name,
        variant,
        seed,
        steps,
        learning,
        threads,
    };
    let _claim = out
        .as_deref()
        .map(|d| RunFolder::claim(d, resume, force))
        .transpose()
        .map_err(errors::trainer)?;
    if let Some(dir) = &out {
        settings.write_config(dir, &note).map_err(errors::trainer)?;
    }
    let failure: Failure = Rc::default();
    // Checkpointed runs seed every reset from the run's own stream (see `GymEnv`).
    let stream =
        (checkpoint_every > 0 || resume || eval_every > 0).then(|| seed_of(seed, u64::MAX));
    let mut env = GymEnv::new(adapter, failure.clone(), stream)?;
    let ck = out.as_deref().map(|dir| Checkpointing {
        dir,
        every: checkpoint_every,
        resume,
    });
    let mut episodes = Vec::new();
    let eval = (eval_every > 0).then_some(custom::Evaluation {
        every: eval_every,
        episodes: eval_episodes,
        seed: eval_seed,
    });
    let result = custom::train(&mut env, &spec, out.as_deref(), ck, eval, |e| {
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
    let evaluations = finished
        .evals
        .iter()
        .map(|p| {
            let d = PyDict::new(py);
            d.set_item("env_step", p.env_step)?;
            d.set_item("mean_return", p.mean_return)?;
            d.set_item("mean_steps", p.mean_steps)?;
            Ok(d)
        })
        .collect::<PyResult<Vec<_>>>()?;
    Ok((
        PyBytes::new(py, &finished.run.policy),
        episodes,
        evaluations,
    ))
}

fn env_fail(failure: &Failure, e: PyErr) {
    failure.borrow_mut().get_or_insert(e);
}
