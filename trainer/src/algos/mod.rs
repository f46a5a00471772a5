//! Learning algorithms over the `nn` networks, and the record of a training episode that every
//! one of them keeps.

use serde::{Deserialize, Serialize};

pub mod actor_critic;
pub mod ddpg;
pub mod dqn;
pub mod drqn;
pub mod noise;
pub mod replay;

/// One finished training episode, as the CSV log records it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// Episode index, from 0.
    pub index: u64,
    /// Environment steps taken when the episode ended.
    pub env_step: u64,
    /// Phase at the episode's first observation.
    pub start_phase: f32,
    /// Steps in the episode.
    pub steps: u32,
    /// Sum of rewards.
    pub ret: f32,
}
