//! The manifold contract of the spaces, under proptest: `⊞` / `⊟` inverse to
//! each other, the quaternion `Exp` / `Log` against nalgebra's axis-angle
//! conversions (an independent implementation), angle wrapping against its
//! definition (in [-π, π), a whole number of turns away), its derivative
//! through a dual number, and `check_covariance` on semi-definite matrices.
#![deny(clippy::float_cmp)]

use approx::assert_relative_eq;
use estim_core::{Angle, Dual, Error, Real, Space, check_covariance, wrap_angle};
use nalgebra::{Matrix2, Matrix3, Quaternion, UnitQuaternion, Vector3};
use proptest::array::uniform3;
use proptest::prelude::*;
use proptest::test_runner::{FileFailurePersistence, RngSeed};
use std::f64::consts::{PI, TAU};

/// A rotation vector of norm `angle` along `direction` (normalised).
fn rotation_vector(direction: [f64; 3], angle: f64) -> Option<Vector3<f64>> {
    let d = Vector3::from(direction);
    (d.norm() > 0.1).then(|| d.normalize() * angle)
}

/// Rotations compared as rotation matrices, so that q and -q (the same
/// rotation) are equal.
fn assert_same_rotation(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>, tol: f64) {
    assert_relative_eq!(*a.to_rotation_matrix().matrix(), *b.to_rotation_matrix().matrix(), epsilon = tol);
}

/// 64 cases per property from a fixed seed (the same cases every run);
/// failing cases are kept in
/// `proptest-regressions/spaces.txt` (relative to the crate, where cargo runs
/// the tests) and replayed first.
fn config() -> ProptestConfig {
    ProptestConfig {
        failure_persistence: Some(Box::new(FileFailurePersistence::Direct("proptest-regressions/spaces.txt"))),
        rng_seed: RngSeed::Fixed(0x5eed),
        ..ProptestConfig::with_cases(64)
    }
}

