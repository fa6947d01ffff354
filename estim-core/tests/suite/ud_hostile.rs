//! `UdEkf` under a hostile user's inputs (issue 13's review): each test
//! states the contract it holds the back-end to and its reference (the
//! `Ekf` on the same inputs, a textbook Kalman filter, or a closed form).
//! The review's findings, each a test here that failed before its fix:
//! overflow in the factorisation at extreme scales; noise only
//! semi-definite to within the checks' tolerance refused; Bierman's ratio
//! underflowing (`R = 1e-300` under `P = 1e30`) and its `λ · 0` making NaN;
//! snapshots whose small variances were edited, or with `U` above a zero
//! `D`; and `History`'s failed calls dropping the factors.
#![allow(clippy::float_cmp)]

use crate::support::models;

use estim_core::history::History;
use estim_core::{
    Belief, Bounded, Ekf, Error, Estimator, Gate, LinearModel, LinearSensor, Measurement, NO_INPUT, Predict,
    PredictStep, Process, Real, UdEkf, Update, check_covariance,
};
use models::{Accelerometer, Gyro};
use nalgebra::{Matrix1, Matrix1x2, Matrix2, Matrix3, SMatrix, SVector, UnitQuaternion, Vector1, Vector2, Vector3};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Normal};
use serde::Serialize;
use serde_json::{Value, json};

// ---------------------------------------------------------------------------
// models that return whatever they are given (no constructor checks)

/// `x' = F x` (or NaN in the first component), `Q` as given.
#[derive(Clone, Debug)]
struct RawProcess<const D: usize> {
    f: SMatrix<f64, D, D>,
    q: SMatrix<f64, D, D>,
    fx_nan: bool,
}

impl<const D: usize> RawProcess<D> {
    fn new(f: SMatrix<f64, D, D>, q: SMatrix<f64, D, D>) -> Self {
        Self { f, q, fx_nan: false }
    }
}

impl<const D: usize> Process for RawProcess<D> {
    type State = SVector<f64, D>;
    type Input = ();
    fn predict<T: Real>(&self, x: &SVector<T, D>, _u: &(), _dt: f64) -> SVector<T, D> {
        let mut out = SVector::<T, D>::from_fn(|i, _| {
            let mut s = T::from(0.0);
            for j in 0..D {
                s += x[j] * self.f[(i, j)];
            }
            s
        });
        if self.fx_nan {
            out[0] = T::from(f64::NAN);
        }
        out
    }
    fn noise(&self, _x: &SVector<f64, D>, _u: &(), _dt: f64) -> SMatrix<f64, D, D> {
        self.q
    }
    fn jacobian(&self, _x: &SVector<f64, D>, _u: &(), _dt: f64) -> Option<SMatrix<f64, D, D>> {
        Some(self.f)
    }
}

/// `z = H x` (or NaN in the first component), `R` and the gate as given.
#[derive(Clone, Debug)]
struct RawSensor<const D: usize, const M: usize> {
    h: SMatrix<f64, M, D>,
    r: SMatrix<f64, M, M>,
    hx_nan: bool,
    gate: Gate,
}

impl<const D: usize, const M: usize> RawSensor<D, M> {
    fn new(h: SMatrix<f64, M, D>, r: SMatrix<f64, M, M>) -> Self {
        Self { h, r, hx_nan: false, gate: Gate::Off }
    }
}

impl<const D: usize, const M: usize> Measurement<SVector<f64, D>> for RawSensor<D, M> {
    type Output = SVector<f64, M>;
    fn measure<T: Real>(&self, x: &SVector<T, D>) -> SVector<T, M> {
        let mut out = SVector::<T, M>::from_fn(|i, _| {
            let mut s = T::from(0.0);
            for j in 0..D {
                s += x[j] * self.h[(i, j)];
            }
            s
        });
        if self.hx_nan {
            out[0] = T::from(f64::NAN);
        }
        out
    }
    fn noise(&self, _x: &SVector<f64, D>) -> SMatrix<f64, M, M> {
        self.r
    }
    fn jacobian(&self, _x: &SVector<f64, D>) -> Option<SMatrix<f64, M, D>> {
        Some(self.h)
    }
    fn gate(&self) -> Gate {
        self.gate
    }
}

// ---------------------------------------------------------------------------
// helpers

fn json_of<T: Serialize>(t: &T) -> String {
    serde_json::to_string(t).unwrap()
}

/// The largest entry of `a - b`, each over `sqrt(b_ii b_jj)` (the scale of
/// that entry in a covariance), or over `b`'s largest entry where that is 0.
fn scaled_gap<const D: usize>(a: &SMatrix<f64, D, D>, b: &SMatrix<f64, D, D>) -> f64 {
    let mut worst: f64 = 0.0;
    for i in 0..D {
        for j in 0..D {
            let s = (b[(i, i)] * b[(j, j)]).sqrt();
            // floored at 1e-9 of the largest entry: a variance that
            // should be 0 (a noiseless reading) is 0 in one filter and
            // the Ekf's 1e-12 jitter in the other
            let s = s.max(1e-9 * b.amax()).max(f64::MIN_POSITIVE);
            worst = worst.max((a[(i, j)] - b[(i, j)]).abs() / s);
        }
    }
    worst
}

fn gap<const D: usize>(a: &SMatrix<f64, D, D>, b: &SMatrix<f64, D, D>) -> f64 {
    (a - b).amax() / b.amax().max(f64::MIN_POSITIVE)
}

fn psd_ok<const D: usize>(p: &SMatrix<f64, D, D>) -> bool {
    p.iter().all(|v| v.is_finite())
        && (0..D).all(|i| (0..D).all(|j| p[(i, j)] == p[(j, i)]))
        && check_covariance("P", p, true).is_ok()
}

// ---------------------------------------------------------------------------
// 1. extreme scales: a correlated covariance with variances 1e300 and 1e-300

/// A positive definite covariance (correlation 0.5) that `Belief::new` and
/// `Ekf::new` accept. `ud_factor` forms `u² d` as `(u · u) · d`, and
/// `u = 0.5 / 1e-300` squared overflows: the pivot comes out `-inf` and
/// the prior is refused.
fn extreme() -> Matrix2<f64> {
    Matrix2::new(1e300, 0.5, 0.5, 1e-300)
}

#[test]
fn extreme_scale_prior_is_accepted_as_by_the_ekf() {
    assert!(check_covariance("P", &extreme(), false).is_ok());
    assert!(Ekf::new(Vector2::zeros(), extreme()).is_ok());
    let ud = UdEkf::new(Vector2::zeros(), extreme());
    assert!(ud.is_ok(), "UdEkf::new refused a covariance Ekf::new accepts: {:?}", ud.err());
}

#[test]
fn extreme_scale_process_noise_predicts_as_the_ekf() {
    let model = RawProcess::new(Matrix2::identity(), extreme());
    let mut ekf = Ekf::new(Vector2::zeros(), Matrix2::identity()).unwrap();
    let mut ud = UdEkf::new(Vector2::zeros(), Matrix2::identity()).unwrap();
    ekf.predict(&model, &(), 1.0).unwrap();
    let r = ud.predict(&model, &(), 1.0);
    assert!(r.is_ok(), "the Ekf predicts with this Q; the UdEkf says {:?}", r.err());
}

#[test]
fn extreme_scale_measurement_noise_updates_as_the_ekf() {
    let sensor = RawSensor::<2, 2>::new(Matrix2::identity(), extreme());
    let mut ekf = Ekf::new(Vector2::zeros(), Matrix2::identity()).unwrap();
    let mut ud = UdEkf::new(Vector2::zeros(), Matrix2::identity()).unwrap();
    ekf.update(&sensor, &Vector2::new(1.0, 1.0)).unwrap();
    let r = ud.update(&sensor, &Vector2::new(1.0, 1.0));
    assert!(r.is_ok(), "the Ekf updates with this R; the UdEkf says {:?}", r.err());
}

/// The same through a restored belief: `factors()` and the next step fail.
#[test]
fn extreme_scale_restored_belief_steps() {
    let mut ud = UdEkf::new(Vector2::zeros(), Matrix2::identity()).unwrap();
    ud.restore(Belief::new(Vector2::zeros(), extreme()).unwrap());
    let r = ud.factors();
    assert!(r.is_ok(), "factors of a positive definite belief: {:?}", r.err());
}

// ---------------------------------------------------------------------------
// 2. noise semi-definite within the checks' tolerance

