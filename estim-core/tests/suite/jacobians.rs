//! Tangent-space Jacobians three ways: derived by forward-mode autodiff
//! (`derive_process` / `derive_measurement`), analytic (each model's
//! `jacobian()`, derived on paper in the model's doc comment), and central
//! finite differences (`central_difference`), under proptest over random
//! states and inputs.
//!
//! Derived and analytic are both exact up to rounding, so they must agree to
//! about 1e-10 relative. Central differences with step h have truncation
//! error O(h²) and rounding error O(ε/h); with h = 1e-6 both sit far below
//! the 1e-6 they are held to.
#![deny(clippy::float_cmp)]

use crate::support::models;

use approx::assert_relative_eq;
use estim_core::jacobian::{
    central_difference, derive_measurement, derive_process, three_way_measurement, three_way_process,
};
use estim_core::{Angle, LinearModel, LinearSensor, Measurement, NO_INPUT, Process};
use models::{Accelerometer, Bearing, BobSensor, Compass, Gyro, Heading, Pendulum, skew};
use nalgebra::{Matrix2x3, Matrix3, Matrix3x2, SMatrix, UnitQuaternion, Vector2, Vector3};
use proptest::array::{uniform3, uniform6, uniform9};
use proptest::prelude::*;
use proptest::test_runner::{FileFailurePersistence, RngSeed};
use std::f64::consts::PI;

/// Finite-difference step.
const STEP: f64 = 1e-6;

/// Derived against analytic: both exact, so only rounding separates them.
fn assert_derived_is_analytic<const R: usize, const C: usize>(
    derived: &SMatrix<f64, R, C>,
    analytic: &SMatrix<f64, R, C>,
) {
    assert_relative_eq!(*derived, *analytic, epsilon = 1e-12, max_relative = 1e-10);
}

/// Either exact Jacobian against central differences.
fn assert_matches_finite_differences<const R: usize, const C: usize>(
    exact: &SMatrix<f64, R, C>,
    fd: &SMatrix<f64, R, C>,
) {
    assert_relative_eq!(*exact, *fd, epsilon = 1e-6, max_relative = 1e-6);
}

/// 64 cases per property from a fixed seed (the same cases every run);
/// failing cases are kept in
/// `proptest-regressions/jacobians.txt` (relative to the crate, where cargo runs
/// the tests) and replayed first.
fn config() -> ProptestConfig {
    ProptestConfig {
        failure_persistence: Some(Box::new(FileFailurePersistence::Direct("proptest-regressions/jacobians.txt"))),
        rng_seed: RngSeed::Fixed(0x5eed),
        ..ProptestConfig::with_cases(64)
    }
}

