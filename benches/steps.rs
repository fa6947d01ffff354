//! Step time (predict + update) per back-end and model, and derived against
//! analytic Jacobians on the same model, in one run.
//!
//! `cargo bench --bench steps`. Every benchmark checks that its filter stayed
//! finite, so a blown-up covariance cannot pass for a fast update.

use criterion::{Criterion, criterion_group, criterion_main};
use estim::attitude::{Attitude, Simulator};
use estim::jacobian::Derived;
use estim::prelude::*;
use estim::robot::{Beacon, Pose, RangeBearing, Twist, Unicycle};
use std::hint::black_box;

/// The seed's sonar: dt = 0.02, Q = diag(1, 3), R = 10, x0 = (0, 20), P0 = 5 I.
fn sonar() -> (LinearModel<2, 0>, LinearSensor<2, 1>, Kf<Vector2<f64>>) {
    let model =
        LinearModel::without_control(Matrix2::new(1.0, 0.02, 0.0, 1.0), Matrix2::new(1.0, 0.0, 0.0, 3.0)).unwrap();
    let sensor = LinearSensor::new(SMatrix::<f64, 1, 2>::new(1.0, 0.0), SMatrix::<f64, 1, 1>::new(10.0)).unwrap();
    let kf = Kf::new(Vector2::new(0.0, 20.0), Matrix2::identity() * 5.0).unwrap();
    (model, sensor, kf)
}

/// The filterpy robot: unicycle at 0.1 s, four beacons, range and bearing.
fn robot() -> (Unicycle, [Beacon; 4], Pose<f64>, Matrix3<f64>) {
    let q = Matrix3::from_diagonal(&Vector3::new(0.002, 0.002, 0.0005));
    let r = Matrix2::new(0.01, 0.0, 0.0, 0.0004);
    let at = [(5.0, 5.0), (-5.0, 8.0), (0.0, -6.0), (10.0, -2.0)];
    let beacons = at.map(|(x, y)| Beacon::new(Vector2::new(x, y), r).unwrap());
    let p0 = Matrix3::from_diagonal(&Vector3::new(0.5, 0.5, 0.1));
    (Unicycle::with_step_noise(q).unwrap(), beacons, Pose::new(0.2, -0.1, 0.25), p0)
}

/// A measurement the robot at `x` would see of `b`, slightly off.
fn seen(b: &Beacon, x: &Pose<f64>) -> RangeBearing<f64> {
    let z = b.measure::<f64>(x);
    RangeBearing { range: z.range + 0.01, bearing: z.bearing - 0.002 }
}

