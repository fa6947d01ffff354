//! Delayed and out-of-order measurements through `History`, against a second
//! method: the same filter run offline with every measurement fused at its
//! own step, in time order (what the history must reproduce exactly, since
//! replaying is the same arithmetic in the same order).

use estim_core::history::{History, Horizon};
use estim_core::{Error, Estimator, Kf, LinearModel, LinearSensor, NO_INPUT, Predict, Update};
use nalgebra::{Matrix1, Matrix1x2, Matrix2, Vector1, Vector2};

const DT: f64 = 0.01;
const STEPS: usize = 300;

type Sensor = LinearSensor<2, 1>;
type Reading = (Sensor, Vector1<f64>);

fn model() -> LinearModel<2, 0> {
    let q = Matrix2::new(DT.powi(3) / 3.0, DT.powi(2) / 2.0, DT.powi(2) / 2.0, DT) * 0.5;
    LinearModel::without_control(Matrix2::new(1.0, DT, 0.0, 1.0), q).unwrap()
}

fn position() -> Sensor {
    LinearSensor::new(Matrix1x2::new(1.0, 0.0), Matrix1::new(0.04)).unwrap()
}

fn speed() -> Sensor {
    LinearSensor::new(Matrix1x2::new(0.0, 1.0), Matrix1::new(0.01)).unwrap()
}

fn filter() -> Kf<Vector2<f64>> {
    Kf::new(Vector2::new(0.0, 1.0), Matrix2::identity()).unwrap()
}

/// A measurement valid at step `valid`, arriving at step `arrives`.
struct Planned {
    valid: usize,
    arrives: usize,
    reading: Reading,
}

impl Planned {
    fn clone_plan(&self) -> Planned {
        Planned { valid: self.valid, arrives: self.arrives, reading: self.reading.clone() }
    }
}

/// Positions every 10 steps arriving 11 steps (110 ms) late, speeds every 7
/// steps arriving 3 late, and one speed that arrives 25 steps late, after
/// newer ones (out of order).
fn plan() -> Vec<Planned> {
    let mut out = Vec::new();
    for k in (5..STEPS).step_by(10) {
        let z = 0.01 * k as f64 + 0.05 * (k as f64).sin();
        out.push(Planned { valid: k, arrives: k + 11, reading: (position(), Vector1::new(z)) });
    }
    for k in (2..STEPS).step_by(7) {
        let v = 1.0 + 0.1 * (0.3 * k as f64).cos();
        let late = if k == 100 { 25 } else { 3 };
        out.push(Planned { valid: k, arrives: k + late, reading: (speed(), Vector1::new(v)) });
    }
    out
}

/// Offline: every measurement fused right after the step it is valid at,
/// in time order.
fn reference(plan: &[Planned], until: usize) -> Kf<Vector2<f64>> {
    let m = model();
    let mut f = filter();
    for k in 1..=until {
        f.predict(&m, &NO_INPUT, DT).unwrap();
        for p in plan.iter().filter(|p| p.valid == k) {
            f.update(&p.reading.0, &p.reading.1).unwrap();
        }
    }
    f
}

fn live(plan: &[Planned], until: usize) -> History<Kf<Vector2<f64>>, LinearModel<2, 0>, Reading> {
    let mut h = History::new(filter(), model(), 0.0, 0.5).unwrap();
    for k in 1..=until {
        h.predict(&NO_INPUT, DT).unwrap();
        for p in plan.iter().filter(|p| p.arrives == k) {
            let report = h.update(p.valid as f64 * DT, p.reading.clone()).unwrap();
            assert!(report.nis.is_finite() && report.dof == 1);
        }
    }
    h
}

#[test]
fn delayed_and_out_of_order_measurements_match_the_offline_run() {
    let plan = plan();
    // at a step where everything valid so far has arrived
    let until = STEPS - 30;
    let done: Vec<Planned> = plan.into_iter().filter(|p| p.arrives <= until).collect();
    let h = live(&done, until);
    let r = reference(&done, until);
    let (a, b) = (h.filter().belief(), r.belief());
    assert!((a.state() - b.state()).amax() < 1e-12, "{} vs {}", a.state(), b.state());
    assert!((a.covariance() - b.covariance()).amax() < 1e-12);
    assert!((h.now() - until as f64 * DT).abs() < 1e-9);
}

