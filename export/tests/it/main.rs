//! The format's integration tests: one binary, a module per area. A new test goes in the
//! module of the area it checks; a new area gets a module here. What more than one module
//! builds headers from lives in `support`.

mod format;
mod quantized;
mod support;
