//! The classic filters against closed forms and against a second method.
//!
//! Where the expected numbers come from:
//! - running average: the batch mean `Σ z_i / n` of the samples so far, and
//!   the Kalman filter of a constant with `Q = 0` and a huge `P0`, whose
//!   estimate in information form is `(x0/P0 + Σz/R) / (1/P0 + n/R)` — the
//!   mean to a relative `R / (n P0)` — and whose gain is `1 / (n + R/P0)`;
//! - moving average: the batch mean of the last `min(n, N)` samples;
//! - low-pass: the step response `1 - (1 - α)^n` from 0, the continuous RC
//!   response `1 - e^{-t/τ}` at `t = n dt` for `α = 1 - e^{-dt/τ}`, and the
//!   Kalman filter of a random walk started at its Riccati fixed point
//!   `P∞`, whose gain is then `K∞` at every step (the battery lab's closed
//!   form: prior `M = (Q + √(Q² + 4QR)) / 2`, `K∞ = M / (M + R)`,
//!   `P∞ = K∞ R`).
#![deny(clippy::float_cmp)]

use approx::assert_relative_eq;
use estim_core::classic::{LowPass, MovingAverage, RunningAverage, Sample, StreamFilter};
use estim_core::{Error, Estimator, Kf, LinearModel, LinearSensor, NO_INPUT, Predict, Update};
use nalgebra::{Matrix1, Vector1, Vector2};
use proptest::prelude::*;
use proptest::test_runner::{FileFailurePersistence, RngSeed};
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};

/// `n` samples `mean + N(0, std²)`, seeded.
fn noisy(n: usize, mean: f64, std: f64, seed: u64) -> Vec<f64> {
    let mut rng = StdRng::seed_from_u64(seed);
    let noise = Normal::new(0.0, std).unwrap();
    (0..n).map(|_| mean + noise.sample(&mut rng)).collect()
}

fn batch_mean(z: &[f64]) -> f64 {
    z.iter().sum::<f64>() / z.len() as f64
}

/// Every estimate `f` gives while pushing `z`.
fn run<F: StreamFilter>(f: &mut F, z: &[F::Sample]) -> Vec<F::Sample> {
    z.iter().map(|&z| f.push(z).unwrap()).collect()
}

#[test]
fn running_average_is_the_batch_mean() {
    let z = noisy(1000, 14.4, 2.0, 1);
    let mut f = RunningAverage::new();
    assert!(f.estimate().is_none());
    for (n, x) in run(&mut f, &z).into_iter().enumerate() {
        assert_relative_eq!(x, batch_mean(&z[..=n]), max_relative = 1e-13);
    }
    assert_eq!(f.count(), 1000);
}

#[test]
fn running_average_is_the_kalman_filter_of_a_constant_with_no_prior() {
    // A = 1, Q = 0, H = 1, R = 4, x0 = 0, P0 = 1e12: the prior's weight
    // 1/P0 is 1e-12 against n/R, so the KF's estimate is the mean to a
    // relative R / (n P0) ≤ 4e-12 and its gain 1/(n + R/P0) is 1/n to the same
    let (r, p0) = (4.0, 1e12);
    let still = LinearModel::without_control(Matrix1::new(1.0), Matrix1::new(0.0)).unwrap();
    let meter = LinearSensor::new(Matrix1::new(1.0), Matrix1::new(r)).unwrap();
    let mut kf = Kf::new(Vector1::new(0.0), Matrix1::new(p0)).unwrap();
    let mut average = RunningAverage::new();
    for (i, z) in noisy(500, 14.4, 2.0, 2).into_iter().enumerate() {
        let n = (i + 1) as f64;
        kf.predict(&still, &NO_INPUT, 1.0).unwrap();
        let report = kf.update(&meter, &Vector1::new(z)).unwrap();
        let mean = average.push(z).unwrap();
        assert_relative_eq!(kf.state()[0], mean, max_relative = 1e-9);
        assert_relative_eq!(report.gain[(0, 0)], 1.0 / n, max_relative = 1e-9);
        // and the closed form of the KF itself, prior included
        assert_relative_eq!(kf.state()[0], mean / (1.0 + r / (n * p0)), max_relative = 1e-12);
    }
}

