//! The filter contract: one suite, written once, that every back-end runs
//! (sophus-rs's `RealLieGroupTest` shape). `contract!` stamps out the same
//! `#[test]` functions for `Kf`, `Ekf`, `Eskf`, `Ukf` and `Bounded<Ekf>`,
//! in a module named after the back-end, so a failure names it.
//!
//! The rules, on a 2-state constant-velocity model with a position sensor:
//!
//! 1. **Linear models are the textbook Kalman filter.** The expected numbers
//!    come from a second method: the recursion `x = F x`, `P = F P Fᵀ + Q`,
//!    `K = P Hᵀ (H P Hᵀ + R)⁻¹`, `x += K y`, `P = (I-KH) P (I-KH)ᵀ + K R Kᵀ`
//!    written out below in plain nalgebra matrices ([`Textbook`]). Every
//!    back-end matches it to 1e-9 relative after each step (the unscented
//!    transform is exact on linear models; limits that do not bind leave the
//!    wrapped filter alone). `predict_step` moves the belief bit for bit as
//!    `predict` does and reports the cross-covariance `P Fᵀ`.
//! 2. **A failed call changes nothing.** Each bad input returns the error
//!    variant `error.rs` and the trait docs name, and the serialised filter
//!    is byte-identical before and after.
//! 3. **Snapshots round-trip bit for bit**: a restored filter and the
//!    original stay equal in every bit over 20 more steps.
//! 4. **Bad snapshots are refused** with a message that names the fault
//!    (the `Display` texts of `error.rs`, or serde's own for a wrong type);
//!    a positive semi-definite covariance is read back by every back-end
//!    but the `Ukf`, which factorises it on every draw.
//!
//! Checks of one back-end's own settings (an `Eskf`'s frozen list, a
//! `Bounded` with an infinite ceiling) follow the suite.
#![deny(clippy::float_cmp)]

use approx::assert_relative_eq;
use estim_core::sigma_points::SigmaPoints;
use estim_core::{
    Bounded, Ekf, Error, Eskf, Estimator, Kf, LinearMeasurement, LinearModel, LinearSensor, Measurement, NO_INPUT,
    PredictStep, Real, UdEkf, Ukf, Update,
};
use nalgebra::{Matrix1, Matrix1x2, Matrix2, Matrix2x1, Vector1, Vector2};
use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::{Value, json};
use std::fmt::Debug;

type X = Vector2<f64>;
type Model = LinearModel<2, 0>;
type Sensor = LinearSensor<2, 1>;

const DT: f64 = 0.1;
/// Spectral density of the white acceleration noise, m²/s³.
const ACCEL_PSD: f64 = 0.5;
/// Variance of a position reading, m².
const R: f64 = 0.25;

fn x0() -> X {
    Vector2::new(0.0, 1.0)
}
fn p0() -> Matrix2<f64> {
    Matrix2::new(1.0, 0.2, 0.2, 2.0)
}
fn transition() -> Matrix2<f64> {
    Matrix2::new(1.0, DT, 0.0, 1.0)
}
/// The continuous white-noise-acceleration model integrated over `DT`
/// (Bar-Shalom et al. 2001, eq. 6.2.2-12).
fn process_noise() -> Matrix2<f64> {
    Matrix2::new(DT.powi(3) / 3.0, DT.powi(2) / 2.0, DT.powi(2) / 2.0, DT) * ACCEL_PSD
}
fn observation() -> Matrix1x2<f64> {
    Matrix1x2::new(1.0, 0.0)
}
fn model() -> Model {
    LinearModel::without_control(transition(), process_noise()).unwrap()
}
fn sensor() -> Sensor {
    LinearSensor::new(observation(), Matrix1::new(R)).unwrap()
}
/// Position readings of a target at 1 m/s with a bounded wiggle.
fn reading(k: usize) -> Vector1<f64> {
    let t = k as f64 * DT;
    Vector1::new(t + 0.3 * (1.7 * k as f64).sin())
}

