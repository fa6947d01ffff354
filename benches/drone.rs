//! The drone INS (23 DOF): one IMU prediction and each update, with the
//! Jacobians derived and with the analytic process Jacobian, in one run;
//! and a whole simulated hour of 400 Hz IMU with GPS, baro and magnetometer
//! (the `drone_hour` example's flight) fused at PX4's delayed horizon, ten
//! samples of one hour each.
//!
//! Also the whole pipeline per IMU sample over a simulated minute, with the
//! filter at PX4's default 10 ms period and at every sample.
//!
//! `cargo bench --bench drone` (the hour alone: `-- hour`, about a minute;
//! the pipeline: `-- pipeline`).
//! Each iteration starts from the same belief.

use criterion::{Criterion, criterion_group, criterion_main};
use estim::drone::{Baro, GpsPosition, GpsVelocity, Imu, Magnetometer, NavState, Strapdown};
use estim::jacobian::Derived;
use estim::prelude::*;
use std::hint::black_box;

fn bench_drone(c: &mut Criterion) {
    let mut g = c.benchmark_group("drone-23");
    let x0 = NavState {
        velocity: Vector3::new(5.0, -1.0, 0.2),
        position: Vector3::new(10.0, 3.0, -20.0),
        ..NavState::at_rest(UnitQuaternion::from_euler_angles(0.1, -0.05, 0.8), Vector3::new(0.25, 0.0, 0.43))
    };
    let p0 = SMatrix::<f64, 23, 23>::from_diagonal(&SVector::<f64, 23>::from_fn(|i, _| 1e-3 * (1.0 + i as f64)));
    let start = Eskf::new(x0, p0).unwrap();
    let imu = Imu::from_rates(Vector3::new(0.1, -0.2, 0.3), Vector3::new(0.2, 0.1, -9.7), 1.0 / 400.0);
    let process = Strapdown::px4();
    let mut f = start.clone();
    g.bench_function("predict/analytic", |b| {
        b.iter(|| {
            f.clone_from(&start);
            f.predict(black_box(&process), black_box(&imu), 1.0 / 400.0).unwrap();
        })
    });
    let derived = Derived(process);
    g.bench_function("predict/derived", |b| {
        b.iter(|| {
            f.clone_from(&start);
            f.predict(black_box(&derived), black_box(&imu), 1.0 / 400.0).unwrap();
        })
    });
    let gps = GpsPosition::px4();
    let z3 = x0.position + Vector3::new(0.3, -0.2, 0.1);
    g.bench_function("update/gps-position-3", |b| {
        b.iter(|| {
            f.clone_from(&start);
            black_box(f.update(black_box(&gps), black_box(&z3)).unwrap().nis)
        })
    });
    let vel = GpsVelocity::px4();
    let v3 = x0.velocity + Vector3::new(0.1, 0.0, -0.1);
    g.bench_function("update/gps-velocity-3", |b| {
        b.iter(|| {
            f.clone_from(&start);
            black_box(f.update(black_box(&vel), black_box(&v3)).unwrap().nis)
        })
    });
    let baro = Baro::px4();
    g.bench_function("update/baro-1", |b| {
        b.iter(|| {
            f.clone_from(&start);
            black_box(f.update(black_box(&baro), black_box(&20.5)).unwrap().nis)
        })
    });
    let mag = Magnetometer::px4();
    let m3 = x0.attitude.inverse_transform_vector(&x0.mag_earth) + Vector3::new(0.01, 0.0, -0.01);
    g.bench_function("update/mag-3", |b| {
        b.iter(|| {
            f.clone_from(&start);
            black_box(f.update(black_box(&mag), black_box(&m3)).unwrap().nis)
        })
    });
    g.bench_function("clone-only", |b| {
        b.iter(|| {
            f.clone_from(&start);
            black_box(f.state().position.x)
        })
    });
    assert!(f.covariance().iter().all(|v| v.is_finite()));
    // the square-root option (issue 13) on the same belief: U-D factors,
    // Thornton's prediction, Bierman's scalar updates
    let start = UdEkf::new(x0, p0).unwrap();
    let mut f = start.clone();
    g.bench_function("ud-ekf/predict/analytic", |b| {
        b.iter(|| {
            f.clone_from(&start);
            f.predict(black_box(&process), black_box(&imu), 1.0 / 400.0).unwrap();
        })
    });
    g.bench_function("ud-ekf/update/gps-position-3", |b| {
        b.iter(|| {
            f.clone_from(&start);
            black_box(f.update(black_box(&gps), black_box(&z3)).unwrap().nis)
        })
    });
    assert!(f.covariance().iter().all(|v| v.is_finite()));
    g.finish();
}

