//! The runtime's integration tests: one binary, a module per area. A new test goes in the
//! module of the area it checks; a new area gets a module here. What more than one module
//! builds policies from lives in `support`. Tests that need the trainer (a policy it trained or
//! exported) go in the workspace's `tests/it/` instead.

mod committed_logs;
mod integer;
mod non_finite;
mod quantized;
mod support;
mod surface;