/// The Kalman filter as textbooks write it, independent of the library.
struct Textbook {
    x: X,
    p: Matrix2<f64>,
}

impl Textbook {
    fn predict(&mut self) {
        let f = transition();
        self.x = f * self.x;
        self.p = f * self.p * f.transpose() + process_noise();
    }
    /// Returns the residual and its NIS `y² / S`.
    fn update(&mut self, z: &Vector1<f64>) -> (f64, f64) {
        let (h, r) = (observation(), Matrix1::new(R));
        let s = h * self.p * h.transpose() + r;
        let k: Matrix2x1<f64> = self.p * h.transpose() * s.try_inverse().unwrap();
        let y = z - h * self.x;
        self.x += k * y;
        let i_kh = Matrix2::identity() - k * h;
        self.p = i_kh * self.p * i_kh.transpose() + k * r * k.transpose();
        (y[0], y[0] * y[0] / s[0])
    }
}

/// A linear position sensor whose model reports a negative variance: a
/// bad `R` that no `LinearSensor` can hold, for the update to refuse.
struct NegativeNoise;

impl Measurement<X> for NegativeNoise {
    type Output = Vector1<f64>;
    fn measure<T: Real>(&self, x: &Vector2<T>) -> Vector1<T> {
        Vector1::new(x[0])
    }
    fn noise(&self, _x: &X) -> Matrix1<f64> {
        Matrix1::new(-1.0)
    }
    fn jacobian(&self, _x: &X) -> Option<Matrix1x2<f64>> {
        Some(observation())
    }
}

impl LinearMeasurement<X> for NegativeNoise {
    fn observation(&self) -> Matrix1x2<f64> {
        observation()
    }
}

/// An edit of a snapshot's JSON, what it breaks, and what the refusal's
/// message must say.
type Tamper = (&'static str, fn(&mut Value), &'static str);

/// What the suite needs of a back-end, and how its snapshot is laid out.
trait Contract:
    Estimator<State = X>
    + PredictStep<Model>
    + Update<Sensor>
    + Update<NegativeNoise>
    + Serialize
    + DeserializeOwned
    + Clone
    + Debug
{
    /// The JSON pointer to the belief (`{x, p}`) in a snapshot.
    const BELIEF: &'static str = "/belief";
    /// Whether a snapshot may hold a positive semi-definite covariance.
    const SEMI_DEFINITE: bool = true;
    /// The back-end at `x0`, `p0`, with settings that keep it the textbook
    /// filter on linear models.
    fn make(x0: X, p0: Matrix2<f64>) -> Result<Self, Error>;
    /// Edits of the back-end's own snapshot fields, each to be refused.
    fn own_tampers() -> Vec<Tamper> {
        Vec::new()
    }
    /// What a hand edit of the snapshot's belief also edits: fields the
    /// back-end derives from the belief (the `UdEkf`'s factors, which
    /// would otherwise no longer multiply to the edited `P`).
    fn after_belief_edit(_snapshot: &mut Value) {}
}

impl Contract for Kf<X> {
    fn make(x0: X, p0: Matrix2<f64>) -> Result<Self, Error> {
        Kf::new(x0, p0)
    }
}

impl Contract for Ekf<X> {
    fn make(x0: X, p0: Matrix2<f64>) -> Result<Self, Error> {
        Ekf::new(x0, p0)
    }
}

impl Contract for Eskf<X> {
    fn make(x0: X, p0: Matrix2<f64>) -> Result<Self, Error> {
        Eskf::new(x0, p0)
    }
    fn own_tampers() -> Vec<Tamper> {
        vec![
            ("a frozen index past the dimension", |v| v["frozen"] = json!([2]), "frozen tangent index"),
            ("an unsorted frozen list", |v| v["frozen"] = json!([1, 0]), "frozen tangent index"),
            ("a frozen index twice", |v| v["frozen"] = json!([0, 0]), "frozen tangent index"),
        ]
    }
}

