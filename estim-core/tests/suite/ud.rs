//! The square-root back-end `UdEkf` (issue 13): the same filter as `Ekf`
//! with `P` carried as U-D factors.
//!
//! Where `Ekf` is exact (well-scaled problems) the two must agree to
//! rounding: the second method is `Ekf`'s Joseph form. Where the expanded
//! update loses `R` (a prior far above the noise), the reference is the
//! closed form of the information filter, `P⁺ = (P⁻¹ + Hᵀ R⁻¹ H)⁻¹`.
#![deny(clippy::float_cmp)]

use crate::support::models;

use estim_core::{
    Ekf, Error, Estimator, LinearModel, LinearSensor, NO_INPUT, Predict, PredictStep, Process, UdEkf, Update,
    check_covariance,
};
use models::{BobSensor, Pendulum};
use nalgebra::{Matrix1, Matrix1x2, Matrix2, Matrix2x3, Matrix3, Vector1, Vector2, Vector3};
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};

const DT: f64 = 0.05;

/// The largest entry of `a - b` over the largest of `b`.
fn gap<const D: usize>(a: &nalgebra::SMatrix<f64, D, D>, b: &nalgebra::SMatrix<f64, D, D>) -> f64 {
    (a - b).amax() / b.amax()
}

/// 200 steps of the nonlinear pendulum (derived Jacobians) under both
/// filters, every other prediction recorded as a smoother step: estimates,
/// covariances, NIS and the steps' cross covariances agree to 1e-9.
#[test]
fn the_factored_filter_is_the_ekf_on_the_pendulum() {
    let (model, sensor) = (Pendulum::new(), BobSensor::new());
    let mut rng = StdRng::seed_from_u64(5);
    let noise = Normal::new(0.0, 1.0).unwrap();
    let (x0, p0) = (Vector2::new(0.5, 0.0), Matrix2::new(0.2, 0.05, 0.05, 0.3));
    let mut ekf = Ekf::new(x0, p0).unwrap();
    let mut ud = UdEkf::new(x0, p0).unwrap();
    let mut truth = Vector2::new(0.8, 0.0);
    for k in 0..200 {
        let u = 0.5 * (0.1 * k as f64).sin();
        truth = model.predict::<f64>(&truth, &u, DT);
        if k % 2 == 0 {
            let (a, b) = (ekf.predict_step(&model, &u, DT).unwrap(), ud.predict_step(&model, &u, DT).unwrap());
            assert!(gap(&b.cross, &a.cross) < 1e-9, "step {k}: cross {:e}", gap(&b.cross, &a.cross));
        } else {
            ekf.predict(&model, &u, DT).unwrap();
            ud.predict(&model, &u, DT).unwrap();
        }
        let z = truth
            + Vector2::new(sensor.position_std * noise.sample(&mut rng), sensor.velocity_std * noise.sample(&mut rng));
        let (a, b) = (ekf.update(&sensor, &z).unwrap(), ud.update(&sensor, &z).unwrap());
        assert!((a.nis - b.nis).abs() < 1e-9 * a.nis.max(1.0), "step {k}: NIS {} against {}", b.nis, a.nis);
        assert!((ekf.state() - ud.state()).amax() < 1e-9, "step {k}: state");
        assert!(
            gap(ud.covariance(), ekf.covariance()) < 1e-9,
            "step {k}: P {:e}",
            gap(ud.covariance(), ekf.covariance())
        );
        // the factors multiply back to the covariance reported
        let (u_factor, d) = ud.factors().unwrap();
        let product = u_factor * Matrix2::from_diagonal(&d) * u_factor.transpose();
        assert!(gap(&product, ud.covariance()) < 1e-14);
    }
}