#[test]
fn moving_average_is_the_batch_mean_of_the_last_n() {
    let z = noisy(200, -3.0, 5.0, 3);
    for window in [1, 2, 3, 7, 50, 200, 300] {
        let mut f = MovingAverage::new(window).unwrap();
        assert!(f.is_empty() && f.estimate().is_none());
        for (n, &zn) in z.iter().enumerate() {
            let x = f.push(zn).unwrap();
            let from = (n + 1).saturating_sub(window);
            assert_relative_eq!(x, batch_mean(&z[from..=n]), max_relative = 1e-12);
            assert_eq!(f.len(), (n + 1).min(window));
        }
        assert_eq!(f.is_full(), window <= z.len());
        assert_eq!(f.window(), window);
    }
}

/// The textbook recursion `sum += z_new - z_oldest`, for comparison.
fn naive_moving_means(z: &[f64], window: usize) -> Vec<f64> {
    let mut sum = 0.0;
    (0..z.len())
        .map(|i| {
            sum += z[i];
            if i >= window {
                sum -= z[i - window];
            }
            sum / (i + 1).min(window) as f64
        })
        .collect()
}

#[test]
fn moving_average_forgets_a_huge_burst_completely() {
    // 30 samples near 1e15 then small ones near 1: once the burst has left
    // the window, the mean must be that of the small samples to full
    // precision. The reference is the batch mean of the last N, summed from
    // scratch. The textbook recursion keeps the burst's rounding (an ulp of
    // 1e16 is 2) for ever (0.59 off here); the assertion on it shows this case
    // can fail.
    let window = 10;
    let mut z = noisy(30, 1e15, 1e3, 4);
    z.extend(noisy(200, 1.0, 0.3, 5));
    let mut f = MovingAverage::new(window).unwrap();
    let ours = run(&mut f, &z);
    let naive = naive_moving_means(&z, window);
    let mut naive_worst: f64 = 0.0;
    for n in 30 + window - 1..z.len() {
        let expected = batch_mean(&z[n + 1 - window..=n]);
        assert_relative_eq!(ours[n], expected, max_relative = 1e-14);
        naive_worst = naive_worst.max((naive[n] - expected).abs());
    }
    assert!(naive_worst > 1e-3, "the textbook recursion was expected to drift here, got {naive_worst:e}");
}

#[test]
fn moving_average_does_not_drift_over_two_million_samples() {
    // an offset of 1e6 with unit noise: the plain recursion's rounding walks
    // with the square root of the stream length; ours stays at the level of
    // one window's sum. Reference: the batch mean of the last N.
    let window = 100;
    let z = noisy(2_000_000, 1e6, 1.0, 6);
    let mut f = MovingAverage::new(window).unwrap();
    let naive = naive_moving_means(&z, window);
    let (mut ours_worst, mut naive_worst): (f64, f64) = (0.0, 0.0);
    for (n, &zn) in z.iter().enumerate() {
        let x = f.push(zn).unwrap();
        if n >= window && n % 1000 == 0 {
            let expected = batch_mean(&z[n + 1 - window..=n]);
            ours_worst = ours_worst.max((x - expected).abs());
            naive_worst = naive_worst.max((naive[n] - expected).abs());
        }
    }
    // the reference's own rounding is that of 100 additions near 1e8 (ulp
    // 1.5e-8), divided by 100: about 1e-9 on the mean. Measured (seed 6):
    // ours 9.3e-10, the textbook recursion 2.0e-8.
    assert!(ours_worst < 5e-9, "moving average drifted by {ours_worst:e}");
    assert!(ours_worst < naive_worst, "ours {ours_worst:e} against the textbook recursion's {naive_worst:e}");
}

