//! Kalman filter numbers that are known in closed form, from every back-end.
//!
//! - The seed's battery (A = 1, H = 1, Q = 0, R = 4, x0 = 14, P0 = 6): with
//!   no process noise the scalar filter is recursive least squares, so in
//!   information form `1/P_n = 1/P0 + n/R`, `x_n = P_n (x0/P0 + Σ z_i / R)`
//!   and the gain is `K_n = P_{n-1} / (P_{n-1} + R)` (= `P_n / R`).
//! - With Q > 0 the posterior variance converges to the fixed point of the
//!   scalar Riccati recursion `P = (P + Q) R / (P + Q + R)`, i.e. of
//!   `P² + Q P - Q R = 0`: `P∞ = (-Q + √(Q² + 4 Q R)) / 2`, gain `P∞ / R`.
//! - The innovation report: `NIS = y² / S` and
//!   `log N(y; 0, S) = -½ (ln(2π S) + y² / S)` for a scalar, and
//!   `-½ (yᵀ S⁻¹ y + ln det S + 2 ln 2π)` for a 2-vector with S inverted by
//!   hand.
//! - The unscented transform is exact on linear models, so the UKF (Merwe
//!   and Julier points alike) equals the KF to rounding.
#![deny(clippy::float_cmp)]

use approx::assert_relative_eq;
use estim_core::sigma_points::SigmaPoints;
use estim_core::{Ekf, Estimator, Kf, LinearModel, LinearSensor, NO_INPUT, Predict, Ukf, Update};
use nalgebra::{Matrix1, Matrix2, Matrix2x1, Vector1, Vector2};
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};
use std::f64::consts::PI;

const R: f64 = 4.0;
const X0: f64 = 14.0;
const P0: f64 = 6.0;

/// One step of a scalar filter: the gain applied, the posterior, and the
/// report's statistics.
#[derive(Debug, Clone, Copy)]
struct Step {
    gain: f64,
    x: f64,
    p: f64,
    nis: f64,
    log_likelihood: f64,
}

/// Battery readings: a constant 14.8 V read with σ = 2 (R = 4), seeded.
fn readings(n: usize, seed: u64) -> Vec<f64> {
    let mut rng = StdRng::seed_from_u64(seed);
    let noise = Normal::new(0.0, R.sqrt()).unwrap();
    (0..n).map(|_| 14.8 + noise.sample(&mut rng)).collect()
}

fn battery_model(q: f64) -> (LinearModel<1, 0>, LinearSensor<1, 1>) {
    (
        LinearModel::without_control(Matrix1::new(1.0), Matrix1::new(q)).unwrap(),
        LinearSensor::new(Matrix1::new(1.0), Matrix1::new(R)).unwrap(),
    )
}

/// Predict then update for every reading.
fn run_scalar<F>(mut f: F, q: f64, z: &[f64]) -> Vec<Step>
where
    F: Predict<LinearModel<1, 0>> + Update<LinearSensor<1, 1>>,
{
    let (model, sensor) = battery_model(q);
    z.iter()
        .map(|z| {
            f.predict(&model, &NO_INPUT, 1.0).unwrap();
            let report = f.update(&sensor, &Vector1::new(*z)).unwrap();
            assert!(report.accepted);
            Step {
                gain: report.gain[(0, 0)],
                x: f.state()[0],
                p: f.covariance()[(0, 0)],
                nis: report.nis,
                log_likelihood: report.log_likelihood(),
            }
        })
        .collect()
}

fn kf() -> Kf<Vector1<f64>> {
    Kf::new(Vector1::new(X0), Matrix1::new(P0)).unwrap()
}
fn ekf() -> Ekf<Vector1<f64>> {
    Ekf::new(Vector1::new(X0), Matrix1::new(P0)).unwrap()
}
fn ukf(points: SigmaPoints) -> Ukf<Vector1<f64>> {
    Ukf::new(Vector1::new(X0), Matrix1::new(P0), points).unwrap()
}

/// The scalar sigma-point sets used: Merwe with α = 0.5 (a small α makes
/// the centre weight huge and costs digits to cancellation) and Julier with
/// κ = 2 (n + κ = 3, Julier and Uhlmann's choice for Gaussians).
fn point_sets() -> [SigmaPoints; 2] {
    [SigmaPoints::merwe(0.5, 2.0, 0.0), SigmaPoints::julier(2.0)]
}

/// The battery's closed form, checked against a run.
fn check_battery(steps: &[Step], z: &[f64]) {
    let mut sum_z = 0.0;
    for (i, (step, z)) in steps.iter().zip(z).enumerate() {
        let n = (i + 1) as f64;
        sum_z += z;
        let p_prev = 1.0 / (1.0 / P0 + (n - 1.0) / R);
        let p_n = 1.0 / (1.0 / P0 + n / R);
        let x_n = p_n * (X0 / P0 + sum_z / R);
        assert_relative_eq!(step.p, p_n, max_relative = 1e-12);
        assert_relative_eq!(step.gain, p_prev / (p_prev + R), max_relative = 1e-12);
        assert_relative_eq!(step.gain, p_n / R, max_relative = 1e-12);
        assert_relative_eq!(step.x, x_n, max_relative = 1e-12);
    }
}