impl Contract for Ukf<X> {
    const SEMI_DEFINITE: bool = false;
    fn make(x0: X, p0: Matrix2<f64>) -> Result<Self, Error> {
        Ukf::new(x0, p0, SigmaPoints::merwe(0.5, 2.0, 0.0))
    }
    fn own_tampers() -> Vec<Tamper> {
        vec![
            ("alpha = -1", |v| v["points"]["Merwe"]["alpha"] = json!(-1.0), "parameter alpha"),
            // λ = α²(n + κ) - n = -2: the points span no covariance
            ("n + lambda = 0", |v| v["points"]["Merwe"]["kappa"] = json!(-2.0), "parameter n + lambda"),
        ]
    }
}

impl Contract for UdEkf<X> {
    fn make(x0: X, p0: Matrix2<f64>) -> Result<Self, Error> {
        UdEkf::new(x0, p0)
    }
    fn after_belief_edit(snapshot: &mut Value) {
        // without factors the next step factors the belief
        snapshot.as_object_mut().unwrap().remove("factors");
    }
    fn own_tampers() -> Vec<Tamper> {
        // factors are stored column by column: [D₀, 0, U₀₁, D₁]
        vec![
            ("a negative D", |v| v["factors"][0] = json!(-1.0), "U-D factors of P"),
            ("an entry below the diagonal", |v| v["factors"][1] = json!(0.5), "U-D factors of P"),
            ("a NaN (null) factor", |v| v["factors"][2] = Value::Null, "invalid type: null"),
        ]
    }
}

impl Contract for Bounded<Ekf<X>, 2> {
    const BELIEF: &'static str = "/inner/belief";
    fn make(x0: X, p0: Matrix2<f64>) -> Result<Self, Error> {
        // limits far outside every variance the runs reach
        Bounded::new(Ekf::new(x0, p0)?, Vector2::zeros(), Vector2::repeat(1e6))
    }
    fn own_tampers() -> Vec<Tamper> {
        vec![
            (
                "a floor above its ceiling",
                |v| (v["floor"], v["ceiling"]) = (json!([2.0, 0.0]), json!([1.0, 1e6])),
                "variance limits",
            ),
            ("a negative floor", |v| v["floor"] = json!([0.0, -1.0]), "variance limits"),
        ]
    }
}

/// Edits of the belief every back-end's snapshot holds. `p` is stored
/// column by column.
fn belief_tampers() -> Vec<Tamper> {
    vec![
        ("a negative variance", |b| b["p"] = json!([-1.0, 0.0, 0.0, 1.0]), "negative variance"),
        ("an asymmetric covariance", |b| b["p"] = json!([1.0, 0.0, 5.0, 1.0]), "not symmetric"),
        ("a symmetric indefinite covariance", |b| b["p"] = json!([1.0, 2.0, 2.0, 1.0]), "not positive definite"),
        // serde_json writes a NaN as null
        ("a NaN (null) in the state", |b| b["x"][0] = Value::Null, "invalid type: null"),
        ("a string in the state", |b| b["x"][1] = json!("1.0"), "invalid type: string"),
        ("a NaN (null) in the covariance", |b| b["p"][3] = Value::Null, "invalid type: null"),
        ("a state of the wrong length", |b| b["x"] = json!([0.5]), "invalid length"),
    ]
}

fn snapshot<F: Serialize>(f: &F) -> String {
    serde_json::to_string(f).expect("serialise")
}

fn bits<F: Estimator<State = X>>(f: &F) -> Vec<u64> {
    f.state().iter().chain(f.covariance().iter()).map(|v| v.to_bits()).collect()
}

/// Predict, then fuse reading `k`.
fn step<F: Contract>(f: &mut F, k: usize) {
    f.predict(&model(), &NO_INPUT, DT).unwrap();
    f.update(&sensor(), &reading(k)).unwrap();
}

