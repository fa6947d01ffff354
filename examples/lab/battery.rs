//! The battery: a constant voltage read directly, under the linear KF.
//!
//! `x' = x` (A = 1), `z = x + v` (H = 1), `R = 4` (a 2 V std voltmeter),
//! starting from `x0 = 14 V`, `P0 = 6 V²`. Run once with `Q = 0` and once
//! with `Q = 0.01`, and hold both against their closed forms.

use crate::report::{Report, Table};
use crate::svg::{BLACK, BLUE, GRAY, ORANGE, Plot};
use estim::nalgebra::{Matrix1, Vector1};
use estim::prelude::*;
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};
use std::error::Error;

/// The RNG seed: the same readings on every run.
pub const SEED: u64 = 14;
const TRUE_VOLTAGE: f64 = 14.4;
const X0: f64 = 14.0;
const P0: f64 = 6.0;
const R: f64 = 4.0;
const Q_FLOOR: f64 = 0.01;

/// One filter's history: the gain, posterior variance and estimate per step.
struct Run {
    gain: Vec<f64>,
    variance: Vec<f64>,
    estimate: Vec<f64>,
}

/// Filters `readings` with process noise `q`.
fn filter(q: f64, readings: &[f64]) -> Result<Run, Box<dyn Error>> {
    // the model and the sensor, as matrices: A = 1, Q = q; H = 1, R = 4
    let still = LinearModel::without_control(Matrix1::new(1.0), Matrix1::new(q))?;
    let voltmeter = LinearSensor::new(Matrix1::new(1.0), Matrix1::new(R))?;
    let mut kf = Kf::new(Vector1::new(X0), Matrix1::new(P0))?;
    let mut run = Run {
        gain: Vec::with_capacity(readings.len()),
        variance: Vec::with_capacity(readings.len()),
        estimate: Vec::with_capacity(readings.len()),
    };
    for &z in readings {
        kf.predict(&still, &NO_INPUT, 1.0)?;
        let report = kf.update(&voltmeter, &Vector1::new(z))?;
        run.gain.push(report.gain[(0, 0)]);
        run.variance.push(kf.covariance()[(0, 0)]);
        run.estimate.push(kf.state()[0]);
    }
    Ok(run)
}

/// `Q = 0`: every reading counts the same, so after `n` of them
/// `1/P_n = 1/P0 + n/R` and the gain is `K_n = P_n / R`.
fn closed_form_q0(n: usize) -> (f64, f64) {
    let p = 1.0 / (1.0 / P0 + n as f64 / R);
    (p / R, p)
}

/// `Q > 0`: the prior variance `M` settles where `M = M R / (M + R) + Q`,
/// i.e. `M² - Q M - Q R = 0`; then `K∞ = M / (M + R)` and `P∞ = K∞ R`.
fn riccati_fixed_point(q: f64) -> (f64, f64) {
    let m = 0.5 * (q + (q * q + 4.0 * q * R).sqrt());
    let k = m / (m + R);
    (k, k * R)
}