#[test]
fn battery_kf_matches_recursive_least_squares() {
    let z = readings(50, 1);
    check_battery(&run_scalar(kf(), 0.0, &z), &z);
}

#[test]
fn battery_ekf_matches_recursive_least_squares() {
    let z = readings(50, 1);
    check_battery(&run_scalar(ekf(), 0.0, &z), &z);
}

#[test]
fn battery_ukf_matches_recursive_least_squares() {
    let z = readings(50, 1);
    for points in point_sets() {
        check_battery(&run_scalar(ukf(points), 0.0, &z), &z);
    }
}

/// The first step by hand, with Q = 0.5 and z = 15: prior P⁻ = 6.5,
/// y = 1, S = 10.5, K = 6.5/10.5, x⁺ = 14 + K, P⁺ = 6.5 · 4 / 10.5.
#[test]
fn first_step_by_hand() {
    let expected = Step {
        gain: 6.5 / 10.5,
        x: 14.0 + 6.5 / 10.5,
        p: 6.5 * 4.0 / 10.5,
        nis: 1.0 / 10.5,
        log_likelihood: -0.5 * ((2.0 * PI * 10.5).ln() + 1.0 / 10.5),
    };
    let runs = [
        run_scalar(kf(), 0.5, &[15.0]),
        run_scalar(ekf(), 0.5, &[15.0]),
        run_scalar(ukf(point_sets()[0]), 0.5, &[15.0]),
        run_scalar(ukf(point_sets()[1]), 0.5, &[15.0]),
    ];
    for run in runs {
        let s = run[0];
        assert_relative_eq!(s.gain, expected.gain, max_relative = 1e-13);
        assert_relative_eq!(s.x, expected.x, max_relative = 1e-13);
        assert_relative_eq!(s.p, expected.p, max_relative = 1e-13);
        assert_relative_eq!(s.nis, expected.nis, max_relative = 1e-13);
        assert_relative_eq!(s.log_likelihood, expected.log_likelihood, max_relative = 1e-13);
    }
}

/// `P∞ = (-Q + √(Q² + 4 Q R)) / 2` and `K∞ = P∞ / R`, after enough steps
/// for the recursion to settle (it contracts by about (1 - K)² per step).
#[test]
fn steady_state_gain_is_the_riccati_fixed_point() {
    for q in [0.5, 0.05] {
        let p_inf = (-q + (q * q + 4.0 * q * R).sqrt()) / 2.0;
        // the fixed point really solves P = (P + Q) R / (P + Q + R)
        assert_relative_eq!(p_inf, (p_inf + q) * R / (p_inf + q + R), max_relative = 1e-14);
        let k_inf = p_inf / R;

        let z = readings(400, 2);
        let runs = [
            run_scalar(kf(), q, &z),
            run_scalar(ekf(), q, &z),
            run_scalar(ukf(point_sets()[0]), q, &z),
            run_scalar(ukf(point_sets()[1]), q, &z),
        ];
        for run in runs {
            let last = run.last().unwrap();
            assert_relative_eq!(last.p, p_inf, max_relative = 1e-12);
            assert_relative_eq!(last.gain, k_inf, max_relative = 1e-12);
        }
    }
}

/// Every step's report against `y²/S` and `-½(ln 2πS + y²/S)` computed from
/// the belief just before the update.
#[test]
fn scalar_innovation_statistics() {
    let (model, sensor) = battery_model(0.3);
    let z = readings(30, 3);
    let mut f = kf();
    for z in z {
        f.predict(&model, &NO_INPUT, 1.0).unwrap();
        let (x, p) = (f.state()[0], f.covariance()[(0, 0)]);
        let (y, s) = (z - x, p + R);
        let report = f.update(&sensor, &Vector1::new(z)).unwrap();
        assert_relative_eq!(report.residual[0], y, max_relative = 1e-12);
        assert_relative_eq!(report.covariance[(0, 0)], s, max_relative = 1e-12);
        assert_relative_eq!(report.nis, y * y / s, max_relative = 1e-12);
        let ll = -0.5 * ((2.0 * PI * s).ln() + y * y / s);
        assert_relative_eq!(report.log_likelihood(), ll, max_relative = 1e-12);
        assert_relative_eq!(report.likelihood(), ll.exp(), max_relative = 1e-12);
        // the normalised residual is y / √S
        assert_relative_eq!(report.normalized_residual()[0], y / s.sqrt(), max_relative = 1e-12);
    }
}

