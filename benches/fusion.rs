//! robot_localization-style fusion: one 15-state prediction plus a wheel
//! odometry update (the step the issue sets under 1 µs), and an hour of a
//! dual-EKF setup (odom and map instances, 50 Hz IMU, 10 Hz wheels, 1 Hz GPS
//! through the navsat transform) replayed end to end.
//!
//! `cargo bench --bench fusion`. The benchmarks check that their filters
//! stayed finite.

use criterion::{Criterion, criterion_group, criterion_main};
use estim::prelude::*;
use estim::robot::fusion::{Body, Drive, FusionConfig, Omnidirectional, Reading, System, Var};
use estim_core::history::Fuse;
use std::hint::black_box;
use std::path::Path;

/// The dual example's wheel odometry reading: vx, vy, vz, vyaw (its
/// `odom0_config`), variances 1e-4.
fn odometry_reading() -> Reading {
    let mut measured = [false; 15];
    for v in [Var::Vx, Var::Vy, Var::Vz, Var::Vyaw] {
        measured[v.index()] = true;
    }
    let mut values = [0.0; 15];
    values[Var::Vx.index()] = 2.0;
    values[Var::Vyaw.index()] = 0.1;
    let cov = estim::robot::fusion::Matrix15::identity() * 1e-4;
    Reading::new(measured, values, cov, f64::INFINITY).unwrap()
}

fn bench_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("fusion");
    let motion = Omnidirectional::robot_localization();
    let mut x0 = Body::at_rest();
    x0.velocity = Vector3::new(2.0, 0.0, 0.0);
    x0.rate = Vector3::new(0.0, 0.0, 0.1);
    let reading = odometry_reading();
    // the steady state of 50 Hz prediction and odometry (10 s of it): a
    // fresh filter's large prior against R = 1e-4 takes the update's
    // factored Joseph form (R below 1e-3 of S), which a running filter does
    // not (estim_core's `r_lost`)
    let mut warm = Ekf::new(x0, estim::robot::fusion::Matrix15::identity() * 0.1).unwrap();
    for _ in 0..500 {
        warm.predict(&motion, &(), 0.02).unwrap();
        reading.fuse(&mut warm).unwrap();
    }
    let (x0, p0) = (*warm.state(), *warm.covariance());
    // the step itself, run on from the steady state (each iteration the
    // next 20 ms): no per-iteration reset of the 1.8 kB filter, which would
    // be a copy the step does not make
    let mut f = Ekf::new(x0, p0).unwrap();
    g.bench_function("ekf-15/predict+odometry-4", |b| {
        b.iter(|| {
            f.predict(black_box(&motion), &(), 0.02).unwrap();
            black_box(black_box(&reading).fuse(&mut f).unwrap().nis)
        })
    });
    assert!(f.covariance().iter().all(|v| v.is_finite()));
    // the two halves apart, each from the same steady state (so with the
    // reset's copy, about 35 ns, in both)
    let f0 = Ekf::new(x0, p0).unwrap();
    g.bench_function("ekf-15/predict", |b| {
        b.iter(|| {
            f.clone_from(&f0);
            f.predict(black_box(&motion), &(), 0.02).unwrap();
        })
    });
    g.bench_function("ekf-15/odometry-4", |b| {
        b.iter(|| {
            f.clone_from(&f0);
            black_box(black_box(&reading).fuse(&mut f).unwrap().nis)
        })
    });
    g.bench_function("ekf-15/reset", |b| {
        b.iter(|| {
            f.clone_from(black_box(&f0));
            black_box(&f);
        })
    });
    let mut e = Eskf::new(x0, p0).unwrap();
    g.bench_function("eskf-15/predict+odometry-4", |b| {
        b.iter(|| {
            e.predict(black_box(&motion), &(), 0.02).unwrap();
            black_box(black_box(&reading).fuse(&mut e).unwrap().nis)
        })
    });
    assert!(e.covariance().iter().all(|v| v.is_finite()));
    // the square-root option on the same step (issue 13): U-D factors,
    // Thornton's prediction and Bierman's scalar updates
    let mut u = UdEkf::new(x0, p0).unwrap();
    g.bench_function("ud-ekf-15/predict+odometry-4", |b| {
        b.iter(|| {
            u.predict(black_box(&motion), &(), 0.02).unwrap();
            black_box(black_box(&reading).fuse(&mut u).unwrap().nis)
        })
    });
    assert!(u.covariance().iter().all(|v| v.is_finite()));
    g.finish();
}

fn bench_hour(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("estim-models/robot/configs/robot_localization_dual_ekf_navsat.toml");
    let config = FusionConfig::read(&path).unwrap();
    let n = config.navsat.clone().unwrap();
    let drive = Drive {
        datum: (55.944831, -3.186998, 80.0),
        speed: 2.0,
        turn_rate: 0.02,
        heading: 0.7,
        declination_and_offset: n.magnetic_declination_radians + n.yaw_offset,
    };
    let messages = drive.messages(3600.0, 50, 10, 1);
    let mut g = c.benchmark_group("fusion");
    g.sample_size(10);
    // outputs at 30 Hz, the instances' frequency
    g.bench_function("dual-ekf/hour-imu50-wheels10-gps1-out30", |b| {
        b.iter(|| {
            let mut sys = System::new(&config).unwrap();
            let mut next = 0;
            for k in 1..=(3600 * 30) {
                let t = k as f64 / 30.0;
                while next < messages.len() && messages[next].0 <= t {
                    let (tm, topic, m) = &messages[next];
                    sys.push(topic, *tm, m.clone()).unwrap();
                    next += 1;
                }
                sys.advance(t).unwrap();
            }
            let e = sys.estimate("ekf_filter_node_map").unwrap();
            assert!(e.covariance.iter().all(|v| v.is_finite()));
            black_box(e.state.position)
        })
    });
    g.finish();
}

criterion_group!(benches, bench_step, bench_hour);
criterion_main!(benches);
