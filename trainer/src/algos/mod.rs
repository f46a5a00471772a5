//! Learning algorithms over the `nn` networks.

pub mod ddpg;
pub mod dqn;
pub mod drqn;
pub mod replay;
