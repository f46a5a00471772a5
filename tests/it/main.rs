//! The workspace's cross-crate tests, in one binary with a module per area: what needs more
//! than one crate (a policy the trainer made, run by the runtime; the C library; the no_std
//! build). A test of one crate alone goes beside that crate (`runtime/tests/it/`,
//! `export/tests/it/`, `trainer/tests/it/`); a new cross-crate test goes in the module of its
//! area here, or a new module listed below. `support` builds the random policies they share.
//!
//! `no_alloc` installs this binary's global allocator, which counts only on a thread that asks
//! it to, so the other modules' tests, on the harness's other threads, are not counted.

mod bad_input;
mod batch;
mod c_api;
mod estimator;
mod import;
mod no_alloc;
mod no_std_build;
mod phase_table;
mod recurrent;
mod replay;
mod runtime_vs_trainer;
mod support;