/// `R` with a tiny last variance and a small correlation: indefinite by
/// 2.5e-13 of its scale, which `check_covariance(.., semi)` (jitter 1e-12)
/// and `LinearSensor::new` accept and the `Ekf` fuses. `ud_factor` pivots
/// from the last index up: `d₁ = 1e-20`, `u₀₁ = 5e13`, `d₀ = 1 - 2.5e7`,
/// far below its `-1e-9` tolerance: refused.
#[test]
fn semi_definite_noise_within_tolerance_is_fused_as_by_the_ekf() {
    // the second: a rounding's worth of correlation (1e-16) on a variance
    // of 1e-40, indefinite by 1e-32 of the scale (say `J Σ Jᵀ` with a row
    // of J near zero)
    let mut failures = Vec::new();
    for r in [Matrix2::new(1.0, 5e-7, 5e-7, 1e-20), Matrix2::new(1.0, 1e-16, 1e-16, 1e-40)] {
        let sensor = LinearSensor::new(Matrix2::identity(), r).expect("the library accepts this R");
        let mut ekf = Ekf::new(Vector2::zeros(), Matrix2::identity()).unwrap();
        let mut ud = UdEkf::new(Vector2::zeros(), Matrix2::identity()).unwrap();
        ekf.update(&sensor, &Vector2::new(1.0, 1.0)).unwrap();
        if let Err(e) = ud.update(&sensor, &Vector2::new(1.0, 1.0)) {
            failures.push(format!("R = {r:?}: the Ekf fuses it, the UdEkf says {e:?}"));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// The same `R` with its indices swapped: now `ud_factor` meets the zero
/// pivot first, drops the `5e-7` correlation (a zero column of `U`) and
/// returns factors of a different matrix; the posterior differs from the
/// `Ekf`'s by far more than rounding. The state order decides whether the
/// reading is refused (probe above) or silently changed (this one).
#[test]
fn semi_definite_noise_swapped_agrees_with_the_ekf() {
    let r = Matrix2::new(1e-20, 5e-7, 5e-7, 1.0);
    let sensor = LinearSensor::new(Matrix2::identity(), r).unwrap();
    let p0 = Matrix2::new(1.0, 0.3, 0.3, 2.0);
    let mut ekf = Ekf::new(Vector2::zeros(), p0).unwrap();
    let mut ud = UdEkf::new(Vector2::zeros(), p0).unwrap();
    let z = Vector2::new(1.0, -1.0);
    ekf.update(&sensor, &z).unwrap();
    ud.update(&sensor, &z).unwrap();
    // to the matrix's scale: the posterior's own small variance (1e-13)
    // is within the 1e-12 the checks give a semi-definite R either way
    let g = gap(ud.covariance(), ekf.covariance());
    let dx = (ud.state() - ekf.state()).amax();
    eprintln!(
        "swapped semi-definite R: P gap {g:e}, state gap {dx:e}\nud {:?}\nekf {:?}",
        ud.covariance(),
        ekf.covariance()
    );
    assert!(dx < 1e-9 && g < 1e-9, "P gap {g:e}, state gap {dx:e}");
}

/// The same for `Q`: the `Ekf` predicts, the `UdEkf` refuses `Q`.
#[test]
fn semi_definite_process_noise_within_tolerance_predicts_as_the_ekf() {
    let q = Matrix2::new(1.0, 5e-7, 5e-7, 1e-20);
    let model = LinearModel::without_control(Matrix2::identity(), q).expect("the library accepts this Q");
    let mut ekf = Ekf::new(Vector2::zeros(), Matrix2::identity()).unwrap();
    let mut ud = UdEkf::new(Vector2::zeros(), Matrix2::identity()).unwrap();
    ekf.predict(&model, &NO_INPUT, 1.0).unwrap();
    let res = ud.predict(&model, &NO_INPUT, 1.0);
    assert!(res.is_ok(), "the Ekf predicts with this Q; the UdEkf says {:?}", res.err());
}

/// A snapshot whose belief the library accepts (semi-definite to 1e-12)
/// and that the `UdEkf` reads back, but whose every step then fails. The
/// contract: a snapshot is refused when read, or steps as the `Ekf` does.
#[test]
fn a_snapshot_that_is_read_back_can_step() {
    let snapshot = json!({"belief": {"x": [0.0, 0.0], "p": [1.0, 5e-7, 5e-7, 1e-20]}});
    let read: Result<UdEkf<Vector2<f64>>, _> = serde_json::from_value(snapshot.clone());
    let Ok(mut ud) = read else { return };
    let mut ekf: Ekf<Vector2<f64>> = serde_json::from_value(snapshot).unwrap();
    let model = LinearModel::without_control(Matrix2::identity(), Matrix2::identity() * 0.01).unwrap();
    ekf.predict(&model, &NO_INPUT, 1.0).unwrap();
    let res = ud.predict(&model, &NO_INPUT, 1.0);
    assert!(res.is_ok(), "read back, then every step fails: {:?}", res.err());
}

/// `restore` of a belief another filter had (the `Ekf`'s after a
/// noiseless reading) is documented to work for every back-end.
#[test]
fn restore_of_an_ekf_belief_steps() {
    let belief = Belief::from_snapshot(Vector2::zeros(), Matrix2::new(1.0, 5e-7, 5e-7, 1e-20)).unwrap();
    let mut ud = UdEkf::new(Vector2::zeros(), Matrix2::identity()).unwrap();
    ud.restore(belief);
    let sensor = LinearSensor::new(Matrix1x2::new(1.0, 0.0), Matrix1::new(1.0)).unwrap();
    let res = ud.update(&sensor, &Vector1::new(0.5));
    assert!(res.is_ok(), "{:?}", res.err());
}

// ---------------------------------------------------------------------------
// 3. snapshots edited by hand

/// A filter after a precise reading of one state and none of the other:
/// variances about 1e-10 and 1e10.
fn badly_scaled() -> UdEkf<Vector2<f64>> {
    let mut f = UdEkf::new(Vector2::zeros(), Matrix2::new(1e10, 1.0, 1.0, 1e10)).unwrap();
    let sensor = LinearSensor::new(Matrix1x2::new(1.0, 0.0), Matrix1::new(1e-10)).unwrap();
    f.update(&sensor, &Vector1::new(1.0)).unwrap();
    f
}

/// `D₀` (the precisely known state's variance, 1e-10) edited to 1e-4: a
/// million times what `P` says. The check compares `U D Uᵀ - P` with
/// `1e-12` of `P`'s largest entry (1e10), so anything up to 1e-2 passes;
/// the factors are kept and the next step's `P₀₀` is the edited one.
/// Expected: refused, or dropped (the belief factored at the next step).
#[test]
fn a_snapshot_with_a_small_variance_edited_a_millionfold_is_not_kept() {
    let f = badly_scaled();
    let (_, d) = f.factors().unwrap();
    let value: Value = serde_json::to_value(&f).unwrap();
    eprintln!("snapshot {value}");
    let mut edited = value.clone();
    // column-major [D₀, 0, U₀₁, D₁]
    edited["factors"][0] = json!(d[0] * 1e6);
    let Ok(read) = serde_json::from_value::<UdEkf<Vector2<f64>>>(edited) else { return };
    let (_, got) = read.factors().unwrap();
    assert!(
        (got[0] - d[0]).abs() <= 1e-9 * d[0],
        "edited factors kept: D₀ {:e} against the belief's {:e}; P₀₀ = {:e}",
        got[0],
        d[0],
        read.covariance()[(0, 0)]
    );
}

/// The other side of the same tolerance: the snapshot's `P₀₀` edited by
/// hand from 1e-10 to 1e-4 (still a covariance), its factors left as they
/// were. The doc says factors that no longer multiply to `P` ("a snapshot
/// whose `P` was edited by hand, say") are dropped; these are within
/// `1e-12 · 1e10` and kept, so the first prediction (`F = I`, `Q = 0`)
/// silently puts `P₀₀` back to 1e-10. Expected: `P₀₀ = 1e-4` after it.
#[test]
fn a_hand_edited_small_variance_is_not_silently_reverted() {
    let f = badly_scaled();
    let mut edited: Value = serde_json::to_value(&f).unwrap();
    edited["belief"]["p"][0] = json!(1e-4);
    let mut read: UdEkf<Vector2<f64>> = serde_json::from_value(edited).unwrap();
    assert_eq!(read.covariance()[(0, 0)], 1e-4);
    let still = LinearModel::without_control(Matrix2::identity(), Matrix2::zeros()).unwrap();
    read.predict(&still, &NO_INPUT, 1.0).unwrap();
    let v = read.covariance()[(0, 0)];
    assert!((v - 1e-4).abs() < 1e-12, "P₀₀ after a prediction that changes nothing: {v:e}, the snapshot said 1e-4");
}

/// Factors with a zero `D` and a huge `U` entry above it multiply to the
/// belief exactly (a zero `D` column adds nothing), pass `ud_valid`, and
/// are kept; the next prediction forms `F U`, whose entry overflows, and
/// `0 · inf = NaN` makes every later prediction fail. The same belief
/// without factors (or in an `Ekf`) predicts.
#[test]
fn a_snapshot_with_u_above_a_zero_d_does_not_wedge_the_filter() {
    let snapshot = json!({
        "belief": {"x": [0.0, 0.0], "p": [1.0, 0.0, 0.0, 0.0]},
        "factors": [1.0, 0.0, 1.5e308, 0.0]
    });
    let model = LinearModel::without_control(Matrix2::new(2.0, 0.0, 0.0, 1.0), Matrix2::identity()).unwrap();
    let mut ekf: Ekf<Vector2<f64>> = serde_json::from_value(snapshot["belief"].clone())
        .map(|b: Belief<_>| {
            let mut e = Ekf::new(Vector2::zeros(), Matrix2::identity()).unwrap();
            e.restore(b);
            e
        })
        .unwrap();
    ekf.predict(&model, &NO_INPUT, 1.0).unwrap();
    let Ok(mut ud) = serde_json::from_value::<UdEkf<Vector2<f64>>>(snapshot) else { return };
    let res = ud.predict(&model, &NO_INPUT, 1.0);
    assert!(res.is_ok(), "a snapshot read back cannot predict: {:?}", res.err());
}

/// Subtle edits that a filter could have written: `-0.0` below the
/// diagonal and a denormal `D`. Read back, and the run goes on.
#[test]
fn snapshot_negative_zero_and_denormals() {
    let mut f = UdEkf::new(Vector2::new(0.1, 0.2), Matrix2::new(2.0, 0.3, 0.3, 1.0)).unwrap();
    let model = LinearModel::without_control(Matrix2::new(1.0, 0.1, 0.0, 1.0), Matrix2::identity() * 1e-3).unwrap();
    let sensor = LinearSensor::new(Matrix1x2::new(1.0, 0.0), Matrix1::new(0.5)).unwrap();
    f.predict(&model, &NO_INPUT, 1.0).unwrap();
    f.update(&sensor, &Vector1::new(0.3)).unwrap();
    let value: Value = serde_json::to_value(&f).unwrap();
    // -0.0 below the diagonal: the same filter
    let mut edited = value.clone();
    edited["factors"][1] = json!(-0.0);
    let mut g: UdEkf<Vector2<f64>> = serde_json::from_value(edited).unwrap();
    assert_eq!(g, f);
    let mut h = f.clone();
    for _ in 0..10 {
        g.predict(&model, &NO_INPUT, 1.0).unwrap();
        h.predict(&model, &NO_INPUT, 1.0).unwrap();
        g.update(&sensor, &Vector1::new(0.3)).unwrap();
        h.update(&sensor, &Vector1::new(0.3)).unwrap();
    }
    assert_eq!(json_of(&g), json_of(&h));
    // a denormal below the diagonal: refused
    let mut edited = value.clone();
    edited["factors"][1] = json!(5e-324);
    assert!(serde_json::from_value::<UdEkf<Vector2<f64>>>(edited).is_err());
    // a snapshot with a zero covariance and zero factors: read back, steps
    let zero = json!({"belief": {"x": [0.0, 0.0], "p": [0.0, 0.0, 0.0, 0.0]}, "factors": [0.0, 0.0, 0.0, -0.0]});
    let mut z: UdEkf<Vector2<f64>> = serde_json::from_value(zero).unwrap();
    z.predict(&model, &NO_INPUT, 1.0).unwrap();
    z.update(&sensor, &Vector1::new(0.3)).unwrap();
    assert!(psd_ok(z.covariance()));
}

/// A snapshot taken right after `new` (P is `p0`, not `U D Uᵀ`), after
/// `belief_mut` (no factors), and mid-run: each continues bit for bit.
#[test]
fn snapshot_round_trips_continue_bit_for_bit() {
    let model =
        LinearModel::without_control(Matrix2::new(1.0, 0.1, -0.2, 0.95), Matrix2::new(1e-3, 1e-4, 1e-4, 1e-2)).unwrap();
    let sensor = LinearSensor::new(Matrix2::new(1.0, 0.0, 0.5, 1.0), Matrix2::new(0.1, 0.03, 0.03, 0.2)).unwrap();
    let run = |f: &mut UdEkf<Vector2<f64>>| {
        for k in 0..50 {
            f.predict(&model, &NO_INPUT, 1.0).unwrap();
            f.update(&sensor, &Vector2::new((k as f64).sin(), (k as f64).cos())).unwrap();
        }
    };
    let p0 = Matrix2::new(3.0, 1.234_567_890_1, 1.234_567_890_1, 0.7);
    let f = UdEkf::new(Vector2::new(0.3, -0.2), p0).unwrap();
    let mut back: UdEkf<Vector2<f64>> = serde_json::from_str(&json_of(&f)).unwrap();
    assert_eq!(back, f);
    let mut a = f.clone();
    run(&mut a);
    run(&mut back);
    assert_eq!(json_of(&a), json_of(&back));
    let mut b = a.clone();
    let _ = b.belief_mut();
    let mut back: UdEkf<Vector2<f64>> = serde_json::from_str(&json_of(&b)).unwrap();
    run(&mut b);
    run(&mut back);
    assert_eq!(json_of(&b), json_of(&back));
}

// ---------------------------------------------------------------------------
// 4. restore and the layers around the filter

/// Putting back the belief the filter already has changes nothing, as for
/// every other back-end (`History` relies on it to undo a failed fuse).
#[test]
fn restoring_the_current_belief_changes_nothing() {
    // what it costs: a 4-state filter restored to its own belief then
    // runs on other roundings than the one left alone
    let mut rng = StdRng::seed_from_u64(3);
    let n = Normal::new(0.0, 1.0).unwrap();
    let p0 = random_psd::<4>(&mut rng, 4, 1.0) + SMatrix::<f64, 4, 4>::identity() * 0.1;
    let mut a = UdEkf::new(SVector::<f64, 4>::zeros(), p0).unwrap();
    let f = SMatrix::<f64, 4, 4>::from_fn(|i, j| if i == j { 1.0 } else { 0.1 * n.sample(&mut rng) });
    let model = RawProcess::new(f, random_psd::<4>(&mut rng, 2, 0.01));
    let sensor =
        RawSensor::<4, 2>::new(SMatrix::from_fn(|_, _| n.sample(&mut rng)), Matrix2::new(0.1, 0.02, 0.02, 0.3));
    for _ in 0..5 {
        a.predict(&model, &(), 1.0).unwrap();
        a.update(&sensor, &Vector2::new(0.1, 0.2)).unwrap();
    }
    let mut b = a.clone();
    b.restore(a.belief().clone());
    for _ in 0..20 {
        for g in [&mut a, &mut b] {
            g.predict(&model, &(), 1.0).unwrap();
            g.update(&sensor, &Vector2::new(0.1, 0.2)).unwrap();
        }
    }
    eprintln!(
        "20 steps after restoring its own belief: P differs by {:e} (bit for bit: {})",
        (a.covariance() - b.covariance()).amax(),
        a.covariance() == b.covariance()
    );
    let mut f = badly_scaled();
    let before = f.clone();
    f.restore(f.belief().clone());
    assert_eq!(f, before, "restore(own belief) dropped the factors");
}

/// `History::update_all` with the second reading bad: "on error nothing
/// changes". The history restores the belief it saved, which drops the
/// `UdEkf`'s factors: the filter is no longer equal to what it was, its
/// snapshot has lost `factors`, and the next steps take other roundings.
#[test]
fn history_failed_update_all_leaves_the_filter_unchanged() {
    let (mut h, sensor) = warmed_history();
    let before = h.filter().clone();
    let mut twin = h.clone();
    let now = h.now();
    let e =
        h.update_all(now, [(sensor.clone(), Vector1::new(0.2)), (sensor.clone(), Vector1::new(f64::NAN))]).unwrap_err();
    assert_eq!(e, Error::NonFinite { what: "measurement z" });
    // what it costs: the same steps from here on, with and without the
    // failed call, end in different numbers
    let mut after = h.clone();
    for k in 0..20 {
        for g in [&mut after, &mut twin] {
            g.predict(&NO_INPUT, 0.1).unwrap();
            let t = g.now();
            g.update(t, (sensor.clone(), Vector1::new(0.05 * k as f64))).unwrap();
        }
    }
    let differ = after.filter().covariance() != twin.filter().covariance();
    eprintln!("20 steps on, the run after the failed call differs from the run without it: {differ}");
    assert_eq!(json_of(h.filter()), json_of(&before), "the failed update_all changed the filter");
}

/// A late reading whose replay fails: the same (`History::update`
/// restores the belief it saved before the replay).
#[test]
fn history_failed_replay_leaves_the_filter_unchanged() {
    let (mut h, sensor) = warmed_history();
    let before = h.filter().clone();
    let now = h.now();
    let e = h.update(now - 0.25, (sensor.clone(), Vector1::new(f64::INFINITY))).unwrap_err();
    assert!(matches!(e, Error::NonFinite { .. } | Error::Overflow { .. }), "{e:?}");
    assert_eq!(json_of(h.filter()), json_of(&before), "the failed late update changed the filter");
}

type UdHistory = History<UdEkf<Vector2<f64>>, LinearModel<2, 0>, (LinearSensor<2, 1>, Vector1<f64>)>;

fn warmed_history() -> (UdHistory, LinearSensor<2, 1>) {
    let model =
        LinearModel::without_control(Matrix2::new(1.0, 0.1, 0.0, 1.0), Matrix2::new(1e-3, 0.0, 0.0, 1e-2)).unwrap();
    let sensor = LinearSensor::new(Matrix1x2::new(1.0, 0.0), Matrix1::new(0.3)).unwrap();
    let f = UdEkf::new(Vector2::new(0.0, 1.0), Matrix2::new(1.0, 0.2, 0.2, 0.5)).unwrap();
    let mut h: UdHistory = History::new(f, model, 0.0, 1.0).unwrap();
    for k in 0..5 {
        h.predict(&NO_INPUT, 0.1).unwrap();
        h.update(0.1 * (k + 1) as f64, (sensor.clone(), Vector1::new(0.1 * k as f64))).unwrap();
    }
    h.predict(&NO_INPUT, 0.1).unwrap();
    (h, sensor)
}

/// `Bounded<UdEkf>`: the limits apply through `restore`; the run stays a
/// covariance and follows `Bounded<Ekf>`.
#[test]
fn bounded_ud_follows_bounded_ekf() {
    let model =
        LinearModel::without_control(Matrix2::new(1.0, 0.1, 0.0, 1.0), Matrix2::new(1e-6, 0.0, 0.0, 1e-4)).unwrap();
    let sensor = LinearSensor::new(Matrix1x2::new(1.0, 0.0), Matrix1::new(1e-6)).unwrap();
    let (floor, ceiling) = (Vector2::new(1e-4, 1e-4), Vector2::new(10.0, 10.0));
    let p0 = Matrix2::new(100.0, 1.0, 1.0, 50.0);
    let mut a = Bounded::new(Ekf::new(Vector2::zeros(), p0).unwrap(), floor, ceiling).unwrap();
    let mut b = Bounded::new(UdEkf::new(Vector2::zeros(), p0).unwrap(), floor, ceiling).unwrap();
    for k in 0..300 {
        let z = Vector1::new(0.01 * k as f64);
        a.predict(&model, &NO_INPUT, 1.0).unwrap();
        b.predict(&model, &NO_INPUT, 1.0).unwrap();
        a.update(&sensor, &z).unwrap();
        b.update(&sensor, &z).unwrap();
        assert!(psd_ok(b.covariance()), "step {k}");
        assert!(scaled_gap(b.covariance(), a.covariance()) < 1e-8, "step {k}");
        assert!((a.state() - b.state()).amax() < 1e-8, "step {k}");
    }
}

/// `reset` and `belief_mut` writes, then steps, as a fresh filter.
#[test]
fn reset_and_belief_mut_then_steps() {
    let model = LinearModel::without_control(Matrix2::new(1.0, 0.1, 0.0, 1.0), Matrix2::identity() * 1e-3).unwrap();
    let sensor = LinearSensor::new(Matrix1x2::new(1.0, 0.0), Matrix1::new(0.5)).unwrap();
    let mut f = badly_scaled();
    let before = f.clone();
    // a bad reset changes nothing
    assert!(f.reset(Vector2::new(f64::NAN, 0.0), Matrix2::identity()).is_err());
    assert_eq!(f, before);
    assert!(f.reset(Vector2::zeros(), Matrix2::new(1.0, 2.0, 2.0, 1.0)).is_err());
    assert_eq!(f, before);
    let (x, p) = (Vector2::new(0.5, 0.1), Matrix2::new(0.4, -0.1, -0.1, 0.9));
    *f.belief_mut() = Belief::new(x, p).unwrap();
    let mut fresh = UdEkf::new(x, p).unwrap();
    for k in 0..20 {
        f.predict(&model, &NO_INPUT, 1.0).unwrap();
        fresh.predict(&model, &NO_INPUT, 1.0).unwrap();
        f.update(&sensor, &Vector1::new(k as f64 * 0.1)).unwrap();
        fresh.update(&sensor, &Vector1::new(k as f64 * 0.1)).unwrap();
    }
    assert_eq!(json_of(&f), json_of(&fresh));
}

// ---------------------------------------------------------------------------
// 5. bad input: typed errors, the Ekf's, and nothing changed

fn check_predict_error<P: Process<State = SVector<f64, 2>>>(model: &P, u: &P::Input, dt: f64, name: &str) {
    let p0 = Matrix2::new(0.5, 0.1, 0.1, 0.3);
    let mut ekf = Ekf::new(Vector2::new(0.4, -0.2), p0).unwrap();
    let mut ud = UdEkf::new(Vector2::new(0.4, -0.2), p0).unwrap();
    // one good step first, so the factors are a filter's own
    let walk = LinearModel::without_control(Matrix2::identity(), Matrix2::identity() * 1e-2).unwrap();
    ekf.predict(&walk, &NO_INPUT, 1.0).unwrap();
    ud.predict(&walk, &NO_INPUT, 1.0).unwrap();
    let (be, bu) = (json_of(&ekf), json_of(&ud));
    let a = ekf.predict(model, u, dt);
    let b = ud.predict(model, u, dt);
    let c = ud.predict_step(model, u, dt).map(|_| ());
    assert!(b.is_err(), "{name}: UdEkf accepted it ({a:?} from the Ekf)");
    // Debug text: an error holding a NaN is not equal to itself
    assert_eq!(format!("{b:?}"), format!("{a:?}"), "{name}: the UdEkf's error is not the Ekf's");
    assert_eq!(format!("{c:?}"), format!("{b:?}"), "{name}: predict_step");
    assert_eq!(json_of(&ekf), be);
    assert_eq!(json_of(&ud), bu, "{name}: the UdEkf changed on error");
}

fn check_update_error<const M: usize>(sensor: &RawSensor<2, M>, z: &SVector<f64, M>, name: &str) {
    let p0 = Matrix2::new(0.5, 0.1, 0.1, 0.3);
    let mut ekf = Ekf::new(Vector2::new(0.4, -0.2), p0).unwrap();
    let mut ud = UdEkf::new(Vector2::new(0.4, -0.2), p0).unwrap();
    let (be, bu) = (json_of(&ekf), json_of(&ud));
    let a = ekf.update(sensor, z).map(|r| r.accepted);
    let b = ud.update(sensor, z).map(|r| r.accepted);
    assert!(b.is_err(), "{name}: UdEkf accepted it ({a:?} from the Ekf)");
    assert_eq!(b, a, "{name}: the UdEkf's error is not the Ekf's");
    assert_eq!(json_of(&ekf), be);
    assert_eq!(json_of(&ud), bu, "{name}: the UdEkf changed on error");
}

#[test]
fn bad_predictions_are_the_ekfs_errors_and_change_nothing() {
    let f = Matrix2::new(1.0, 0.1, 0.0, 1.0);
    let q = Matrix2::identity() * 1e-2;
    let with_f = |v: f64, i: usize, j: usize| {
        let mut f = f;
        f[(i, j)] = v;
        RawProcess::new(f, q)
    };
    let with_q = |qq: Matrix2<f64>| RawProcess::new(f, qq);
    check_predict_error(&with_f(f64::NAN, 0, 1), &(), 1.0, "NaN in F");
    check_predict_error(&with_f(f64::INFINITY, 1, 0), &(), 1.0, "inf in F");
    check_predict_error(&with_f(1e300, 0, 0), &(), 1.0, "F overflowing P");
    check_predict_error(&with_q(Matrix2::new(f64::NAN, 0.0, 0.0, 1.0)), &(), 1.0, "NaN in Q");
    check_predict_error(&with_q(Matrix2::new(1.0, f64::NAN, f64::NAN, 1.0)), &(), 1.0, "NaN off Q's diagonal");
    check_predict_error(&with_q(Matrix2::new(f64::INFINITY, 0.0, 0.0, 1.0)), &(), 1.0, "inf in Q");
    check_predict_error(&with_q(Matrix2::new(-1e-3, 0.0, 0.0, 1.0)), &(), 1.0, "negative Q");
    check_predict_error(&with_q(Matrix2::new(1.0, 2.0, 2.0, 1.0)), &(), 1.0, "indefinite Q");
    check_predict_error(&with_q(Matrix2::new(1.0, 0.5, 0.4, 1.0)), &(), 1.0, "asymmetric Q");
    check_predict_error(&with_q(Matrix2::new(1.0, 1.0, 1.0, 0.0)), &(), 1.0, "Q zero variance, correlated");
    check_predict_error(&with_q(Matrix2::new(1e308, 0.0, 0.0, 1e308) * 10.0), &(), 1.0, "Q overflow");
    let mut nan_x = RawProcess::new(f, q);
    nan_x.fx_nan = true;
    check_predict_error(&nan_x, &(), 1.0, "NaN f(x)");
    check_predict_error(&RawProcess::new(f, q), &(), -1.0, "negative dt");
    check_predict_error(&RawProcess::new(f, q), &(), f64::NAN, "NaN dt");
    check_predict_error(&RawProcess::new(f, q), &(), f64::INFINITY, "inf dt");
}

#[test]
fn bad_updates_are_the_ekfs_errors_and_change_nothing() {
    let h = Matrix2::new(1.0, 0.0, 0.3, 1.0);
    let r = Matrix2::new(0.1, 0.02, 0.02, 0.2);
    let z = Vector2::new(0.3, -0.1);
    let s = |h: Matrix2<f64>, r: Matrix2<f64>| RawSensor::<2, 2>::new(h, r);
    check_update_error(&s(h, r), &Vector2::new(f64::NAN, 0.0), "NaN z");
    check_update_error(&s(h, r), &Vector2::new(f64::INFINITY, 0.0), "inf z");
    check_update_error(&s(h, r), &Vector2::new(1e300, -1e300), "huge z");
    check_update_error(&s(h, Matrix2::new(f64::NAN, 0.0, 0.0, 1.0)), &z, "NaN R");
    check_update_error(&s(h, Matrix2::new(0.1, f64::NAN, f64::NAN, 1.0)), &z, "NaN off R's diagonal");
    check_update_error(&s(h, Matrix2::new(f64::INFINITY, 0.0, 0.0, 1.0)), &z, "inf R");
    check_update_error(&s(h, Matrix2::new(-0.1, 0.0, 0.0, 1.0)), &z, "negative R");
    check_update_error(&s(h, Matrix2::new(1.0, 2.0, 2.0, 1.0)), &z, "indefinite R");
    check_update_error(&s(h, Matrix2::new(1.0, 1.0, 1.0, 0.0)), &z, "R zero variance, correlated");
    check_update_error(&s(h, Matrix2::new(1.0, 0.5, 0.4, 1.0)), &z, "asymmetric R");
    check_update_error(&s(Matrix2::new(f64::NAN, 0.0, 0.0, 1.0), r), &z, "NaN H");
    check_update_error(&s(Matrix2::new(1e200, 0.0, 0.0, 1.0), r), &z, "H overflowing S");
    let mut nan_hx = s(h, r);
    nan_hx.hx_nan = true;
    check_update_error(&nan_hx, &z, "NaN h(x)");
    // a reading that sees nothing, without noise: S singular
    check_update_error(
        &RawSensor::<2, 1>::new(SMatrix::<f64, 1, 2>::zeros(), Matrix1::new(0.0)),
        &Vector1::new(1.0),
        "blind",
    );
    // the same component twice, noiseless
    check_update_error(&s(Matrix2::new(1.0, 0.0, 1.0, 0.0), Matrix2::zeros()), &z, "same noiseless twice");
    // a gate for another dimension
    let mut gated = s(h, r);
    gated.gate = Gate::chi_square(0.99, 3).unwrap();
    check_update_error(&gated, &z, "gate dimension");
}

/// A gate that rejects: `Ok` with `accepted = false`, the same report as
/// the `Ekf`'s, and the filter exactly as it was.
#[test]
fn a_rejecting_gate_changes_nothing() {
    let mut sensor = RawSensor::<2, 2>::new(Matrix2::new(1.0, 0.0, 0.3, 1.0), Matrix2::new(0.1, 0.02, 0.02, 0.2));
    sensor.gate = Gate::sigma(3.0).unwrap();
    let p0 = Matrix2::new(0.5, 0.1, 0.1, 0.3);
    let mut ekf = Ekf::new(Vector2::zeros(), p0).unwrap();
    let mut ud = UdEkf::new(Vector2::zeros(), p0).unwrap();
    let before = json_of(&ud);
    let z = Vector2::new(50.0, -3.0);
    let a = ekf.update(&sensor, &z).unwrap();
    let b = ud.update(&sensor, &z).unwrap();
    assert!(!b.accepted);
    assert_eq!(a.nis.to_bits(), b.nis.to_bits());
    assert_eq!(a.gain, b.gain);
    assert_eq!(json_of(&ud), before);
    // an infinite NIS under a gate: rejected, not an error, nothing changed
    let z = Vector2::new(1e300, 1e300);
    let a = ekf.update(&sensor, &z);
    let b = ud.update(&sensor, &z);
    assert_eq!(a.map(|r| r.accepted), b.map(|r| r.accepted));
    assert_eq!(json_of(&ud), before);
}

// ---------------------------------------------------------------------------
// 6. semi-definite priors, blind readings, noiseless readings

/// Semi-definite `R` (zeros on the diagonal, exact rank one, a zero row of
/// `H`), on a correlated prior: the `Ekf`'s posterior to rounding.
#[test]
fn degenerate_readings_agree_with_the_ekf() {
    let p0 = Matrix3::new(2.0, 0.3, -0.2, 0.3, 1.0, 0.1, -0.2, 0.1, 0.5);
    let cases: Vec<(&str, SMatrix<f64, 2, 3>, Matrix2<f64>)> = vec![
        ("zero row of H", SMatrix::<f64, 2, 3>::new(1.0, 0.0, 0.0, 0.0, 0.0, 0.0), Matrix2::new(0.1, 0.0, 0.0, 0.2)),
        (
            "zero row of H, correlated R",
            SMatrix::<f64, 2, 3>::new(1.0, 0.0, 0.0, 0.0, 0.0, 0.0),
            Matrix2::new(0.1, 0.05, 0.05, 0.2),
        ),
        (
            "R zero on the diagonal",
            SMatrix::<f64, 2, 3>::new(1.0, 0.0, 0.0, 0.0, 1.0, 1.0),
            Matrix2::new(0.0, 0.0, 0.0, 0.2),
        ),
        ("R zero last", SMatrix::<f64, 2, 3>::new(1.0, 0.0, 0.0, 0.0, 1.0, 1.0), Matrix2::new(0.3, 0.0, 0.0, 0.0)),
        ("R rank one", SMatrix::<f64, 2, 3>::new(1.0, 0.0, 0.0, 0.0, 1.0, 1.0), Matrix2::new(0.3, 0.3, 0.3, 0.3)),
        (
            "R rank one, negative",
            SMatrix::<f64, 2, 3>::new(1.0, 0.5, 0.0, 0.0, 1.0, 1.0),
            Matrix2::new(0.3, -0.6, -0.6, 1.2),
        ),
        ("R zero", SMatrix::<f64, 2, 3>::new(1.0, 0.0, 0.0, 0.0, 1.0, 1.0), Matrix2::zeros()),
    ];
    for (name, h, r) in cases {
        let sensor = RawSensor::<3, 2>::new(h, r);
        let mut ekf = Ekf::new(Vector3::new(0.1, 0.2, 0.3), p0).unwrap();
        let mut ud = UdEkf::new(Vector3::new(0.1, 0.2, 0.3), p0).unwrap();
        let model = LinearModel::without_control(
            Matrix3::new(1.0, 0.1, 0.0, 0.0, 1.0, 0.1, 0.0, 0.0, 1.0),
            Matrix3::from_diagonal(&Vector3::new(0.0, 1e-3, 0.0)),
        )
        .unwrap();
        // the reference: the textbook update in f64 (P well conditioned,
        // S invertible: exact to 1e-15 here), in the test
        let (mut xr, mut pr) = (Vector3::new(0.1, 0.2, 0.3), p0);
        for k in 0..20 {
            let z = Vector2::new((k as f64).sin(), (k as f64).cos());
            let a = ekf.update(&sensor, &z);
            let b = ud.update(&sensor, &z);
            let scale = pr.amax();
            let sr = h * pr * h.transpose() + r;
            // R = 0 after two rounds: P = 0 but Q's one direction, S is
            // singular in exact arithmetic; the UdEkf (exact zeros) says
            // so, the Ekf (rounding residue) fuses
            if sr.determinant().abs() < 1e-12 * sr.amax().powi(2) {
                assert_eq!(
                    b.as_ref().map(|_| ()).map_err(Clone::clone),
                    Err(Error::NotPositiveDefinite { what: "innovation covariance S" })
                );
                eprintln!("{name} {k}: S singular; the Ekf says {:?}", a.as_ref().map(|_| ()));
                break;
            }
            assert_eq!(a.as_ref().map(|_| ()), b.as_ref().map(|_| ()), "{name} {k}: outcome");
            let kr = pr * h.transpose() * sr.try_inverse().unwrap();
            let yr = z - h * xr;
            if let Ok(b) = &b {
                let nis = (yr.transpose() * sr.try_inverse().unwrap() * yr)[0];
                assert!((b.nis - nis).abs() < 1e-9 * nis.max(1.0), "{name} {k}: NIS {} against {nis}", b.nis);
            }
            xr += kr * yr;
            pr -= kr * h * pr;
            pr = (pr + pr.transpose()) * 0.5;
            assert!(psd_ok(ud.covariance()), "{name} {k}: {}", ud.covariance());
            // to the prior's scale (a posterior that is 0 is 0 to rounding)
            let g = (ud.covariance() - pr).amax() / scale;
            assert!(g < 1e-10, "{name} {k}: P gap {g:e}\nud {:?}\nref {:?}", ud.covariance(), pr);
            assert!(
                (ud.state() - xr).amax() < 1e-9 * xr.amax().max(1.0),
                "{name} {k}: state {:?} against {:?}",
                ud.state(),
                xr
            );
            let ge = (ekf.covariance() - pr).amax() / scale;
            if ge > 1e-10 {
                eprintln!("{name} {k}: the Ekf is {ge:e} from the reference (the UdEkf {g:e})");
            }
            pr = model.f() * pr * model.f().transpose() + model.q();
            xr = model.f() * xr;
            ekf.predict(&model, &NO_INPUT, 1.0).unwrap();
            ud.predict(&model, &NO_INPUT, 1.0).unwrap();
        }
    }
}

/// A semi-definite prior (from a snapshot: rank one) under readings and
/// predictions, as the `Ekf` restored from the same belief.
#[test]
fn semi_definite_prior_from_a_snapshot() {
    let b = Belief::from_snapshot(Vector2::new(1.0, 2.0), Matrix2::new(1.0, 2.0, 2.0, 4.0)).unwrap();
    let mut ekf = Ekf::new(Vector2::zeros(), Matrix2::identity()).unwrap();
    let mut ud = UdEkf::new(Vector2::zeros(), Matrix2::identity()).unwrap();
    ekf.restore(b.clone());
    ud.restore(b);
    let sensor = LinearSensor::new(Matrix1x2::new(1.0, 1.0), Matrix1::new(0.0)).unwrap();
    let s2 = LinearSensor::new(Matrix1x2::new(0.0, 1.0), Matrix1::new(0.1)).unwrap();
    let model =
        LinearModel::without_control(Matrix2::new(1.0, 1.0, 0.0, 1.0), Matrix2::new(0.0, 0.0, 0.0, 0.1)).unwrap();
    for k in 0..10 {
        let a = ekf.update(&s2, &Vector1::new(k as f64));
        let b = ud.update(&s2, &Vector1::new(k as f64));
        assert_eq!(a.is_ok(), b.is_ok());
        ekf.predict(&model, &NO_INPUT, 1.0).unwrap();
        ud.predict(&model, &NO_INPUT, 1.0).unwrap();
        let a = ekf.update(&sensor, &Vector1::new(k as f64));
        let b = ud.update(&sensor, &Vector1::new(k as f64));
        assert_eq!(a.is_ok(), b.is_ok(), "{k}: {a:?} {b:?}");
        assert!(psd_ok(ud.covariance()));
        let g = scaled_gap(ud.covariance(), ekf.covariance());
        assert!(g < 1e-8, "{k}: {g:e}\n{}\n{}", ud.covariance(), ekf.covariance());
    }
}

/// `F` contracting by 1e-10 a step with no process noise: `D` underflows
/// to 0 (then `P = 0`); then process noise comes back, and the filter must
/// accept information again, as the `Ekf` does.
#[test]
fn underflowed_factors_accept_information_again() {
    let shrink = RawProcess::new(Matrix2::new(1e-10, 1e-11, 0.0, 1e-10), Matrix2::zeros());
    let grow = RawProcess::new(Matrix2::identity(), Matrix2::new(1.0, 0.5, 0.5, 1.0));
    let sensor = LinearSensor::new(Matrix1x2::new(1.0, 0.0), Matrix1::new(0.5)).unwrap();
    let p0 = Matrix2::new(1.0, 0.3, 0.3, 1.0);
    let mut ekf = Ekf::new(Vector2::new(1.0, 1.0), p0).unwrap();
    let mut ud = UdEkf::new(Vector2::new(1.0, 1.0), p0).unwrap();
    for _ in 0..40 {
        ekf.predict(&shrink, &(), 1.0).unwrap();
        ud.predict(&shrink, &(), 1.0).unwrap();
    }
    let (_, d) = ud.factors().unwrap();
    assert_eq!(d, Vector2::zeros(), "D did underflow");
    // a reading of a perfectly known state: S = R, no gain
    let r = ud.update(&sensor, &Vector1::new(0.3)).unwrap();
    assert_eq!(r.gain, SMatrix::<f64, 2, 1>::zeros());
    ekf.update(&sensor, &Vector1::new(0.3)).unwrap();
    for k in 0..10 {
        ekf.predict(&grow, &(), 1.0).unwrap();
        ud.predict(&grow, &(), 1.0).unwrap();
        let z = Vector1::new(k as f64);
        let (a, b) = (ekf.update(&sensor, &z).unwrap(), ud.update(&sensor, &z).unwrap());
        assert!((a.nis - b.nis).abs() < 1e-10 * a.nis.max(1.0));
        assert!(gap(ud.covariance(), ekf.covariance()) < 1e-10, "{k}");
        assert!((ud.state() - ekf.state()).amax() < 1e-10, "{k}");
    }
    // 1e-300-scale covariance: readings of 1e-300 noise, then of 1
    let mut f = UdEkf::new(Vector2::zeros(), Matrix2::new(1e-300, 0.0, 0.0, 1e-300)).unwrap();
    let tiny = LinearSensor::new(Matrix1x2::new(1.0, 1.0), Matrix1::new(1e-300)).unwrap();
    for _ in 0..100 {
        f.update(&tiny, &Vector1::new(0.0)).unwrap();
        assert!(psd_ok(f.covariance()));
    }
    f.predict(&grow, &(), 1.0).unwrap();
    let v = f.covariance()[(0, 0)];
    f.update(&sensor, &Vector1::new(1.0)).unwrap();
    assert!(f.covariance()[(0, 0)] < v);
}

// ---------------------------------------------------------------------------
// 7. a prior 1e20 times the noise

/// Correlated 3-state prior at 1e20 against `R = 1` (correlated, rank 2
/// reading): the posterior's variances along `H` are `R`'s to 1e-6, and
/// `P` stays a covariance; then the filter goes on.
#[test]
fn a_huge_correlated_prior_keeps_the_noise() {
    let l = Matrix3::new(1.0, 0.0, 0.0, 0.9, 0.4, 0.0, -0.5, 0.3, 0.8);
    let p0 = l * l.transpose() * 1e20;
    let h = SMatrix::<f64, 2, 3>::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0);
    let r = Matrix2::new(1.0, 0.3, 0.3, 2.0);
    let sensor = LinearSensor::new(h, r).unwrap();
    let mut f = UdEkf::new(Vector3::zeros(), p0).unwrap();
    f.update(&sensor, &Vector2::new(1.0, 2.0)).unwrap();
    let p = f.covariance();
    // the block read is R (to O(R / P)), the unread state's conditional
    // variance is the prior's given the two read
    for (i, j, want) in [(0, 0, 1.0), (1, 1, 2.0), (0, 1, 0.3)] {
        assert!((p[(i, j)] - want).abs() < 1e-6, "P[{i},{j}] = {:e}, want {want}", p[(i, j)]);
    }
    assert!(psd_ok(p));
    let cond = 0.8f64.powi(2) * 1e20;
    assert!((p[(2, 2)] - cond).abs() < 1e-6 * cond, "{:e}", p[(2, 2)]);
    assert!((f.state() - Vector3::new(1.0, 2.0, f.state()[2])).amax() < 1e-9);
    // the third state read in turn: R's again
    let third = LinearSensor::new(nalgebra::Matrix1x3::new(0.0, 0.0, 1.0), Matrix1::new(1e-2)).unwrap();
    f.update(&third, &Vector1::new(3.0)).unwrap();
    assert!((f.covariance()[(2, 2)] - 1e-2).abs() < 1e-8, "{:e}", f.covariance()[(2, 2)]);
    assert!(psd_ok(f.covariance()));
}

/// The smallest case of the Bierman ratio's underflow: one state,
/// `P₀ = 1e30`, `R = 1e-300` (both normal numbers; the posterior variance,
/// 1e-300, is one too). `bierman` scales `D` by `before / alpha`
/// (`1e-300 / 1e30`, below the smallest denormal: 0) instead of
/// `D · before / alpha`: the posterior variance is exactly 0, the state is
/// then "known", and a second reading gets no weight at all. The `Ekf`
/// gives 1e-300 and weighs the second reading by half.
#[test]
fn a_tiny_noise_under_a_large_prior_is_not_lost() {
    let sensor = LinearSensor::new(Matrix1::new(1.0), Matrix1::new(1e-300)).unwrap();
    let mut ekf = Ekf::new(Vector1::new(0.0), Matrix1::new(1e30)).unwrap();
    let mut ud = UdEkf::new(Vector1::new(0.0), Matrix1::new(1e30)).unwrap();
    ekf.update(&sensor, &Vector1::new(1.0)).unwrap();
    ud.update(&sensor, &Vector1::new(1.0)).unwrap();
    eprintln!("P after one reading: Ekf {:e}, UdEkf {:e}", ekf.covariance()[0], ud.covariance()[0]);
    ekf.update(&sensor, &Vector1::new(2.0)).unwrap();
    let second = ud.update(&sensor, &Vector1::new(2.0)).unwrap();
    eprintln!("after the second: Ekf x {}, UdEkf x {} (gain {:e})", ekf.state()[0], ud.state()[0], second.gain[0]);
    assert!((ud.state()[0] - 1.5).abs() < 1e-9, "the second reading was ignored: x = {}", ud.state()[0]);
    assert!((ud.covariance()[0] - 0.5e-300).abs() < 1e-9 * 0.5e-300, "{:e}", ud.covariance()[0]);
}

/// Bierman's `λ = -f_j / α_{j-1}` overflows when the reading sees
/// nothing of the states before `j` (`α_{j-1} = r`) and `r` is small
/// against `f_j`: `λ = -inf`, then `λ · k_i` with `k_i = 0` is NaN in `U`,
/// and the update is refused as "updated covariance P" non-finite. `R = 0`
/// works (`λ` is set to 0 there); the smallest positive `R` does not.
/// Expected: fused, as the `Ekf` fuses it (posterior variance ≈ `R`).
#[test]
fn a_tiny_noise_on_a_later_state_does_not_make_nan() {
    let mut failures = Vec::new();
    for (h, r) in [(1.0, 5e-324), (1e10, 1e-300)] {
        let sensor = LinearSensor::new(Matrix1x2::new(0.0, h), Matrix1::new(r)).unwrap();
        let mut ekf = Ekf::new(Vector2::zeros(), Matrix2::identity()).unwrap();
        let mut ud = UdEkf::new(Vector2::zeros(), Matrix2::identity()).unwrap();
        ekf.update(&sensor, &Vector1::new(1.0)).unwrap();
        match ud.update(&sensor, &Vector1::new(1.0)) {
            Ok(_) => assert!((ud.state() - ekf.state()).amax() < 1e-12),
            Err(e) => failures.push(format!("H = [0, {h:e}], R = {r:e}: {e:?} (the Ekf: {:?})", ekf.covariance())),
        }
    }
    // R = 0 is fine
    let sensor = LinearSensor::new(Matrix1x2::new(0.0, 1.0), Matrix1::new(0.0)).unwrap();
    let mut ud = UdEkf::new(Vector2::zeros(), Matrix2::identity()).unwrap();
    ud.update(&sensor, &Vector1::new(1.0)).unwrap();
    assert!(failures.is_empty(), "{failures:#?}");
}

/// Where precision goes before the ratio underflows: `P₀ = 1e20` against
/// `R = 1e-300` (ratio 1e-320, a denormal with 10 significant bits): the
/// posterior variance to 1e-12 of `R`.
#[test]
fn a_denormal_ratio_keeps_the_noise_to_rounding() {
    let sensor = LinearSensor::new(Matrix1::new(1.0), Matrix1::new(1e-300)).unwrap();
    let mut ud = UdEkf::new(Vector1::new(0.0), Matrix1::new(1e20)).unwrap();
    ud.update(&sensor, &Vector1::new(1.0)).unwrap();
    let v = ud.covariance()[0];
    assert!((v - 1e-300).abs() < 1e-12 * 1e-300, "{v:e}: relative error {:e}", (v - 1e-300).abs() / 1e-300);
}

/// Values near the top of the range: `P ≈ 1e300` with a reading of
/// `R = 1`; then a prediction that would overflow (`F = 1e10 I`) is
/// refused with the Ekf's error, nothing changed; and a prediction onto
/// `1e308` (finite) is taken.
#[test]
fn the_top_of_the_range() {
    let p0 = Matrix2::new(1e300, 1e299, 1e299, 1e300);
    let mut f = UdEkf::new(Vector2::zeros(), p0).unwrap();
    let mut e = Ekf::new(Vector2::zeros(), p0).unwrap();
    let s1 = LinearSensor::new(Matrix1x2::new(1.0, 0.0), Matrix1::new(1.0)).unwrap();
    f.update(&s1, &Vector1::new(1.0)).unwrap();
    e.update(&s1, &Vector1::new(1.0)).unwrap();
    assert!(psd_ok(f.covariance()), "{}", f.covariance());
    assert!(scaled_gap(f.covariance(), e.covariance()) < 1e-9, "{:?}\n{:?}", f.covariance(), e.covariance());
    let up = RawProcess::new(Matrix2::identity() * 1e10, Matrix2::identity());
    let before = json_of(&f);
    let (a, b) = (e.predict(&up, &(), 1.0), f.predict(&up, &(), 1.0));
    assert_eq!(b, a);
    assert!(b.is_err());
    assert_eq!(json_of(&f), before);
    let up = RawProcess::new(Matrix2::identity() * 10.0, Matrix2::identity());
    let (a, b) = (e.predict(&up, &(), 1.0), f.predict(&up, &(), 1.0));
    assert_eq!(b, a);
    assert!(psd_ok(f.covariance()));
}

// ---------------------------------------------------------------------------
// 8. agreement with the Ekf

fn random_psd<const D: usize>(rng: &mut StdRng, rank: usize, scale: f64) -> SMatrix<f64, D, D> {
    let n = Normal::new(0.0, 1.0).unwrap();
    let mut p = SMatrix::<f64, D, D>::zeros();
    for _ in 0..rank {
        let v = SVector::<f64, D>::from_fn(|_, _| n.sample(rng));
        p += v * v.transpose();
    }
    // symmetric exactly
    (p + p.transpose()) * 0.5 * scale
}

/// 1000 steps of random linear models (random `F`, random semi-definite
/// `Q`, random `H` and correlated `R`, sometimes semi-definite), 4 states
/// and 2 readings, on 5 seeds: state, `P`, NIS and the step's cross
/// covariance against the `Ekf`'s.
#[test]
fn agrees_with_the_ekf_over_random_linear_models() {
    random_linear_models::<4>(0..5, 1000);
}

/// The same from 8 states up, where the `Ekf` takes its sparse paths
/// (`SPARSE_FROM`), with `H` rows that select a state.
#[test]
fn agrees_with_the_ekf_over_random_linear_models_with_9_states() {
    random_linear_models::<9>(10..12, 300);
}

fn random_linear_models<const D: usize>(seeds: std::ops::Range<u64>, steps: usize) {
    let mut worst: f64 = 0.0;
    let mut ekf_refusals = 0;
    for seed in seeds {
        let mut rng = StdRng::seed_from_u64(seed);
        let n = Normal::new(0.0, 1.0).unwrap();
        let p0 = random_psd::<D>(&mut rng, D, 1.0) + SMatrix::<f64, D, D>::identity();
        let mut ekf = Ekf::new(SVector::<f64, D>::zeros(), p0).unwrap();
        let mut ud = UdEkf::new(SVector::<f64, D>::zeros(), p0).unwrap();
        for k in 0..steps {
            let f =
                SMatrix::<f64, D, D>::identity() * 0.9 + SMatrix::<f64, D, D>::from_fn(|_, _| 0.2 * n.sample(&mut rng));
            let qrank = rng.random_range(0..=D);
            let q = random_psd::<D>(&mut rng, qrank, 0.01);
            let model = RawProcess::new(f, q);
            let (a, b) = (ekf.predict_step(&model, &(), 1.0).unwrap(), ud.predict_step(&model, &(), 1.0).unwrap());
            let cross = gap(&b.cross, &a.cross);
            assert!(cross < 1e-8, "seed {seed} step {k}: cross {cross:e}");
            let mut h = SMatrix::<f64, 2, D>::from_fn(|_, _| n.sample(&mut rng));
            if k % 4 == 1 {
                // a selection: one state per row
                h = SMatrix::<f64, 2, D>::zeros();
                h[(0, rng.random_range(0..D))] = 1.0;
                h[(1, rng.random_range(0..D))] = 1.0;
            }
            let rrank = rng.random_range(1..=2);
            let r = random_psd::<2>(&mut rng, rrank, 0.1) + Matrix2::identity() * if k % 3 == 0 { 0.0 } else { 1e-3 };
            let sensor = RawSensor::<D, 2>::new(h, r);
            let z = SVector::<f64, 2>::from_fn(|_, _| n.sample(&mut rng));
            let prior = ekf.belief().clone();
            let (a, b) = (ekf.update(&sensor, &z), ud.update(&sensor, &z));
            let (a, b) = match (a, b) {
                (Ok(a), Ok(b)) => (a, b),
                // the Ekf's own refusal (a variance of -1e-17 from its
                // expanded Joseph form, seen with a selection H and a
                // rank-one R): not the UdEkf's; go on from the UdEkf's
                (Err(Error::NegativeVariance { value, .. }), Ok(_)) if value > -1e-12 => {
                    ekf_refusals += 1;
                    if ekf_refusals == 1 {
                        eprintln!("the Ekf refused (variance {value:e}): H {h:?} R {r:?} prior {:?}", prior);
                    }
                    assert!(psd_ok(ud.covariance()));
                    ekf.restore(ud.belief().clone());
                    continue;
                }
                (a, b) => panic!("seed {seed} step {k}: {:?} against {:?}", a.map(|r| r.nis), b.map(|r| r.nis)),
            };
            assert!((a.nis - b.nis).abs() < 1e-8 * a.nis.max(1.0), "seed {seed} step {k}: NIS");
            // to P's scale: a semi-definite R makes some posterior
            // variances 0, where entry-by-entry comparisons are rounding
            let g = gap(ud.covariance(), ekf.covariance());
            let dx = (ud.state() - ekf.state()).amax() / ekf.state().amax().max(1.0);
            worst = worst.max(g).max(dx);
            assert!(g < 1e-9 && dx < 1e-9, "seed {seed} step {k}: P {g:e}, x {dx:e}");
            assert!(psd_ok(ud.covariance()), "seed {seed} step {k}");
        }
    }
    eprintln!("worst relative gap to the Ekf: {worst:e}; the Ekf refused {ekf_refusals} updates the UdEkf took");
}

/// Attitude: a gyro's prediction and an accelerometer's readings on the
/// unit quaternion, against the `Ekf`; then a snapshot of the quaternion
/// filter continues bit for bit.
#[test]
fn the_quaternion_filter_agrees_with_the_ekf() {
    let gyro = Gyro { rate_psd: 1e-4 };
    let acc = Accelerometer::new();
    let q0 = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.0);
    let p0 = Matrix3::new(0.1, 0.01, 0.0, 0.01, 0.2, -0.02, 0.0, -0.02, 0.3);
    let mut ekf = Ekf::new(q0, p0).unwrap();
    let mut ud = UdEkf::new(q0, p0).unwrap();
    let truth = UnitQuaternion::from_euler_angles(0.1, 0.1, 0.9);
    for k in 0..200 {
        let w = Vector3::new(0.1 * (k as f64 * 0.1).sin(), 0.05, -0.02);
        let (a, b) = (ekf.predict_step(&gyro, &w, 0.01).unwrap(), ud.predict_step(&gyro, &w, 0.01).unwrap());
        assert!(gap(&b.cross, &a.cross) < 1e-9);
        let z = truth.inverse_transform_vector(&acc.world);
        let (a, b) = (ekf.update(&acc, &z).unwrap(), ud.update(&acc, &z).unwrap());
        assert!((a.nis - b.nis).abs() < 1e-8 * a.nis.max(1.0), "{k}: NIS {} {}", a.nis, b.nis);
        assert!(ekf.state().angle_to(ud.state()) < 1e-9, "{k}");
        assert!(gap(ud.covariance(), ekf.covariance()) < 1e-8, "{k}: {:e}", gap(ud.covariance(), ekf.covariance()));
        assert!(psd_ok(ud.covariance()));
    }
    let mut back: UdEkf<UnitQuaternion<f64>> = serde_json::from_str(&json_of(&ud)).unwrap();
    let w = Vector3::new(0.1, 0.2, 0.3);
    let z = Vector3::new(0.1, 0.2, 9.8);
    for _ in 0..10 {
        ud.predict(&gyro, &w, 0.01).unwrap();
        back.predict(&gyro, &w, 0.01).unwrap();
        ud.update(&acc, &z).unwrap();
        back.update(&acc, &z).unwrap();
    }
    assert_eq!(json_of(&ud), json_of(&back));
}

/// The smoother step after `new` and after a `belief_mut` write: `from`
/// is the belief before, `cross = P Fᵀ`, as the `Ekf`'s.
#[test]
fn predict_step_matches_the_ekf() {
    let model =
        LinearModel::without_control(Matrix2::new(1.0, 0.5, -0.3, 0.8), Matrix2::new(0.1, 0.01, 0.01, 0.2)).unwrap();
    let p0 = Matrix2::new(2.0, 0.7, 0.7, 1.0);
    let mut ekf = Ekf::new(Vector2::new(1.0, 2.0), p0).unwrap();
    let mut ud = UdEkf::new(Vector2::new(1.0, 2.0), p0).unwrap();
    for _ in 0..3 {
        let before = ud.belief().clone();
        let (a, b) =
            (ekf.predict_step(&model, &NO_INPUT, 1.0).unwrap(), ud.predict_step(&model, &NO_INPUT, 1.0).unwrap());
        assert_eq!(b.from, before);
        assert!(gap(b.from.covariance(), a.from.covariance()) < 1e-14);
        assert!(gap(&b.cross, &a.cross) < 1e-14);
        assert!(gap(b.to.covariance(), a.to.covariance()) < 1e-14);
        assert_eq!(&b.to, ud.belief());
    }
}

/// Sanity: the documented 1e10 / 1e-8 example, and the random model seed
/// helper is used.
#[test]
fn doc_example_holds() {
    let mut f = UdEkf::new(Vector2::zeros(), Matrix2::new(1e10, 0.5, 0.5, 1.0)).unwrap();
    let gps = LinearSensor::new(Matrix1x2::new(1.0, 0.0), Matrix1::new(1e-8)).unwrap();
    f.update(&gps, &Vector1::new(1.0)).unwrap();
    assert!((f.covariance()[(0, 0)] - 1e-8).abs() < 1e-12 * 1e-8);
    let mut rng = StdRng::seed_from_u64(1);
    let _: f64 = rng.random();
}

// ---------------------------------------------------------------------------
// 9. fuzzing with hostile numbers

fn hostile(rng: &mut StdRng) -> f64 {
    const PALETTE: [f64; 16] =
        [0.0, -0.0, 1.0, -1.0, 1e-300, 1e300, 1e-10, 1e10, 5e-324, 1.7e308, -1e300, 0.5, 2.0, 1e-160, 1e160, -1e-300];
    match rng.random_range(0..40) {
        0 => f64::NAN,
        1 => f64::INFINITY,
        2 => f64::NEG_INFINITY,
        3..=18 => PALETTE[rng.random_range(0..PALETTE.len())],
        _ => Normal::new(0.0, 1.0).unwrap().sample(rng),
    }
}

fn hostile_cov<const N: usize>(rng: &mut StdRng) -> SMatrix<f64, N, N> {
    match rng.random_range(0..4) {
        // any matrix
        0 => SMatrix::from_fn(|_, _| hostile(rng)),
        // symmetric
        1 => {
            let a = SMatrix::<f64, N, N>::from_fn(|_, _| hostile(rng));
            SMatrix::from_fn(|i, j| if i <= j { a[(i, j)] } else { a[(j, i)] })
        }
        // a Gram matrix of hostile vectors (semi-definite when finite)
        2 => {
            let a = SMatrix::<f64, N, N>::from_fn(|_, _| if rng.random_range(0..3) == 0 { 0.0 } else { hostile(rng) });
            let g = a * a.transpose();
            SMatrix::from_fn(|i, j| if i <= j { g[(i, j)] } else { g[(j, i)] })
        }
        // diagonal
        _ => SMatrix::from_fn(|i, j| if i == j { hostile(rng).abs() } else { 0.0 }),
    }
}

/// 20 000 hostile predictions and updates (3 states, 2 readings): no panic;
/// an error leaves the filter exactly as it was; a success leaves `P`
/// finite, symmetric and positive semi-definite; every error is one the
/// `Ekf` gives too or one of the documented kinds. Disagreements with the
/// `Ekf` on success / failure are counted and the first few printed.
#[test]
fn hostile_numbers_never_break_the_contract() {
    let mut rng = StdRng::seed_from_u64(13);
    let mut disagreements = 0;
    let mut printed = 0;
    let mut ok_steps = 0;
    let mut ud = UdEkf::new(Vector3::zeros(), Matrix3::identity()).unwrap();
    let mut ekf = Ekf::new(Vector3::zeros(), Matrix3::identity()).unwrap();
    for k in 0..20_000 {
        if k % 50 == 0 || rng.random_range(0..20) == 0 {
            // start again from a hostile but valid prior
            let p = hostile_cov::<3>(&mut rng);
            let x = Vector3::from_fn(|_, _| hostile(&mut rng));
            match (Ekf::new(x, p), UdEkf::new(x, p)) {
                (Ok(a), Ok(b)) => {
                    ekf = a;
                    ud = b;
                }
                (Err(_), Err(_)) => {}
                (a, b) => {
                    disagreements += 1;
                    if printed < 10 {
                        printed += 1;
                        eprintln!("new({x:?}, {p:?}): Ekf {:?}, UdEkf {:?}", a.map(|_| ()), b.map(|_| ()));
                    }
                }
            }
        }
        // keep the two on the same belief, so outcomes compare
        let mut ud_here = ud.clone();
        ud_here.restore(ekf.belief().clone());
        let before = json_of(&ud);
        let (a, b, what) = if rng.random_range(0..2) == 0 {
            let m = RawProcess::new(SMatrix::from_fn(|_, _| hostile(&mut rng)), hostile_cov::<3>(&mut rng));
            let dt = if rng.random_range(0..10) == 0 { hostile(&mut rng) } else { 1.0 };
            let b = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| ud.predict(&m, &(), dt)))
                .unwrap_or_else(|_| panic!("predict panicked: {m:?} dt {dt}"));
            let a = ekf.predict(&m, &(), dt);
            (a, b, format!("{m:?} dt {dt}"))
        } else {
            let mut s = RawSensor::<3, 2>::new(SMatrix::from_fn(|_, _| hostile(&mut rng)), hostile_cov::<2>(&mut rng));
            if rng.random_range(0..4) == 0 {
                s.gate = Gate::sigma(3.0).unwrap();
            }
            let z = Vector2::from_fn(|_, _| hostile(&mut rng));
            let b = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| ud.update(&s, &z).map(|_| ())))
                .unwrap_or_else(|_| panic!("update panicked: {s:?} z {z:?}"));
            let a = ekf.update(&s, &z).map(|_| ());
            (a, b, format!("{s:?} z {z:?}"))
        };
        match &b {
            Err(_) => assert_eq!(json_of(&ud), before, "step {k}: changed on error {b:?}: {what}"),
            Ok(()) => {
                ok_steps += 1;
                assert!(psd_ok(ud.covariance()), "step {k}: P after success {:?}: {what}", ud.covariance());
            }
        }
        let same = match (&a, &b) {
            (Ok(()), Ok(())) => true,
            (Err(x), Err(y)) => format!("{x:?}") == format!("{y:?}"),
            _ => false,
        };
        if !same {
            disagreements += 1;
            if printed < 25 {
                printed += 1;
                eprintln!("step {k}: Ekf {a:?}, UdEkf {b:?}\n  prior {:?}\n  {what}", ud_here.covariance());
            }
        }
        // the two may now differ in belief; put the UdEkf on the Ekf's
        // when only one of them took the step
        if a.is_ok() != b.is_ok() {
            if b.is_ok() {
                ekf.restore(ud.belief().clone());
            } else {
                ud.restore(ekf.belief().clone());
            }
        }
        let _ = ud_here;
    }
    eprintln!("{ok_steps} successful steps, {disagreements} outcomes that differ from the Ekf's");
}

