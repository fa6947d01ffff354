//! 3-D attitude and gyro bias from a gyro, an accelerometer and a
//! magnetometer: the error-state filter against the UKF and the EKF, over
//! Monte-Carlo runs of `estim::attitude::Simulator`.

use crate::report::{Report, Table};
use crate::svg::{self, BLUE, GRAY, GREEN, ORANGE, Plot, RED};
use estim::Belief;
use estim::attitude::{Attitude, Simulator, VectorSensor};
use estim::evaluate::Scorecard;
use estim::jacobian::Derived;
use estim::prelude::*;
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};
use std::error::Error;
use std::time::Instant;

/// Run `i` of the Monte-Carlo set draws from seed `SEED + i`.
pub const SEED: u64 = 2017;
/// 30 s at 100 Hz, accelerometer and magnetometer at 10 Hz.
const STEPS: usize = 3000;

/// The initial uncertainty of a coarse alignment (about 2.3° per axis, a
/// bias within 0.6°/s), and of a cold start (17°, 3°/s).
const WARM: (f64, f64) = (0.04, 0.01);
const COLD: (f64, f64) = (0.3, 0.05);

fn p0((attitude, bias): (f64, f64)) -> Matrix6<f64> {
    Matrix6::from_diagonal(&Vector6::new(
        attitude.powi(2),
        attitude.powi(2),
        attitude.powi(2),
        bias.powi(2),
        bias.powi(2),
        bias.powi(2),
    ))
}

/// One back-end's loop over a run: predict at the gyro rate, fuse the
/// accelerometer and the magnetometer when they read. Written once for any
/// back-end and any pair of models (analytic or derived Jacobians).
struct Method {
    name: &'static str,
    run: Runner,
}

/// Runs one method over a run's readings from `(x0, P0)`, into a log.
type Runner = fn(&[Readings], &Simulator, Attitude<f64>, Matrix6<f64>, &mut Log) -> Result<(), estim::Error>;

/// A Monte-Carlo set's scores, the first run's logs and its readings.
type Scored = (Scorecard<Attitude<f64>>, Vec<Log>, Vec<Readings>);

type Readings = estim::attitude::Readings;

/// What a run produced, for scoring and plotting.
#[derive(Default)]
struct Log {
    beliefs: Vec<(usize, Belief<Attitude<f64>>)>,
    nis: Vec<Innovation<Vector3<f64>, Attitude<f64>>>,
    seconds: f64,
}

fn drive<F, P, M>(
    mut f: F,
    gyro: &P,
    accel: &M,
    mag: &M,
    readings: &[Readings],
    dt: f64,
    log: &mut Log,
) -> Result<(), estim::Error>
where
    F: Predict<P> + Update<M> + Estimator<State = Attitude<f64>>,
    P: Process<State = Attitude<f64>, Input = Vector3<f64>>,
    M: Measurement<Attitude<f64>, Output = Vector3<f64>>,
{
    let started = Instant::now();
    for (k, r) in readings.iter().enumerate() {
        f.predict(gyro, &r.gyro, dt)?;
        if let (Some(a), Some(m)) = (r.accel, r.mag) {
            log.nis.push(f.update(accel, &a)?);
            log.nis.push(f.update(mag, &m)?);
            log.beliefs.push((k, f.belief().clone()));
        }
    }
    log.seconds += started.elapsed().as_secs_f64();
    Ok(())
}

const METHODS: [Method; 5] = [
    Method {
        name: "ESKF (analytic)",
        run: |r, sim, x0, p0, log| drive(Eskf::new(x0, p0)?, &sim.gyro, &sim.accel, &sim.mag, r, sim.dt, log),
    },
    Method {
        name: "ESKF (derived)",
        run: |r, sim, x0, p0, log| {
            let (g, a, m) = (Derived(sim.gyro), Derived(sim.accel), Derived(sim.mag));
            drive(Eskf::new(x0, p0)?, &g, &a, &m, r, sim.dt, log)
        },
    },
    Method {
        name: "EKF (no reset)",
        run: |r, sim, x0, p0, log| drive(Ekf::new(x0, p0)?, &sim.gyro, &sim.accel, &sim.mag, r, sim.dt, log),
    },
    Method {
        name: "UKF (Merwe α=1)",
        run: |r, sim, x0, p0, log| {
            let f = Ukf::new(x0, p0, SigmaPoints::merwe(1.0, 2.0, 0.0))?;
            drive(f, &sim.gyro, &sim.accel, &sim.mag, r, sim.dt, log)
        },
    },
    Method {
        name: "gyro only",
        run: |r, sim, x0, p0, log| {
            // the same ESKF with sensors so noisy they carry nothing: the
            // attitude drifts with the gyro's bias
            let deaf_accel = VectorSensor::new(sim.accel.reference, 1e6);
            let deaf_mag = VectorSensor::new(sim.mag.reference, 1e6);
            drive(Eskf::new(x0, p0)?, &sim.gyro, &deaf_accel, &deaf_mag, r, sim.dt, log)
        },
    },
];

/// A simulated run: the filters' start, and every step's readings.
fn simulate(seed: u64, start: (f64, f64)) -> (Simulator, Attitude<f64>, Vec<Readings>) {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut normal = || -> f64 { StandardNormal.sample(&mut rng) };
    let x0 = Attitude { orientation: UnitQuaternion::identity(), gyro_bias: Vector3::zeros() };
    // the truth is a draw from the filters' prior around their start
    let chol = p0(start).cholesky().map(|c| c.l()).unwrap_or_else(Matrix6::identity);
    let truth = x0.oplus(&(chol * Vector6::from_fn(|_, _| normal())));
    let mut sim = Simulator::consumer(truth);
    let readings = (0..STEPS).map(|_| sim.step(&mut normal)).collect();
    (sim, x0, readings)
}

