//! Variance limits: `Belief::bounded` and the `Bounded` wrapper, under
//! proptest. Expected properties from the construction (a diagonal raise
//! adds a positive semi-definite matrix; a row/column scaling is a
//! congruence): the result is positive definite, its variances lie within
//! the limits, and the correlation coefficients of rows that were only
//! scaled are unchanged.

use estim_core::{Belief, Bounded, Ekf, Error, Estimator, LinearModel, NO_INPUT, Predict};
use nalgebra::{Matrix4, Vector4};
use proptest::prelude::*;

fn spd() -> impl Strategy<Value = Matrix4<f64>> {
    proptest::collection::vec(-2.0..2.0f64, 16).prop_map(|v| {
        let a = Matrix4::from_column_slice(&v);
        a * a.transpose() + Matrix4::identity() * 1e-3
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn bounded_stays_a_covariance_within_limits(p in spd(), lo in 0.0..0.5f64, hi in 0.5..3.0f64) {
        let b = Belief::new(Vector4::zeros(), p).unwrap();
        let (floor, ceiling) = (Vector4::repeat(lo), Vector4::repeat(hi));
        let c = b.bounded(&floor, &ceiling);
        let q = c.covariance();
        prop_assert!(q.cholesky().is_some(), "not positive definite: {q}");
        for i in 0..4 {
            prop_assert!(q[(i, i)] >= lo * (1.0 - 1e-12) && q[(i, i)] <= hi * (1.0 + 1e-12));
        }
        // rows only scaled keep their correlations with each other
        let untouched: Vec<usize> = (0..4).filter(|&i| p[(i, i)] >= lo).collect();
        for &i in &untouched {
            for &j in &untouched {
                let before = p[(i, j)] / (p[(i, i)] * p[(j, j)]).sqrt();
                let after = q[(i, j)] / (q[(i, i)] * q[(j, j)]).sqrt();
                prop_assert!((before - after).abs() < 1e-9);
            }
        }
    }
}

#[test]
fn bad_limits_are_refused() {
    let f = Ekf::new(Vector4::zeros(), Matrix4::identity()).unwrap();
    for (lo, hi) in [(-1.0, 1.0), (2.0, 1.0), (f64::NAN, 1.0), (0.0, f64::NAN)] {
        let e = Bounded::new(f.clone(), Vector4::repeat(lo), Vector4::repeat(hi)).unwrap_err();
        assert!(matches!(e, Error::InvalidParameter { .. }), "{lo}, {hi}: {e}");
    }
    // an infinite ceiling is no ceiling
    assert!(Bounded::new(f, Vector4::zeros(), Vector4::repeat(f64::INFINITY)).is_ok());
}

/// A random walk's variance grows by Q a step (closed form n Q + P0): the
/// bounded filter follows it to the ceiling and stays there.
#[test]
fn a_ceiling_caps_a_random_walk() {
    let walk = LinearModel::without_control(Matrix4::identity(), Matrix4::identity() * 0.5).unwrap();
    let inner = Ekf::new(Vector4::zeros(), Matrix4::identity()).unwrap();
    let mut f = Bounded::new(inner, Vector4::zeros(), Vector4::repeat(4.0)).unwrap();
    for n in 1..=10 {
        f.predict(&walk, &NO_INPUT, 1.0).unwrap();
        let expected = (1.0 + 0.5 * n as f64).min(4.0);
        assert!((f.covariance()[(0, 0)] - expected).abs() < 1e-12, "step {n}");
    }
}
