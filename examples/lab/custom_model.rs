//! Tutorial: a model of your own, from scratch, under the EKF and the UKF.
//!
//! The world: a damped pendulum swinging wide. The sensor: a camera that
//! sees only how far the bob is to the side of the pivot, `x = L sin θ` —
//! so it cannot tell θ from π - θ, and near θ = ±90° it hardly sees θ move.
//! Read this file top to bottom: steps 1 to 3 are the whole model (a few
//! dozen lines), step 4 runs it, step 5 checks it.

use crate::report::{Report, Table, mean, rms};
use crate::svg::{BLACK, BLUE, GRAY, ORANGE, Plot};
use estim::prelude::*;
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};
use std::error::Error;

// ---------------------------------------------------------------------------
// Step 1: the state.
//
// A plain struct, generic over its scalar `T`. `#[derive(State)]` makes it a
// state space: it counts the degrees of freedom (2), knows that `theta` is an
// angle (so `⊞` and `⊟` wrap it to [-π, π) — the filter never sees a
// residual of 2π), names the fields for the covariance
// (`Pendulum::<f64>::THETA` is the index range of θ) and lets the framework
// run the same struct over f64 (simulation, UKF sigma points) and over dual
// numbers (the EKF's Jacobians).
// ---------------------------------------------------------------------------

/// The pendulum's angle from straight down and its angular rate.
#[derive(State, Clone, Copy, Debug, PartialEq)]
pub struct Pendulum<T> {
    /// Angle from the vertical, radians (wrapped).
    #[angle]
    pub theta: T,
    /// Angular rate, rad/s.
    pub omega: T,
}

// ---------------------------------------------------------------------------
// Step 2: how it moves.
//
// `predict` is ordinary Rust over `T: Real`. Write constants on the right of
// an operator (`x * 2.0`, not `2.0 * x`): the scalar is generic. There is no
// Jacobian to write; the EKF derives F from this very function by forward-
// mode automatic differentiation.
// ---------------------------------------------------------------------------

const G: f64 = 9.81;

/// A damped pendulum, stepped by semi-implicit Euler (rate first, then angle
/// with the new rate: it keeps the energy of an undamped swing bounded).
pub struct Swing {
    /// Length of the rod, metres.
    pub length: f64,
    /// Viscous damping, 1/s.
    pub damping: f64,
    /// Std of the unmodelled angular acceleration (air, a shaky pivot), rad/s².
    pub accel_std: f64,
}

impl Process for Swing {
    type State = Pendulum<f64>;
    type Input = (); // nothing drives it

    fn predict<T: Real>(&self, x: &Pendulum<T>, _u: &(), dt: f64) -> Pendulum<T> {
        let alpha = -x.theta.sin() * (G / self.length) - x.omega * self.damping;
        let omega = x.omega + alpha * dt;
        Pendulum { theta: x.theta + omega * dt, omega }
    }

    /// White angular acceleration of std σ over a step of `dt`:
    /// `Q = σ² [[dt³/3, dt²/2], [dt²/2, dt]]`.
    fn noise(&self, _x: &Pendulum<f64>, _u: &(), dt: f64) -> Cov<Pendulum<f64>> {
        let q = self.accel_std * self.accel_std;
        Matrix2::new(dt.powi(3) / 3.0, dt * dt / 2.0, dt * dt / 2.0, dt) * q
    }
}

// ---------------------------------------------------------------------------
// Step 3: what the sensor sees.
//
// `measure` is `h(x)`, again generic over the scalar; `noise` is `R`. The
// output here is a single number, so `Output = f64` and `R` is 1 x 1. A
// measurement with named fields would be another `#[derive(State)]` struct.
// ---------------------------------------------------------------------------

/// A camera looking at the bob from the front: it reads the bob's
/// horizontal offset from the pivot.
pub struct BobCamera {
    /// Length of the rod, metres.
    pub length: f64,
    /// Reading noise std, metres.
    pub std: f64,
}

impl Measurement<Pendulum<f64>> for BobCamera {
    type Output = f64;

    fn measure<T: Real>(&self, x: &Pendulum<T>) -> T {
        x.theta.sin() * self.length
    }

    fn noise(&self, _x: &Pendulum<f64>) -> Cov<f64> {
        cov_from_std::<f64>(&self.std)
    }
}

