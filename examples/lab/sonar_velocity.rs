//! The sonar: altitude measured, velocity inferred, under the linear KF.
//!
//! State `[z, ż]`, `F = [[1, dt], [0, 1]]`, `H = [1, 0]`, `Q = diag(1, 3)`,
//! `R = 10`, `x0 = [0, 20]`, `P0 = 5 I`, `dt = 0.02 s`: the seed's tuning.

use crate::report::{Report, Table, rms};
use crate::svg::{self, BLACK, BLUE, GRAY, GREEN, Plot};
use estim::nalgebra::{Matrix1, Matrix1x2, Vector1};
use estim::prelude::*;
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};
use std::error::Error;
use std::f64::consts::TAU;

/// The RNG seed: the same echoes on every run.
pub const SEED: u64 = 2;
const DT: f64 = 0.02;
const R: f64 = 10.0;

/// The true flight: climbing at 20 m/s, slowing, descending, climbing
/// again: `ż = 20 cos(2π t / 8)`.
fn truth(t: f64) -> (f64, f64) {
    let period = 8.0;
    let w = TAU / period;
    (20.0 / w * (w * t).sin(), 20.0 * (w * t).cos())
}

/// What one estimator got: altitude and velocity per step, with the
/// velocity's standard deviation when it has one.
struct Track {
    altitude: Vec<f64>,
    velocity: Vec<f64>,
    velocity_std: Vec<f64>,
}

fn kalman(q: Matrix2<f64>, echoes: &[f64]) -> Result<Track, Box<dyn Error>> {
    let model = LinearModel::without_control(Matrix2::new(1.0, DT, 0.0, 1.0), q)?;
    let sonar = LinearSensor::new(Matrix1x2::new(1.0, 0.0), Matrix1::new(R))?;
    let mut kf = Kf::new(Vector2::new(0.0, 20.0), Matrix2::identity() * 5.0)?;
    let mut track = Track {
        altitude: Vec::with_capacity(echoes.len()),
        velocity: Vec::with_capacity(echoes.len()),
        velocity_std: Vec::with_capacity(echoes.len()),
    };
    for &z in echoes {
        kf.predict(&model, &NO_INPUT, DT)?;
        kf.update(&sonar, &Vector1::new(z))?;
        track.altitude.push(kf.state()[0]);
        track.velocity.push(kf.state()[1]);
        track.velocity_std.push(kf.std_dev()[1]);
    }
    Ok(track)
}