/// A reading with correlated noise (a full 2×2 `R`) on a 3-state linear
/// model: decorrelated by `R`'s own factors, then fused one component at a
/// time; the `Ekf` fuses it as one vector.
#[test]
fn correlated_noise_is_decorrelated() {
    let model = LinearModel::without_control(
        Matrix3::new(1.0, DT, 0.5 * DT * DT, 0.0, 1.0, DT, 0.0, 0.0, 1.0),
        Matrix3::from_diagonal(&Vector3::new(1e-4, 1e-3, 1e-2)),
    )
    .unwrap();
    let sensor = LinearSensor::new(
        Matrix2x3::new(1.0, 0.0, 0.0, 0.3, 1.0, 0.0),
        Matrix2::new(0.04, 0.018, 0.018, 0.09), // correlation 0.3
    )
    .unwrap();
    let (x0, p0) = (Vector3::new(0.0, 1.0, 0.0), Matrix3::identity());
    let mut ekf = Ekf::new(x0, p0).unwrap();
    let mut ud = UdEkf::new(x0, p0).unwrap();
    for k in 0..100 {
        let t = k as f64 * DT;
        let z = Vector2::new(t + 0.1 * (7.0 * t).sin(), 0.3 * t + 1.0 + 0.1 * (5.0 * t).cos());
        ekf.predict(&model, &NO_INPUT, DT).unwrap();
        ud.predict(&model, &NO_INPUT, DT).unwrap();
        let (a, b) = (ekf.update(&sensor, &z).unwrap(), ud.update(&sensor, &z).unwrap());
        assert!((a.nis - b.nis).abs() < 1e-10 * a.nis.max(1.0));
        assert!((ekf.state() - ud.state()).amax() < 1e-10, "step {k}: state");
        assert!(gap(ud.covariance(), ekf.covariance()) < 1e-10, "step {k}");
    }
}

/// The case: `P₀ = 1e10 I`, `R = 1e-8`, `H = [1, 1]` then `[1, -1]`.
/// The information form gives `P⁺ = (1e-10 I + Hᵀ R⁻¹ H)⁻¹ = I / (2e8 +
/// 1e-10)`, variances 5e-9; the expanded update made `P` all zeros.
#[test]
fn a_huge_prior_and_two_readings_keep_the_noise() {
    let mut f = UdEkf::new(Vector2::zeros(), Matrix2::identity() * 1e10).unwrap();
    let sum = LinearSensor::new(Matrix1x2::new(1.0, 1.0), Matrix1::new(1e-8)).unwrap();
    let difference = LinearSensor::new(Matrix1x2::new(1.0, -1.0), Matrix1::new(1e-8)).unwrap();
    f.update(&sum, &Vector1::new(2.0)).unwrap();
    f.update(&difference, &Vector1::new(0.0)).unwrap();
    let exact = 1.0 / (2e8 + 1e-10);
    for i in 0..2 {
        let v = f.covariance()[(i, i)];
        assert!((v - exact).abs() < 1e-6 * exact, "variance {i}: {v:e} against {exact:e}");
    }
    assert!(f.covariance()[(0, 1)].abs() < 1e-6 * exact);
    // the estimate is the readings' solution, x = (1, 1)
    assert!((f.state() - Vector2::new(1.0, 1.0)).amax() < 1e-8);
    // and a third reading is weighed as it should be: NIS = y² / (H P Hᵀ + R)
    let third = f.update(&sum, &Vector1::new(2.0 + 1e-4)).unwrap();
    let expected = 1e-8 / (2.0 * exact + 1e-8);
    assert!((third.nis - expected).abs() < 1e-6 * expected, "NIS {} against {expected}", third.nis);
}