/// The back-end after `n` steps from `x0`, `p0`.
fn warmed<F: Contract>(n: usize) -> F {
    let mut f = F::make(x0(), p0()).unwrap();
    (0..n).for_each(|k| step(&mut f, k));
    f
}

/// 1. State, covariance and innovation equal the textbook filter's.
fn agrees_with_the_textbook_kalman_filter<F: Contract>() {
    let mut f = F::make(x0(), p0()).unwrap();
    let mut book = Textbook { x: x0(), p: p0() };
    for k in 0..8 {
        let before = f.covariance() * transition().transpose();
        let mut g = f.clone();
        let recorded = g.predict_step(&model(), &NO_INPUT, DT).unwrap();
        f.predict(&model(), &NO_INPUT, DT).unwrap();
        book.predict();
        assert_eq!(bits(&g), bits(&f), "predict_step and predict differ at step {k}");
        assert_eq!(&recorded.to, f.belief());
        assert_relative_eq!(recorded.cross, before, max_relative = 1e-9);
        assert_relative_eq!(*f.state(), book.x, max_relative = 1e-9);
        assert_relative_eq!(*f.covariance(), book.p, max_relative = 1e-9);

        let report = f.update(&sensor(), &reading(k)).unwrap();
        let (residual, nis) = book.update(&reading(k));
        assert!(report.accepted);
        assert_relative_eq!(report.residual[0], residual, max_relative = 1e-9);
        assert_relative_eq!(report.nis, nis, max_relative = 1e-9);
        assert_relative_eq!(*f.state(), book.x, max_relative = 1e-9);
        assert_relative_eq!(*f.covariance(), book.p, max_relative = 1e-9);
    }
}

/// Runs `$call` on `$f`: it must fail with `$pat`, leaving the serialised
/// filter byte-identical.
macro_rules! refused {
    ($f:ident, $call:expr, $pat:pat $(if $guard:expr)?) => {{
        let before = snapshot(&$f);
        let result = $call;
        assert!(matches!(result, Err($pat) $(if $guard)?), "{}: got {:?}", stringify!($call), result);
        assert_eq!(snapshot(&$f), before, "{} changed the filter", stringify!($call));
    }};
}

/// 2. Every refused call returns its typed error and changes nothing.
fn failed_calls_change_nothing<F: Contract>() {
    let mut f = warmed::<F>(3);
    refused!(f, f.predict(&model(), &NO_INPUT, -DT), Error::InvalidTimeStep { dt } if dt < 0.0);
    refused!(f, f.predict(&model(), &NO_INPUT, f64::NAN), Error::InvalidTimeStep { dt } if dt.is_nan());
    refused!(f, f.predict(&model(), &NO_INPUT, f64::INFINITY), Error::InvalidTimeStep { .. });
    refused!(f, f.update(&sensor(), &Vector1::new(f64::NAN)), Error::NonFinite { what: "measurement z" });
    refused!(
        f,
        f.update(&NegativeNoise, &reading(3)),
        Error::NegativeVariance { what: "measurement noise R", index: 0, .. }
    );
    refused!(f, f.reset(x0(), Matrix2::new(1.0, 2.0, 2.0, 1.0)), Error::NotPositiveDefinite { .. });
    refused!(f, f.reset(Vector2::new(f64::NAN, 0.0), p0()), Error::NonFinite { what: "state" });
    // such a sensor cannot be made at all
    let bad = LinearSensor::<2, 1>::new(observation(), Matrix1::new(-1.0));
    assert!(matches!(bad, Err(Error::NegativeVariance { what: "measurement noise R", index: 0, .. })), "{bad:?}");
    // and the filter still runs
    step(&mut f, 3);
}

/// 3. A restored filter continues bit for bit beside the original.
fn snapshots_round_trip_bit_for_bit<F: Contract>() {
    let mut original = warmed::<F>(5);
    let json = snapshot(&original);
    let mut restored: F = serde_json::from_str(&json).expect("deserialise");
    assert_eq!(snapshot(&restored), json);
    for k in 5..25 {
        step(&mut original, k);
        step(&mut restored, k);
        assert_eq!(bits(&restored), bits(&original), "restored filter differs after step {k}");
    }
}