/// Runs the sonar example; `quick` shortens the flight.
pub fn run(quick: bool) -> Result<Report, Box<dyn Error>> {
    let duration = if quick { 8.0 } else { 16.0 };
    let steps = (duration / DT).round() as usize;
    let times: Vec<f64> = (1..=steps).map(|k| k as f64 * DT).collect();
    let true_state: Vec<(f64, f64)> = times.iter().map(|&t| truth(t)).collect();

    let mut rng = StdRng::seed_from_u64(SEED);
    let noise = Normal::new(0.0, R.sqrt())?;
    let echoes: Vec<f64> = true_state.iter().map(|&(z, _)| z + noise.sample(&mut rng)).collect();

    // the seed's filter, and one whose Q is shaped by the model: white
    // acceleration of std σa over a step gives
    // Q = σa² [[dt⁴/4, dt³/2], [dt³/2, dt²]] (position and velocity noise
    // correlated, as a push moves both)
    let seed = kalman(Matrix2::new(1.0, 0.0, 0.0, 3.0), &echoes)?;
    // the flight's acceleration peaks at 20 · 2π/8 ≈ 15.7 m/s² but is far
    // from white: σa must be a few times that for the KF not to lag
    let sigma_a: f64 = 50.0;
    let q_white = Matrix2::new(DT.powi(4) / 4.0, DT.powi(3) / 2.0, DT.powi(3) / 2.0, DT * DT) * sigma_a.powi(2);
    let white = kalman(q_white, &echoes)?;

    // the naive velocity: difference two echoes, divide by dt
    let mut finite_difference = Vec::with_capacity(steps);
    let mut previous = 0.0; // x0's altitude
    for &z in &echoes {
        finite_difference.push((z - previous) / DT);
        previous = z;
    }

    let altitude_error = |a: &[f64]| rms(a.iter().zip(&true_state).map(|(x, t)| x - t.0));
    let velocity_error = |v: &[f64]| rms(v.iter().zip(&true_state).map(|(x, t)| x - t.1));
    let coverage = |tr: &Track| {
        let inside = tr
            .velocity
            .iter()
            .zip(&tr.velocity_std)
            .zip(&true_state)
            .filter(|((v, s), t)| (*v - t.1).abs() <= 2.0 * *s)
            .count();
        format!("{:.0} %", 100.0 * inside as f64 / steps as f64)
    };

    let mut out = Report::new("sonar_velocity");
    out.line(format!("sonar_velocity: {steps} echoes at dt = {DT} s, noise std √10 = {:.2} m; seed {SEED}", R.sqrt()));
    out.line("");
    let mut table = Table::new(&["estimator", "altitude RMSE [m]", "velocity RMSE [m/s]", "truth within ±2σ"]);
    table.row([
        "raw echoes / finite differences Δz/dt".to_string(),
        format!("{:.3}", altitude_error(&echoes)),
        format!("{:.2}", velocity_error(&finite_difference)),
        "-".to_string(),
    ]);
    table.row([
        "KF, the seed's Q = diag(1, 3)".to_string(),
        format!("{:.3}", altitude_error(&seed.altitude)),
        format!("{:.2}", velocity_error(&seed.velocity)),
        coverage(&seed),
    ]);
    table.row([
        format!("KF, white-acceleration Q (σa = {sigma_a} m/s²)"),
        format!("{:.3}", altitude_error(&white.altitude)),
        format!("{:.2}", velocity_error(&white.velocity)),
        coverage(&white),
    ]);
    out.table(&table);
    out.line(format!(
        "Differencing two echoes {DT} s apart multiplies their noise by √2/dt ≈ {:.0} m/s; the KF never \
         sees the velocity and still recovers it {:.0}x better.",
        (2.0 * R).sqrt() / DT,
        velocity_error(&finite_difference) / velocity_error(&seed.velocity)
    ));
    out.line("");

    let at = |values: &[f64]| -> Vec<(f64, f64)> { times.iter().copied().zip(values.iter().copied()).collect() };
    let true_altitude: Vec<f64> = true_state.iter().map(|s| s.0).collect();
    let true_velocity: Vec<f64> = true_state.iter().map(|s| s.1).collect();
    let altitude = Plot::new("Altitude: sonar echoes and the KF")
        .x_label("time [s]")
        .y_label("altitude [m]")
        .points("echoes (σ = 3.2 m)", GRAY, at(&echoes))
        .line("truth", BLACK, at(&true_altitude))
        .line("KF, seed's Q", BLUE, at(&seed.altitude));
    let velocity = Plot::new("Velocity, never measured: KF against finite differences")
        .x_label("time [s]")
        .y_label("velocity [m/s]")
        .y_range(-60.0, 85.0)
        .points("finite differences Δz/dt (clipped to the axes)", GRAY, at(&finite_difference))
        .sigma_band("KF ±2σ", BLUE, 2.0, (0..steps).map(|i| (times[i], seed.velocity[i], seed.velocity_std[i])))
        .line("truth", BLACK, at(&true_velocity))
        .line("KF, seed's Q", BLUE, at(&seed.velocity))
        .line("KF, white-acceleration Q", GREEN, at(&white.velocity));
    let raw = Plot::new("Finite differences at full scale")
        .x_label("time [s]")
        .y_label("velocity [m/s]")
        .points("finite differences Δz/dt", GRAY, at(&finite_difference))
        .line("truth", BLACK, at(&true_velocity));
    out.plots = vec![svg::save_panels("sonar_velocity", vec![altitude, velocity, raw])?];

    out.headline = format!(
        "velocity from position only: KF RMSE {:.2} m/s, finite differences {:.0} m/s",
        velocity_error(&seed.velocity),
        velocity_error(&finite_difference)
    );
    Ok(out)
}
