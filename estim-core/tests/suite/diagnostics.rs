//! The tuning diagnostics against numbers known from elsewhere.
//!
//! - Sample mean and covariance of small data sets worked by hand.
//! - Variance intervals `(dof s² / χ²(0.975; dof), dof s² / χ²(0.025; dof))`
//!   with the quantiles from published tables (NIST/SEMATECH e-Handbook
//!   1.3.6.7.4; the digits as scipy.stats.chi2.ppf prints them).
//! - Coverage: an interval at 95 % covers the true variance in 95 % of
//!   repeated experiments (the definition of a confidence interval); over
//!   4,000 draws the observed rate has a binomial standard error of 0.34 %.
//! - The scalar random walk under a filter with a fixed, mis-tuned gain has
//!   closed-form innovation statistics (derived in `walk_theory`): the
//!   checks measure what the algebra predicts.
//! - Verdicts on a simulated constant-velocity KF with known Q and R: the
//!   true tuning passes at about the rate its bands allow, and Q x 0.01,
//!   Q x 100, R x 0.01 and R x 100 are each named.
#![deny(clippy::float_cmp)]

use approx::assert_relative_eq;
use estim_core::diagnostics::{Correlation, InnovationCheck, Level, NoiseEstimate, Verdict};
use estim_core::{Error, Gate, Kf, LinearModel, LinearSensor, NO_INPUT, Predict, Update};
use nalgebra::{Matrix1, Matrix1x2, Matrix2, Vector1, Vector2};
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};

// ---------------------------------------------------------------- R from a log

/// x = 1, 2, 3, 4 and y = 2, 1, 4, 3: both means 2.5, both variances
/// Σ d² / 3 = 5 / 3, covariance Σ dx dy / 3 = (0.75 · 4) / 3 = 1.
#[test]
fn sample_mean_and_covariance_by_hand() {
    let z = [Vector2::new(1.0, 2.0), Vector2::new(2.0, 1.0), Vector2::new(3.0, 4.0), Vector2::new(4.0, 3.0)];
    let e = NoiseEstimate::from_samples(&z, 0.95).unwrap();
    assert_eq!((e.samples, e.dof), (4, 3));
    assert_relative_eq!(e.mean, Vector2::new(2.5, 2.5), epsilon = 1e-14);
    assert_relative_eq!(e.covariance, Matrix2::new(5.0 / 3.0, 1.0, 1.0, 5.0 / 3.0), epsilon = 1e-14);
}

/// Two samples 0 and 2: s² = 2 on one degree of freedom, so the 95 %
/// interval is (2 / 5.023886, 2 / 0.000982069). Eleven samples 0..=10:
/// s² = 11, dof 10, interval (110 / 20.483177, 110 / 3.246973).
#[test]
fn variance_interval_from_chi_square_tables() {
    let e = NoiseEstimate::from_scalars(&[0.0, 2.0], 0.95).unwrap();
    assert_relative_eq!(e.covariance[(0, 0)], 2.0, epsilon = 1e-14);
    let (lo, hi) = e.variance_interval[0];
    assert_relative_eq!(lo, 2.0 / 5.023_886, max_relative = 1e-6);
    assert_relative_eq!(hi, 2.0 / 0.000_982_069, max_relative = 1e-5);

    let ten: Vec<f64> = (0..=10).map(f64::from).collect();
    let e = NoiseEstimate::from_scalars(&ten, 0.95).unwrap();
    assert_relative_eq!(e.covariance[(0, 0)], 11.0, epsilon = 1e-12);
    let (lo, hi) = e.variance_interval[0];
    assert_relative_eq!(lo, 110.0 / 20.483_177, max_relative = 1e-6);
    assert_relative_eq!(hi, 110.0 / 3.246_973, max_relative = 1e-6);
}

