//! Snapshots: a filter serialised with serde_json (`float_roundtrip` on),
//! restored, and run on beside the original continues bit for bit.
//!
//! The reference is the original filter itself: 50 steps, snapshot, then 50
//! more identical steps on both; every entry of the state and covariance is
//! compared through `to_bits()`, so a restore that lost even one ulp anywhere
//! fails (`one_ulp_is_detected` shows the comparison is that sharp).
#![deny(clippy::float_cmp)]

use crate::support::models;

use estim_core::sigma_points::SigmaPoints;
use estim_core::{
    Ekf, Estimator, Kf, LinearModel, LinearSensor, Measurement, NO_INPUT, Predict, Process, Space, UdEkf, Ukf, Update,
};
use models::{Accelerometer, BobSensor, Gyro, Pendulum};
use nalgebra::{Matrix1, Matrix1x2, Matrix2, Matrix3, UnitQuaternion, Vector1, Vector2, Vector3};
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};
use serde::Serialize;
use serde::de::DeserializeOwned;

const DT: f64 = 0.05;
const HALF: usize = 50;

fn bits<'a>(values: impl IntoIterator<Item = &'a f64>) -> Vec<u64> {
    values.into_iter().map(|v| v.to_bits()).collect()
}

fn round_trip<F: Serialize + DeserializeOwned>(f: &F) -> F {
    let json = serde_json::to_string(f).expect("serialise");
    serde_json::from_str(&json).expect("deserialise")
}

/// Inputs and measurements of a simulated pendulum (seeded noise).
fn pendulum_run(steps: usize) -> Vec<(f64, Vector2<f64>)> {
    let (model, sensor) = (Pendulum::new(), BobSensor::new());
    let mut rng = StdRng::seed_from_u64(7);
    let pos = Normal::new(0.0, sensor.position_std).unwrap();
    let vel = Normal::new(0.0, sensor.velocity_std).unwrap();
    let mut x = Vector2::new(0.8, 0.0);
    (0..steps)
        .map(|k| {
            let u = 0.5 * (0.1 * k as f64).sin();
            x = model.predict::<f64>(&x, &u, DT);
            let z = sensor.measure::<f64>(&x) + Vector2::new(pos.sample(&mut rng), vel.sample(&mut rng));
            (u, z)
        })
        .collect()
}

fn pendulum_steps<F>(f: &mut F, run: &[(f64, Vector2<f64>)])
where
    F: Predict<Pendulum> + Update<BobSensor>,
{
    let (model, sensor) = (Pendulum::new(), BobSensor::new());
    for (u, z) in run {
        f.predict(&model, u, DT).unwrap();
        assert!(f.update(&sensor, z).unwrap().accepted);
    }
}

/// Whether two filters on a vector state hold the same bits.
fn same_bits<F: Estimator<State = Vector2<f64>>>(a: &F, b: &F) -> bool {
    bits(a.state().iter()) == bits(b.state().iter()) && bits(a.covariance().iter()) == bits(b.covariance().iter())
}

/// 50 steps, snapshot, 50 more on original and restored: bit-for-bit equal
/// after every one of them (a filter forgets its prior, so the last step
/// alone could hide an early difference).
fn check_pendulum<F>(mut f: F)
where
    F: Predict<Pendulum> + Update<BobSensor> + Serialize + DeserializeOwned,
    F: Estimator<State = Vector2<f64>>,
{
    let run = pendulum_run(2 * HALF);
    pendulum_steps(&mut f, &run[..HALF]);
    let mut restored = round_trip(&f);
    assert!(same_bits(&restored, &f), "restored filter differs");

    let at_snapshot = *f.state();
    for (k, step) in run[HALF..].chunks(1).enumerate() {
        pendulum_steps(&mut f, step);
        pendulum_steps(&mut restored, step);
        assert!(same_bits(&restored, &f), "step {k} after the restore differs");
    }
    // the second half did move the filter: the equality is not of two frozen copies
    assert!((f.state() - at_snapshot).norm() > 1e-3);
}

#[test]
fn ekf_pendulum_continues_bit_for_bit() {
    let f = Ekf::new(Vector2::new(0.5, 0.0), Matrix2::identity() * 0.2).unwrap();
    check_pendulum(f);
}

/// The square-root back-end: its U-D factors travel in the snapshot, so
/// the restored filter's next steps start from the same factors, not from
/// a refactored `P`.
#[test]
fn ud_ekf_pendulum_continues_bit_for_bit() {
    let f = UdEkf::new(Vector2::new(0.5, 0.0), Matrix2::identity() * 0.2).unwrap();
    check_pendulum(f);
}

#[test]
fn ukf_merwe_pendulum_continues_bit_for_bit() {
    let f = Ukf::new(Vector2::new(0.5, 0.0), Matrix2::identity() * 0.2, SigmaPoints::merwe(0.5, 2.0, 0.0)).unwrap();
    check_pendulum(f);
}

#[test]
fn ukf_julier_pendulum_continues_bit_for_bit() {
    let f = Ukf::new(Vector2::new(0.5, 0.0), Matrix2::identity() * 0.2, SigmaPoints::julier(1.0)).unwrap();
    let restored = round_trip(&f);
    // the sigma-point parameters survive too
    assert_eq!(restored.sigma_points(), f.sigma_points());
    check_pendulum(f);
}

