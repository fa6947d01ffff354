//! A seeded, deterministic fuzzing harness (issue 13, section 6): random
//! valid, edge and garbage inputs through every back-end's predict and
//! update, `History`, `Horizon`, the three trackers, the MOT reader and
//! snapshots with a number tampered, each call under `catch_unwind`.
//!
//! Checked on every call: no panic; a failed call changes nothing (the
//! serialised state before and after, or the trackers' frame and tracks);
//! a successful one leaves `P` finite, symmetric and positive
//! semi-definite (`check_covariance`, the constructors' own test). A
//! snapshot read back is a filter these checks accept.
//!
//! `cargo test --test suite fuzz` runs a short budget (`ESTIM_FUZZ_CASES`,
//! default 3000 per target); `ESTIM_FUZZ_CASES=200000 cargo test --release
//! --test suite fuzz` a long one.

use estim::history::{History, Horizon};
use estim::random::SplitMix64;
use estim::sigma_points::SigmaPoints;
use estim::tracking::BBox;
use estim::tracking::mot::{FrameOrder, parse};
use estim::tracking::track::Detection;
use estim::tracking::tracker::{ByteTrack, OcSort, Sort, Tracker};
use estim::{
    Cov, Ekf, Error, Eskf, Estimator, Kf, LinearMeasurement, LinearProcess, Measurement, Predict, Process, Real, UdEkf,
    Ukf, Update, check_covariance,
};
use nalgebra::{Matrix2, Vector2};
use serde::{Serialize, de::DeserializeOwned};
use std::panic::{AssertUnwindSafe, catch_unwind};

