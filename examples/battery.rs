//! The seed's first problem: a battery's constant voltage, read directly by
//! a noisy voltmeter, under the linear Kalman filter.
//!
//! ```text
//! cargo run --release --example battery
//! ```
//!
//! The model is the simplest there is: `A = 1` (the voltage does not move),
//! `H = 1` (the meter reads it), `R = 4` (2 V of noise), from `x0 = 14 V`
//! with `P0 = 6`. The true voltage is 14.4 V; the readings are drawn from a
//! seeded RNG (seed 14), so every run prints the same numbers.
//!
//! The story it tells: with `Q = 0` the filter believes the voltage never
//! changes, so each reading is worth a little less than the one before —
//! the gain falls as `K_n = P_n / R = 1 / (n + R/P0)` (from
//! `1/P_n = 1/P0 + n/R`) towards zero and the filter stops listening. With
//! `Q = 0.01` it keeps a little doubt every step and the gain settles on the
//! floor given by the Riccati fixed point. The table prints the filter's
//! gain and variance next to both closed forms; the plots show the estimate
//! against readings and truth, and the gain against the step for both `Q`.
//! They go to `target/plots/battery_estimate.svg` and
//! `target/plots/battery_gain.svg`.

use estim_lab::battery;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    battery::run(false)?.print();
    Ok(())
}