/// 4,000 logs of 10 samples each from N(0, R), R with correlated
/// components: each variance's 95 % interval covers the truth at
/// 95 % ± 1.5 % (4.4 binomial standard errors), and the mean of the
/// covariance estimates is R (unbiased: each entry within 4 standard errors).
#[test]
fn variance_interval_covers_at_its_rate() {
    let r = Matrix2::new(4.0, 0.6, 0.6, 0.25);
    let l = r.cholesky().unwrap().l();
    let mut rng = StdRng::seed_from_u64(11);
    let n01 = Normal::new(0.0, 1.0).unwrap();
    let trials = 4000;
    let mut covered = [0usize; 2];
    let mut sum = Matrix2::zeros();
    for _ in 0..trials {
        let z: Vec<Vector2<f64>> = (0..10)
            .map(|_| Vector2::new(3.0, -1.0) + l * Vector2::new(n01.sample(&mut rng), n01.sample(&mut rng)))
            .collect();
        let e = NoiseEstimate::from_samples(&z, 0.95).unwrap();
        for (i, c) in covered.iter_mut().enumerate() {
            let (lo, hi) = e.variance_interval[i];
            if lo <= r[(i, i)] && r[(i, i)] <= hi {
                *c += 1;
            }
        }
        sum += e.covariance;
    }
    for c in covered {
        let rate = c as f64 / trials as f64;
        assert!((rate - 0.95).abs() < 0.015, "coverage {rate}");
    }
    // var(s²) = 2 σ⁴ / dof for a Gaussian: the standard error of the mean of
    // 4,000 estimates of R_00 = 4 on 9 dof is 4 · √(2/9) / √4000 = 0.03
    let mean = sum / trials as f64;
    assert!((mean[(0, 0)] - 4.0).abs() < 4.0 * 4.0 * (2.0f64 / 9.0).sqrt() / (trials as f64).sqrt());
    assert!((mean[(1, 1)] - 0.25).abs() < 4.0 * 0.25 * (2.0f64 / 9.0).sqrt() / (trials as f64).sqrt());
}

/// Pooling two groups about their own means: scatter 2 (0, 2) plus scatter 8
/// (10, 12, 14) over 1 + 2 dof gives s² = 10 / 3.
#[test]
fn pooled_estimate_by_hand() {
    let a = NoiseEstimate::from_scalars(&[0.0, 2.0], 0.95).unwrap();
    let b = NoiseEstimate::from_scalars(&[10.0, 12.0, 14.0], 0.95).unwrap();
    let p = NoiseEstimate::pool(&[a, b]).unwrap();
    assert_eq!((p.samples, p.dof), (5, 3));
    assert_relative_eq!(p.covariance[(0, 0)], 10.0 / 3.0, epsilon = 1e-12);
    assert_relative_eq!(p.mean[0], (2.0 * 1.0 + 3.0 * 12.0) / 5.0, epsilon = 1e-12);
}

#[test]
fn noise_estimate_errors() {
    assert!(matches!(NoiseEstimate::from_scalars(&[], 0.95), Err(Error::NotEnoughData { needed: 2, found: 0, .. })));
    assert!(matches!(NoiseEstimate::from_scalars(&[1.0], 0.95), Err(Error::NotEnoughData { found: 1, .. })));
    assert!(matches!(NoiseEstimate::from_scalars(&[1.0, f64::NAN], 0.95), Err(Error::NonFinite { .. })));
    assert!(matches!(NoiseEstimate::from_scalars(&[1.0, 2.0], 1.0), Err(Error::InvalidParameter { .. })));
    assert!(matches!(NoiseEstimate::from_scalars(&[1.0, 2.0], f64::NAN), Err(Error::InvalidParameter { .. })));
    assert!(matches!(NoiseEstimate::<1>::pool(&[]), Err(Error::NotEnoughData { .. })));
    // rows read at run time: a 3-number row in a 2-D log
    let rows: Vec<Vec<f64>> = vec![vec![1.0, 2.0], vec![2.0, 1.0, 0.0]];
    assert!(matches!(NoiseEstimate::<2>::from_rows(&rows, 0.95), Err(Error::Dimension { expected: 2, found: 3, .. })));
    let rows = [[1.0, 2.0], [2.0, 1.0], [3.0, 4.0], [4.0, 3.0]];
    let by_rows = NoiseEstimate::<2>::from_rows(&rows, 0.95).unwrap();
    assert_relative_eq!(by_rows.covariance, Matrix2::new(5.0 / 3.0, 1.0, 1.0, 5.0 / 3.0), epsilon = 1e-14);
    let a = NoiseEstimate::from_scalars(&[0.0, 2.0], 0.95).unwrap();
    let b = NoiseEstimate::from_scalars(&[0.0, 2.0], 0.9).unwrap();
    assert!(matches!(NoiseEstimate::pool(&[a, b]), Err(Error::InvalidParameter { .. })));
}