proptest! {
    #![proptest_config(config())]

    /// `x ⊞ (y ⊟ x) = y` for any two rotations.
    #[test]
    fn quaternion_oplus_of_ominus(a in uniform3(-2.0..2.0f64), b in uniform3(-2.0..2.0f64)) {
        let x = UnitQuaternion::from_scaled_axis(Vector3::from(a));
        let y = UnitQuaternion::from_scaled_axis(Vector3::from(b));
        let d = y.ominus(&x);
        // Log takes the short way round: the angle is at most π
        prop_assert!(d.norm() <= PI + 1e-12);
        assert_same_rotation(&x.oplus(&d), &y, 1e-12);
    }

    /// `(x ⊞ d) ⊟ x = d` for tangent vectors of norm below π (here < 3).
    #[test]
    fn quaternion_ominus_of_oplus(
        a in uniform3(-2.0..2.0f64),
        direction in uniform3(-1.0..1.0f64),
        angle in 0.0..3.0f64,
    ) {
        let d = rotation_vector(direction, angle);
        prop_assume!(d.is_some());
        let d = d.unwrap();
        let x = UnitQuaternion::from_scaled_axis(Vector3::from(a));
        assert_relative_eq!(x.oplus(&d).ominus(&x), d, epsilon = 1e-12);
        // and ⊞ is right multiplication by nalgebra's axis-angle rotation
        assert_same_rotation(&x.oplus(&d), &(x * UnitQuaternion::from_scaled_axis(d)), 1e-12);
    }

    /// `Exp(d) = identity ⊞ d` against nalgebra's `from_scaled_axis`
    /// (`[cos(θ/2), sin(θ/2) d/θ]`), from 1e-9 rad, where the series branch
    /// is taken, to 3 rad; for θ < π both have w > 0, so the quaternions
    /// themselves agree, not only the rotations.
    #[test]
    fn exp_matches_axis_angle(
        direction in uniform3(-1.0..1.0f64),
        log_angle in -9.0..0.48f64,
    ) {
        let d = rotation_vector(direction, 10f64.powf(log_angle));
        prop_assume!(d.is_some());
        let d = d.unwrap();
        let ours = UnitQuaternion::<f64>::identity().oplus(&d);
        let theirs = UnitQuaternion::from_scaled_axis(d);
        assert_relative_eq!(ours.coords, theirs.coords, epsilon = 1e-15, max_relative = 1e-12);
        assert_relative_eq!(ours.norm(), 1.0, epsilon = 1e-15);
        // `from_tangent` is the same map
        assert_relative_eq!(UnitQuaternion::from_tangent(&d).coords, theirs.coords, epsilon = 1e-15, max_relative = 1e-12);
    }

    /// `Log(q) = q ⊟ identity` against nalgebra's `scaled_axis` and against
    /// the rotation vector the quaternion was built from.
    #[test]
    fn log_matches_axis_angle(
        direction in uniform3(-1.0..1.0f64),
        log_angle in -9.0..0.48f64,
    ) {
        let d = rotation_vector(direction, 10f64.powf(log_angle));
        prop_assume!(d.is_some());
        let d = d.unwrap();
        let q = UnitQuaternion::from_scaled_axis(d);
        let log = q.ominus(&UnitQuaternion::identity());
        assert_relative_eq!(log, d, epsilon = 1e-15, max_relative = 1e-10);
        assert_relative_eq!(log, q.scaled_axis(), epsilon = 1e-15, max_relative = 1e-10);
        assert_relative_eq!(q.to_tangent(), d, epsilon = 1e-15, max_relative = 1e-10);
        // -q is the same rotation: the same Log
        let minus_q = UnitQuaternion::new_unchecked(-q.into_inner());
        assert_relative_eq!(minus_q.to_tangent(), d, epsilon = 1e-15, max_relative = 1e-10);
    }

    /// `wrap_angle(a)` lies in [-π, π) and differs from `a` by a whole
    /// number of turns (checked against the turn count `(a - w) / 2π` and
    /// against sin and cos, which do not wrap).
    #[test]
    fn wrap_angle_range_and_turns(a in -100.0..100.0f64) {
        let w = wrap_angle(a);
        prop_assert!((-PI..PI).contains(&w), "wrap_angle({a}) = {w}");
        let turns = (a - w) / TAU;
        assert_relative_eq!(turns, turns.round(), epsilon = 1e-12);
        assert_relative_eq!(w.sin(), a.sin(), epsilon = 1e-12);
        assert_relative_eq!(w.cos(), a.cos(), epsilon = 1e-12);
    }

    /// The wrap is a shift by a constant, so its derivative is 1 wherever it
    /// is taken; the dual number's real part is the plain wrap.
    #[test]
    fn wrap_angle_derivative_is_one(a in -100.0..100.0f64) {
        let x = Dual::<1>::from(a).derivative(0);
        let w = wrap_angle(x);
        let eps = w.eps.0.expect("the derivative survives the wrap");
        assert_relative_eq!(eps[0], 1.0, epsilon = 1e-15);
        assert_relative_eq!(w.re(), wrap_angle(a), epsilon = 1e-15);
    }

    /// `Angle` as a space: `b ⊟ a` is the short way round (|·| ≤ π) and
    /// `a ⊞ (b ⊟ a) = b` on the circle; `(a ⊞ d) ⊟ a = d` for |d| < π.
    #[test]
    fn angle_space(a in -PI..PI, b in -PI..PI, d in -3.1..3.1f64) {
        let (x, y) = (Angle(a), Angle(b));
        let diff = y.ominus(&x)[0];
        prop_assert!(diff.abs() <= PI);
        let back = x.oplus(&y.ominus(&x));
        assert_relative_eq!(back.0.sin(), b.sin(), epsilon = 1e-12);
        assert_relative_eq!(back.0.cos(), b.cos(), epsilon = 1e-12);
        let there = x.oplus(&nalgebra::Vector1::new(d));
        prop_assert!((-PI..PI).contains(&there.0));
        assert_relative_eq!(there.ominus(&x)[0], d, epsilon = 1e-12);
    }

    /// A positive semi-definite 3 x 3 of rank 2 (`u uᵀ + v vᵀ`) is accepted
    /// as a noise covariance (`semi = true`).
    #[test]
    fn rank_deficient_covariance_is_semi_definite(u in uniform3(-2.0..2.0f64), v in uniform3(-2.0..2.0f64)) {
        let (u, v) = (Vector3::from(u), Vector3::from(v));
        let m: Matrix3<f64> = u * u.transpose() + v * v.transpose();
        prop_assume!(m.amax() > 1e-3);
        prop_assert_eq!(check_covariance("Q", &m, true), Ok(()));
    }
}