/// Runs the battery example; `quick` shortens the run.
pub fn run(quick: bool) -> Result<Report, Box<dyn Error>> {
    let steps = if quick { 200 } else { 500 };
    let mut rng = StdRng::seed_from_u64(SEED);
    let noise = Normal::new(0.0, R.sqrt())?;
    let readings: Vec<f64> = (0..steps).map(|_| TRUE_VOLTAGE + noise.sample(&mut rng)).collect();

    let still = filter(0.0, &readings)?;
    let drift = filter(Q_FLOOR, &readings)?;

    let mut out = Report::new("battery");
    out.line(format!(
        "battery: true {TRUE_VOLTAGE} V read with N(0, 2²) noise; x0 = {X0}, P0 = {P0}, R = {R}; seed {SEED}"
    ));
    out.line("");
    let mut table = Table::new(&["step", "K (Q=0)", "closed", "P (Q=0)", "closed", "K (Q=0.01)", "P (Q=0.01)"]);
    for n in [1, 2, 3, 5, 10, 20, 50, 100, 200, 500] {
        if n > steps {
            break;
        }
        let (k, p) = closed_form_q0(n);
        table.row([
            n.to_string(),
            format!("{:.5}", still.gain[n - 1]),
            format!("{k:.5}"),
            format!("{:.5}", still.variance[n - 1]),
            format!("{p:.5}"),
            format!("{:.5}", drift.gain[n - 1]),
            format!("{:.5}", drift.variance[n - 1]),
        ]);
    }
    out.table(&table);

    // how far the filter is from the closed forms over the whole run
    let q0_error = (1..=steps).map(|n| (still.gain[n - 1] - closed_form_q0(n).0).abs()).fold(0.0, f64::max);
    let (k_inf, p_inf) = riccati_fixed_point(Q_FLOOR);
    let k_last = drift.gain[steps - 1];
    let p_last = drift.variance[steps - 1];
    // with Q = 0 the estimate is the prior-weighted mean of the readings
    let sum: f64 = readings.iter().sum();
    let weighted_mean = (X0 / P0 + sum / R) / (1.0 / P0 + steps as f64 / R);

    let mut checks = Table::new(&["check", "filter", "closed form", "|difference|"]);
    checks.row([
        "Q=0: max |K_n - P_n/R| over all steps".to_string(),
        String::new(),
        String::new(),
        format!("{q0_error:.2e}"),
    ]);
    checks.row([
        format!("Q=0: estimate after {steps} readings"),
        format!("{:.6}", still.estimate[steps - 1]),
        format!("{weighted_mean:.6}"),
        format!("{:.2e}", (still.estimate[steps - 1] - weighted_mean).abs()),
    ]);
    checks.row([
        "Q=0.01: gain floor K∞".to_string(),
        format!("{k_last:.6}"),
        format!("{k_inf:.6}"),
        format!("{:.2e}", (k_last - k_inf).abs()),
    ]);
    checks.row([
        "Q=0.01: variance floor P∞".to_string(),
        format!("{p_last:.6}"),
        format!("{p_inf:.6}"),
        format!("{:.2e}", (p_last - p_inf).abs()),
    ]);
    out.table(&checks);
    out.line(format!(
        "With Q = 0 the gain falls as 1/n and the filter stops listening (K = {:.4} at step {steps}); \
         with Q = {Q_FLOOR} it settles on K∞ = {k_inf:.4} and keeps tracking.",
        still.gain[steps - 1]
    ));
    out.line("");

    let step = |i: usize| (i + 1) as f64;
    let estimate = Plot::new("Battery voltage: readings, truth and the KF estimate")
        .x_label("step")
        .y_label("voltage [V]")
        .points("readings (σ = 2 V)", GRAY, readings.iter().enumerate().map(|(i, &z)| (step(i), z)))
        .sigma_band("±2σ, Q = 0", BLUE, 2.0, (0..steps).map(|i| (step(i), still.estimate[i], still.variance[i].sqrt())))
        .line("truth", BLACK, [(1.0, TRUE_VOLTAGE), (steps as f64, TRUE_VOLTAGE)])
        .line("estimate, Q = 0", BLUE, still.estimate.iter().enumerate().map(|(i, &x)| (step(i), x)))
        .line(
            &format!("estimate, Q = {Q_FLOOR}"),
            ORANGE,
            drift.estimate.iter().enumerate().map(|(i, &x)| (step(i), x)),
        )
        .save("battery_estimate")?;
    let gain = Plot::new("Kalman gain per step")
        .x_label("step")
        .y_label("gain K (log scale)")
        .log_y()
        .line("K, Q = 0", BLUE, still.gain.iter().enumerate().map(|(i, &k)| (step(i), k)))
        .dashed("closed form P_n / R", BLACK, (1..=steps).map(|n| (n as f64, closed_form_q0(n).0)))
        .line(&format!("K, Q = {Q_FLOOR}"), ORANGE, drift.gain.iter().enumerate().map(|(i, &k)| (step(i), k)))
        .dashed("Riccati fixed point K∞", GRAY, [(1.0, k_inf), (steps as f64, k_inf)])
        .save("battery_gain")?;
    out.plots = vec![estimate, gain];

    out.headline = format!(
        "K(Q=0) {:.4} at step {steps}, closed form {:.4}; K(Q={Q_FLOOR}) floor {k_last:.4}, Riccati {k_inf:.4}",
        still.gain[steps - 1],
        closed_form_q0(steps).0
    );
    Ok(out)
}
