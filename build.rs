//! The root package's build script: the trainer's rpath to MuJoCo, for its tests and examples.
include!("trainer/rpath.rs");