fn bench_steps(c: &mut Criterion) {
    let mut g = c.benchmark_group("step");

    let (model, sensor, kf0) = sonar();
    let z = Vector1::new(0.5);
    // one step from the same prior each iteration, as in the robot benches
    // below: the steps are independent, so this is the cost of a step when
    // many filters run side by side (one per tracked object)
    let mut kf = kf0.clone();
    g.bench_function("kf/sonar-2", |b| {
        b.iter(|| {
            kf.clone_from(&kf0);
            kf.predict(black_box(&model), &NO_INPUT, 0.02).unwrap();
            let r = kf.update(black_box(&sensor), black_box(&z)).unwrap();
            black_box(r.nis)
        })
    });
    assert!(kf.covariance().iter().all(|v| v.is_finite()));
    // a running recursion: each step starts from the last one's result, so
    // this is the latency of the chain P -> S -> K -> P (one filter alone)
    let mut kf = kf0.clone();
    g.bench_function("kf/sonar-2/chained", |b| {
        b.iter(|| {
            kf.predict(black_box(&model), &NO_INPUT, 0.02).unwrap();
            let r = kf.update(black_box(&sensor), black_box(&z)).unwrap();
            black_box(r.nis)
        })
    });
    assert!(kf.covariance().iter().all(|v| v.is_finite()));

    let (unicycle, beacons, x0, p0) = robot();
    let twist = Twist { v: 1.0, w: 0.25 };
    let z: Vec<_> = beacons.iter().map(|b| seen(b, &x0)).collect();
    macro_rules! robot_step {
        ($name:expr, $filter:expr, $process:expr, $sensors:expr) => {{
            let start = $filter;
            let process = $process;
            let sensors = $sensors;
            let mut f = start.clone();
            let mut k = 0usize;
            g.bench_function($name, |b| {
                b.iter(|| {
                    // the same prior every step: the timing is of one step,
                    // not of a drifting run
                    f.clone_from(&start);
                    f.predict(black_box(&process), black_box(&twist), 0.1).unwrap();
                    let i = k % 4;
                    k += 1;
                    let r = f.update(black_box(&sensors[i]), black_box(&z[i])).unwrap();
                    black_box(r.nis)
                })
            });
            assert!(f.covariance().iter().all(|v| v.is_finite()) && f.state().is_finite());
        }};
    }
    robot_step!("ekf/robot-3/analytic", Ekf::new(x0, p0).unwrap(), unicycle, beacons);
    robot_step!("ekf/robot-3/derived", Ekf::new(x0, p0).unwrap(), Derived(unicycle), beacons.map(Derived));
    robot_step!("ud-ekf/robot-3/analytic", UdEkf::new(x0, p0).unwrap(), unicycle, beacons);
    robot_step!("ukf/robot-3", Ukf::new(x0, p0, SigmaPoints::merwe(0.5, 2.0, 0.0)).unwrap(), unicycle, beacons);

    // the attitude problem: one gyro prediction, then the accelerometer and
    // the magnetometer (a 10 Hz fusion step of estim::attitude's simulation)
    let x0 = Attitude { orientation: UnitQuaternion::from_euler_angles(0.1, -0.05, 0.8), gyro_bias: Vector3::zeros() };
    let sim = Simulator::consumer(x0);
    let p0 = Matrix6::identity() * 1e-3;
    let gyro_reading = Vector3::new(0.1, -0.2, 0.3);
    let a = sim.accel.measure_truth(&x0) + Vector3::new(0.01, -0.02, 0.0);
    let m = sim.mag.measure_truth(&x0) + Vector3::new(0.1, 0.0, -0.1);
    macro_rules! attitude_step {
        ($name:expr, $filter:expr, $gyro:expr, $accel:expr, $mag:expr) => {{
            let start = $filter;
            let (gyro, accel, mag) = ($gyro, $accel, $mag);
            let mut f = start.clone();
            g.bench_function($name, |b| {
                b.iter(|| {
                    f.clone_from(&start);
                    f.predict(black_box(&gyro), black_box(&gyro_reading), 0.01).unwrap();
                    f.update(black_box(&accel), black_box(&a)).unwrap();
                    let r = f.update(black_box(&mag), black_box(&m)).unwrap();
                    black_box(r.nis)
                })
            });
            assert!(f.covariance().iter().all(|v| v.is_finite()) && f.state().is_finite());
        }};
    }
    attitude_step!("eskf/attitude-6/analytic", Eskf::new(x0, p0).unwrap(), sim.gyro, sim.accel, sim.mag);
    attitude_step!(
        "eskf/attitude-6/derived",
        Eskf::new(x0, p0).unwrap(),
        Derived(sim.gyro),
        Derived(sim.accel),
        Derived(sim.mag)
    );
    attitude_step!("ekf/attitude-6/analytic", Ekf::new(x0, p0).unwrap(), sim.gyro, sim.accel, sim.mag);
    attitude_step!(
        "ukf/attitude-6",
        Ukf::new(x0, p0, SigmaPoints::merwe(1.0, 2.0, 0.0)).unwrap(),
        sim.gyro,
        sim.accel,
        sim.mag
    );
    g.finish();
}

criterion_group!(benches, bench_steps);
criterion_main!(benches);
