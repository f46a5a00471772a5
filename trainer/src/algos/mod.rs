//! Learning algorithms over the `nn` networks.

pub mod ddpg;
