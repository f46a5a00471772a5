//! Frame stacking for feed-forward networks: the current observation and the previous ones.

use super::{Action, ActionSpace, Environment, Step};

/// The last `frames` observations of an environment, newest first; at an episode's start the
/// first observation fills every slot.
#[derive(Debug, Clone)]
pub struct FrameStack<E> {
    env: E,
    frames: usize,
    stacked: Vec<f32>,
}

impl<E: Environment> FrameStack<E> {
    /// Stacks `frames` (at least 1) observations of `env`.
    pub fn new(env: E, frames: usize) -> Self {
        let frames = frames.max(1);
        let mut s = FrameStack {
            stacked: vec![0.0; env.observation_dim() * frames],
            env,
            frames,
        };
        s.fill();
        s
    }

    /// The wrapped environment.
    pub fn inner(&self) -> &E {
        &self.env
    }

    fn fill(&mut self) {
        let d = self.env.observation_dim();
        let obs = self.env.observation().to_vec();
        for f in 0..self.frames {
            self.stacked[f * d..(f + 1) * d].copy_from_slice(&obs);
        }
    }
}

impl<E: Environment> Environment for FrameStack<E> {
    fn observation_dim(&self) -> usize {
        self.env.observation_dim() * self.frames
    }
    fn action_space(&self) -> ActionSpace {
        self.env.action_space()
    }
    fn reset(&mut self, seed: Option<u64>) {
        self.env.reset(seed);
        self.fill();
    }
    fn observation(&self) -> &[f32] {
        &self.stacked
    }
    fn phase(&self) -> f32 {
        self.env.phase()
    }
    fn text_frame(&self) -> Option<String> {
        self.env.text_frame()
    }
    /// The stack refills from the inner task's reset, and keeps its frames in its state.
    fn draws_only_at_reset(&self) -> bool {
        self.env.draws_only_at_reset()
    }
    fn step(&mut self, action: Action<'_>) -> Step {
        let step = self.env.step(action);
        let d = self.env.observation_dim();
        self.stacked.copy_within(0..(self.frames - 1) * d, d);
        self.stacked[..d].copy_from_slice(self.env.observation());
        step
    }
    fn save_state(&self) -> crate::Result<Vec<u8>> {
        super::save_serde(&(self.env.save_state()?, &self.stacked))
    }
    fn load_state(&mut self, state: &[u8]) -> crate::Result<()> {
        let (inner, stacked): (Vec<u8>, Vec<f32>) = super::load_serde(state)?;
        if stacked.len() != self.stacked.len() {
            return Err(crate::Error::Checkpoint(
                "frame stack of another width".into(),
            ));
        }
        self.env.load_state(&inner)?;
        self.stacked = stacked;
        Ok(())
    }
}
