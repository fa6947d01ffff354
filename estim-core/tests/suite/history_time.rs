//! Times as users pass them: Unix-epoch timestamps, and steps of zero
//! length (issue 13, section 5).
//!
//! The reference is the same run started at time 0, where an `f64` second
//! resolves 1e-16 s: started at 1.7e9 s (where it resolves 2.4e-7 s) the
//! history and the horizon must fuse every reading at the same step and end
//! with the same numbers, bit for bit.

use estim_core::history::{DEFAULT_MAX_STEPS, History, Horizon};
use estim_core::{Error, Estimator, Kf, LinearModel, LinearSensor, NO_INPUT};
use nalgebra::{Matrix1, Matrix1x2, Matrix2, Vector1, Vector2};

const DT: f64 = 0.0025;
const STEPS: usize = 4000;
const EPOCH: f64 = 1.7e9;

type Reading = (LinearSensor<2, 1>, Vector1<f64>);

fn model() -> LinearModel<2, 0> {
    let q = Matrix2::new(DT.powi(3) / 3.0, DT.powi(2) / 2.0, DT.powi(2) / 2.0, DT) * 0.5;
    LinearModel::without_control(Matrix2::new(1.0, DT, 0.0, 1.0), q).unwrap()
}

fn filter() -> Kf<Vector2<f64>> {
    Kf::new(Vector2::new(0.0, 1.0), Matrix2::identity()).unwrap()
}

/// A position valid at step `k`.
fn reading(k: usize) -> Reading {
    let z = DT * k as f64 + 0.05 * (k as f64).sin();
    (LinearSensor::new(Matrix1x2::new(1.0, 0.0), Matrix1::new(0.04)).unwrap(), Vector1::new(z))
}

/// 4000 steps of 2.5 ms (the caller's constant `dt`, not representable),
/// a position every 10 steps arriving 11 steps late, stamped `start + k dt`
/// as the caller's clock computes it.
fn history_run(start: f64) -> (Kf<Vector2<f64>>, f64) {
    let mut h: History<_, _, Reading> = History::new(filter(), model(), start, 0.1).unwrap();
    for step in 1..=STEPS {
        h.predict(&NO_INPUT, DT).unwrap();
        if step >= 16 && (step - 16) % 10 == 0 {
            let k = step - 11;
            h.update(start + DT * k as f64, reading(k)).unwrap();
        }
    }
    (h.filter().clone(), h.now())
}

fn horizon_run(start: f64) -> (Kf<Vector2<f64>>, f64, f64) {
    let mut h: Horizon<_, _, Reading> = Horizon::new(filter(), model(), start, 0.05).unwrap();
    let mut fused = 0;
    for step in 1..=STEPS {
        h.predict(&NO_INPUT, DT, |_, r| {
            assert!(r.is_ok());
            fused += 1;
        })
        .unwrap();
        if step >= 16 && (step - 16) % 10 == 0 {
            let k = step - 11;
            h.update(start + DT * k as f64, reading(k)).unwrap();
        }
    }
    assert!(fused > 390, "{fused} readings fused");
    (h.filter().clone(), h.now(), h.horizon())
}

#[test]
fn a_history_at_epoch_timestamps_runs_as_from_zero() {
    let (from_zero, now0) = history_run(0.0);
    let (at_epoch, now) = history_run(EPOCH);
    // the clock: the caller's end time to within its own resolution (the
    // time summed onto 1.7e9 drifted by 2.3e-4 s over these steps)
    let end = DT * STEPS as f64;
    assert!((now0 - end).abs() < 1e-12, "{now0}");
    assert!((now - (EPOCH + end)).abs() < 5e-7, "now {now}, against {}", EPOCH + end);
    // every reading at the same step: the same numbers
    assert_eq!(at_epoch.state(), from_zero.state());
    assert_eq!(at_epoch.covariance(), from_zero.covariance());
}

#[test]
fn a_horizon_at_epoch_timestamps_runs_as_from_zero() {
    let (from_zero, now0, horizon0) = horizon_run(0.0);
    let (at_epoch, now, horizon) = horizon_run(EPOCH);
    assert!((now - (EPOCH + now0)).abs() < 5e-7 && (horizon - (EPOCH + horizon0)).abs() < 5e-7);
    assert_eq!(at_epoch.state(), from_zero.state());
    assert_eq!(at_epoch.covariance(), from_zero.covariance());
}