fn cases() -> usize {
    std::env::var("ESTIM_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(3000)
}

/// Numbers: ordinary ones most of the time, the edges of `f64` often.
struct Gen(SplitMix64);

impl Gen {
    fn f(&mut self) -> f64 {
        match self.0.next_u64() % 20 {
            0 => f64::NAN,
            1 => f64::INFINITY,
            2 => f64::NEG_INFINITY,
            3 => 0.0,
            4 => -0.0,
            5 => 1e300,
            6 => -1e300,
            7 => 1e-300,
            8 => 5e-324,
            9 => 1e20 * self.0.uniform(),
            10 => -self.0.uniform(),
            _ => 4.0 * self.0.uniform() - 2.0,
        }
    }
    /// A variance: mostly a plain positive one.
    fn var(&mut self) -> f64 {
        if self.0.next_u64().is_multiple_of(4) { self.f() } else { 0.01 + self.0.uniform() }
    }
    fn matrix(&mut self, garbage: bool) -> Matrix2<f64> {
        if garbage {
            Matrix2::new(self.f(), self.f(), self.f(), self.f())
        } else {
            let (a, b, c) = (self.var(), self.var(), 0.1 * self.f());
            Matrix2::new(a, c, c, b)
        }
    }
    fn pick(&mut self, n: u64) -> u64 {
        self.0.next_u64() % n
    }
}

/// A linear model of whatever it is given, unchecked: a user's model gone wrong.
#[derive(Clone, Debug, Serialize, serde::Deserialize)]
struct Raw {
    f: Matrix2<f64>,
    q: Matrix2<f64>,
}

impl Process for Raw {
    type State = Vector2<f64>;
    type Input = ();
    fn predict<T: Real>(&self, x: &Vector2<T>, _u: &(), _dt: f64) -> Vector2<T> {
        Vector2::new(x[0] * self.f[(0, 0)] + x[1] * self.f[(0, 1)], x[0] * self.f[(1, 0)] + x[1] * self.f[(1, 1)])
    }
    fn noise(&self, _x: &Vector2<f64>, _u: &(), _dt: f64) -> Cov<Vector2<f64>> {
        self.q
    }
}

impl LinearProcess for Raw {
    fn transition(&self, _u: &(), _dt: f64) -> Matrix2<f64> {
        self.f
    }
    fn control(&self, _u: &(), _dt: f64) -> Vector2<f64> {
        Vector2::zeros()
    }
}

/// A sensor of whatever it is given (`h` and `R`), and a bent one when
/// `bend` (a sine of the first state: the nonlinear back-ends' case).
#[derive(Clone, Debug, Serialize, serde::Deserialize)]
struct RawSensor {
    h: Matrix2<f64>,
    r: Matrix2<f64>,
    bend: bool,
}

impl Measurement<Vector2<f64>> for RawSensor {
    type Output = Vector2<f64>;
    fn measure<T: Real>(&self, x: &Vector2<T>) -> Vector2<T> {
        let a = if self.bend { x[0].sin() } else { x[0] };
        Vector2::new(a * self.h[(0, 0)] + x[1] * self.h[(0, 1)], a * self.h[(1, 0)] + x[1] * self.h[(1, 1)])
    }
    fn noise(&self, _x: &Vector2<f64>) -> Cov<Vector2<f64>> {
        self.r
    }
}

impl LinearMeasurement<Vector2<f64>> for RawSensor {
    fn observation(&self) -> Matrix2<f64> {
        self.h
    }
}

fn json<T: Serialize>(t: &T) -> String {
    serde_json::to_string(t).expect("every state serialises")
}

/// The covariance a successful call leaves, or why it is not one.
fn check_result<F: Estimator<State = Vector2<f64>>>(f: &F, what: &str) {
    if let Err(e) = check_covariance("P", f.covariance(), true) {
        panic!("{what}: succeeded and left {}: {e}", f.covariance());
    }
}

/// One call on `f`: no panic, unchanged on error, a covariance on success.
fn call<F, T>(f: &mut F, what: &str, op: impl FnOnce(&mut F) -> Result<T, Error>) -> bool
where
    F: Estimator<State = Vector2<f64>> + Serialize,
{
    call_on(f, what, |f| *f.covariance(), op)
}

/// A snapshot of `f` with one number replaced by an edge value: reading it
/// back must not panic, and what it gives back must be a filter.
fn tampered<F>(f: &F, g: &mut Gen, what: &str)
where
    F: Estimator<State = Vector2<f64>> + Serialize + DeserializeOwned,
{
    let mut v: serde_json::Value = serde_json::to_value(f).unwrap();
    let mut numbers = Vec::new();
    collect(&mut v, &mut numbers);
    if numbers.is_empty() {
        return;
    }
    let k = g.pick(numbers.len() as u64) as usize;
    let x = g.f();
    // JSON has no NaN or infinities: those are written as null
    *numbers.swap_remove(k) =
        serde_json::Number::from_f64(x).map_or(serde_json::Value::Null, serde_json::Value::Number);
    match catch_unwind(AssertUnwindSafe(|| serde_json::from_value::<F>(v))) {
        Err(_) => panic!("{what}: reading a tampered snapshot panicked"),
        Ok(Ok(back)) => check_result(&back, &format!("{what} (tampered snapshot)")),
        Ok(Err(_)) => {}
    }
}

fn collect<'a>(v: &'a mut serde_json::Value, out: &mut Vec<&'a mut serde_json::Value>) {
    match v {
        serde_json::Value::Number(_) => out.push(v),
        serde_json::Value::Array(a) => a.iter_mut().for_each(|x| collect(x, out)),
        serde_json::Value::Object(o) => o.values_mut().for_each(|x| collect(x, out)),
        _ => {}
    }
}

/// Predicts and updates `f` with random models and readings; returns how
/// many calls succeeded.
fn drive<F>(make: impl Fn() -> F, g: &mut Gen, what: &str) -> (usize, usize)
where
    F: Estimator<State = Vector2<f64>> + Predict<Raw> + Update<RawSensor> + Serialize + DeserializeOwned,
{
    let mut f = make();
    let (mut calls, mut ok) = (0, 0);
    for _ in 0..cases() {
        let garbage = g.pick(5) == 0;
        calls += 1;
        ok += usize::from(match g.pick(3) {
            0 => {
                let model = Raw { f: Matrix2::identity() + 0.1 * g.matrix(garbage), q: 0.01 * g.matrix(garbage) };
                let dt = if garbage { g.f() } else { 0.1 };
                call(&mut f, &format!("{what} predict {model:?} dt {dt}"), |f| f.predict(&model, &(), dt))
            }
            1 => {
                let sensor = RawSensor { h: g.matrix(garbage), r: g.matrix(garbage), bend: g.pick(2) == 0 };
                let z = Vector2::new(g.f(), g.f());
                call(&mut f, &format!("{what} update {sensor:?} z {z:?}"), |f| f.update(&sensor, &z))
            }
            _ => {
                tampered(&f, g, what);
                true
            }
        });
        // a filter driven to the edge of f64 is started again, so that the
        // rest of the budget is not spent on refusals
        if f.covariance().amax() > 1e100 || f.state().amax() > 1e100 {
            f = make();
        }
    }
    (calls, ok)
}

