//! The 15-DOF strapdown INS and its GPS fix (`support/ins.rs`): Jacobians
//! three ways under proptest, derived by forward-mode autodiff, analytic
//! (derived on paper in the model's doc comments) and central finite
//! differences, plus a run of the EKF on both to show they drive the filter
//! identically.
//!
//! Derived and analytic are exact up to rounding, so they agree to 1e-10
//! relative; central differences (step 1e-6) are held to 1e-6.
#![deny(clippy::float_cmp)]

use crate::support::ins;

use approx::assert_relative_eq;
use estim_core::jacobian::{Derived, three_way_measurement, three_way_process};
use estim_core::{Ekf, Estimator, Measurement, Predict, Process, Space, Update};
use ins::{Gps, Imu, Nav, Strapdown, cruising, prior, turning};
use nalgebra::{SMatrix, UnitQuaternion, Vector3};
use proptest::array::uniform3;
use proptest::prelude::*;
use proptest::test_runner::{FileFailurePersistence, RngSeed};

/// Finite-difference step.
const STEP: f64 = 1e-6;

fn assert_derived_is_analytic<const R: usize, const C: usize>(
    derived: &SMatrix<f64, R, C>,
    analytic: &SMatrix<f64, R, C>,
) {
    assert_relative_eq!(*derived, *analytic, epsilon = 1e-12, max_relative = 1e-10);
}

fn assert_matches_finite_differences<const R: usize, const C: usize>(
    exact: &SMatrix<f64, R, C>,
    fd: &SMatrix<f64, R, C>,
) {
    assert_relative_eq!(*exact, *fd, epsilon = 1e-6, max_relative = 1e-6);
}

/// 64 cases per property from a fixed seed; failures are kept in
/// `proptest-regressions/ins.txt` and replayed first.
fn config() -> ProptestConfig {
    ProptestConfig {
        failure_persistence: Some(Box::new(FileFailurePersistence::Direct("proptest-regressions/ins.txt"))),
        rng_seed: RngSeed::Fixed(0x1a5),
        ..ProptestConfig::with_cases(64)
    }
}

fn vector(v: [f64; 3]) -> Vector3<f64> {
    Vector3::from(v)
}

prop_compose! {
    /// Any attitude, flight-envelope velocities and positions, and biases
    /// up to a few times what a MEMS IMU shows.
    fn any_state()(
        attitude in uniform3(-3.0..3.0f64),
        velocity in uniform3(-50.0..50.0f64),
        position in uniform3(-1e3..1e3f64),
        gyro_bias in uniform3(-0.05..0.05f64),
        accel_bias in uniform3(-0.5..0.5f64),
    ) -> Nav<f64> {
        Nav {
            attitude: UnitQuaternion::from_scaled_axis(vector(attitude)),
            velocity: vector(velocity),
            position: vector(position),
            gyro_bias: vector(gyro_bias),
            accel_bias: vector(accel_bias),
        }
    }
}

prop_compose! {
    /// Rates up to 3 rad/s and specific forces up to 3 g on every axis.
    fn any_imu()(gyro in uniform3(-3.0..3.0f64), accel in uniform3(-30.0..30.0f64)) -> Imu {
        Imu { gyro: vector(gyro), accel: vector(accel) }
    }
}

proptest! {
    #![proptest_config(config())]

    /// The strapdown F: derived = analytic (Solà's Jacobian with the exact
    /// right Jacobian for the gyro bias), both = finite differences.
    #[test]
    fn strapdown_process(x in any_state(), u in any_imu(), dt in 1e-3..0.1f64) {
        let j = three_way_process(&Strapdown::new(), &x, &u, dt, STEP);
        let (derived, analytic, fd) = (j.derived, j.analytic.unwrap(), j.numeric);
        assert_derived_is_analytic(&derived, &analytic);
        assert_matches_finite_differences(&derived, &fd);
        assert_matches_finite_differences(&analytic, &fd);
    }

    /// The GPS H with its lever arm: derived = analytic = finite differences.
    #[test]
    fn gps_measurement(x in any_state(), gyro in uniform3(-3.0..3.0f64), arm in uniform3(-2.0..2.0f64)) {
        let gps = Gps { lever_arm: vector(arm), ..Gps::new(vector(gyro)) };
        let j = three_way_measurement(&gps, &x, STEP);
        let (derived, analytic, fd) = (j.derived, j.analytic.unwrap(), j.numeric);
        assert_derived_is_analytic(&derived, &analytic);
        assert_matches_finite_differences(&derived, &fd);
        assert_matches_finite_differences(&analytic, &fd);
    }
}

/// At zero rate and zero bias the attitude block of F is the identity and
/// the gyro-bias block `-dt I` (`J_r(0) = I`): the series branches of Exp and
/// Log at work in the derived Jacobian.
#[test]
fn strapdown_at_rest() {
    let x = Nav { gyro_bias: Vector3::zeros(), ..cruising() };
    let u = Imu { gyro: Vector3::zeros(), accel: Vector3::new(0.0, 0.0, -9.81) };
    let dt = 0.01;
    let j = three_way_process(&Strapdown::new(), &x, &u, dt, STEP);
    let att = Nav::<f64>::ATTITUDE;
    let bias = Nav::<f64>::GYRO_BIAS;
    let expected = SMatrix::<f64, 3, 3>::identity();
    assert_derived_is_analytic(&j.derived.fixed_view::<3, 3>(att.start, att.start).into_owned(), &expected);
    assert_derived_is_analytic(&j.derived.fixed_view::<3, 3>(att.start, bias.start).into_owned(), &(expected * -dt));
    assert_derived_is_analytic(&j.derived, &j.analytic.unwrap());
}

/// 200 steps of the EKF at 100 Hz with a GPS fix every step, once with the
/// analytic Jacobians and once with the derived ones: the same estimate and
/// covariance to rounding (the second method here is the first filter).
#[test]
fn filters_agree() {
    let (model, u, dt) = (Strapdown::new(), turning(), 0.01);
    let gps = Gps::new(u.gyro);
    let mut analytic = Ekf::new(cruising(), prior()).unwrap();
    let mut derived = analytic.clone();
    let mut truth = cruising();
    for _ in 0..200 {
        truth = model.predict::<f64>(&truth, &u, dt);
        let z = gps.measure::<f64>(&truth);
        analytic.predict(&model, &u, dt).unwrap();
        derived.predict(&Derived(model.clone()), &u, dt).unwrap();
        let ra = analytic.update(&gps, &z).unwrap();
        let rd = derived.update(&Derived(gps.clone()), &z).unwrap();
        assert_relative_eq!(ra.nis, rd.nis, epsilon = 1e-9, max_relative = 1e-8);
    }
    assert_relative_eq!(*analytic.covariance(), *derived.covariance(), epsilon = 1e-12, max_relative = 1e-8);
    let e = derived.state().ominus(analytic.state());
    assert!(e.norm() < 1e-9, "estimates differ by {e}");
}