#[test]
fn fusing_on_arrival_is_not_the_same() {
    // the same run, but each measurement fused when it arrives, as if valid
    // then: the estimate differs from the offline one, the history's does not
    let plan = plan();
    let until = STEPS - 30;
    let done: Vec<Planned> = plan.into_iter().filter(|p| p.arrives <= until).collect();
    let m = model();
    let mut naive = filter();
    for k in 1..=until {
        naive.predict(&m, &NO_INPUT, DT).unwrap();
        for p in done.iter().filter(|p| p.arrives == k) {
            naive.update(&p.reading.0, &p.reading.1).unwrap();
        }
    }
    let r = reference(&done, until);
    let h = live(&done, until);
    let naive_gap = (naive.state() - r.state()).amax();
    let history_gap = (h.filter().state() - r.state()).amax();
    assert!(naive_gap > 1e-4 && history_gap < 1e-12, "naive {naive_gap:e}, history {history_gap:e}");
}

#[test]
fn too_old_and_future_measurements_are_refused_unchanged() {
    let mut h: History<_, _, Reading> = History::new(filter(), model(), 0.0, 0.1).unwrap();
    for _ in 0..50 {
        h.predict(&NO_INPUT, DT).unwrap();
    }
    let before = h.filter().clone();
    let priors: Vec<_> = h.priors().map(|(t, b)| (t, b.clone())).collect();
    for t in [0.2, 0.5 + 0.02, f64::NAN] {
        let e = h.update(t, (position(), Vector1::new(1.0))).unwrap_err();
        assert!(matches!(e, Error::OutOfWindow { .. }), "{t}: {e}");
        assert_eq!(*h.filter(), before);
    }
    assert!((h.earliest() - 0.4).abs() < 1e-9, "window start {}", h.earliest());
    // a bad value fused in the past fails and leaves the past as it was
    let e = h.update(0.45, (position(), Vector1::new(f64::NAN))).unwrap_err();
    assert!(matches!(e, Error::NonFinite { .. }), "{e}");
    assert_eq!(*h.filter(), before);
    let after: Vec<_> = h.priors().map(|(t, b)| (t, b.clone())).collect();
    assert_eq!(priors, after);
    assert_eq!(h.measurements(), 0);
}

#[test]
fn bad_window_parameters_are_refused() {
    assert!(History::<_, _, Reading>::new(filter(), model(), 0.0, -1.0).is_err());
    assert!(History::<_, _, Reading>::new(filter(), model(), f64::INFINITY, 1.0).is_err());
}

/// A history restored from a serde snapshot mid-run continues bit for bit.
#[test]
fn a_snapshot_continues_bit_for_bit() {
    let plan = plan();
    let mut h = live(&plan, 150);
    let json = serde_json::to_string(&h).unwrap();
    let mut restored: History<Kf<Vector2<f64>>, LinearModel<2, 0>, Reading> = serde_json::from_str(&json).unwrap();
    for k in 151..=200 {
        for hist in [&mut h, &mut restored] {
            hist.predict(&NO_INPUT, DT).unwrap();
            for p in plan.iter().filter(|p| p.arrives == k) {
                hist.update(p.valid as f64 * DT, p.reading.clone()).unwrap();
            }
        }
    }
    assert_eq!(h.filter(), restored.filter());
}