fn assert_refused<F: Contract>(v: &Value, what: &str, needle: &str) {
    assert_text_refused::<F>(&serde_json::to_string(v).unwrap(), what, needle);
}

fn assert_text_refused<F: Contract>(text: &str, what: &str, needle: &str) {
    match serde_json::from_str::<F>(text) {
        Ok(f) => panic!("a snapshot with {what} was accepted: {f:?}"),
        Err(e) => assert!(e.to_string().contains(needle), "{what}: the error \"{e}\" does not say {needle:?}"),
    }
}

/// 4. Tampered snapshots fail to deserialise, saying why.
fn bad_snapshots_are_refused<F: Contract>() {
    let good = serde_json::to_value(warmed::<F>(3)).unwrap();
    for (what, edit, needle) in belief_tampers() {
        let mut v = good.clone();
        edit(v.pointer_mut(F::BELIEF).expect("the snapshot holds a belief"));
        assert_refused::<F>(&v, what, needle);
    }
    // what JSON cannot hold as a number is written in place of a
    // placeholder in the text
    for (what, literal, needle) in [
        ("a NaN literal in the state", "NaN", "expected value"),
        ("an overflowing 1e999 in the state", "1e999", "number out of range"),
    ] {
        let mut v = good.clone();
        v.pointer_mut(F::BELIEF).unwrap()["x"][0] = json!("PLACEHOLDER");
        let text = serde_json::to_string(&v).unwrap().replace("\"PLACEHOLDER\"", literal);
        assert_text_refused::<F>(&text, what, needle);
    }
    for (what, edit, needle) in F::own_tampers() {
        let mut v = good.clone();
        edit(&mut v);
        assert_refused::<F>(&v, what, needle);
    }
}

/// 4b. A positive semi-definite covariance is a belief a filter may hold,
/// so its snapshot reads back unchanged and the filter runs on from it:
/// the one a position reading without noise (`R = 0`) leaves, and a
/// rank-1 `[[1, 1], [1, 1]]` written into a snapshot. The `Ukf` needs a
/// positive definite one and refuses the latter.
fn semi_definite_snapshots<F: Contract>() {
    let mut v = serde_json::to_value(warmed::<F>(3)).unwrap();
    v.pointer_mut(F::BELIEF).unwrap()["p"] = json!([1.0, 1.0, 1.0, 1.0]);
    F::after_belief_edit(&mut v);
    if !F::SEMI_DEFINITE {
        return assert_refused::<F>(&v, "a singular covariance", "not positive definite");
    }
    let text = serde_json::to_string(&v).unwrap();
    let mut f: F = serde_json::from_str(&text).expect("a semi-definite covariance reads back");
    // (a `Value` orders its keys: compared as one)
    assert_eq!(serde_json::to_value(&f).unwrap(), v);
    step(&mut f, 3);

    let mut f = warmed::<F>(3);
    let exact = LinearSensor::new(observation(), Matrix1::new(0.0)).unwrap();
    f.update(&exact, &Vector1::new(0.3)).unwrap();
    assert!(f.covariance().cholesky().is_none(), "R = 0 leaves P singular: {}", f.covariance());
    let mut restored: F = serde_json::from_str(&snapshot(&f)).expect("the filter's own belief reads back");
    assert_eq!(bits(&restored), bits(&f));
    step(&mut f, 4);
    step(&mut restored, 4);
    assert_eq!(bits(&restored), bits(&f));
}