#[test]
fn zero_length_steps_do_not_grow_a_history_without_bound() {
    // the default cap
    let mut h: History<_, _, Reading> = History::new(filter(), model(), 0.0, 1.0).unwrap();
    for _ in 0..DEFAULT_MAX_STEPS + 1000 {
        h.predict(&NO_INPUT, 0.0).unwrap();
    }
    assert_eq!(h.priors().count(), DEFAULT_MAX_STEPS);
    // a cap of the caller's, and what it means: a reading at the instant is
    // still fused, the window's other epochs being the same instant
    let mut h: History<_, _, Reading> = History::new(filter(), model(), 0.0, 1.0).unwrap();
    h.set_max_epochs(50).unwrap();
    for _ in 0..10_000 {
        h.predict(&NO_INPUT, 0.0).unwrap();
    }
    assert_eq!(h.priors().count(), 50);
    assert!(h.update(0.0, reading(0)).unwrap().accepted);
    // a snapshot stays small, and reads back with its cap
    let json = serde_json::to_string(&h).unwrap();
    assert!(json.len() < 50_000, "{} bytes", json.len());
    let back: History<Kf<Vector2<f64>>, LinearModel<2, 0>, Reading> = serde_json::from_str(&json).unwrap();
    assert_eq!(back.priors().count(), 50);
    assert!(matches!(h.set_max_epochs(0), Err(Error::InvalidParameter { .. })));
    assert_eq!(h.priors().count(), 50);
}

#[test]
fn zero_length_inputs_do_not_grow_a_horizon_without_bound() {
    let mut h: Horizon<_, _, Reading> = Horizon::new(filter(), model(), 0.0, 1.0).unwrap();
    h.set_max_inputs(40).unwrap();
    for _ in 0..10_000 {
        h.predict(&NO_INPUT, 0.0, |_, _| {}).unwrap();
        assert!(h.buffered() <= 40);
    }
    assert_eq!(h.buffered(), 40);
    // inputs of length past the cap: the oldest are predicted early, and
    // the estimate is that of the same inputs through a filter alone
    let mut alone = filter();
    let mut h: Horizon<_, _, Reading> = Horizon::new(filter(), model(), 0.0, 1.0).unwrap();
    h.set_max_inputs(5).unwrap();
    for _ in 0..100 {
        h.predict(&NO_INPUT, DT, |_, _| {}).unwrap();
    }
    for _ in 0..95 {
        estim_core::Predict::predict(&mut alone, &model(), &NO_INPUT, DT).unwrap();
    }
    assert_eq!(h.buffered(), 5);
    assert_eq!(h.filter().covariance(), alone.covariance());
    assert!((h.horizon() - 95.0 * DT).abs() < 1e-12);
    // a cap below what is buffered is refused, and changes nothing
    assert!(matches!(h.set_max_inputs(0), Err(Error::InvalidParameter { .. })));
    assert!(matches!(h.set_max_inputs(4), Err(Error::InvalidParameter { .. })));
    assert_eq!(h.buffered(), 5);
}

/// Epochs that share a time (steps of `dt = 0`): a late reading is fused
/// after the steps before it and before those after it, each reading once.
/// Records were keyed by time, so a replay from the second epoch at a time
/// fused the first epoch's readings again (a reviewer's case). Against a
/// plain filter run in the true order.
#[test]
fn readings_at_repeated_times_are_fused_once_in_order() {
    use estim_core::{Predict, Update};
    let m = model();
    let (z1, z2) = (reading(100), reading(150));
    let mut h: History<_, _, Reading> = History::new(filter(), m.clone(), 0.0, 10.0).unwrap();
    h.predict(&NO_INPUT, 1.0).unwrap();
    h.update(1.0, z1.clone()).unwrap();
    h.predict(&NO_INPUT, 0.0).unwrap();
    h.predict(&NO_INPUT, 1.0).unwrap();
    h.update(1.0, z2.clone()).unwrap();
    let mut f = filter();
    f.predict(&m, &NO_INPUT, 1.0).unwrap();
    f.update(&z1.0, &z1.1).unwrap();
    f.predict(&m, &NO_INPUT, 0.0).unwrap();
    f.update(&z2.0, &z2.1).unwrap();
    f.predict(&m, &NO_INPUT, 1.0).unwrap();
    assert_eq!(h.filter().state(), f.state());
    assert_eq!(h.filter().covariance(), f.covariance());
    // with a cap that drops same-time epochs, their readings go with them:
    // what is left replays as a filter from the oldest kept epoch would
    let mut h: History<_, _, Reading> = History::new(filter(), m.clone(), 0.0, 10.0).unwrap();
    h.set_max_epochs(3).unwrap();
    h.predict(&NO_INPUT, 1.0).unwrap();
    h.update(1.0, z1.clone()).unwrap();
    for _ in 0..3 {
        h.predict(&NO_INPUT, 0.0).unwrap();
    }
    h.predict(&NO_INPUT, 1.0).unwrap();
    h.update(1.0, z2.clone()).unwrap();
    let mut f = filter();
    f.predict(&m, &NO_INPUT, 1.0).unwrap();
    f.update(&z1.0, &z1.1).unwrap();
    for _ in 0..3 {
        f.predict(&m, &NO_INPUT, 0.0).unwrap();
    }
    f.update(&z2.0, &z2.1).unwrap();
    f.predict(&m, &NO_INPUT, 1.0).unwrap();
    assert_eq!(h.filter().state(), f.state());
    assert_eq!(h.filter().covariance(), f.covariance());
    // and the snapshot reads back, and continues the same
    let back: History<Kf<Vector2<f64>>, LinearModel<2, 0>, Reading> =
        serde_json::from_str(&serde_json::to_string(&h).unwrap()).unwrap();
    assert_eq!(back.filter().covariance(), h.filter().covariance());
}