// That is the whole model. Everything below uses it.

// ---------------------------------------------------------------------------
// Step 4: run it.
//
// The filter loop is written once, for any back-end `F` that can predict
// with `Swing` and fuse `BobCamera` readings. Which back-end runs is decided
// by one line, where the filter is built (see `run_backend`).
// ---------------------------------------------------------------------------

/// The RNG seed of the first run; Monte-Carlo run `i` uses `SEED + i`.
pub const SEED: u64 = 42;
const DT: f64 = 0.02;
const DURATION: f64 = 12.0;
/// The first seconds, while the filters find the swing.
const SETTLE: f64 = 2.0;

/// What a filter made of one simulated swing, step by step.
struct Estimates {
    states: Vec<Pendulum<f64>>,
    std: Vec<Pendulum<f64>>,
    nis: Vec<f64>,
}

fn filter_loop<F>(mut f: F, swing: &Swing, camera: &BobCamera, readings: &[f64]) -> Result<Estimates, Box<dyn Error>>
where
    F: Predict<Swing> + Update<BobCamera>,
{
    let mut out = Estimates {
        states: Vec::with_capacity(readings.len()),
        std: Vec::with_capacity(readings.len()),
        nis: Vec::with_capacity(readings.len()),
    };
    for z in readings {
        f.predict(swing, &(), DT)?; // EKF: F derived by autodiff; UKF: sigma points
        let report = f.update(camera, z)?; // the innovation report of this reading
        out.nis.push(report.nis);
        out.states.push(*f.state());
        out.std.push(f.std_dev()); // standard deviations by field: .theta, .omega
    }
    Ok(out)
}

#[derive(Clone, Copy)]
enum Backend {
    Ekf,
    Ukf,
}

fn run_backend(
    backend: Backend,
    x0: Pendulum<f64>,
    p0: Cov<Pendulum<f64>>,
    swing: &Swing,
    camera: &BobCamera,
    readings: &[f64],
) -> Result<Estimates, Box<dyn Error>> {
    match backend {
        // the one line that changes between back-ends:
        Backend::Ekf => filter_loop(Ekf::new(x0, p0)?, swing, camera, readings),
        Backend::Ukf => filter_loop(Ukf::new(x0, p0, SigmaPoints::merwe(0.5, 2.0, 0.0))?, swing, camera, readings),
    }
}

/// A simulated swing: the true states and the camera's readings.
struct Simulated {
    truth: Vec<Pendulum<f64>>,
    readings: Vec<f64>,
}

/// Simulates a swing from `start`. The simulation is
/// the model itself, run in f64, with noise drawn from its own `Q` and `R`
/// and added on the manifold (`x ⊞ w`, so θ stays wrapped).
fn simulate(seed: u64, swing: &Swing, camera: &BobCamera, start: Pendulum<f64>) -> Result<Simulated, Box<dyn Error>> {
    let mut rng = StdRng::seed_from_u64(seed);
    let std_normal = Normal::new(0.0, 1.0)?;
    let q = swing.noise(&start, &(), DT);
    let l = q.cholesky().ok_or("Q is not positive definite")?.l();
    let steps = (DURATION / DT).round() as usize;
    let mut truth = Vec::with_capacity(steps);
    let mut readings = Vec::with_capacity(steps);
    let mut x = start;
    for _ in 0..steps {
        let w = l * Vector2::new(std_normal.sample(&mut rng), std_normal.sample(&mut rng));
        x = swing.predict::<f64>(&x, &(), DT).oplus(&w);
        readings.push(camera.measure::<f64>(&x) + camera.std * std_normal.sample(&mut rng));
        truth.push(x);
    }
    Ok(Simulated { truth, readings })
}

/// Pooled errors of one back-end over the Monte-Carlo runs.
#[derive(Default)]
struct Pooled {
    theta_sq: Vec<f64>,
    omega_sq: Vec<f64>,
    nis: Vec<f64>,
    /// Runs whose final angle error exceeds 0.5 rad: the filter settled on
    /// the mirror swing (θ ↔ π - θ), which the camera cannot tell apart.
    lost: usize,
}

