//! The drone INS (23 DOF): one IMU prediction and each update, with the
//! Jacobians derived and with the analytic process Jacobian, in one run; and
//! a simulated hour is too long for a criterion loop, so the example
//! `drone_hour` times that instead.
//!
//! `cargo bench --bench drone`. Each iteration starts from the same belief.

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
    g.finish();
}

criterion_group!(benches, bench_drone);
criterion_main!(benches);