/// A history's snapshot that breaks its invariants is refused when read
/// back (issue 13, section 3): no epochs, a negative or infinite window,
/// epochs out of order, a step with a negative or NaN `dt`, a measurement
/// out of order or outside the window. Each field's tamper alone.
#[test]
fn a_bad_history_snapshot_is_refused() {
    type H = History<Kf<Vector2<f64>>, LinearModel<2, 0>, Reading>;
    let h = live(&plan(), 150);
    assert!(h.measurements() >= 2 && h.earliest() < h.now(), "the test needs a window with readings");
    let good: serde_json::Value = serde_json::to_value(&h).unwrap();
    assert!(serde_json::from_value::<H>(good.clone()).is_ok());
    let tampered = |edit: &dyn Fn(&mut serde_json::Value)| {
        let mut v = good.clone();
        edit(&mut v);
        serde_json::from_value::<H>(v).map(|_| ())
    };
    let now = h.now();
    type Tamper<'a> = (&'a str, &'a dyn Fn(&mut serde_json::Value));
    let refused: [Tamper; 8] = [
        ("no epochs", &|v| v["epochs"] = serde_json::json!([])),
        ("negative window", &|v| v["window"] = (-1.0).into()),
        ("infinite window (written as null)", &|v| v["window"] = serde_json::Value::Null),
        ("epochs out of order", &|v| v["epochs"].as_array_mut().unwrap().swap(0, 1)),
        ("a negative step", &|v| v["epochs"][1]["step"][1] = (-0.1).into()),
        ("measurements out of order", &|v| v["records"].as_array_mut().unwrap().swap(0, 1)),
        ("a measurement in the future", &|v| {
            let n = v["records"].as_array().unwrap().len();
            v["records"][n - 1]["valid"] = (now + 1.0).into();
        }),
        ("a measurement before the window", &|v| v["records"][0]["epoch"] = (h.earliest() - 1.0).into()),
    ];
    for (what, edit) in refused {
        assert!(tampered(edit).is_err(), "{what} was read back");
    }
}

/// A horizon's snapshot that breaks its invariants is refused when read
/// back: a negative lag, a horizon after the present, readings out of
/// time order.
#[test]
fn a_bad_horizon_snapshot_is_refused() {
    let plan: Vec<Planned> = plan().into_iter().filter(|p| p.arrives - p.valid <= 11).collect();
    let (h, _) = lagged(&plan, 160, 12);
    assert!(h.pending() >= 2, "the test needs queued readings");
    let good: serde_json::Value = serde_json::to_value(&h).unwrap();
    assert!(serde_json::from_value::<Lagged>(good.clone()).is_ok());
    let now = good["now"].as_f64().unwrap();
    let tampered = |edit: &dyn Fn(&mut serde_json::Value)| {
        let mut v = good.clone();
        edit(&mut v);
        serde_json::from_value::<Lagged>(v)
    };
    assert!(tampered(&|v| v["lag"] = (-1.0).into()).is_err());
    assert!(tampered(&|v| v["time"] = (now + 1.0).into()).is_err());
    assert!(
        tampered(&|v| {
            let queue = v["queue"].as_array_mut().unwrap();
            queue.swap(0, 1);
            queue[1][0] = (queue[0][0].as_f64().unwrap() - 0.05).into();
        })
        .is_err()
    );
}