// ------------------------------------------------------- the random-walk theory

/// The scalar random walk `x⁺ = x + w`, `z = x + v` (true variances `q`,
/// `r`) under a filter tuned with `q'`, `r'`, in steady state.
///
/// The filter's predicted variance solves `P'² - q' P' - q' r' = 0`, its gain
/// is `K = P' / (P' + r')` and its innovation variance `S' = P' + r'`. The
/// true prediction error `ε = x - x̂⁻` follows
/// `ε⁺ = (1 - K) ε + w - K v`, so its variance is
/// `P = (q + K² r) / (1 - (1 - K)²)`; the innovation `e = ε + v` has variance
/// `P + r` and lag-`l` covariance `(1 - K)^(l-1) ((1 - K) P - K r)`.
/// Hence `E[NIS] = (P + r) / S'` and
/// `ρ(l) = (1 - K)^(l-1) ((1 - K) P - K r) / (P + r)` (0 when `q' = q`,
/// `r' = r`).
struct WalkTheory {
    average_nis: f64,
    rho: [f64; 3],
}

fn walk_theory(q: f64, r: f64, q_filter: f64, r_filter: f64) -> WalkTheory {
    let p_filter = (q_filter + (q_filter * q_filter + 4.0 * q_filter * r_filter).sqrt()) / 2.0;
    let k = p_filter / (p_filter + r_filter);
    let s_filter = p_filter + r_filter;
    let p = (q + k * k * r) / (1.0 - (1.0 - k) * (1.0 - k));
    let rho1 = ((1.0 - k) * p - k * r) / (p + r);
    WalkTheory { average_nis: (p + r) / s_filter, rho: [rho1, (1.0 - k) * rho1, (1.0 - k) * (1.0 - k) * rho1] }
}

/// Runs the random walk for `steps` under a KF tuned with `q'`, `r'`,
/// started at its steady state, and returns its check.
fn walk_check(seed: u64, steps: usize, q: f64, r: f64, q_filter: f64, r_filter: f64) -> InnovationCheck {
    let walk = LinearModel::without_control(Matrix1::new(1.0), Matrix1::new(q_filter)).unwrap();
    let sensor = LinearSensor::new(Matrix1::new(1.0), Matrix1::new(r_filter)).unwrap();
    // start from the steady-state posterior so the run has no transient
    let p_prior = (q_filter + (q_filter * q_filter + 4.0 * q_filter * r_filter).sqrt()) / 2.0;
    let p_post = p_prior * r_filter / (p_prior + r_filter);
    let mut f = Kf::new(Vector1::new(0.0), Matrix1::new(p_post)).unwrap();
    let mut rng = StdRng::seed_from_u64(seed);
    let n01 = Normal::new(0.0, 1.0).unwrap();
    let mut x = 0.0;
    let mut check = InnovationCheck::new();
    for _ in 0..steps {
        x += q.sqrt() * n01.sample(&mut rng);
        f.predict(&walk, &NO_INPUT, 1.0).unwrap();
        let report = f.update(&sensor, &Vector1::new(x + r.sqrt() * n01.sample(&mut rng))).unwrap();
        check.record(&report).unwrap();
    }
    check
}

/// The measured average NIS and autocorrelations against the closed forms,
/// for the true tuning and four mis-tunings. Tolerances: 20,000 steps; the
/// autocorrelation's standard error is about 1/√N = 0.007 for white
/// innovations and a few times that for strongly correlated ones, so 0.04;
/// the average NIS within 6 % (its relative standard error is
/// `√(2 (1 + 2 Σ ρ²)/N)`, under 3 % here).
#[test]
fn random_walk_matches_closed_forms() {
    let (q, r) = (1.0, 1.0);
    for (qf, rf) in [(1.0, 1.0), (0.01, 1.0), (100.0, 1.0), (1.0, 0.01), (1.0, 100.0)] {
        let theory = walk_theory(q, r, qf, rf);
        let s = walk_check(3, 20_000, q, r, qf, rf).summary(3, 0.95).unwrap();
        assert_relative_eq!(s.average_nis, theory.average_nis, max_relative = 0.06);
        for (measured, expected) in s.autocorrelation.iter().zip(theory.rho) {
            assert!((measured - expected).abs() < 0.04, "q' {qf} r' {rf}: ρ {measured} against {expected}");
        }
    }
    // the theory itself: consistent tuning is white with NIS 1
    let t = walk_theory(2.0, 0.5, 2.0, 0.5);
    assert_relative_eq!(t.average_nis, 1.0, epsilon = 1e-12);
    assert!(t.rho[0].abs() < 1e-12);
}