#[test]
fn low_pass_step_response_is_one_minus_one_minus_alpha_to_the_n() {
    for alpha in [0.05, 0.2, 0.5, 1.0] {
        let mut f = LowPass::new(alpha).unwrap().starting_at(0.0).unwrap();
        assert_relative_eq!(f.estimate().unwrap(), 0.0);
        for n in 1..=100 {
            let x = f.push(1.0).unwrap();
            let expected: f64 = 1.0 - (1.0 - alpha).powi(n);
            assert_relative_eq!(x, expected, epsilon = 1e-13);
        }
    }
}

#[test]
fn low_pass_from_a_time_constant_samples_the_rc_step_response() {
    // α = 1 - e^{-dt/τ}: after n samples of a unit step, 1 - e^{-n dt/τ}
    let (tau, dt) = (0.5, 0.01);
    let mut f = LowPass::from_time_constant(tau, dt).unwrap().starting_at(0.0).unwrap();
    assert_relative_eq!(f.alpha(), 1.0 - (-dt / tau).exp(), max_relative = 1e-12);
    assert_relative_eq!(f.time_constant(dt), tau, max_relative = 1e-12);
    for n in 1..=200 {
        let x = f.push(1.0).unwrap();
        assert_relative_eq!(x, 1.0 - (-(n as f64) * dt / tau).exp(), epsilon = 1e-12);
    }
    // at t = τ: 1 - 1/e
    let mut g = LowPass::from_time_constant(tau, dt).unwrap().starting_at(0.0).unwrap();
    let at_tau = (0..50).map(|_| g.push(1.0).unwrap()).last().unwrap();
    assert_relative_eq!(at_tau, 1.0 - (-1.0f64).exp(), epsilon = 1e-12);
    // a tiny time step keeps its precision: α ≈ dt/τ, not 0
    let tiny = LowPass::<f64>::from_time_constant(1.0, 1e-20).unwrap();
    assert_relative_eq!(tiny.alpha(), 1e-20, max_relative = 1e-12);
}

#[test]
fn low_pass_is_the_steady_state_kalman_filter_of_a_random_walk() {
    let (q, r): (f64, f64) = (0.01, 4.0);
    let m = 0.5 * (q + (q * q + 4.0 * q * r).sqrt());
    let k_inf = m / (m + r);
    let p_inf = k_inf * r;
    let walk = LinearModel::without_control(Matrix1::new(1.0), Matrix1::new(q)).unwrap();
    let meter = LinearSensor::new(Matrix1::new(1.0), Matrix1::new(r)).unwrap();
    let mut kf = Kf::new(Vector1::new(14.0), Matrix1::new(p_inf)).unwrap();
    let mut low_pass = LowPass::new(k_inf).unwrap().starting_at(14.0).unwrap();
    for z in noisy(300, 14.4, 2.0, 7) {
        kf.predict(&walk, &NO_INPUT, 1.0).unwrap();
        let report = kf.update(&meter, &Vector1::new(z)).unwrap();
        assert_relative_eq!(report.gain[(0, 0)], k_inf, max_relative = 1e-12);
        assert_relative_eq!(kf.state()[0], low_pass.push(z).unwrap(), max_relative = 1e-12);
    }
}

/// Filtering 2-vectors is filtering each component on its own.
fn vector_matches_components<F, G>(make_vector: impl Fn() -> F, make_scalar: impl Fn() -> G)
where
    F: StreamFilter<Sample = Vector2<f64>>,
    G: StreamFilter<Sample = f64>,
{
    let a = noisy(120, 3.0, 1.0, 8);
    let b = noisy(120, -40.0, 9.0, 9);
    let z: Vec<Vector2<f64>> = a.iter().zip(&b).map(|(&a, &b)| Vector2::new(a, b)).collect();
    let both = run(&mut make_vector(), &z);
    let first = run(&mut make_scalar(), &a);
    let second = run(&mut make_scalar(), &b);
    for i in 0..z.len() {
        // the same operations in the same order: equal to the last bit
        assert_relative_eq!(both[i][0], first[i], max_relative = 0.0);
        assert_relative_eq!(both[i][1], second[i], max_relative = 0.0);
    }
}