/// Scores every method over `runs` runs from `start`; returns the table and
/// the first run's logs.
fn monte_carlo(runs: usize, start: (f64, f64)) -> Result<Scored, Box<dyn Error>> {
    let names: Vec<&str> = METHODS.iter().map(|m| m.name).collect();
    let mut card = Scorecard::new(&names);
    let mut first = Vec::new();
    let mut first_readings = Vec::new();
    for run in 0..runs {
        let (sim, x0, readings) = simulate(SEED + run as u64, start);
        for (i, m) in METHODS.iter().enumerate() {
            let mut log = Log::default();
            if (m.run)(&readings, &sim, x0, p0(start), &mut log).is_err() {
                card.failure(i);
                continue;
            }
            for (step, (k, b)) in log.beliefs.iter().enumerate() {
                card.estimate(i, step, &readings[*k].truth, b)?;
            }
            for report in &log.nis {
                card.innovation(i, report);
            }
            card.time(i, std::time::Duration::from_secs_f64(log.seconds), readings.len());
            if run == 0 {
                first.push(log);
            }
        }
        if run == 0 {
            first_readings = readings;
        }
    }
    Ok((card, first, first_readings))
}

/// Runs the example; `quick` uses 20 Monte-Carlo runs instead of 100.
pub fn run(quick: bool) -> Result<Report, Box<dyn Error>> {
    let runs = if quick { 20 } else { 100 };
    let mut out = Report::new("attitude_eskf");
    out.line(format!(
        "3-D attitude + gyro bias, {runs} Monte-Carlo runs of {:.0} s (gyro 100 Hz, accelerometer and \
         magnetometer 10 Hz). NEES band: 95 % for the average of {runs} runs of a 6-DOF state.",
        STEPS as f64 * 0.01
    ));
    out.line("");
    let (warm, first, readings) = monte_carlo(runs, WARM)?;
    out.line("Coarse alignment (2.3°, 0.6°/s):");
    out.line(warm.table(0.95)?);
    let (cold, _, _) = monte_carlo(runs, COLD)?;
    out.line("Cold start (17°, 3°/s): where the reset and the sigma points differ from the plain EKF:");
    out.line(cold.table(0.95)?);
    let w = warm.summary(0.95)?;
    let c = cold.summary(0.95)?;
    let mut table = Table::new(&["method", "attitude RMSE [deg]", "bias RMSE [deg/s]", "NEES warm", "NEES cold"]);
    for (a, b) in w.iter().zip(&c) {
        table.row([
            a.name.clone(),
            format!("{:.3}", a.rmse[0].1.to_degrees()),
            format!("{:.3}", a.rmse[1].1.to_degrees()),
            format!("{:.2}", a.nees.map_or(f64::NAN, |n| n.value)),
            format!("{:.2}", b.nees.map_or(f64::NAN, |n| n.value)),
        ]);
    }
    out.table(&table);

    // the first run: attitude error per axis with the ESKF's ±3σ, and the
    // bias estimate against the truth
    let eskf = &first[0];
    let ukf = &first[3];
    let t = |k: usize| (k + 1) as f64 * 0.01;
    let error = |log: &Log, axis: usize| -> Vec<(f64, f64)> {
        log.beliefs.iter().map(|(k, b)| (t(*k), readings[*k].truth.ominus(b.state())[axis].to_degrees())).collect()
    };
    let mut panels = Vec::new();
    for (axis, name) in ["x (roll)", "y (pitch)", "z (yaw)"].iter().enumerate() {
        let band = eskf.beliefs.iter().map(|(k, b)| (t(*k), 0.0, b.covariance()[(axis, axis)].sqrt().to_degrees()));
        panels.push(
            Plot::new(&format!("Attitude error about body {name}, first run"))
                .x_label("time [s]")
                .y_label("error [deg]")
                .sigma_band("ESKF ±3σ", GRAY, 3.0, band)
                .line("ESKF", BLUE, error(eskf, axis))
                .dashed("UKF", ORANGE, error(ukf, axis)),
        );
    }
    let mut bias =
        Plot::new("Gyro bias: truth and ESKF estimate, first run").x_label("time [s]").y_label("bias [deg/s]");
    for (axis, colour) in [(0, RED), (1, GREEN), (2, BLUE)] {
        let name = ["x", "y", "z"][axis];
        bias = bias
            .line(
                &format!("truth {name}"),
                colour,
                readings.iter().enumerate().map(|(k, r)| (t(k), r.truth.gyro_bias[axis].to_degrees())),
            )
            .dashed(
                &format!("ESKF {name}"),
                colour,
                eskf.beliefs.iter().map(|(k, b)| (t(*k), b.state().gyro_bias[axis].to_degrees())),
            );
    }
    panels.push(bias);
    out.plots.push(svg::save_panels("attitude_eskf", panels)?);

    let gyro_only = &w[4];
    out.headline = format!(
        "attitude RMSE {:.3}° (ESKF), {:.3}° (UKF), {:.1}° gyro only; ESKF NEES {:.2} in [{:.2}, {:.2}]",
        w[0].rmse[0].1.to_degrees(),
        w[3].rmse[0].1.to_degrees(),
        gyro_only.rmse[0].1.to_degrees(),
        w[0].nees.map_or(f64::NAN, |n| n.value),
        w[0].nees.map_or(f64::NAN, |n| n.low),
        w[0].nees.map_or(f64::NAN, |n| n.high),
    );
    Ok(out)
}
