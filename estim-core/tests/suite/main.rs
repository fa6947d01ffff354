//! estim-core's integration tests, in one test binary (`cargo test --test suite`): each
//! module was its own file under `tests/` and its own binary, and every one
//! of them linked the dependencies and compiled the same generic filter
//! code again. One binary does that once (issue 12: the cold build of
//! `cargo test --workspace`). Run one part with `cargo test --test suite
//! MODULE::`.

mod bounded;
mod classic;
mod contract;
mod derive;
mod diagnostics;
mod growing;
mod growing_precision;
mod history;
mod history_time;
mod ins;
mod jacobian_check;
mod jacobians;
mod jets;
mod kalman_closed_forms;
mod layers;
mod monte_carlo;
mod robustness;
mod smoother;
mod snapshot;
mod spaces;
mod support;
mod transition_pattern;
mod ud;
mod ud_hostile;
mod update_precision;
