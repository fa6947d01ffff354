//! The seed's first filters against the Kalman filter: a noisy step and a
//! climbing altitude.
//!
//! ```text
//! cargo run --release --example filters_compare
//! ```
//!
//! Five filters read the same samples at 10 Hz: the running average, a
//! moving average over 2 s (N = 20), a first-order low-pass with a 1 s time
//! constant, the Kalman filter of a constant level (tuned so that its steady
//! gain is the low-pass's α) and the Kalman filter of position and velocity
//! (white acceleration). The signals are (a) a level stepping from 0 to 1 at
//! t = 10 s, read with σ = 0.2, and (b) an altitude climbing at 2 m/s from
//! t = 5 s to 25 s, read by a barometer with σ = 0.5 m; the noise comes from
//! a seeded RNG (seeds 3 and 4), so every run prints the same table.
//!
//! The story it tells: averaging trades lag for noise. The running average
//! never forgets, so it never follows the step; the moving average and the
//! low-pass lag by the closed forms printed beside the measured figures; the
//! constant-level KF, once converged, is the low-pass; and only a model that
//! expects motion (position + velocity) follows the climb without lag. The
//! plots, estimates over the truth with a zoom on each change, go to
//! `target/plots/filters_compare_step.svg` and
//! `target/plots/filters_compare_climb.svg`.

use estim_lab::filters_compare;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    filters_compare::run(false)?.print();
    Ok(())
}
