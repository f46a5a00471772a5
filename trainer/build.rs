//! The trainer's build script: the rpath to MuJoCo (see rpath.rs).
include!("rpath.rs");