// --------------------------------------------------------------- the verdicts

/// A constant-velocity target (`dt` 0.1 s, white acceleration q = 1) read in
/// position with R = 0.25, under a KF tuned with `q_scale · q` and
/// `r_scale · R`, for 1,000 steps after a 50-step warm-up.
fn cv_check(seed: u64, q_scale: f64, r_scale: f64) -> InnovationCheck {
    let dt: f64 = 0.1;
    let (q, r) = (1.0, 0.25);
    let q_matrix = Matrix2::new(dt.powi(4) / 4.0, dt.powi(3) / 2.0, dt.powi(3) / 2.0, dt * dt) * q;
    let f_matrix = Matrix2::new(1.0, dt, 0.0, 1.0);
    let model = LinearModel::without_control(f_matrix, q_matrix * q_scale).unwrap();
    let sensor = LinearSensor::new(Matrix1x2::new(1.0, 0.0), Matrix1::new(r * r_scale)).unwrap();
    let mut f = Kf::new(Vector2::new(0.0, 0.0), Matrix2::identity()).unwrap();
    let mut rng = StdRng::seed_from_u64(seed);
    let n01 = Normal::new(0.0, 1.0).unwrap();
    // Q = g gᵀ q with g = (dt²/2, dt): one white acceleration per step
    let g = Vector2::new(dt * dt / 2.0, dt) * q.sqrt();
    let mut x = Vector2::new(0.0, 0.0);
    let mut check = InnovationCheck::new();
    for k in 0..1050 {
        x = f_matrix * x + g * n01.sample(&mut rng);
        f.predict(&model, &NO_INPUT, dt).unwrap();
        let report = f.update(&sensor, &Vector1::new(x[0] + r.sqrt() * n01.sample(&mut rng))).unwrap();
        if k >= 50 {
            check.record(&report).unwrap();
        }
    }
    check
}

/// Over 40 seeds: the true tuning is called consistent in at least 28 (each
/// of the three tests — NIS band, lag-1 band, mean band — has a 5 % false
/// alarm rate, so about 86 % pass; 28 of 40 is 2.9 binomial standard
/// deviations below that). Each mis-tuning gets its verdict in at least 38
/// of 40: the effects are many times the bands' width.
#[test]
fn verdicts_on_a_simulated_kf() {
    let seeds = 0..40u64;
    let count = |q_scale: f64, r_scale: f64, verdict: Verdict| {
        seeds.clone().filter(|&s| cv_check(s, q_scale, r_scale).summary(10, 0.95).unwrap().verdict == verdict).count()
    };
    let consistent = count(1.0, 1.0, Verdict::Consistent);
    assert!(consistent >= 28, "consistent in {consistent} of 40");
    for (q_scale, r_scale, verdict) in [
        (0.01, 1.0, Verdict::ProcessNoiseTooSmall),
        (1.0, 100.0, Verdict::MeasurementNoiseTooLarge),
        (100.0, 1.0, Verdict::ProcessNoiseTooLarge),
        (1.0, 0.01, Verdict::MeasurementNoiseTooSmall),
    ] {
        let n = count(q_scale, r_scale, verdict);
        assert!(n >= 38, "Q x {q_scale}, R x {r_scale}: {verdict:?} in {n} of 40");
    }
}

/// The parts of a summary for the consistent run and for Q x 0.01: the NIS
/// band is χ²(N)/N at 2.5 % and 97.5 %; for N = 1000 the Wilson-Hilferty
/// cube-root formula `(1 - 2/(9N) ± 1.96 √(2/(9N)))³` gives 0.91426 and
/// 1.08953 (it is good to about 1e-5 at this N). The whiteness band is
/// 1.96 / √1000 = 0.0620.
#[test]
fn summary_fields() {
    let s = cv_check(1, 1.0, 1.0).summary(10, 0.95).unwrap();
    assert_eq!((s.samples, s.dimension, s.rejected, s.autocorrelation.len()), (1000, 1, 0, 10));
    assert_relative_eq!(s.nis_band.0, 0.914_26, max_relative = 5e-5);
    assert_relative_eq!(s.nis_band.1, 1.089_53, max_relative = 5e-5);
    assert_relative_eq!(s.correlation_band, 1.959_964 / 1000f64.sqrt(), max_relative = 1e-6);
    // white unit innovations: the mean's band is near 1.96 / √N too
    assert_relative_eq!(s.mean_band[0], 1.959_964 / 1000f64.sqrt(), max_relative = 0.15);
    let lagging = cv_check(1, 0.01, 1.0).summary(10, 0.95).unwrap();
    assert_eq!((lagging.nis_level, lagging.correlation), (Level::High, Correlation::Positive));
    assert!(lagging.lags_outside_band() > 0.5);
}