/// `update_all` against a second method, `update` on each in turn: the same
/// filter and the same past bit for bit, both for a late pair (one replay
/// instead of two) and for a pair at the present; and a pair whose second
/// measurement fails changes nothing, the first included.
#[test]
fn update_all_is_update_in_turn_with_one_replay() {
    let run = |batched: bool| {
        let mut h: History<_, _, Reading> = History::new(filter(), model(), 0.0, 0.5).unwrap();
        let mut reports = Vec::new();
        for k in 1..=60 {
            h.predict(&NO_INPUT, DT).unwrap();
            if k % 7 == 0 {
                h.update(k as f64 * DT, (speed(), Vector1::new(1.0 + 0.01 * k as f64))).unwrap();
            }
            // a late pair (11 steps) every 10 steps, and a pair at the present
            for (t, z) in [((k as f64 - 11.0) * DT, 0.3), (k as f64 * DT, 0.6)] {
                if k % 10 == 0 && t >= 0.0 {
                    let pair = [(position(), Vector1::new(z)), (speed(), Vector1::new(1.1))];
                    if batched {
                        reports.extend(h.update_all(t, pair).unwrap());
                    } else {
                        for m in pair {
                            reports.push(h.update(t, m).unwrap());
                        }
                    }
                }
            }
        }
        (h, reports)
    };
    let ((one, one_reports), (turn, turn_reports)) = (run(true), run(false));
    assert_eq!(one.filter(), turn.filter());
    assert_eq!(one_reports, turn_reports);
    let priors = |h: &History<_, _, Reading>| h.priors().map(|(t, b)| (t, b.clone())).collect::<Vec<_>>();
    assert_eq!(priors(&one), priors(&turn));
    assert_eq!(one.measurements(), turn.measurements());

    let mut h = one;
    let before = (h.filter().clone(), priors(&h), h.measurements());
    for t in [h.now() - 0.1, h.now()] {
        let pair = [(position(), Vector1::new(0.5)), (speed(), Vector1::new(f64::NAN))];
        let e = h.update_all(t, pair).unwrap_err();
        assert!(matches!(e, Error::NonFinite { .. }), "{e}");
        assert_eq!((h.filter().clone(), priors(&h), h.measurements()), before);
    }
}

type Lagged = Horizon<Kf<Vector2<f64>>, LinearModel<2, 0>, Reading>;

/// The plan through a `Horizon` with lag `lag` steps; returns it and the
/// accepted count reported through the callback.
fn lagged(plan: &[Planned], until: usize, lag: usize) -> (Lagged, usize) {
    let mut h = Horizon::new(filter(), model(), 0.0, lag as f64 * DT).unwrap();
    let mut fused = 0;
    for k in 1..=until {
        h.predict(&NO_INPUT, DT, |_, outcome| fused += usize::from(outcome.unwrap().accepted)).unwrap();
        for p in plan.iter().filter(|p| p.arrives == k) {
            h.update(p.valid as f64 * DT, p.reading.clone()).unwrap();
        }
    }
    (h, fused)
}

/// The delayed horizon against two second methods: its filter at
/// `now - lag` is the offline run to that step (every measurement valid
/// before it fused at its own step), and its forecast to the present is
/// the history's filter, bit for bit (the same arithmetic in the same
/// order, with no replay).
#[test]
fn the_horizon_is_the_offline_run_lag_behind_and_forecasts_the_history() {
    // without the 25-step straggler, every measurement is at most 11 late
    let plan: Vec<Planned> = plan().into_iter().filter(|p| p.arrives - p.valid <= 11).collect();
    let until = STEPS - 30;
    let lag = 12;
    let (h, fused) = lagged(&plan, until, lag);
    assert!((h.horizon() - (until - lag) as f64 * DT).abs() < 1e-9 && (h.now() - until as f64 * DT).abs() < 1e-9);
    // the offline run fuses at step k what is valid at k; the horizon at
    // step until - lag has fused what is valid before it (the measurements
    // of its own step come when it moves on)
    let before: Vec<Planned> = plan.iter().filter(|p| p.valid < until - lag).map(|p| p.clone_plan()).collect();
    let r = reference(&before, until - lag);
    // (to rounding: two measurements valid at one step are fused in plan
    // order offline and in arrival order here)
    let (a, b) = (h.filter().belief(), r.belief());
    assert!((a.state() - b.state()).amax() < 1e-12 && (a.covariance() - b.covariance()).amax() < 1e-12);
    assert_eq!(fused, before.len());
    let done: Vec<Planned> = plan.iter().filter(|p| p.arrives <= until).map(|p| p.clone_plan()).collect();
    assert_eq!(h.pending(), done.len() - before.len());
    let history = live(&done, until);
    assert_eq!(h.forecast().unwrap().belief(), history.filter().belief());
}