#[test]
fn filters_hold_their_promises_under_random_input() {
    let mut g = Gen(SplitMix64::new(2026));
    let p0 = Matrix2::new(0.5, 0.1, 0.1, 0.3);
    let x0 = Vector2::new(0.4, -0.2);
    let report = [
        ("Kf", drive(|| Kf::new(x0, p0).unwrap(), &mut g, "Kf")),
        ("Ekf", drive(|| Ekf::new(x0, p0).unwrap(), &mut g, "Ekf")),
        ("Eskf", drive(|| Eskf::new(x0, p0).unwrap(), &mut g, "Eskf")),
        ("Ukf", drive(|| Ukf::new(x0, p0, SigmaPoints::merwe(0.5, 2.0, 0.0)).unwrap(), &mut g, "Ukf")),
        ("UdEkf", drive(|| UdEkf::new(x0, p0).unwrap(), &mut g, "UdEkf")),
    ];
    for (what, (calls, ok)) in report {
        println!("{what}: {calls} calls, {ok} succeeded");
        // the inputs are mostly valid: most calls must go through
        assert!(ok * 4 > calls, "{what}: only {ok} of {calls} calls succeeded");
    }
}

type Reading = (RawSensor, Vector2<f64>);

fn reading(g: &mut Gen, garbage: bool) -> Reading {
    let sensor = RawSensor { h: g.matrix(garbage), r: g.matrix(garbage), bend: false };
    (sensor, Vector2::new(g.f(), g.f()))
}

/// One call on `h` (a filter, or a history of one): no panic, unchanged on
/// error (its serialised state), `filter(h)` a covariance on success.
fn call_on<H: Serialize, T>(
    h: &mut H,
    what: &str,
    filter: impl Fn(&H) -> Matrix2<f64>,
    op: impl FnOnce(&mut H) -> Result<T, Error>,
) -> bool {
    let before = json(h);
    match catch_unwind(AssertUnwindSafe(|| op(h))) {
        Err(_) => panic!("{what} panicked from {before}"),
        Ok(Err(_)) => {
            assert_eq!(json(h), before, "{what} failed and changed it");
            false
        }
        Ok(Ok(_)) => {
            if let Err(e) = check_covariance("P", &filter(h), true) {
                panic!("{what}: succeeded from {before} and left {}: {e}", filter(h));
            }
            true
        }
    }
}

