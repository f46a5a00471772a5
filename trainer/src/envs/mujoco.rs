//! Gymnasium's `Hopper-v5` and `Walker2d-v5` on MuJoCo 3.17.0, rule for rule: the same model
//! files (Gymnasium 1.4.0's, fetched by `tools/provision-mujoco` and compiled in), the same reset
//! noise, observation, reward terms, health rules, termination and 1000-step limit. From the same
//! start state and actions they reproduce Gymnasium's trajectories bit for bit (the fixture tests
//! check it), so returns compare with published ones.
//!
//! The simulation runs in f64 as MuJoCo does; [`Environment`] hands out f32 observations and
//! rewards, and [`Locomotion::step_exact`] keeps the f64 path for exact comparisons.

use std::sync::Arc;

use mujoco_rs::prelude::{MjData, MjModel, MjtState};
use phaserl_export::EstimatorSpec;
use phaserl_runtime::PhaseEstimator;
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

use super::{Action, ActionSpace, Environment, Step};
use crate::{Error, Result};

/// Which body.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Body {
    /// `hopper-v5`: a one-legged hopper, 11 observations, 3 actions.
    Hopper,
    /// `walker2d-v5`: a two-legged walker, 17 observations, 6 actions.
    Walker2d,
}

/// Gymnasium's frame skip: one environment step is four MuJoCo steps.
pub const FRAME_SKIP: usize = 4;
/// Gymnasium's time limit.
pub const MAX_STEPS: u32 = 1000;
/// Half-width of the uniform reset noise on every position and velocity.
pub const RESET_NOISE: f64 = 5e-3;

impl Body {
    /// The command-line and provenance name.
    pub fn name(self) -> &'static str {
        match self {
            Body::Hopper => "hopper-v5",
            Body::Walker2d => "walker2d-v5",
        }
    }

    /// The body named `name` (`hopper-v5`, `walker2d-v5`).
    pub fn parse(name: &str) -> Option<Body> {
        match name {
            "hopper-v5" => Some(Body::Hopper),
            "walker2d-v5" => Some(Body::Walker2d),
            _ => None,
        }
    }

    fn xml(self) -> &'static str {
        match self {
            Body::Hopper => include_str!(concat!(env!("PHASERL_MUJOCO_MODELS"), "/hopper.xml")),
            Body::Walker2d => {
                include_str!(concat!(env!("PHASERL_MUJOCO_MODELS"), "/walker2d_v5.xml"))
            }
        }
    }

    /// Gymnasium's health rule (all bounds strict).
    fn healthy(self, qpos: &[f64], qvel: &[f64]) -> bool {
        let (z, angle) = (qpos[1], qpos[2]);
        match self {
            Body::Hopper => {
                qpos[2..]
                    .iter()
                    .chain(qvel)
                    .all(|&v| -100.0 < v && v < 100.0)
                    && z > 0.7
                    && -0.2 < angle
                    && angle < 0.2
            }
            Body::Walker2d => 0.8 < z && z < 2.0 && -1.0 < angle && angle < 1.0,
        }
    }

    /// The default phase estimator inputs: the torso's height (`qpos[1]`, observation 0) and
    /// vertical velocity (`qvel[1]`). The paper reads the centre of mass; a device can measure
    /// the torso.
    pub fn estimator_inputs(self) -> (u32, u32) {
        match self {
            Body::Hopper => (0, 6),
            Body::Walker2d => (0, 9),
        }
    }
}

/// What one exact step did, in f64 as Gymnasium reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExactStep {
    /// `forward + healthy - control cost`.
    pub reward: f64,
    /// The body left its healthy range.
    pub terminated: bool,
    /// The 1000-step limit was reached.
    pub truncated: bool,
}

/// A MuJoCo locomotion task, with an optional self-generated phase.
#[derive(Debug)]
pub struct Locomotion {
    body: Body,
    data: MjData<Arc<MjModel>>,
    init_qpos: Vec<f64>,
    rng: Xoshiro256PlusPlus,
    obs64: Vec<f64>,
    obs: Vec<f32>,
    /// The f32 action of [`Environment::step`] widened to f64, kept to avoid an allocation.
    action64: Vec<f64>,
    steps: u32,
    estimator: Option<PhaseEstimator>,
    phase: f32,
}