proptest! {
    #![proptest_config(config())]

    /// `x' = F x + B u`: the tangent Jacobian is `F` itself, whatever `x`
    /// and `u` (the matrix the model was built from is the reference).
    #[test]
    fn linear_model(
        f in uniform9(-2.0..2.0f64),
        b in uniform6(-2.0..2.0f64),
        x in uniform3(-10.0..10.0f64),
        u in proptest::array::uniform2(-3.0..3.0f64),
        dt in 0.0..1.0f64,
    ) {
        let f = Matrix3::from_row_slice(&f);
        let b = Matrix3x2::from_row_slice(&b);
        let model = LinearModel::new(f, b, Matrix3::identity()).unwrap();
        let (x, u) = (Vector3::from(x), Vector2::from(u));

        let (fx, derived) = derive_process(&model, &x, &u, dt);
        let analytic = model.jacobian(&x, &u, dt).unwrap();
        let fd = central_difference(&x, STEP, |x: &Vector3<f64>| model.predict::<f64>(x, &u, dt));

        assert_relative_eq!(fx, f * x + b * u, epsilon = 1e-12, max_relative = 1e-12);
        assert_derived_is_analytic(&derived, &f);
        assert_derived_is_analytic(&analytic, &f);
        assert_matches_finite_differences(&derived, &fd);
    }

    /// The same without control, through `NO_INPUT`.
    #[test]
    fn linear_model_without_control(f in uniform9(-2.0..2.0f64), x in uniform3(-10.0..10.0f64)) {
        let f = Matrix3::from_row_slice(&f);
        let model = LinearModel::without_control(f, Matrix3::zeros()).unwrap();
        let x = Vector3::from(x);
        let (_, derived) = derive_process(&model, &x, &NO_INPUT, 0.1);
        let fd = central_difference(&x, STEP, |x: &Vector3<f64>| {
            model.predict::<f64>(x, &NO_INPUT, 0.1)
        });
        assert_derived_is_analytic(&derived, &f);
        assert_matches_finite_differences(&derived, &fd);
    }

    /// `z = H x`: the tangent Jacobian is `H`.
    #[test]
    fn linear_sensor(h in uniform6(-2.0..2.0f64), x in uniform3(-10.0..10.0f64)) {
        let h = Matrix2x3::from_row_slice(&h);
        let sensor = LinearSensor::new(h, nalgebra::Matrix2::identity()).unwrap();
        let x = Vector3::from(x);

        let (hx, derived) = derive_measurement(&sensor, &x);
        let analytic = sensor.jacobian(&x).unwrap();
        let fd = central_difference(&x, STEP, |x: &Vector3<f64>| sensor.measure::<f64>(x));

        assert_relative_eq!(hx, h * x, epsilon = 1e-12, max_relative = 1e-12);
        assert_derived_is_analytic(&derived, &h);
        assert_derived_is_analytic(&analytic, &h);
        assert_matches_finite_differences(&derived, &fd);
    }

    /// The pendulum's F against its hand-written Jacobian (see
    /// `support/models.rs`: `[[1, dt], [-(g/L) cos θ dt, 1 - b dt]]`).
    #[test]
    fn pendulum_process(
        theta in -PI..PI,
        omega in -5.0..5.0f64,
        u in -2.0..2.0f64,
        dt in 0.001..0.2f64,
    ) {
        let model = Pendulum::new();
        let x = Vector2::new(theta, omega);

        let j = three_way_process(&model, &x, &u, dt, STEP);
        let (derived, analytic, fd) = (j.derived, j.analytic.unwrap(), j.numeric);

        assert_derived_is_analytic(&derived, &analytic);
        assert_matches_finite_differences(&derived, &fd);
        assert_matches_finite_differences(&analytic, &fd);
    }

    /// The bob sensor's H against `[[L cos θ, 0], [-L ω sin θ, L cos θ]]`.
    #[test]
    fn pendulum_measurement(theta in -PI..PI, omega in -5.0..5.0f64) {
        let sensor = BobSensor::new();
        let x = Vector2::new(theta, omega);

        let j = three_way_measurement(&sensor, &x, STEP);
        let (derived, analytic, fd) = (j.derived, j.analytic.unwrap(), j.numeric);

        assert_derived_is_analytic(&derived, &analytic);
        assert_matches_finite_differences(&derived, &fd);
        assert_matches_finite_differences(&analytic, &fd);
    }

    /// Gyro attitude propagation `q ⊗ Exp(ω dt)` on the right-perturbed
    /// tangent: `F = R(Exp(ω dt))ᵀ` (derivation in `support/models.rs`:
    /// `Log(E⁻¹ Exp(δ) E) = R(E)ᵀ δ`).
    #[test]
    fn quaternion_gyro_process(
        attitude in uniform3(-2.0..2.0f64),
        rate in uniform3(-3.0..3.0f64),
        dt in 0.001..0.5f64,
    ) {
        let model = Gyro { rate_psd: 1e-4 };
        let q = UnitQuaternion::from_scaled_axis(Vector3::from(attitude));
        let w = Vector3::from(rate);

        let j = three_way_process(&model, &q, &w, dt, STEP);
        let (derived, analytic, fd) = (j.derived, j.analytic.unwrap(), j.numeric);

        assert_derived_is_analytic(&derived, &analytic);
        assert_matches_finite_differences(&derived, &fd);
        assert_matches_finite_differences(&analytic, &fd);
    }

    /// The accelerometer `h(q) = q⁻¹ g`: `H = [q⁻¹ g]×` (derivation in
    /// `support/models.rs`).
    #[test]
    fn quaternion_accelerometer(attitude in uniform3(-2.0..2.0f64)) {
        let sensor = Accelerometer::new();
        let q = UnitQuaternion::from_scaled_axis(Vector3::from(attitude));

        let j = three_way_measurement(&sensor, &q, STEP);
        let (derived, analytic, fd) = (j.derived, j.analytic.unwrap(), j.numeric);

        assert_derived_is_analytic(&derived, &analytic);
        assert_matches_finite_differences(&derived, &fd);
        assert_matches_finite_differences(&analytic, &fd);
    }

    /// A heading `θ' = wrap(θ + w dt)` on the whole circle: `F = 1`, also
    /// when the step crosses ±π.
    #[test]
    fn heading_process(theta in -PI..PI, w in -3.0..3.0f64, dt in 0.0..0.5f64) {
        let model = Heading { rate_psd: 1e-3 };
        let x = Angle(theta);

        let j = three_way_process(&model, &x, &w, dt, STEP);
        let (derived, analytic, fd) = (j.derived, j.analytic.unwrap(), j.numeric);

        assert_derived_is_analytic(&derived, &analytic);
        assert_matches_finite_differences(&derived, &fd);
    }

    /// The same within 1e-3 of ±π, where the finite-difference steps wrap.
    #[test]
    fn heading_process_near_pi(
        offset in 1e-9..1e-3f64,
        upper in any::<bool>(),
        w in -3.0..3.0f64,
        dt in 0.0..0.01f64,
    ) {
        let model = Heading { rate_psd: 1e-3 };
        let x = Angle(if upper { PI - offset } else { -PI + offset });

        let (_, derived) = derive_process(&model, &x, &w, dt);
        let fd = central_difference(&x, STEP, |x: &Angle<f64>| model.predict::<f64>(x, &w, dt));

        assert_derived_is_analytic(&derived, &SMatrix::<f64, 1, 1>::new(1.0));
        assert_matches_finite_differences(&derived, &fd);
    }

    /// A landmark bearing `wrap(atan2(Δy, Δx) - θ)`: `H = -1`.
    #[test]
    fn bearing_measurement(
        theta in -PI..PI,
        robot in proptest::array::uniform2(-5.0..5.0f64),
        landmark in proptest::array::uniform2(-5.0..5.0f64),
    ) {
        let (robot, landmark) = (Vector2::from(robot), Vector2::from(landmark));
        prop_assume!((landmark - robot).norm() > 0.1);
        let sensor = Bearing { robot, landmark, std: 0.01 };
        let x = Angle(theta);

        let j = three_way_measurement(&sensor, &x, STEP);
        let (derived, analytic, fd) = (j.derived, j.analytic.unwrap(), j.numeric);

        assert_derived_is_analytic(&derived, &analytic);
        assert_matches_finite_differences(&derived, &fd);
    }

    /// A compass `[cos θ, sin θ]`: `H = [-sin θ, cos θ]ᵀ`.
    #[test]
    fn compass_measurement(theta in -PI..PI) {
        let sensor = Compass { std: 0.05 };
        let x = Angle(theta);

        let j = three_way_measurement(&sensor, &x, STEP);
        let (derived, analytic, fd) = (j.derived, j.analytic.unwrap(), j.numeric);

        assert_derived_is_analytic(&derived, &analytic);
        assert_matches_finite_differences(&derived, &fd);
    }
}