/// A 2-D random walk read in both coordinates with the true noises: the
/// pooled statistics are those of white unit innovations (average NIS near
/// m = 2, autocorrelation inside ±1.96 / √(N m)); ten seeds, at least seven
/// consistent.
#[test]
fn two_dimensional_innovations() {
    let mut consistent = 0;
    for seed in 0..10 {
        let q = Matrix2::new(0.5, 0.1, 0.1, 0.3);
        let r = Matrix2::new(0.2, -0.05, -0.05, 0.4);
        let walk = LinearModel::without_control(Matrix2::identity(), q).unwrap();
        let sensor = LinearSensor::new(Matrix2::identity(), r).unwrap();
        let mut f = Kf::new(Vector2::zeros(), Matrix2::identity()).unwrap();
        let (lq, lr) = (q.cholesky().unwrap().l(), r.cholesky().unwrap().l());
        let mut rng = StdRng::seed_from_u64(100 + seed);
        let n01 = Normal::new(0.0, 1.0).unwrap();
        let mut draw = || Vector2::new(n01.sample(&mut rng), n01.sample(&mut rng));
        let mut x = Vector2::zeros();
        let mut check = InnovationCheck::new();
        for k in 0..1050 {
            x += lq * draw();
            f.predict(&walk, &NO_INPUT, 1.0).unwrap();
            let report = f.update(&sensor, &(x + lr * draw())).unwrap();
            if k >= 50 {
                check.record(&report).unwrap();
            }
        }
        let s = check.summary(5, 0.95).unwrap();
        assert_eq!(s.dimension, 2);
        assert_relative_eq!(s.average_nis, 2.0, max_relative = 0.15);
        if s.verdict == Verdict::Consistent {
            consistent += 1;
        }
    }
    assert!(consistent >= 7, "{consistent} of 10");
}

/// A gated sensor's rejections are counted, not tested: a 99 % chi-square
/// gate on a consistent run rejects about 1 % of the readings, plus every
/// one of the injected 50 m outliers.
#[test]
fn rejected_reports_are_counted() {
    let model = LinearModel::without_control(Matrix1::new(1.0), Matrix1::new(1.0)).unwrap();
    let sensor =
        LinearSensor::new(Matrix1::new(1.0), Matrix1::new(1.0)).unwrap().with_gate(Gate::chi_square(0.99, 1).unwrap());
    let mut f = Kf::new(Vector1::new(0.0), Matrix1::new(1.0)).unwrap();
    let mut rng = StdRng::seed_from_u64(5);
    let n01 = Normal::new(0.0, 1.0).unwrap();
    let mut x = 0.0;
    let mut check = InnovationCheck::new();
    for k in 0..2000 {
        x += n01.sample(&mut rng);
        f.predict(&model, &NO_INPUT, 1.0).unwrap();
        let outlier = if k % 100 == 0 { 50.0 } else { 0.0 };
        let report = f.update(&sensor, &Vector1::new(x + n01.sample(&mut rng) + outlier)).unwrap();
        check.record(&report).unwrap();
    }
    let s = check.summary(3, 0.95).unwrap();
    assert_eq!(s.samples + s.rejected, 2000);
    // 20 outliers plus 1 % of 1980: 20 + 19.8 ± 3 · 4.4
    assert!((20..=47).contains(&s.rejected), "rejected {}", s.rejected);
    assert!(s.rejection_rate() > 0.01);
}