impl Locomotion {
    /// The task, its reset noise drawn from `seed`, at the start of an episode. With an
    /// estimator, [`phase`](Environment::phase) is its phase of the current observation (the
    /// runtime's own code); without one it is 0.
    pub fn new(body: Body, seed: u64, estimator: Option<EstimatorSpec>) -> Result<Self> {
        let model = MjModel::from_xml_string(body.xml())
            .map_err(|e| Error::Simulator(format!("{}: {e}", body.name())))?;
        let model = Arc::new(model);
        let data = MjData::try_new(model)
            .map_err(|e| Error::Simulator(format!("{}: {e}", body.name())))?;
        let estimator = estimator.map(PhaseEstimator::new).transpose()?;
        let mut env = Locomotion {
            body,
            init_qpos: data.qpos().to_vec(),
            data,
            rng: Xoshiro256PlusPlus::seed_from_u64(seed),
            obs64: Vec::new(),
            obs: Vec::new(),
            action64: Vec::new(),
            steps: 0,
            estimator,
            phase: 0.0,
        };
        env.reset(None);
        Ok(env)
    }

    /// Attaches (or removes) the phase estimator; it starts at the next reset.
    pub fn set_estimator(&mut self, estimator: Option<EstimatorSpec>) -> Result<()> {
        self.estimator = estimator.map(PhaseEstimator::new).transpose()?;
        self.phase = 0.0;
        Ok(())
    }

    /// Which body.
    pub fn body(&self) -> Body {
        self.body
    }

    /// Starts an episode from exactly this state (positions, velocities), as Gymnasium's
    /// `set_state` after a reset does.
    pub fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) -> Result<()> {
        let (nq, nv) = (self.data.qpos().len(), self.data.qvel().len());
        if qpos.len() != nq || qvel.len() != nv {
            return Err(Error::Usage(format!(
                "{} takes {nq} positions and {nv} velocities, got {} and {}",
                self.body.name(),
                qpos.len(),
                qvel.len()
            )));
        }
        self.start(qpos, qvel);
        Ok(())
    }

    /// `mj_resetData`, this state, `mj_forward`: a new episode (sizes already checked).
    fn start(&mut self, qpos: &[f64], qvel: &[f64]) {
        self.data.reset();
        self.data.qpos_mut().copy_from_slice(qpos);
        self.data.qvel_mut().copy_from_slice(qvel);
        self.data.forward();
        self.steps = 0;
        if let Some(e) = &mut self.estimator {
            e.reset();
        }
        self.observe();
    }

    /// `qpos[1:]` then `clip(qvel, -10, 10)`, and the phase of it.
    fn observe(&mut self) {
        self.read_observation();
        if let Some(e) = &mut self.estimator {
            // Observations of a simulation that has not blown up are finite; a non-finite one
            // keeps the previous phase (the episode is ending anyway: it is unhealthy).
            self.phase = e.phase(&self.obs).unwrap_or(self.phase);
        }
    }

    /// `qpos[1:]` then `clip(qvel, -10, 10)`, in f64 and in f32.
    fn read_observation(&mut self) {
        self.obs64.clear();
        self.obs64.extend_from_slice(&self.data.qpos()[1..]);
        self.obs64
            .extend(self.data.qvel().iter().map(|v| v.clamp(-10.0, 10.0)));
        self.obs.clear();
        self.obs.extend(self.obs64.iter().map(|&v| v as f32));
    }

    /// The observation in f64, as Gymnasium returns it.
    pub fn observation_exact(&self) -> &[f64] {
        &self.obs64
    }

    /// One step with an f64 action, exactly as Gymnasium's `step`.
    pub fn step_exact(&mut self, action: &[f64]) -> ExactStep {
        let x_before = self.data.qpos()[0];
        let ctrl = self.data.ctrl_mut();
        let n = ctrl.len().min(action.len());
        ctrl[..n].copy_from_slice(&action[..n]);
        for _ in 0..FRAME_SKIP {
            self.data.step();
        }
        self.data.rne_post_constraint();
        let x_after = self.data.qpos()[0];
        let dt = self.data.model().opt().timestep * FRAME_SKIP as f64;
        let healthy = self.body.healthy(self.data.qpos(), self.data.qvel());
        // Gymnasium: rewards = forward + healthy; reward = rewards - ctrl_cost, with
        // ctrl_cost = 1e-3 * sum(action^2) summed left to right.
        let forward = (x_after - x_before) / dt;
        let control = 1e-3 * action.iter().fold(0.0, |s, a| s + a * a);
        let reward = (forward + if healthy { 1.0 } else { 0.0 }) - control;
        self.steps += 1;
        self.observe();
        ExactStep {
            reward,
            terminated: !healthy,
            truncated: self.steps >= MAX_STEPS,
        }
    }
}