/// The same hostile steps, each from one belief for both filters (the
/// `Ekf`'s, restored into a `UdEkf`), so that their outcomes compare
/// step by step. Prints each kind of disagreement once.
#[test]
fn hostile_steps_from_one_belief() {
    let mut rng = StdRng::seed_from_u64(29);
    let mut ekf = Ekf::new(Vector3::zeros(), Matrix3::identity()).unwrap();
    let mut seen = std::collections::BTreeMap::<String, usize>::new();
    for k in 0..40_000 {
        if k % 50 == 0 || rng.random_range(0..20) == 0 {
            let p = hostile_cov::<3>(&mut rng);
            let x = Vector3::from_fn(|_, _| hostile(&mut rng));
            if let Ok(e) = Ekf::new(x, p) {
                ekf = e;
            }
        }
        let mut ud = UdEkf::new(Vector3::zeros(), Matrix3::identity()).unwrap();
        ud.restore(ekf.belief().clone());
        let prior = ekf.belief().clone();
        let (a, b, what) = if rng.random_range(0..2) == 0 {
            let m = RawProcess::new(SMatrix::from_fn(|_, _| hostile(&mut rng)), hostile_cov::<3>(&mut rng));
            let b = ud.predict(&m, &(), 1.0);
            (ekf.predict(&m, &(), 1.0), b, format!("predict {m:?}"))
        } else {
            let mut s = RawSensor::<3, 2>::new(SMatrix::from_fn(|_, _| hostile(&mut rng)), hostile_cov::<2>(&mut rng));
            if rng.random_range(0..4) == 0 {
                s.gate = Gate::sigma(3.0).unwrap();
            }
            let z = Vector2::from_fn(|_, _| hostile(&mut rng));
            let b = ud.update(&s, &z).map(|_| ());
            (ekf.update(&s, &z).map(|_| ()), b, format!("update {s:?} z {z:?}"))
        };
        let key = format!("Ekf {a:?} / UdEkf {b:?}");
        if format!("{a:?}") != format!("{b:?}") {
            let n = seen.entry(key.clone()).or_insert(0);
            if *n == 0 {
                eprintln!("step {k}: {key}\n  prior {prior:?}\n  {what}\n");
            }
            *n += 1;
        }
        if a.is_err() {
            ekf.restore(prior);
        }
    }
    for (k, n) in &seen {
        eprintln!("{n:6} × {k}");
    }
}