macro_rules! contract {
    ($($name:ident: $backend:ty),* $(,)?) => {$(
        mod $name {
            use super::*;

            #[test]
            fn agrees_with_the_textbook_kalman_filter() {
                super::agrees_with_the_textbook_kalman_filter::<$backend>();
            }
            #[test]
            fn failed_calls_change_nothing() {
                super::failed_calls_change_nothing::<$backend>();
            }
            #[test]
            fn snapshots_round_trip_bit_for_bit() {
                super::snapshots_round_trip_bit_for_bit::<$backend>();
            }
            #[test]
            fn bad_snapshots_are_refused() {
                super::bad_snapshots_are_refused::<$backend>();
            }
            #[test]
            fn semi_definite_snapshots() {
                super::semi_definite_snapshots::<$backend>();
            }
        }
    )*};
}

contract! {
    kf: Kf<X>,
    ekf: Ekf<X>,
    eskf: Eskf<X>,
    ukf: Ukf<X>,
    ud_ekf: UdEkf<X>,
    bounded_ekf: Bounded<Ekf<X>, 2>,
}

/// The layouts the pointers above assume, as each back-end writes them.
#[test]
fn snapshot_layouts() {
    let fields = |v: Value| v.as_object().unwrap().keys().cloned().collect::<Vec<_>>();
    assert_eq!(fields(serde_json::to_value(warmed::<Kf<X>>(0)).unwrap()), ["belief"]);
    assert_eq!(fields(serde_json::to_value(warmed::<Ekf<X>>(0)).unwrap()), ["belief"]);
    assert_eq!(fields(serde_json::to_value(warmed::<Eskf<X>>(0)).unwrap()), ["belief", "frozen"]);
    assert_eq!(fields(serde_json::to_value(warmed::<Ukf<X>>(0)).unwrap()), ["belief", "points"]);
    assert_eq!(fields(serde_json::to_value(warmed::<UdEkf<X>>(0)).unwrap()), ["belief", "factors"]);
    assert_eq!(fields(serde_json::to_value(warmed::<Bounded<Ekf<X>, 2>>(0)).unwrap()), ["ceiling", "floor", "inner"]);
    let kf = snapshot(&warmed::<Kf<X>>(0));
    assert_eq!(kf, r#"{"belief":{"x":[0.0,1.0],"p":[1.0,0.2,0.2,2.0]}}"#);
}

/// A frozen list the `Eskf` keeps is read back (the tampers above are
/// refused for their content, not for having a list).
#[test]
fn eskf_frozen_indices_round_trip() {
    let mut f = warmed::<Eskf<X>>(3);
    f.freeze(1..2);
    let restored: Eskf<X> = serde_json::from_str(&snapshot(&f)).unwrap();
    assert_eq!(restored.frozen(), [1]);
    assert_eq!(snapshot(&restored), snapshot(&f));
}

/// `freeze(0..usize::MAX)` walked the whole range (a hang in a debug
/// build): it is clamped to the state's dimension, freezing all of it, and
/// `thaw` of the same range lets it all go.
#[test]
fn freezing_an_unbounded_range_freezes_the_state() {
    let mut f = warmed::<Eskf<X>>(3);
    f.freeze(0..usize::MAX);
    assert_eq!(f.frozen(), [0, 1]);
    f.freeze(5..usize::MAX);
    assert_eq!(f.frozen(), [0, 1]);
    f.thaw(0..usize::MAX);
    assert!(f.frozen().is_empty());
}

/// `Bounded::new` takes an infinite ceiling ("a ceiling may be infinite"),
/// so such a filter's snapshot must read back too (JSON has no infinity:
/// it is written as `null`).
#[test]
fn bounded_with_an_infinite_ceiling_round_trips() {
    let inner = Ekf::new(x0(), p0()).unwrap();
    let f = Bounded::new(inner, Vector2::zeros(), Vector2::new(1e6, f64::INFINITY)).unwrap();
    let json = snapshot(&f);
    let restored: Bounded<Ekf<X>, 2> = serde_json::from_str(&json).unwrap_or_else(|e| panic!("{e}: {json}"));
    assert_eq!(snapshot(&restored), json);
}
