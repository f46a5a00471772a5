//! Experiments: training runs, evaluation through the runtime, and the paper's tables.

pub mod eval;
pub mod locomotion;
pub mod plot;
pub mod run;
pub mod table3;
pub mod tables;