/// A long, badly scaled run (process noise 1e6 on one state, readings of
/// another with `R = 1e-12`, a state never read): the factors keep `P`
/// positive semi-definite and the variances those of the `Ekf` where it is
/// well conditioned (the unread state's variance grows exactly as `Q`
/// adds).
#[test]
fn a_badly_scaled_run_stays_a_covariance() {
    let model = LinearModel::without_control(
        Matrix3::new(1.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        Matrix3::from_diagonal(&Vector3::new(1e-9, 1e6, 1.0)),
    )
    .unwrap();
    let sensor = LinearSensor::new(nalgebra::Matrix1x3::new(1.0, 0.0, 0.0), Matrix1::new(1e-12)).unwrap();
    let mut f = UdEkf::new(Vector3::zeros(), Matrix3::identity()).unwrap();
    for k in 0..20_000 {
        f.predict(&model, &NO_INPUT, 1.0).unwrap();
        f.update(&sensor, &Vector1::new((k as f64).sin())).unwrap();
        check_covariance("P", f.covariance(), true).unwrap();
        let (_, d) = f.factors().unwrap();
        assert!(d.iter().all(|&v| v >= 0.0));
    }
    // the unread state: 1 + 20 000 steps of Q = 1
    assert!((f.covariance()[(2, 2)] - 20_001.0).abs() < 1e-9 * 20_001.0);
    // the read state: about R (its steady-state variance is R to first order)
    let v = f.covariance()[(0, 0)];
    assert!(v > 0.0 && v <= 1e-12 * (1.0 + 1e-9), "{v:e}");
}

/// A belief written through `reset` is factored at the next step: the run
/// goes on as a filter built from that belief would.
#[test]
fn a_reset_belief_is_factored_again() {
    let (model, sensor) = (Pendulum::new(), BobSensor::new());
    let mut f = UdEkf::new(Vector2::new(0.5, 0.0), Matrix2::identity() * 0.2).unwrap();
    f.predict(&model, &0.1, DT).unwrap();
    let (x, p) = (Vector2::new(0.7, -0.1), Matrix2::new(0.3, 0.1, 0.1, 0.2));
    f.reset(x, p).unwrap();
    let mut fresh = UdEkf::new(x, p).unwrap();
    assert_eq!(f.factors().unwrap(), fresh.factors().unwrap());
    let z = Vector2::new(0.6, 0.0);
    f.predict(&model, &0.1, DT).unwrap();
    fresh.predict(&model, &0.1, DT).unwrap();
    assert_eq!(f.update(&sensor, &z).unwrap().nis.to_bits(), fresh.update(&sensor, &z).unwrap().nis.to_bits());
    assert_eq!(f, fresh);
}

/// Bad input changes nothing, the factors included (the robustness suite
/// runs every bad input through this back-end too).
#[test]
fn bad_input_changes_nothing() {
    let mut f = UdEkf::new(Vector2::new(0.5, 0.0), Matrix2::identity() * 0.2).unwrap();
    let before = f.clone();
    let e = f.predict(&Pendulum::new(), &0.0, -1.0).unwrap_err();
    assert_eq!(e, Error::InvalidTimeStep { dt: -1.0 });
    let e = f.update(&BobSensor::new(), &Vector2::new(f64::NAN, 0.0)).unwrap_err();
    assert_eq!(e, Error::NonFinite { what: "measurement z" });
    assert_eq!(f, before);
}

/// Snapshots: a restored filter continues bit for bit (its factors
/// travel with it); malformed factors are refused; factors that no longer
/// multiply to `P`, or none, leave the belief to be factored at the next
/// step.
#[test]
fn snapshots_carry_the_factors() {
    let (model, sensor) = (Pendulum::new(), BobSensor::new());
    let mut f = UdEkf::new(Vector2::new(0.5, 0.0), Matrix2::identity() * 0.2).unwrap();
    let steps = |f: &mut UdEkf<Vector2<f64>>, from: usize, to: usize| {
        for k in from..to {
            let u = 0.3 * (0.2 * k as f64).cos();
            f.predict(&model, &u, DT).unwrap();
            f.update(&sensor, &Vector2::new(0.4 * (0.1 * k as f64).sin(), 0.0)).unwrap();
        }
    };
    steps(&mut f, 0, 30);
    let at_snapshot = f.clone();
    let json = estim_core::snapshot::to_json(&f).unwrap();
    let mut restored: UdEkf<Vector2<f64>> = estim_core::snapshot::from_json(&json).unwrap();
    assert_eq!(restored, f);
    steps(&mut f, 30, 60);
    steps(&mut restored, 30, 60);
    assert_eq!(restored, f, "the restored filter went another way");

    let value: serde_json::Value = serde_json::from_str(&json).unwrap();
    // a negative D is no factor: refused
    let mut edited = value.clone();
    edited["factors"][0] = serde_json::json!(-1.0);
    assert!(serde_json::from_value::<UdEkf<Vector2<f64>>>(edited).is_err());
    // no factors: read back, the belief factored at the first step
    let mut bare = value.clone();
    bare.as_object_mut().unwrap().remove("factors");
    let bare: UdEkf<Vector2<f64>> = serde_json::from_value(bare).unwrap();
    assert_eq!(bare.belief(), at_snapshot.belief());
    // factors that do not multiply to P (U's entry above the diagonal
    // changed, or P edited by hand): the belief is what the snapshot says,
    // and the factors are dropped as if absent
    let mut edited = value;
    let u01 = edited["factors"][2].as_f64().unwrap();
    edited["factors"][2] = serde_json::json!(2.0 * u01 + 1.0);
    let edited: UdEkf<Vector2<f64>> = serde_json::from_value(edited).unwrap();
    assert_eq!(edited, bare);
    let (u, d) = bare.factors().unwrap();
    assert!(gap(&(u * Matrix2::from_diagonal(&d) * u.transpose()), bare.covariance()) < 1e-14);
}