/// Runs the tutorial; `quick` runs fewer Monte-Carlo trials.
pub fn run(quick: bool) -> Result<Report, Box<dyn Error>> {
    let runs = if quick { 10 } else { 100 };
    let swing = Swing { length: 1.0, damping: 0.15, accel_std: 0.5 };
    let camera = BobCamera { length: 1.0, std: 0.05 };
    // released from 2.4 rad (past horizontal) at rest; the filter believes
    // 1.0 ± 1.0 rad and has no idea of the rate: it must find the swing
    let start = Pendulum { theta: 2.4, omega: 0.0 };
    let x0 = Pendulum { theta: 1.0, omega: 0.0 };
    let p0 = cov_from_std::<Pendulum<f64>>(&Pendulum { theta: 1.0, omega: 1.0 });

    let backends = [("EKF", Backend::Ekf), ("UKF", Backend::Ukf)];
    let mut pooled: Vec<Pooled> = backends.iter().map(|_| Pooled::default()).collect();
    let mut first = Vec::new();
    let mut first_truth = Vec::new();
    for r in 0..runs {
        let Simulated { truth, readings } = simulate(SEED + r as u64, &swing, &camera, start)?;
        for ((_, backend), stats) in backends.iter().zip(&mut pooled) {
            let est = run_backend(*backend, x0, p0, &swing, &camera, &readings)?;
            for (x, t) in est.states.iter().zip(&truth) {
                let e = t.ominus(x); // (wrapped dθ, dω)
                stats.theta_sq.push(e[0] * e[0]);
                stats.omega_sq.push(e[1] * e[1]);
            }
            stats.nis.extend(&est.nis);
            if let (Some(x), Some(t)) = (est.states.last(), truth.last()) {
                stats.lost += usize::from(t.ominus(x)[0].abs() > 0.5);
            }
            if r == 0 {
                first.push(est);
            }
        }
        if r == 0 {
            first_truth = truth;
        }
    }

    // ---------------------------------------------------------------------
    // Step 5: check it.
    //
    // The derived Jacobian can be held against one worked out by hand (a
    // model may also hand its own to the filter through
    // `Process::jacobian`; here it does not need to), and, in one call,
    // against central differences: the check to keep in a model's tests
    // (it catches a model whose derived F is silently wrong, such as one
    // that rotates with nalgebra's `from_scaled_axis` instead of `oplus`).
    // ---------------------------------------------------------------------
    let at = Pendulum { theta: 1.1, omega: -0.7 };
    let (_, derived) = estim::jacobian::derive_process(&swing, &at, &(), DT);
    let dw_dtheta = -(G / swing.length) * at.theta.cos() * DT;
    let dw_domega = 1.0 - swing.damping * DT;
    let by_hand = Matrix2::new(1.0 + DT * dw_dtheta, DT * dw_domega, dw_dtheta, dw_domega);
    let jacobian_gap = (derived - by_hand).amax();
    let numeric_check = estim::jacobian::check_process_jacobian(&swing, &at, &(), DT, 1e-6);

    let mut out = Report::new("custom_model");
    out.line(format!(
        "custom_model: a damped pendulum (L = {} m) released from θ = {} rad, seen as x = L sin θ (σ = {} m); \
         {runs} Monte-Carlo runs of {DURATION} s, seeds {SEED}..{}",
        swing.length,
        start.theta,
        camera.std,
        SEED + runs as u64 - 1
    ));
    out.line("");
    let steps = first_truth.len();
    let settle = (SETTLE / DT).round() as usize; // steps in the capture transient
    let mut table = Table::new(&[
        "back-end",
        &format!("θ RMSE, first {SETTLE} s"),
        "θ RMSE, after [rad]",
        "ω RMSE [rad/s]",
        "avg NIS (1)",
        "runs ending on the mirror swing",
    ]);
    let mut theta_rmse = Vec::new();
    let mut nis = Vec::new();
    for ((name, _), s) in backends.iter().zip(&pooled) {
        let t = mean(s.theta_sq.iter().copied()).sqrt();
        let part = |transient: bool| {
            let picked = s.theta_sq.iter().enumerate().filter(|(i, _)| (i % steps < settle) == transient);
            mean(picked.map(|(_, e)| *e)).sqrt()
        };
        let avg_nis = mean(s.nis.iter().copied());
        table.row([
            name.to_string(),
            format!("{:.4}", part(true)),
            format!("{:.4}", part(false)),
            format!("{:.4}", mean(s.omega_sq.iter().copied()).sqrt()),
            format!("{avg_nis:.3}"),
            format!("{} / {runs}", s.lost),
        ]);
        theta_rmse.push(t);
        nis.push(avg_nis);
    }
    out.table(&table);
    out.line(
        "At release the reading sin 2.4 = sin(π - 2.4) also fits the mirror angle 0.74 rad, nearer the prior \
         (1.0 ± 1.0): both filters start there, confident and wrong, until the swing's dynamics give the truth \
         away (about half a second in the first run, see the plot). That transient is the first 2 s RMSE and \
         the NIS above 1.",
    );
    out.line(format!(
        "derived F against the hand-written one at θ = {}, ω = {}: {} (largest difference {jacobian_gap:.1e})",
        at.theta,
        at.omega,
        agreement(jacobian_gap)
    ));
    out.line(format!(
        "check_process_jacobian against central differences: {}",
        match &numeric_check {
            Ok(()) => "agrees to 1e-6".to_string(),
            Err(e) => format!("{e}"),
        }
    ));
    out.line("");

    // the first run, plotted: angle and rate with the filters' ±2σ
    let time = |k: usize| (k + 1) as f64 * DT;
    let series = |v: &[Pendulum<f64>], f: fn(&Pendulum<f64>) -> f64| -> Vec<(f64, f64)> {
        v.iter().enumerate().map(|(k, x)| (time(k), f(x))).collect()
    };
    let band = |e: &Estimates, f: fn(&Pendulum<f64>) -> f64| -> Vec<(f64, f64, f64)> {
        e.states.iter().zip(&e.std).enumerate().map(|(k, (x, s))| (time(k), f(x), f(s))).collect()
    };
    let theta = |x: &Pendulum<f64>| x.theta;
    let omega = |x: &Pendulum<f64>| x.omega;
    let (ekf, ukf) = (&first[0], &first[1]);
    let angle = Plot::new("Pendulum angle (first run)")
        .x_label("time [s]")
        .y_label("θ [rad]")
        .sigma_band("EKF ±2σ", BLUE, 2.0, band(ekf, theta))
        .sigma_band("UKF ±2σ", ORANGE, 2.0, band(ukf, theta))
        .line("truth", BLACK, series(&first_truth, theta))
        .line("EKF", BLUE, series(&ekf.states, theta))
        .dashed("UKF", ORANGE, series(&ukf.states, theta));
    let rate = Plot::new("Angular rate, never measured (first run)")
        .x_label("time [s]")
        .y_label("ω [rad/s]")
        .sigma_band("EKF ±2σ", BLUE, 2.0, band(ekf, omega))
        .sigma_band("UKF ±2σ", ORANGE, 2.0, band(ukf, omega))
        .line("truth", BLACK, series(&first_truth, omega))
        .line("EKF", BLUE, series(&ekf.states, omega))
        .dashed("UKF", ORANGE, series(&ukf.states, omega));
    let error =
        Plot::new("Angle error, RMS over the runs").x_label("time [s]").y_label("|θ error| [rad] (log scale)").log_y();
    let rms_by_step = |s: &Pooled| -> Vec<(f64, f64)> {
        (0..steps).map(|k| (time(k), rms((0..runs).map(|r| s.theta_sq[r * steps + k].sqrt())))).collect()
    };
    let error = error.line("EKF", BLUE, rms_by_step(&pooled[0])).dashed("UKF", ORANGE, rms_by_step(&pooled[1])).dashed(
        "camera σ / L (for scale)",
        GRAY,
        [(time(0), camera.std / camera.length), (time(steps - 1), camera.std / camera.length)],
    );
    out.plots = vec![crate::svg::save_panels("custom_model", vec![angle, rate, error])?];

    out.headline = format!(
        "θ RMSE EKF {:.3} / UKF {:.3} rad, avg NIS {:.2} / {:.2}; derived F = hand-written F {}",
        theta_rmse[0],
        theta_rmse[1],
        nis[0],
        nis[1],
        agreement(jacobian_gap)
    );
    Ok(out)
}

/// How closely two Jacobians agree, in words.
fn agreement(gap: f64) -> String {
    if gap < f64::MIN_POSITIVE { "exactly".to_string() } else { format!("to {gap:.0e}") }
}