/// A 2-D innovation with S inverted by hand: `P0 = [[2, ½], [½, 1]]`,
/// `H = I`, `R = diag(1, 2)` give `S = [[3, ½], [½, 3]]`, `det S = 35/4`,
/// `S⁻¹ = [[3, -½], [-½, 3]] · 4/35`.
#[test]
fn two_dimensional_innovation_statistics() {
    let sensor = LinearSensor::new(Matrix2::identity(), Matrix2::new(1.0, 0.0, 0.0, 2.0)).unwrap();
    let x = Vector2::new(1.0, -1.0);
    let z = Vector2::new(2.5, 0.5);
    let y = z - x;
    let det: f64 = 35.0 / 4.0;
    let s_inv = Matrix2::new(3.0, -0.5, -0.5, 3.0) / det;
    let nis = (y.transpose() * s_inv * y)[(0, 0)];
    // y = (1.5, 1.5): yᵀ S⁻¹ y = 1.5² (3 - ½ - ½ + 3) / det = 11.25 · 4/35
    assert_relative_eq!(nis, 11.25 * 4.0 / 35.0, max_relative = 1e-14);
    let ll = -0.5 * (nis + det.ln() + 2.0 * (2.0 * PI).ln());

    let p0 = Matrix2::new(2.0, 0.5, 0.5, 1.0);
    let mut kf = Kf::new(x, p0).unwrap();
    let mut ekf = Ekf::new(x, p0).unwrap();
    let mut ukf = Ukf::new(x, p0, SigmaPoints::merwe(0.5, 2.0, 0.0)).unwrap();
    let reports = [kf.update(&sensor, &z).unwrap(), ekf.update(&sensor, &z).unwrap(), ukf.update(&sensor, &z).unwrap()];
    for r in reports {
        assert_relative_eq!(r.covariance, Matrix2::new(3.0, 0.5, 0.5, 3.0), max_relative = 1e-12);
        assert_relative_eq!(r.nis, nis, max_relative = 1e-12);
        assert_relative_eq!(r.log_likelihood(), ll, max_relative = 1e-12);
        // K = P S⁻¹ (H = I)
        assert_relative_eq!(r.gain, p0 * s_inv, max_relative = 1e-12);
    }
}

/// A 2-D constant-velocity model with an acceleration input and position
/// readings: KF, EKF, UKF (Merwe) and UKF (Julier) agree at every step to
/// rounding, on the estimate, covariance, gain and NIS.
#[test]
fn all_back_ends_agree_on_a_linear_model() {
    let dt = 0.1;
    let model = LinearModel::new(
        Matrix2::new(1.0, dt, 0.0, 1.0),
        Matrix2x1::new(0.5 * dt * dt, dt),
        Matrix2::new(dt.powi(3) / 3.0, dt.powi(2) / 2.0, dt.powi(2) / 2.0, dt) * 0.2,
    )
    .unwrap();
    let sensor = LinearSensor::new(nalgebra::Matrix1x2::new(1.0, 0.0), Matrix1::new(0.3)).unwrap();
    let (x0, p0) = (Vector2::new(0.0, 1.0), Matrix2::new(1.0, 0.2, 0.2, 0.5));

    let mut kf = Kf::new(x0, p0).unwrap();
    let mut ekf = Ekf::new(x0, p0).unwrap();
    // n = 2: Merwe α = 0.5 (λ = -1.5), Julier κ = 1 (n + κ = 3)
    let mut merwe = Ukf::new(x0, p0, SigmaPoints::merwe(0.5, 2.0, 0.0)).unwrap();
    let mut julier = Ukf::new(x0, p0, SigmaPoints::julier(1.0)).unwrap();

    let mut rng = StdRng::seed_from_u64(4);
    let noise = Normal::new(0.0, 0.3_f64.sqrt()).unwrap();
    for k in 0..50 {
        let u = Vector1::new((0.2 * k as f64).cos());
        let z = Vector1::new(0.1 * k as f64 + noise.sample(&mut rng));
        kf.predict(&model, &u, dt).unwrap();
        ekf.predict(&model, &u, dt).unwrap();
        merwe.predict(&model, &u, dt).unwrap();
        julier.predict(&model, &u, dt).unwrap();
        let reference = kf.update(&sensor, &z).unwrap();
        let others =
            [ekf.update(&sensor, &z).unwrap(), merwe.update(&sensor, &z).unwrap(), julier.update(&sensor, &z).unwrap()];
        for r in &others {
            assert_relative_eq!(r.gain, reference.gain, epsilon = 1e-14, max_relative = 1e-12);
            assert_relative_eq!(r.nis, reference.nis, epsilon = 1e-14, max_relative = 1e-12);
        }
        for (x, p) in [
            (ekf.state(), ekf.covariance()),
            (merwe.state(), merwe.covariance()),
            (julier.state(), julier.covariance()),
        ] {
            assert_relative_eq!(*x, *kf.state(), epsilon = 1e-14, max_relative = 1e-12);
            assert_relative_eq!(*p, *kf.covariance(), epsilon = 1e-14, max_relative = 1e-12);
        }
    }
}
