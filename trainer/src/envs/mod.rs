//! Environments: the two cyclic grid worlds of the paper and Gymnasium's MuJoCo Hopper and
//! Walker2d, behind one trait. Actions are the runtime's [`Action`], so what a policy returns is what a step takes.

mod grid;
#[cfg(feature = "mujoco")]
mod mujoco;
mod stack;

pub use grid::{
    EVAL_START, FlyingWithWind, FreewayOnRamp, FreewaySetting, GridConfig, Move, NamedSetting,
    WindConfig,
};
#[cfg(feature = "mujoco")]
pub use mujoco::{Body, ExactStep, Locomotion, MAX_STEPS};
pub use phaserl_runtime::Action;
pub use stack::FrameStack;

/// What one step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// The reward for the transition.
    pub reward: f32,
    /// The episode ended in a terminal state (no bootstrapping past it).
    pub terminated: bool,
    /// The episode was cut off by the step limit (bootstrapping past it is right).
    pub truncated: bool,
}

/// The action space of an environment.
#[derive(Debug, Clone, PartialEq)]
pub enum ActionSpace {
    /// `n` discrete actions.
    Discrete(usize),
    /// A box of continuous actions.
    Continuous {
        /// Lower bounds.
        low: Vec<f32>,
        /// Upper bounds.
        high: Vec<f32>,
    },
}

/// An episodic environment with a phase.
pub trait Environment {
    /// Entries of [`observation`](Self::observation).
    fn observation_dim(&self) -> usize;
    /// The actions a step accepts.
    fn action_space(&self) -> ActionSpace;
    /// Starts an episode. `Some(seed)` reseeds the environment's random source first (as
    /// Gymnasium's `reset(seed=...)` does); `None` continues it.
    fn reset(&mut self, seed: Option<u64>);
    /// The current observation.
    fn observation(&self) -> &[f32];
    /// The current phase in radians, `[0, 2pi)`.
    fn phase(&self) -> f32;
    /// Applies an action.
    fn step(&mut self, action: Action<'_>) -> Step;
    /// The environment's whole state (clock, agent, random source...) as bytes, for training
    /// checkpoints. Environments that cannot be checkpointed say so.
    fn save_state(&self) -> crate::Result<Vec<u8>> {
        Err(crate::Error::Checkpoint(
            "this environment cannot be checkpointed".into(),
        ))
    }
    /// Restores a state from [`save_state`](Self::save_state) of an environment built alike.
    fn load_state(&mut self, _state: &[u8]) -> crate::Result<()> {
        Err(crate::Error::Checkpoint(
            "this environment cannot be checkpointed".into(),
        ))
    }
    /// The error that spoilt the last [`reset`](Self::reset) or [`step`](Self::step), taken. An
    /// environment that runs foreign code (a user's Gymnasium environment) can fail where the
    /// built-in ones cannot; the loops that drive an environment ask after every call (through
    /// [`checked`]) and stop with it.
    fn take_error(&mut self) -> Option<crate::Error> {
        None
    }
    /// Whether only [`reset`](Self::reset) draws from the random source (never
    /// [`step`](Self::step)), and a reset leaves nothing of the episode before it: then each
    /// episode's start depends on the seed and its index alone, and an evaluation may run
    /// episodes side by side (from [`save_state`](Self::save_state)s) with the results of
    /// running them one after another.
    fn draws_only_at_reset(&self) -> bool {
        false
    }
    /// A text picture of the current state, a line per grid row from the top, for a viewer
    /// (Gymnasium's `render`); `None` for an environment without one.
    fn text_frame(&self) -> Option<String> {
        None
    }
}

/// `Err` with the error `env` met in its last reset or step, if it met one.
pub fn checked<E: Environment + ?Sized>(env: &mut E) -> crate::Result<()> {
    env.take_error().map_or(Ok(()), Err)
}

/// `save_state` for environments whose whole state is their serde representation.
pub(crate) fn save_serde<T: serde::Serialize>(v: &T) -> crate::Result<Vec<u8>> {
    postcard::to_allocvec(v).map_err(|e| crate::Error::Checkpoint(e.to_string()))
}

/// `load_state` for environments whose whole state is their serde representation.
pub(crate) fn load_serde<T: serde::de::DeserializeOwned>(bytes: &[u8]) -> crate::Result<T> {
    postcard::from_bytes(bytes)
        .map_err(|e| crate::Error::Checkpoint(format!("environment state: {e}")))
}

impl<E: Environment + ?Sized> Environment for Box<E> {
    fn observation_dim(&self) -> usize {
        (**self).observation_dim()
    }
    fn action_space(&self) -> ActionSpace {
        (**self).action_space()
    }
    fn reset(&mut self, seed: Option<u64>) {
        (**self).reset(seed)
    }
    fn observation(&self) -> &[f32] {
        (**self).observation()
    }
    fn phase(&self) -> f32 {
        (**self).phase()
    }
    fn step(&mut self, action: Action<'_>) -> Step {
        (**self).step(action)
    }
    fn save_state(&self) -> crate::Result<Vec<u8>> {
        (**self).save_state()
    }
    fn load_state(&mut self, state: &[u8]) -> crate::Result<()> {
        (**self).load_state(state)
    }
    fn take_error(&mut self) -> Option<crate::Error> {
        (**self).take_error()
    }
    fn draws_only_at_reset(&self) -> bool {
        (**self).draws_only_at_reset()
    }
    fn text_frame(&self) -> Option<String> {
        (**self).text_frame()
    }
}