/// Bearings whose value sits within 1e-9 of ±π, so that `h(x ⊞ ±h)` lands on
/// both sides of the cut: without the wrap in `⊟` the difference quotient
/// would be about 2π / 2h = 3e6 instead of -1.
#[test]
fn bearing_across_the_cut() {
    let origin = Vector2::zeros();
    let cases = [
        // landmark just above the negative x axis: atan2 = π - 1e-9
        (Vector2::new(-1.0, 1e-9), 0.0),
        // just below it: atan2 = -π + 1e-9
        (Vector2::new(-1.0, -1e-9), 0.0),
        // landmark ahead, heading ±π: bearing = ∓π
        (Vector2::new(1.0, 0.0), PI - 1e-9),
        (Vector2::new(1.0, 0.0), -PI + 1e-9),
    ];
    for (landmark, theta) in cases {
        let sensor = Bearing { robot: origin, landmark, std: 0.01 };
        let x = Angle(theta);
        let (hx, derived) = derive_measurement(&sensor, &x);
        // the bearing really is at the cut
        assert_relative_eq!(hx.0.abs(), PI, epsilon = 1e-8);
        let fd = central_difference(&x, STEP, |x: &Angle<f64>| sensor.measure::<f64>(x));
        // H = -1 from `∂(atan2(Δy, Δx) - θ)/∂θ`
        let expected = SMatrix::<f64, 1, 1>::new(-1.0);
        assert_derived_is_analytic(&derived, &expected);
        assert_matches_finite_differences(&fd, &expected);
    }
}