/// Odd multiples of π are where the wrap's subtraction rounds to the edge:
/// the result must still be in [-π, π) (π itself wraps to -π). Before the
/// fold-back in `wrap_angle`, -39 π gave -3.1415926535897967 < -π.
#[test]
fn wrap_angle_at_multiples_of_pi() {
    for k in -1000..=1000 {
        let a = k as f64 * PI;
        let w = wrap_angle(a);
        assert!((-PI..PI).contains(&w), "wrap_angle({k} π) = {w:e}");
        // `k as f64 * PI` is within rounding of kπ, on either side of it,
        // so an odd multiple lands at -π or just below +π
        let (got, expected) = if k % 2 == 0 { (w, 0.0) } else { (w.abs(), PI) };
        assert_relative_eq!(got, expected, epsilon = 1e-12 * (1.0 + a.abs()));
        let turns = (a - w) / TAU;
        assert_relative_eq!(turns, turns.round(), epsilon = 1e-12);
    }
    assert_relative_eq!(wrap_angle(PI), -PI);
    assert_relative_eq!(wrap_angle(-PI), -PI);
    assert_relative_eq!(wrap_angle(1.5 * PI), -0.5 * PI, epsilon = 1e-15);
}

/// The series branch of Exp keeps the quaternion a unit one and its
/// derivative at zero the identity: `∂Exp(d)/∂d` at d = 0 is ½ I in the
/// vector part (from `[cos(θ/2), sin(θ/2) d/θ]`), through dual numbers.
#[test]
fn exp_derivative_at_identity() {
    let d = Vector3::from_fn(|i, _| Dual::<3>::from(0.0).derivative(i));
    let q = UnitQuaternion::<Dual<3>>::identity().oplus(&d);
    let imag = q.as_ref().imag();
    for i in 0..3 {
        let e = imag[i].eps.0.expect("seeded");
        for j in 0..3 {
            let expected = if i == j { 0.5 } else { 0.0 };
            assert_relative_eq!(e[j], expected, epsilon = 1e-15);
        }
    }
    // d(cos(θ/2))/dd = 0 at 0
    let w = q.as_ref().w.eps.0.unwrap_or_default();
    assert_relative_eq!(w.norm(), 0.0, epsilon = 1e-15);
}

/// `[[1, 1], [1, 1]]` has eigenvalues 0 and 2: a valid noise covariance
/// (`semi = true`) but not a valid state covariance (`semi = false`).
#[test]
fn semi_definite_with_a_zero_eigenvalue() {
    let m = Matrix2::new(1.0, 1.0, 1.0, 1.0);
    assert_eq!(check_covariance("Q", &m, true), Ok(()));
    assert_eq!(check_covariance("P", &m, false), Err(Error::NotPositiveDefinite { what: "P" }));
    // the zero eigenvalue is found at any scale
    let small = m * 1e-9;
    assert_eq!(check_covariance("Q", &small, true), Ok(()));
    assert_eq!(check_covariance("P", &small, false), Err(Error::NotPositiveDefinite { what: "P" }));
    // a zero variance: exactly singular
    let zero = Matrix3::from_diagonal(&Vector3::new(2.0, 0.0, 1.0));
    assert_eq!(check_covariance("Q", &zero, true), Ok(()));
    assert_eq!(check_covariance("P", &zero, false), Err(Error::NotPositiveDefinite { what: "P" }));
    // [[4, 2, 0], [2, 1, 0], [0, 0, 3]]: second pivot 1 - 2²/4 = 0 exactly
    let m3 = Matrix3::new(4.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 3.0);
    assert_eq!(check_covariance("Q", &m3, true), Ok(()));
    assert_eq!(check_covariance("P", &m3, false), Err(Error::NotPositiveDefinite { what: "P" }));
}

/// A negative eigenvalue is refused even as semi-definite:
/// `[[1, 2], [2, 1]]` has eigenvalues 3 and -1.
#[test]
fn indefinite_is_refused_even_when_semi() {
    let m = Matrix2::new(1.0, 2.0, 2.0, 1.0);
    assert_eq!(check_covariance("Q", &m, true), Err(Error::NotPositiveDefinite { what: "Q" }));
    // and a strictly positive definite one is accepted both ways
    let pd = Matrix2::new(2.0, 1.0, 1.0, 2.0);
    assert_eq!(check_covariance("P", &pd, false), Ok(()));
    assert_eq!(check_covariance("Q", &pd, true), Ok(()));
}

/// A rotation of exactly π: both ±axis are valid logs; the one returned has
/// norm π and exponentiates back to the same rotation.
#[test]
fn log_at_half_turn() {
    let axis = Vector3::new(1.0, -2.0, 0.5).normalize();
    let q = UnitQuaternion::new_unchecked(Quaternion::from_parts(0.0, axis));
    let log = q.to_tangent();
    assert_relative_eq!(log.norm(), PI, epsilon = 1e-12);
    assert_relative_eq!(log.normalize().dot(&axis).abs(), 1.0, epsilon = 1e-12);
    assert_same_rotation(&UnitQuaternion::from_tangent(&log), &q, 1e-12);
}
