//! Simulated flights through the whole INS (error-state filter, history for
//! the 110 ms late GPS, gates, output predictor) over Monte-Carlo runs: the
//! average NEES of the 23-DOF state lies in its 95 % chi-square band (the
//! closed form: N × mean NEES ~ χ²(23 N) for a consistent filter), and a
//! filter told an IMU ten times quieter than the simulated one fails it.

use crate::support;

use estim_core::evaluate::{MonteCarlo, Scorecard};
use estim_core::{Eskf, Estimator};
use estim_drone::sim::{Flight, ImuErrors, Sensors, Trajectory};
use estim_drone::sim::{GpsHandling, SensorModels};
use estim_drone::*;
use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};
use support::{drive, flight};

const RUNS: usize = 40;
const SECONDS: f64 = 30.0;

/// Runs the INS over a flight, scoring every 25 IMU samples (0.1 s) into
/// `card` as method `method`.
fn run(
    card: &mut Scorecard<NavState<f64>>,
    method: usize,
    process: Strapdown,
    start: NavState<f64>,
    f: &Flight,
    m: &SensorModels,
) -> Ins<Eskf<NavState<f64>>> {
    let mut ins = support::ins(process, start);
    drive(&mut ins, &f.imu, f, m, GpsHandling::default(), |k, ins| {
        if k % 25 == 24 {
            card.estimate(method, k / 25, &f.truth[k], ins.filter().belief()).unwrap();
        }
    });
    ins
}

#[test]
fn circle_flights_are_consistent() {
    let imu = ImuErrors::mems();
    let sensors = Sensors::default();
    let m = sensors.models();
    let trajectory = Trajectory::Circle { radius: 15.0, speed: 5.0 };
    let quiet =
        Strapdown { gyro_noise: imu.noise.gyro_noise / 10.0, accel_noise: imu.noise.accel_noise / 10.0, ..imu.noise };
    let rejected = AtomicUsize::new(0);
    // the runs on every core; the runner merges the cards in run order, so
    // the figures are those of a serial loop (each run's flight from its
    // own seed, not from the runner's generator)
    let card = MonteCarlo::new(RUNS, 0)
        .progress(false)
        .run(&["eskf", "eskf, IMU noise told 10x too small"], |r, _, card| {
            let (start, f) = flight(7000 + r as u64, &trajectory, &imu, &sensors, SECONDS);
            let ins = run(card, 0, imu.noise, start, &f, &m);
            rejected.fetch_add(Sensor::ALL.iter().map(|s| ins.counts().rejected(*s)).sum::<usize>(), Relaxed);
            run(card, 1, quiet, start, &f, &m);
            Ok::<(), ()>(())
        })
        .unwrap();
    let rejected = rejected.into_inner();
    println!("{}", card.table(0.95).unwrap());
    println!("rejected by the gates over all runs: {rejected}");
    let s = card.summary(0.95).unwrap();
    let every: Vec<String> = s[0].nees_by_step.iter().step_by(15).map(|v| format!("{v:.1}")).collect();
    println!("NEES every 1.5 s: {}", every.join(" "));
    let nees = s[0].nees.unwrap();
    assert!(nees.inside(), "mean NEES {:.2} outside [{:.2}, {:.2}]", nees.value, nees.low, nees.high);
    let (inside, steps) = s[0].steps_in_band;
    assert!(inside * 100 >= steps * 80, "only {inside}/{steps} steps in band");
    let over = s[1].nees.unwrap();
    assert!(over.value > over.high, "the overconfident filter passed: {:.2}", over.value);
}

/// With an airspeed sensor the wind becomes observable: on a 10 m/s circle
/// (the airspeed's direction sweeps all round, which is what separates the
/// wind from the ground speed), the wind's uncertainty falls far below its
/// 1 m/s prior and the estimate lies within 3 σ of the truth on every run.
#[test]
fn airspeed_makes_the_wind_observable() {
    let imu = ImuErrors::mems();
    let sensors = Sensors { airspeed: (10.0, 0.05, 0.3), ..Sensors::default() };
    let m = sensors.models();
    let trajectory = Trajectory::Circle { radius: 40.0, speed: 10.0 };
    for run in 0..5 {
        let (start, f) = flight(9100 + run, &trajectory, &imu, &sensors, 60.0);
        let mut ins = support::ins(imu.noise, start);
        drive(&mut ins, &f.imu, &f, &m, GpsHandling::default(), |_, _| {});
        let truth = f.truth.last().unwrap().wind;
        let estimate = ins.filter().state().wind;
        let p = ins.filter().covariance();
        let sigma = [p[(21, 21)].sqrt(), p[(22, 22)].sqrt()];
        println!("run {run}: wind {estimate:?} ± {sigma:?}, truth {truth:?}");
        for i in 0..2 {
            assert!(sigma[i] < 0.3, "wind σ {} did not fall from its 1 m/s prior", sigma[i]);
            assert!((estimate[i] - truth[i]).abs() < 3.0 * sigma[i], "wind {i}: {estimate:?} vs {truth:?}");
        }
        assert!(ins.counts().fused(Sensor::Airspeed) > 500);
    }
}
