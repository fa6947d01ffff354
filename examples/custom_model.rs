//! Tutorial: write a model of your own — state, motion, sensor — and run it
//! under the EKF and the UKF, unchanged.
//!
//! ```text
//! cargo run --release --example custom_model
//! ```
//!
//! The tutorial itself is `examples/lab/custom_model.rs`; read it top to
//! bottom. In a few dozen lines it
//!
//! 1. declares the state, `Pendulum<T> { #[angle] theta: T, omega: T }`,
//!    with `#[derive(State)]`;
//! 2. says how it moves (`impl Process for Swing`: a damped pendulum);
//! 3. says what a sensor sees (`impl Measurement for BobCamera`: the bob's
//!    horizontal offset `L sin θ`, which cannot tell θ from π - θ);
//! 4. runs one filter loop, generic over the back-end, under the EKF (its
//!    Jacobians derived by autodiff, never written) and the UKF — one line
//!    apart;
//! 5. checks the derived Jacobian against one written by hand.
//!
//! The story it tells: the model is written once, as plain Rust over named
//! fields, and every back-end runs it; the table compares their angle and
//! rate RMSE, average NIS (1 for a consistent filter) and how often each
//! settles on the mirror swing, over 100 simulated swings. The simulation is
//! the model itself in f64, seeded (seed 42 + run), so every run prints the
//! same numbers. The plot, `target/plots/custom_model.svg`, shows the first
//! swing's angle and rate with ±2σ bands and the angle error over all runs.

use estim_lab::custom_model;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    custom_model::run(false)?.print();
    Ok(())
}