#[test]
fn the_horizon_refuses_late_future_and_bad_input_unchanged() {
    let plan: Vec<Planned> = plan().into_iter().filter(|p| p.arrives - p.valid <= 11).collect();
    let (mut h, _) = lagged(&plan, 100, 12);
    let json = |h: &Lagged| serde_json::to_string(h).unwrap();
    let before = json(&h);
    // older than the horizon (0.88 s), after the present (1.0 s), NaN
    for t in [0.85, 1.02, f64::NAN] {
        let e = h.update(t, (position(), Vector1::new(1.0))).unwrap_err();
        assert!(matches!(e, Error::OutOfWindow { .. }), "{t}: {e}");
        assert_eq!(json(&h), before);
    }
    for dt in [-0.01, f64::NAN, f64::INFINITY] {
        let e = h.predict(&NO_INPUT, dt, |_, _| panic!("nothing is fused")).unwrap_err();
        assert!(matches!(e, Error::InvalidTimeStep { .. }), "{dt}: {e}");
        assert_eq!(json(&h), before);
    }
    // a NaN reading is refused when it arrives, not when the horizon gets
    // there (and not one of a pair)
    let e = h.update(0.9, (position(), Vector1::new(f64::NAN))).unwrap_err();
    assert!(matches!(e, Error::NonFinite { .. }), "{e}");
    let pair = [(position(), Vector1::new(1.0)), (speed(), Vector1::new(f64::NAN))];
    assert!(h.update_all(0.9, pair).is_err());
    assert_eq!(json(&h), before);
    // a bad control input likewise, though its prediction would come lag later
    let pushed = LinearModel::new(Matrix2::new(1.0, DT, 0.0, 1.0), Vector2::new(0.0, DT), Matrix2::identity() * 1e-3);
    let mut pushed: Horizon<_, _, Reading> = Horizon::new(filter(), pushed.unwrap(), 0.0, 0.1).unwrap();
    for _ in 0..20 {
        pushed.predict(&Vector1::new(0.5), DT, |_, _| {}).unwrap();
    }
    let before_push = serde_json::to_string(&pushed).unwrap();
    let e = pushed.predict(&Vector1::new(f64::NAN), DT, |_, _| {}).unwrap_err();
    assert!(matches!(e, Error::NonFinite { .. }), "{e}");
    assert_eq!(serde_json::to_string(&pushed).unwrap(), before_push);
    // a reading that passes its check but cannot be fused (a sensor that
    // sees nothing, with no noise: S = 0 is not positive definite) is
    // reported as failed when the horizon gets there, and the filter is as
    // if it had not come
    let blind = LinearSensor::new(Matrix1x2::new(0.0, 0.0), Matrix1::new(0.0)).unwrap();
    let mut clean = h.clone();
    h.update(0.9, (blind, Vector1::new(1.0))).unwrap();
    let mut failures = 0;
    for _ in 0..20 {
        h.predict(&NO_INPUT, DT, |_, outcome| failures += usize::from(outcome.is_err())).unwrap();
        clean.predict(&NO_INPUT, DT, |_, _| {}).unwrap();
    }
    assert_eq!(failures, 1);
    assert_eq!(h.filter(), clean.filter());
    assert!(Lagged::new(filter(), model(), 0.0, -0.1).is_err());
    assert!(Lagged::new(filter(), model(), f64::NAN, 0.1).is_err());
}

/// A horizon restored from a serde snapshot mid-run continues bit for bit,
/// pending inputs and measurements included.
#[test]
fn a_horizon_snapshot_continues_bit_for_bit() {
    let plan: Vec<Planned> = plan().into_iter().filter(|p| p.arrives - p.valid <= 11).collect();
    let (mut h, _) = lagged(&plan, 150, 12);
    let mut restored: Lagged = serde_json::from_str(&serde_json::to_string(&h).unwrap()).unwrap();
    for k in 151..=200 {
        for lag in [&mut h, &mut restored] {
            lag.predict(&NO_INPUT, DT, |_, _| {}).unwrap();
            for p in plan.iter().filter(|p| p.arrives == k) {
                lag.update(p.valid as f64 * DT, p.reading.clone()).unwrap();
            }
        }
    }
    assert_eq!(h.filter(), restored.filter());
}
