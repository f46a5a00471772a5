//! Learning algorithms over the `nn` networks.

pub mod ddpg;
pub mod dqn;
pub mod replay;