/// A simulated flight of the aggressive figure-eight at 400 Hz (GPS 10 Hz
/// 110 ms late, baro and magnetometer 50 Hz), `seconds` long from `seed`:
/// its start, its readings, the prior's covariance and the sensor models.
fn flight(
    seconds: f64,
    seed: u64,
) -> (NavState<f64>, estim::drone::sim::Flight, SMatrix<f64, 23, 23>, estim::drone::sim::SensorModels) {
    use estim::drone::sim::{ImuErrors, Sensors, Trajectory, aligned_prior, monte_carlo_flight};
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};
    let sensors = Sensors { imu_rate: 400.0, ..Sensors::default() };
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut normal = || -> f64 { StandardNormal.sample(&mut rng) };
    let (start, flight) = monte_carlo_flight(
        &Trajectory::aggressive(),
        &ImuErrors::mems(),
        &sensors,
        &aligned_prior(),
        seconds,
        &mut normal,
    );
    (start, flight, estim::cov_from_std::<NavState<f64>>(&aligned_prior()), sensors.models())
}

/// The flight through the INS at PX4's delayed horizon (120 ms), the
/// filter at `period` (0: every sample), checked to have ended within
/// `tolerance` m of the truth (a run that went wrong must not pass for a
/// fast one).
fn fly(
    start: NavState<f64>,
    flight: &estim::drone::sim::Flight,
    p0: SMatrix<f64, 23, 23>,
    models: &estim::drone::sim::SensorModels,
    period: f64,
    tolerance: f64,
) -> usize {
    use estim::drone::sim::{GpsHandling, feed};
    let mut ins = estim::drone::Ins::delayed(Eskf::new(start, p0).unwrap(), Strapdown::px4(), 0.0, 0.12).unwrap();
    ins.set_filter_period(period).unwrap();
    feed(&mut ins, &flight.imu, flight, models, GpsHandling::default(), |_, _| {}).unwrap();
    let truth = flight.truth.last().unwrap();
    assert!((ins.output().position - truth.position).norm() < tolerance);
    ins.counts().fused(estim::drone::Sensor::GpsPosition)
}

/// The hour: simulated once (not timed), then fed whole per iteration.
fn bench_hour(c: &mut Criterion) {
    let (start, flight, p0, models) = flight(3600.0, 7);
    let mut g = c.benchmark_group("drone-23");
    g.sample_size(10);
    g.bench_function("hour-400hz/horizon", |b| b.iter(|| black_box(fly(start, &flight, p0, &models, 0.0, 5.0))));
    g.finish();
}

/// The whole pipeline per IMU sample, as PX4 EKF2's `update()` is timed:
/// a simulated minute of 400 Hz IMU with GPS (10 Hz, 110 ms late), baro and
/// magnetometer (50 Hz) at the delayed horizon (120 ms), the output
/// predictor at every sample; the filter at PX4's default period (10 ms,
/// the IMU down-sampled to 100 Hz) and at every sample. Criterion's
/// throughput gives the time per IMU sample.
fn bench_pipeline(c: &mut Criterion) {
    let (start, flight, p0, models) = flight(60.0, 11);
    let mut g = c.benchmark_group("drone-23/pipeline");
    g.sample_size(20);
    g.throughput(criterion::Throughput::Elements(flight.imu.len() as u64));
    for (name, period) in
        [("imu400-filter100-gps10-baro50-mag50/horizon", 0.01), ("imu400-filter400-gps10-baro50-mag50/horizon", 0.0)]
    {
        g.bench_function(name, |b| b.iter(|| black_box(fly(start, &flight, p0, &models, period, 2.0))));
    }
    g.finish();
}

criterion_group!(benches, bench_drone, bench_hour, bench_pipeline);
criterion_main!(benches);
