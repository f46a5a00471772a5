//! Learning algorithms over the `nn` networks.

pub mod actor_critic;
pub mod ddpg;
pub mod dqn;
pub mod drqn;
pub mod noise;
pub mod replay;