#[test]
fn vectors_are_filtered_component_by_component() {
    vector_matches_components(RunningAverage::new, RunningAverage::new);
    vector_matches_components(|| MovingAverage::new(7).unwrap(), || MovingAverage::new(7).unwrap());
    vector_matches_components(|| LowPass::new(0.3).unwrap(), || LowPass::new(0.3).unwrap());
}

#[test]
fn bad_parameters_are_typed_errors() {
    assert!(matches!(MovingAverage::<f64>::new(0), Err(Error::InvalidParameter { what: "window", .. })));
    assert!(matches!(MovingAverage::<f64>::new(usize::MAX), Err(Error::InvalidParameter { what: "window", .. })));
    for alpha in [0.0, -0.1, 1.0 + 1e-12, f64::NAN, f64::INFINITY, -f64::INFINITY] {
        assert!(matches!(LowPass::<f64>::new(alpha), Err(Error::InvalidParameter { what: "alpha", .. })), "{alpha}");
    }
    for (tau, dt) in [(0.0, 0.1), (-1.0, 0.1), (f64::NAN, 0.1), (f64::INFINITY, 0.1), (1.0, 0.0), (1.0, f64::NAN)] {
        assert!(
            matches!(LowPass::<f64>::from_time_constant(tau, dt), Err(Error::InvalidParameter { .. })),
            "tau {tau} dt {dt}"
        );
    }
    // dt/τ = 1e-300/1e300 underflows to 0, so would α: refused, not a filter that never moves
    assert!(matches!(LowPass::<f64>::from_time_constant(1e300, 1e-300), Err(Error::InvalidParameter { .. })));
    assert!(matches!(LowPass::new(0.5).unwrap().starting_at(f64::NAN), Err(Error::NonFinite { .. })));
    // α = 1 is valid: the estimate is the last sample
    let mut pass = LowPass::new(1.0).unwrap();
    run(&mut pass, &[3.0, -7.5]);
    assert_relative_eq!(pass.estimate().unwrap(), -7.5);
    assert_relative_eq!(pass.time_constant(0.1), 0.0);
}

/// A non-finite sample is refused and changes nothing: the filter afterwards
/// is equal to a copy taken before, and continues exactly as the copy does.
fn refuses_non_finite<F>(mut f: F, good: &[F::Sample], bad: &[F::Sample], next: F::Sample)
where
    F: StreamFilter + Clone + PartialEq + std::fmt::Debug,
{
    run(&mut f, good);
    let before = f.clone();
    for &z in bad {
        assert!(matches!(f.push(z), Err(Error::NonFinite { what: "sample" })), "{z:?}");
        assert_eq!(f, before);
    }
    let mut copy = before.clone();
    assert_eq!(f.push(next).unwrap().all_finite(), copy.push(next).unwrap().all_finite());
    assert_eq!(f, copy);
}

#[test]
fn non_finite_samples_leave_the_filter_unchanged() {
    let good = noisy(15, 1.0, 1.0, 10);
    let bad = [f64::NAN, f64::INFINITY, -f64::INFINITY];
    refuses_non_finite(RunningAverage::new(), &good, &bad, 2.0);
    refuses_non_finite(MovingAverage::new(4).unwrap(), &good, &bad, 2.0);
    refuses_non_finite(MovingAverage::new(40).unwrap(), &good, &bad, 2.0);
    refuses_non_finite(LowPass::new(0.1).unwrap(), &good, &bad, 2.0);
    // before any sample, too
    refuses_non_finite(RunningAverage::new(), &[], &bad, 2.0);
    // one bad component spoils a vector
    let good_v = [Vector2::new(1.0, 2.0), Vector2::new(3.0, 4.0)];
    let bad_v = [Vector2::new(1.0, f64::NAN), Vector2::new(f64::INFINITY, 0.0)];
    refuses_non_finite(MovingAverage::new(3).unwrap(), &good_v, &bad_v, Vector2::new(0.5, 0.5));
    refuses_non_finite(LowPass::new(0.5).unwrap(), &good_v, &bad_v, Vector2::new(0.5, 0.5));
}