#[test]
fn histories_and_horizons_hold_their_promises_under_random_input() {
    let mut g = Gen(SplitMix64::new(17));
    let kf = || Kf::new(Vector2::new(0.4, -0.2), Matrix2::new(0.5, 0.1, 0.1, 0.3)).unwrap();
    let model = Raw { f: Matrix2::new(1.0, 0.1, 0.0, 1.0), q: Matrix2::identity() * 1e-3 };
    let mut h: History<Kf<Vector2<f64>>, Raw, Reading> = History::new(kf(), model.clone(), 0.0, 1.0).unwrap();
    let mut z: Horizon<Kf<Vector2<f64>>, Raw, Reading> = Horizon::new(kf(), model.clone(), 0.0, 0.3).unwrap();
    let (mut ok, mut calls) = (0, 0);
    for _ in 0..cases() {
        let garbage = g.pick(5) == 0;
        let dt = if garbage { g.f() } else { 0.05 * g.0.uniform() };
        let (now_h, now_z) = (h.now(), z.now());
        let t_h = now_h - 1.2 * g.0.uniform() + if garbage { g.f() } else { 0.0 };
        let t_z = now_z - 0.5 * g.0.uniform() + if garbage { g.f() } else { 0.0 };
        calls += 4;
        ok += usize::from(call_on(&mut h, "History::predict", |h| *h.filter().covariance(), |h| h.predict(&(), dt)));
        let r = reading(&mut g, garbage);
        ok += usize::from(call_on(
            &mut h,
            &format!("History::update at {t_h}"),
            |h| *h.filter().covariance(),
            |h| h.update(t_h, r),
        ));
        ok += usize::from(call_on(
            &mut z,
            "Horizon::predict",
            |z| *z.filter().covariance(),
            |z| z.predict(&(), dt, |_, _| {}),
        ));
        let r = reading(&mut g, garbage);
        ok += usize::from(call_on(
            &mut z,
            &format!("Horizon::update at {t_z}"),
            |z| *z.filter().covariance(),
            |z| z.update(t_z, r),
        ));
        // a tampered snapshot of each reads back or is refused, never panics
        if g.pick(8) == 0 {
            for text in [json(&h), json(&z)] {
                let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
                let mut numbers = Vec::new();
                collect(&mut v, &mut numbers);
                if !numbers.is_empty() {
                    let k = g.pick(numbers.len() as u64) as usize;
                    let x = g.f();
                    *numbers.swap_remove(k) =
                        serde_json::Number::from_f64(x).map_or(serde_json::Value::Null, serde_json::Value::Number);
                }
                let read = catch_unwind(AssertUnwindSafe(|| {
                    let _ = serde_json::from_value::<History<Kf<Vector2<f64>>, Raw, Reading>>(v.clone());
                    let _ = serde_json::from_value::<Horizon<Kf<Vector2<f64>>, Raw, Reading>>(v);
                }));
                assert!(read.is_ok(), "reading a tampered snapshot panicked");
            }
        }
        if h.filter().covariance().amax() > 1e100 || z.filter().covariance().amax() > 1e100 {
            h = History::new(kf(), model.clone(), 0.0, 1.0).unwrap();
            z = Horizon::new(kf(), model.clone(), 0.0, 0.3).unwrap();
        }
    }
    println!("History and Horizon: {calls} calls, {ok} succeeded");
    assert!(ok * 4 > calls, "only {ok} of {calls} calls succeeded");
}

fn boxes(g: &mut Gen) -> Vec<Detection> {
    (0..g.pick(8))
        .map(|_| {
            let garbage = g.pick(6) == 0;
            let (x, y) = (100.0 * g.0.uniform(), 100.0 * g.0.uniform());
            let (w, h) =
                if garbage { (g.f(), g.f()) } else { (5.0 + 50.0 * g.0.uniform(), 5.0 + 50.0 * g.0.uniform()) };
            let score = if g.pick(10) == 0 { g.f() } else { g.0.uniform() };
            Detection::new(BBox { x, y, w, h }, score)
        })
        .collect()
}

#[test]
fn trackers_and_the_mot_reader_hold_their_promises_under_random_input() {
    let mut g = Gen(SplitMix64::new(99));
    let mut trackers: Vec<Box<dyn Tracker>> =
        vec![Box::new(Sort::original()), Box::new(ByteTrack::original()), Box::new(OcSort::original())];
    let (mut calls, mut ok) = (0, 0);
    for _ in 0..cases() {
        let frame = boxes(&mut g);
        for t in &mut trackers {
            let before = (t.frame(), t.live());
            calls += 1;
            match catch_unwind(AssertUnwindSafe(|| t.update(&frame))) {
                Err(_) => panic!("a tracker panicked on {frame:?}"),
                Ok(Err(_)) => assert_eq!((t.frame(), t.live()), before, "a failed frame changed a tracker"),
                Ok(Ok(out)) => {
                    ok += 1;
                    assert!(out.iter().all(|b| b.bbox.validate().is_ok()), "a tracker reported a box that is not one");
                }
            }
        }
        // MOTChallenge text: digits, separators and garbage
        let text: String = (0..g.pick(120)).map(|_| b"0123456789,.-eNa \n"[g.pick(18) as usize] as char).collect();
        assert!(catch_unwind(|| parse(&text, FrameOrder::Sorted)).is_ok(), "the MOT reader panicked on {text:?}");
    }
    println!("trackers: {calls} frames, {ok} taken");
    assert!(ok * 2 > calls, "only {ok} of {calls} frames taken");
}