/// MuJoCo's state selection for an exact continuation: positions, velocities, actuator and
/// plugin state, controls and applied forces, the time, and the solver's warm start.
const SIMULATION_STATE: u32 = MjtState::mjSTATE_INTEGRATION as u32;

/// What [`Environment::save_state`] keeps of a [`Locomotion`]: with the same body built, the
/// next step from it gives the same bits as the next step of the task that saved it.
#[derive(serde::Serialize, serde::Deserialize)]
struct LocomotionState {
    body: Body,
    simulation: Vec<f64>,
    rng: Xoshiro256PlusPlus,
    steps: u32,
    phase: f32,
    /// The estimator and the phase it gave last.
    estimator: Option<(EstimatorSpec, f32)>,
}

impl Environment for Locomotion {
    fn observation_dim(&self) -> usize {
        self.data.qpos().len() - 1 + self.data.qvel().len()
    }

    fn action_space(&self) -> ActionSpace {
        let n = self.data.ctrl().len();
        let range = self.data.model().actuator_ctrlrange();
        ActionSpace::Continuous {
            low: range.iter().take(n).map(|r| r[0] as f32).collect(),
            high: range.iter().take(n).map(|r| r[1] as f32).collect(),
        }
    }

    /// Gymnasium's reset: `mj_resetData`, then every position and velocity plus `U(-5e-3, 5e-3)`.
    fn reset(&mut self, seed: Option<u64>) {
        if let Some(s) = seed {
            self.rng = Xoshiro256PlusPlus::seed_from_u64(s);
        }
        let qpos: Vec<f64> = self
            .init_qpos
            .iter()
            .map(|q| q + self.rng.random_range(-RESET_NOISE..RESET_NOISE))
            .collect();
        let qvel: Vec<f64> = (0..self.data.qvel().len())
            .map(|_| self.rng.random_range(-RESET_NOISE..RESET_NOISE))
            .collect();
        self.start(&qpos, &qvel);
    }

    fn observation(&self) -> &[f32] {
        &self.obs
    }

    fn phase(&self) -> f32 {
        self.phase
    }

    fn save_state(&self) -> Result<Vec<u8>> {
        super::save_serde(&LocomotionState {
            body: self.body,
            simulation: self.data.state(SIMULATION_STATE).into_vec(),
            rng: self.rng.clone(),
            steps: self.steps,
            phase: self.phase,
            estimator: self.estimator.map(|e| (*e.spec(), e.last_phase())),
        })
    }

    fn load_state(&mut self, state: &[u8]) -> Result<()> {
        let s: LocomotionState = super::load_serde(state)?;
        let size = self.data.model().state_size(SIMULATION_STATE);
        if s.body != self.body || s.simulation.len() != size {
            return Err(Error::Checkpoint(format!(
                "the saved environment is not {} ({} state values, expected {size})",
                self.body.name(),
                s.simulation.len()
            )));
        }
        self.data
            .set_state(&s.simulation, SIMULATION_STATE)
            .map_err(|e| Error::Checkpoint(format!("{}: {e}", self.body.name())))?;
        self.rng = s.rng;
        self.steps = s.steps;
        self.phase = s.phase;
        self.estimator = match s.estimator {
            Some((spec, last)) => {
                let mut e = PhaseEstimator::new(spec)?;
                e.resume_at(last);
                Some(e)
            }
            None => None,
        };
        self.read_observation();
        Ok(())
    }

    /// Gymnasium's MuJoCo tasks are deterministic between resets, and a reset starts from
    /// `mj_resetData`.
    fn draws_only_at_reset(&self) -> bool {
        true
    }

    fn step(&mut self, action: Action<'_>) -> Step {
        let mut exact = std::mem::take(&mut self.action64);
        exact.clear();
        match action {
            Action::Continuous(a) => exact.extend(a.iter().map(|&v| f64::from(v))),
            // A discrete action has no meaning here: the body gets no torque.
            Action::Discrete(_) => exact.resize(self.data.ctrl().len(), 0.0),
        }
        let s = self.step_exact(&exact);
        self.action64 = exact;
        Step {
            reward: s.reward as f32,
            terminated: s.terminated,
            truncated: s.truncated,
        }
    }
}