#[test]
fn reset_returns_to_the_constructed_state() {
    let z = noisy(37, 5.0, 2.0, 11);
    let mut average = RunningAverage::new();
    let mut moving = MovingAverage::new(5).unwrap();
    let mut seeded = LowPass::new(0.25).unwrap();
    let mut started = LowPass::new(0.25).unwrap().starting_at(-1.0).unwrap();
    let first = (run(&mut average, &z), run(&mut moving, &z), run(&mut seeded, &z), run(&mut started, &z));
    average.reset();
    moving.reset();
    seeded.reset();
    started.reset();
    assert!(average.estimate().is_none() && average.count() == 0);
    assert!(moving.estimate().is_none() && moving.is_empty() && moving.window() == 5);
    assert!(seeded.estimate().is_none());
    assert_relative_eq!(started.estimate().unwrap(), -1.0);
    let again = (run(&mut average, &z), run(&mut moving, &z), run(&mut seeded, &z), run(&mut started, &z));
    assert_eq!(first, again);
}

/// A snapshot taken mid-run restores to an equal filter that continues bit
/// for bit (the JSON round trip is exact with serde_json's
/// `float_roundtrip`).
fn snapshot_continues<F>(mut f: F, z: &[F::Sample])
where
    F: StreamFilter + Clone + PartialEq + std::fmt::Debug + serde::Serialize + serde::de::DeserializeOwned,
    F::Sample: PartialEq,
{
    let (head, tail) = z.split_at(z.len() / 2);
    run(&mut f, head);
    let json = serde_json::to_string(&f).unwrap();
    let mut restored: F = serde_json::from_str(&json).unwrap();
    assert_eq!(restored, f);
    assert_eq!(run(&mut restored, tail), run(&mut f, tail));
}

#[test]
fn snapshots_continue_bit_for_bit() {
    let z = noisy(101, 2.0, 3.0, 12);
    let zv: Vec<Vector2<f64>> = z.iter().map(|&a| Vector2::new(a, -a * 0.5)).collect();
    snapshot_continues(RunningAverage::new(), &z);
    snapshot_continues(RunningAverage::new(), &zv);
    // mid-way through a lap, and while still filling
    snapshot_continues(MovingAverage::new(7).unwrap(), &z);
    snapshot_continues(MovingAverage::new(80).unwrap(), &z);
    snapshot_continues(MovingAverage::new(7).unwrap(), &zv);
    snapshot_continues(LowPass::new(0.1).unwrap(), &z);
    snapshot_continues(LowPass::new(0.1).unwrap().starting_at(Vector2::new(1.0, 1.0)).unwrap(), &zv);
}

#[test]
fn corrupt_snapshots_are_refused() {
    let mut f = MovingAverage::new(3).unwrap();
    run(&mut f, &[1.0, 2.0, 3.0, 4.0]);
    let good: serde_json::Value = serde_json::to_value(&f).unwrap();
    assert!(serde_json::from_value::<MovingAverage>(good.clone()).is_ok());
    let with = |key: &str, value: serde_json::Value| {
        let mut v = good.clone();
        v[key] = value;
        serde_json::from_value::<MovingAverage>(v)
    };
    assert!(with("window", 0.into()).is_err());
    assert!(with("window", 2.into()).is_err()); // 3 samples in a window of 2
    assert!(with("next", 3.into()).is_err()); // the cursor past the ring
    assert!(with("window", 5.into()).is_err()); // filling, yet a cursor at 1
    assert!(with("buffer", serde_json::json!([1.0, null, 3.0])).is_err());

    let low: serde_json::Value = serde_json::to_value(LowPass::new(0.5).unwrap().starting_at(1.0).unwrap()).unwrap();
    let mut bad_alpha = low.clone();
    bad_alpha["alpha"] = 1.5.into();
    assert!(serde_json::from_value::<LowPass>(bad_alpha).is_err());
    let mut lost_estimate = low;
    lost_estimate["x"] = serde_json::Value::Null;
    assert!(serde_json::from_value::<LowPass>(lost_estimate).is_err());

    let mut average = RunningAverage::new();
    average.push(1.0).unwrap();
    let mut no_count = serde_json::to_value(&average).unwrap();
    no_count["count"] = 0.into();
    assert!(serde_json::from_value::<RunningAverage>(no_count).is_err());
}