/// The drone INS and its redundant lanes: IMU samples and fixes from
/// ordinary, edge and garbage values, at times around the present.
#[test]
fn the_drone_ins_and_lanes_hold_their_promises_under_random_input() {
    use estim::drone::{
        Baro, Fix, GpsPosition, GpsVelocity, Imu, Ins, LaneConfig, Lanes, Magnetometer, NavState, Strapdown,
    };
    use nalgebra::{SMatrix, UnitQuaternion, Vector3};
    type Nav = Ins<Eskf<NavState<f64>>>;
    let mut g = Gen(SplitMix64::new(5));
    let start = NavState::at_rest(UnitQuaternion::identity(), Vector3::new(0.2, 0.0, 0.4));
    let ins = || -> Nav {
        Ins::new(Eskf::new(start, SMatrix::<f64, 23, 23>::identity() * 0.01).unwrap(), Strapdown::px4(), 0.0, 0.3)
            .unwrap()
    };
    let mut one = ins();
    let mut lanes = Lanes::new(vec![ins(), ins()], LaneConfig::default()).unwrap();
    let vector = |g: &mut Gen, garbage: bool, scale: f64| {
        if garbage {
            Vector3::new(g.f(), g.f(), g.f())
        } else {
            Vector3::new(g.0.uniform(), g.0.uniform(), g.0.uniform()) * scale
        }
    };
    let nav_p = |f: &Nav| -> bool { check_covariance("P", f.filter().covariance(), true).is_ok() };
    let (mut calls, mut ok) = (0, 0);
    // a 23-state step is dearer: a tenth of the budget
    for k in 0..cases().div_ceil(10) {
        let garbage = g.pick(6) == 0;
        let imu = Imu {
            delta_angle: vector(&mut g, garbage, 1e-3),
            delta_velocity: vector(&mut g, garbage, 1e-2) - Vector3::new(0.0, 0.0, 0.098),
        };
        let dt = if garbage { g.f() } else { 0.01 };
        let t = k as f64 * 0.01 - 0.2 * g.0.uniform() + if garbage { g.f() } else { 0.0 };
        let fix = match g.pick(4) {
            0 => Fix::GpsPosition(GpsPosition::px4(), vector(&mut g, garbage, 1.0)),
            1 => Fix::GpsVelocity(GpsVelocity::px4(), vector(&mut g, garbage, 0.5)),
            2 => Fix::Baro(Baro::px4(), if garbage { g.f() } else { g.0.uniform() }),
            _ => Fix::Mag(Magnetometer::px4(), vector(&mut g, garbage, 0.4)),
        };
        for step in 0..2 {
            calls += 2;
            let before = (json(&one), json(&lanes));
            let (a, b) = match catch_unwind(AssertUnwindSafe(|| {
                if step == 0 {
                    (one.imu(&imu, dt).is_ok(), lanes.imu(&[imu, imu], dt).is_ok())
                } else {
                    (one.fuse(t, fix).is_ok(), lanes.fuse(t, fix).is_ok())
                }
            })) {
                Ok(r) => r,
                Err(_) => panic!("the INS panicked from {}", before.0),
            };
            if a {
                assert!(nav_p(&one), "an INS step left an indefinite P");
                ok += 1
            } else {
                assert_eq!(json(&one), before.0, "a failed INS step changed it")
            }
            if b { ok += 1 } else { assert_eq!(json(&lanes), before.1, "a failed lanes step changed them") }
        }
        if one.filter().covariance().amax() > 1e100 {
            one = ins();
            lanes = Lanes::new(vec![ins(), ins()], LaneConfig::default()).unwrap();
        }
    }
    println!("drone INS and lanes: {calls} calls, {ok} succeeded");
    // fixes out of the window and refused samples are most of the rest
    assert!(ok * 10 > calls, "only {ok} of {calls} calls succeeded");
}
