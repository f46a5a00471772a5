//! The files the trainer writes and reads besides a run's CSV logs: policy files (encoding a
//! trained network, describing, measuring and tabulating one), the episode logs the runtime
//! replays, and training checkpoints. Every one is written atomically through
//! [`policy_file::write_atomic`].

pub mod checkpoint;
pub mod describe;
pub mod footprint;
pub mod phase_table;
pub mod policy_file;
pub mod replay_log;