#[test]
fn samples_near_the_limits_of_f64_never_give_infinity() {
    let big = 1.7e308;
    // z - x overflows here; the filters take another route to the same value
    let mut average = RunningAverage::new();
    run(&mut average, &[big, -big]);
    assert_relative_eq!(average.estimate().unwrap(), 0.0, epsilon = 1e292);
    let mut low_pass = LowPass::new(0.5).unwrap();
    run(&mut low_pass, &[big, -big]);
    assert_relative_eq!(low_pass.estimate().unwrap(), 0.0, epsilon = 1e292);
    let mut pass = LowPass::new(1.0).unwrap();
    run(&mut pass, &[big, -big]);
    assert_relative_eq!(pass.estimate().unwrap(), -big);
    // a window whose sum is beyond f64 is refused, and the filter unchanged
    let mut moving = MovingAverage::new(2).unwrap();
    moving.push(big).unwrap();
    let before = moving.clone();
    assert!(matches!(moving.push(big), Err(Error::NonFinite { .. })));
    assert_eq!(moving, before);
    assert_relative_eq!(moving.push(-big).unwrap(), 0.0, epsilon = 1e292);
}

/// 64 cases per property from a fixed seed (the same cases every run);
/// failing cases are kept in `proptest-regressions/classic.txt` (relative to
/// the crate) and replayed first.
fn config() -> ProptestConfig {
    ProptestConfig {
        failure_persistence: Some(Box::new(FileFailurePersistence::Direct("proptest-regressions/classic.txt"))),
        rng_seed: RngSeed::Fixed(0xc1a551c),
        ..ProptestConfig::with_cases(64)
    }
}

/// Samples spread over many magnitudes, so sums cancel and round.
fn samples() -> impl Strategy<Value = Vec<f64>> {
    proptest::collection::vec((-1.0..1.0f64, -3i32..7).prop_map(|(m, e)| m * 10f64.powi(e)), 1..300)
}

proptest! {
    #![proptest_config(config())]

    /// Against the batch mean of the last `min(n, N)` samples, to a
    /// tolerance relative to the largest sample in the window (the batch
    /// sum's own rounding is of that order).
    #[test]
    fn moving_average_is_a_batch_mean(z in samples(), window in 1usize..40) {
        let mut f = MovingAverage::new(window).unwrap();
        for n in 0..z.len() {
            let x = f.push(z[n]).unwrap();
            let last = &z[(n + 1).saturating_sub(window)..=n];
            let scale = last.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            prop_assert!((x - batch_mean(last)).abs() <= 1e-12 * scale, "n {} window {}", n, window);
        }
    }

    /// Against the batch mean of everything so far.
    #[test]
    fn running_average_is_a_batch_mean(z in samples()) {
        let mut f = RunningAverage::new();
        let mut scale = 0.0f64;
        for n in 0..z.len() {
            let x = f.push(z[n]).unwrap();
            scale = scale.max(z[n].abs());
            prop_assert!((x - batch_mean(&z[..=n])).abs() <= 1e-12 * scale, "n {}", n);
        }
    }

    /// Against the explicit convolution
    /// `x_n = (1 - α)^n x0 + Σ_k α (1 - α)^(n-k) z_k`, summed afresh at every
    /// step (a second method: no recursion).
    #[test]
    fn low_pass_is_its_convolution(z in samples(), alpha in 0.001..=1.0f64, x0 in -100.0..100.0f64) {
        let mut f = LowPass::new(alpha).unwrap().starting_at(x0).unwrap();
        let mut scale = x0.abs();
        for n in 0..z.len() {
            let x = f.push(z[n]).unwrap();
            scale = scale.max(z[n].abs());
            let m = (n + 1) as i32;
            let direct = (1.0 - alpha).powi(m) * x0
                + (0..=n).map(|k| alpha * (1.0 - alpha).powi(m - 1 - k as i32) * z[k]).sum::<f64>();
            prop_assert!((x - direct).abs() <= 1e-11 * scale, "n {}", n);
        }
    }
}