/// The sign of the attitude Jacobians matters: the transpose-free `R(E)`
/// and `-[v]×` (the left-perturbation / wrong-sign answers) are far from
/// finite differences, while the derived forms match them. Checked at one
/// attitude and rate where the two candidates differ by O(1).
#[test]
fn attitude_jacobian_signs() {
    let q = UnitQuaternion::from_euler_angles(0.3, -0.7, 1.1);
    let w = Vector3::new(0.9, -1.4, 2.0);
    let dt = 0.5;

    let gyro = Gyro { rate_psd: 1e-4 };
    let fd = central_difference(&q, STEP, |q: &UnitQuaternion<f64>| gyro.predict::<f64>(q, &w, dt));
    let e = UnitQuaternion::from_scaled_axis(w * dt).to_rotation_matrix();
    let transposed: Matrix3<f64> = e.matrix().transpose();
    assert_matches_finite_differences(&transposed, &fd);
    assert!((e.matrix() - fd).norm() > 0.5, "R(E) without transpose must not fit");

    let acc = Accelerometer::new();
    let fd = central_difference(&q, STEP, |q: &UnitQuaternion<f64>| acc.measure::<f64>(q));
    let v = q.inverse_transform_vector(&acc.world);
    assert_matches_finite_differences(&skew(&v), &fd);
    assert!((-skew(&v) - fd).norm() > 1.0, "-[v]x must not fit");
}

/// For a rotation about one axis the gyro Jacobian is known in closed form:
/// about z by angle a, `R(E)ᵀ = [[cos a, sin a, 0], [-sin a, cos a, 0], [0, 0, 1]]`.
#[test]
fn gyro_jacobian_about_one_axis() {
    let gyro = Gyro { rate_psd: 1e-4 };
    let q = UnitQuaternion::from_euler_angles(0.2, 0.1, -0.4);
    let (rate, dt) = (1.2, 0.5);
    let a: f64 = rate * dt;
    let (_, derived) = derive_process(&gyro, &q, &Vector3::new(0.0, 0.0, rate), dt);
    let (s, c) = a.sin_cos();
    let expected = Matrix3::new(c, s, 0.0, -s, c, 0.0, 0.0, 0.0, 1.0);
    assert_derived_is_analytic(&derived, &expected);
}

/// At zero rate the gyro step is the identity map, so `F = I` exactly; the
/// derived Jacobian goes through the series branches of Exp and Log there.
#[test]
fn gyro_jacobian_at_rest() {
    let gyro = Gyro { rate_psd: 1e-4 };
    let q = UnitQuaternion::from_euler_angles(-1.0, 0.5, 2.5);
    let (_, derived) = derive_process(&gyro, &q, &Vector3::zeros(), 0.1);
    assert_derived_is_analytic(&derived, &Matrix3::identity());
}
