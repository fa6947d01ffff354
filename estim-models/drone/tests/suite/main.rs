//! estim-drone's integration tests, in one test binary (`cargo test --test suite`): each
//! module was its own file under `tests/` and its own binary, and every one
//! of them linked the dependencies and compiled the same generic filter
//! code again. One binary does that once (issue 12: the cold build of
//! `cargo test --workspace`). Run one part with `cargo test --test suite
//! MODULE::`.

mod downsample;
mod faults;
mod flights;
mod horizon;
mod jacobians;
mod long_flight;
mod support;
mod ulog;