/// The comparison is sharp: a restored EKF whose estimate differs by one ulp
/// in one entry is caught at the first step after the restore, in either
/// direction. (The estimate, not P: the update contracts the variances, so a
/// one-ulp change in P can round away within a step, depending on how the
/// update rounds; a change in x reaches the next x through the residual.)
#[test]
fn one_ulp_is_detected() {
    let run = pendulum_run(HALF + 1);
    let mut f = Ekf::new(Vector2::new(0.5, 0.0), Matrix2::identity() * 0.2).unwrap();
    pendulum_steps(&mut f, &run[..HALF]);
    let restored = round_trip(&f);
    for (i, up) in [(0, true), (0, false), (1, true), (1, false)] {
        let mut f = f.clone();
        let mut restored = restored.clone();
        let mut x = *restored.state();
        let bits = x[i].to_bits();
        x[i] = f64::from_bits(if up { bits + 1 } else { bits - 1 });
        restored.reset(x, *restored.covariance()).unwrap();
        pendulum_steps(&mut f, &run[HALF..]);
        pendulum_steps(&mut restored, &run[HALF..]);
        assert!(!same_bits(&restored, &f), "a one-ulp change of x[{i}] must show");
    }
}

/// The linear KF on constant velocity with position readings.
#[test]
fn kf_continues_bit_for_bit() {
    let model = LinearModel::without_control(
        Matrix2::new(1.0, DT, 0.0, 1.0),
        Matrix2::new(DT.powi(3) / 3.0, DT.powi(2) / 2.0, DT.powi(2) / 2.0, DT) * 0.1,
    )
    .unwrap();
    let sensor = LinearSensor::new(Matrix1x2::new(1.0, 0.0), Matrix1::new(0.04)).unwrap();
    let mut rng = StdRng::seed_from_u64(11);
    let noise = Normal::new(0.0, 0.2).unwrap();
    let z: Vec<Vector1<f64>> =
        (0..2 * HALF).map(|k| Vector1::new(0.3 * k as f64 * DT + noise.sample(&mut rng))).collect();
    let steps = |f: &mut Kf<Vector2<f64>>, z: &[Vector1<f64>]| {
        for z in z {
            f.predict(&model, &NO_INPUT, DT).unwrap();
            f.update(&sensor, z).unwrap();
        }
    };

    let mut f = Kf::new(Vector2::zeros(), Matrix2::identity()).unwrap();
    steps(&mut f, &z[..HALF]);
    let mut restored = round_trip(&f);
    for (k, z) in z[HALF..].chunks(1).enumerate() {
        steps(&mut f, z);
        steps(&mut restored, z);
        assert!(same_bits(&restored, &f), "step {k} after the restore differs");
    }
}

/// Gyro readings (true rate plus noise) and accelerometer readings of
/// gravity in the body frame, from a simulated tumbling body.
fn attitude_run(steps: usize) -> Vec<(Vector3<f64>, Vector3<f64>)> {
    let acc = Accelerometer::new();
    let mut rng = StdRng::seed_from_u64(3);
    let gyro_noise = Normal::new(0.0, 0.01).unwrap();
    let acc_noise = Normal::new(0.0, acc.std).unwrap();
    let mut q = UnitQuaternion::from_euler_angles(0.2, -0.1, 0.5);
    (0..steps)
        .map(|k| {
            let t = k as f64 * DT;
            let w = Vector3::new(0.4 * t.sin(), 0.3, -0.2 * (0.5 * t).cos());
            q = q.oplus(&(w * DT));
            let measured_w = w + Vector3::from_fn(|_, _| gyro_noise.sample(&mut rng));
            let z = acc.measure::<f64>(&q) + Vector3::from_fn(|_, _| acc_noise.sample(&mut rng));
            (measured_w, z)
        })
        .collect()
}

fn attitude_steps<F>(f: &mut F, run: &[(Vector3<f64>, Vector3<f64>)])
where
    F: Predict<Gyro> + Update<Accelerometer>,
{
    let (gyro, acc) = (Gyro { rate_psd: 1e-4 }, Accelerometer::new());
    for (w, z) in run {
        f.predict(&gyro, w, DT).unwrap();
        f.update(&acc, z).unwrap();
    }
}

fn check_attitude<F>(mut f: F)
where
    F: Predict<Gyro> + Update<Accelerometer> + Serialize + DeserializeOwned,
    F: Estimator<State = UnitQuaternion<f64>>,
{
    let run = attitude_run(2 * HALF);
    attitude_steps(&mut f, &run[..HALF]);
    let mut restored = round_trip(&f);
    assert_eq!(bits(restored.state().coords.iter()), bits(f.state().coords.iter()));
    let at_snapshot = *f.state();
    for (k, step) in run[HALF..].chunks(1).enumerate() {
        attitude_steps(&mut f, step);
        attitude_steps(&mut restored, step);
        assert_eq!(bits(restored.state().coords.iter()), bits(f.state().coords.iter()), "step {k}");
        assert_eq!(bits(restored.covariance().iter()), bits(f.covariance().iter()), "step {k}");
    }
    assert!(f.state().angle_to(&at_snapshot) > 0.1);
}

#[test]
fn ekf_quaternion_continues_bit_for_bit() {
    let q0 = UnitQuaternion::from_euler_angles(0.1, 0.0, 0.4);
    check_attitude(Ekf::new(q0, Matrix3::identity() * 0.05).unwrap());
}

#[test]
fn ukf_quaternion_continues_bit_for_bit() {
    let q0 = UnitQuaternion::from_euler_angles(0.1, 0.0, 0.4);
    check_attitude(Ukf::new(q0, Matrix3::identity() * 0.05, SigmaPoints::merwe(0.5, 2.0, 0.0)).unwrap());
}