#[test]
fn innovation_check_errors() {
    let mut check = InnovationCheck::new();
    assert!(matches!(check.summary(3, 0.95), Err(Error::NotEnoughData { found: 0, .. })));
    check.record_normalized(1.0, &[1.0]).unwrap();
    // a 2-D innovation in a 1-D check
    assert!(matches!(check.record_normalized(2.0, &[1.0, 1.0]), Err(Error::Dimension { expected: 1, found: 2, .. })));
    assert!(matches!(check.record_normalized(f64::NAN, &[1.0]), Err(Error::NonFinite { .. })));
    assert!(matches!(check.record_normalized(1.0, &[f64::INFINITY]), Err(Error::NonFinite { .. })));
    assert!(matches!(check.record_normalized(1.0, &[]), Err(Error::Dimension { .. })));
    assert_eq!(check.len(), 1, "failed records leave the check unchanged");
    for v in [0.5, -0.3, 1.2] {
        check.record_normalized(v * v, &[v]).unwrap();
    }
    assert!(matches!(check.summary(3, 0.95), Err(Error::NotEnoughData { needed: 5, found: 4, .. })));
    assert!(matches!(check.summary(0, 0.95), Err(Error::InvalidParameter { .. })));
    assert!(matches!(check.summary(1, 1.5), Err(Error::InvalidParameter { .. })));
    assert!(check.summary(2, 0.95).is_ok());
}

/// A long run: a million white unit innovations give an average NIS band of
/// 1 ± 1.96 √(2 / 10⁶) to first order (0.99723, 1.00278 by the
/// Wilson-Hilferty formula) and pass, in well under a second in release.
#[test]
fn a_million_innovations() {
    let mut rng = StdRng::seed_from_u64(9);
    let n01 = Normal::new(0.0, 1.0).unwrap();
    let mut check = InnovationCheck::new();
    for _ in 0..1_000_000 {
        let v: f64 = n01.sample(&mut rng);
        check.record_normalized(v * v, &[v]).unwrap();
    }
    let s = check.summary(3, 0.95).unwrap();
    assert_relative_eq!(s.nis_band.0, 0.997_23, max_relative = 2e-5);
    assert_relative_eq!(s.nis_band.1, 1.002_78, max_relative = 2e-5);
    assert_eq!(s.nis_level, Level::InBand);
}

/// A random walk read in turn by two sensors, the second 2σ high without
/// the filter knowing: the estimate settles between them, so each sensor's
/// innovations are off zero by about 1σ — 15 times the mean's band over 500
/// readings. In every one of 40 seeds both checks flag the bias, with the
/// right signs; the verdict is `Biased` in at least 72 of the 80 checks
/// (each sensor's innovations are near white, but the filter leans towards
/// each reading in turn, which can show as a slightly negative lag-1
/// correlation: then the verdict names the NIS and correlation instead).
#[test]
fn an_unknown_offset_is_called_biased() {
    let walk = LinearModel::without_control(Matrix1::new(1.0), Matrix1::new(0.01)).unwrap();
    let sensor = LinearSensor::new(Matrix1::new(1.0), Matrix1::new(1.0)).unwrap();
    let mut called_biased = 0;
    for seed in 0..40 {
        let mut f = Kf::new(Vector1::new(0.0), Matrix1::new(1.0)).unwrap();
        let mut rng = StdRng::seed_from_u64(200 + seed);
        let n01 = Normal::new(0.0, 1.0).unwrap();
        let (mut x, mut unbiased, mut offset) = (0.0, InnovationCheck::new(), InnovationCheck::new());
        for k in 0..1100 {
            x += 0.1 * n01.sample(&mut rng);
            f.predict(&walk, &NO_INPUT, 1.0).unwrap();
            let high = k % 2 == 1;
            let z = x + n01.sample(&mut rng) + if high { 2.0 } else { 0.0 };
            let report = f.update(&sensor, &Vector1::new(z)).unwrap();
            if k >= 100 {
                if high { offset.record(&report).unwrap() } else { unbiased.record(&report).unwrap() }
            }
        }
        let (a, b) = (unbiased.summary(10, 0.95).unwrap(), offset.summary(10, 0.95).unwrap());
        assert!(a.biased && b.biased, "seed {seed}");
        assert!(a.mean[0] < -0.5 && b.mean[0] > 0.5, "means {} and {}", a.mean[0], b.mean[0]);
        called_biased += [a.verdict, b.verdict].iter().filter(|v| **v == Verdict::Biased).count();
    }
    assert!(called_biased >= 72, "Biased in {called_biased} of 80");
}
