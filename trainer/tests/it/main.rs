//! The trainer's integration tests: one test binary (one link, instead of one per file), a
//! module per area. A new test goes into the module of what it checks; a new area gets a module
//! here. The command line's tests (`cli`, `branch`, `resume`, `sweep`, `disk_full`, `readme`,
//! `docs`) run the `phaserl` binary that cargo builds beside this one; data they read is under
//! `trainer/tests/data/`.

mod actor_critic;
mod branch;
mod cli;
mod disk_full;
mod docs;
mod dqn;
mod drqn;
mod envs;
mod gradcheck;
mod gru_gradcheck;
mod mujoco;
mod provision;
mod readme;
mod resume;
mod stats;
mod support;
mod sweep;
