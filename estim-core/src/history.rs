//! Delayed and out-of-order measurements: a short history of the filter's
//! past, rewound to a measurement's own time and replayed to the present.
//!
//! A GPS fix arrives 110 ms after the moment it describes; fused on arrival
//! it would correct the wrong state (a fast vehicle has moved meters since).
//! A [`History`] keeps, for every prediction step inside its window, the
//! predicted belief and the input that produced it, and every measurement
//! fused since. A late measurement is fused at the last step at or before
//! its time, then every later step is predicted again and its measurements
//! fused again, bringing the estimate to the present. Measurements may
//! arrive in any order within the window; one older than the window is
//! refused with [`Error::OutOfWindow`].
//!
//! Measurements of different sensors go through one history as one type
//! the user chooses, usually an enum over the sensors, that says how to
//! fuse itself ([`Fuse`]); a `(model, z)` pair already is one. It is kept
//! by value, so a history serialises with serde when its parts do, and
//! there is no allocation once its buffers have grown to the window.
//!
//! Cost: a measurement `d` seconds late replays `d / dt` predictions and the
//! measurements among them. PX4's EKF2 avoids replays by running its filter
//! at a fixed delayed horizon and predicting its output forward: that is
//! [`Horizon`], one prediction per input, for measurements at most its lag
//! late. A history handles any delay within its window, per sensor and
//! varying, and out-of-order data, and its filter is at the present.
//!
//! # Example
//!
//! ```
//! use estim_core::history::History;
//! use estim_core::{Estimator, Kf, LinearModel, LinearSensor, NO_INPUT};
//! use nalgebra::{Matrix1, Vector1};
//!
//! let walk = LinearModel::without_control(Matrix1::new(1.0), Matrix1::new(0.01)).unwrap();
//! let sensor = LinearSensor::new(Matrix1::new(1.0), Matrix1::new(0.1)).unwrap();
//! let kf = Kf::new(Vector1::new(0.0), Matrix1::new(1.0)).unwrap();
//! let mut h = History::new(kf, walk, 0.0, 1.0).unwrap();
//! for _ in 0..10 {
//!     h.predict(&NO_INPUT, 0.05).unwrap();
//! }
//! // valid 0.2 s ago, fused there, and the estimate replayed to now (0.5 s)
//! let report = h.update(0.3, (sensor, Vector1::new(1.0))).unwrap();
//! assert!(report.accepted);
//! assert!((h.now() - 0.5).abs() < 1e-12);
//! assert!(h.filter().state()[0] > 0.5);
//! ```

use crate::error::Error;
use crate::filter::{Belief, Estimator, Predict, Update};
pub use crate::innovation::Fused;
use crate::model::{Measurement, Process};
use crate::space::{Space, State};
use nalgebra::Const;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

mod horizon;
pub use horizon::Horizon;

/// Times closer than this (seconds) are the same instant, in a run that
/// starts near time 0. A [`History`] or [`Horizon`] started at a larger
/// time (a Unix-epoch timestamp, 1.7e9 s, where an `f64` resolves only
/// 2.4e-7 s) takes as the same instant times closer than
/// [`same_time`]`(start)`.
pub const SAME_TIME: f64 = 1e-9;

/// The tolerance of "the same instant" for a run that started at time
/// `start`: [`SAME_TIME`], or one unit in the last place of `start` when
/// that is coarser (2.4e-7 s at 1.7e9 s). Inside, times are kept relative
/// to `start` (steps summed from 0, not onto the epoch timestamp, so they
/// do not drift by a rounding per step), and a caller's time `t` becomes
/// `t - start`, exact for any `t` within a factor 2 of `start`; a time the
/// caller computed as `start + offset` is off the offset by at most half
/// a unit of `start`, inside the tolerance.
pub fn same_time(start: f64) -> f64 {
    let a = start.abs();
    let ulp = if a.is_finite() { f64::from_bits(a.to_bits() + 1) - a } else { 0.0 };
    SAME_TIME.max(ulp)
}

/// How many epochs a [`History`] keeps at most, and inputs a [`Horizon`]
/// buffers at most, unless told otherwise: the window is in seconds, and
/// steps of `dt = 0` (an odometry increment's, whose model ignores `dt`)
/// would otherwise grow it without bound. Past the cap the oldest go first
/// (the window, or the lag, is then shorter than asked: a window of 100 s
/// at a 1 kHz IMU needs [`History::set_max_epochs`] of 100,000). A
/// snapshot written before the cap existed reads back with the larger of
/// this and what it holds.
pub const DEFAULT_MAX_STEPS: usize = 65_536;

/// A start time and a span (a history's window, a horizon's lag): `now`
/// finite, the span finite and not negative.
fn check_start(now: f64, what: &'static str, span: f64) -> Result<(), Error> {
    if !now.is_finite() {
        return Err(Error::InvalidParameter { what: "now", value: now, expected: "a finite time" });
    }
    if !(span.is_finite() && span >= 0.0) {
        return Err(Error::InvalidParameter { what, value: span, expected: "finite and >= 0 s" });
    }
    Ok(())
}

/// A measurement that knows how to fuse itself into filter `F`.
///
/// Implemented for `(model, z)` pairs; a system with several sensors
/// implements it on an enum of its measurements.
///
/// # Example
///
/// ```
/// use estim_core::history::{Fuse, Fused};
/// use estim_core::{Ekf, Error, LinearSensor, Update};
/// use nalgebra::{Matrix1, Matrix1x2, Matrix2, Vector1, Vector2};
///
/// /// Everything this system measures.
/// #[derive(Clone)]
/// enum Reading {
///     Position(f64),
///     Speed(f64),
/// }
///
/// impl Fuse<Ekf<Vector2<f64>>> for Reading {
///     fn fuse(&self, f: &mut Ekf<Vector2<f64>>) -> Result<Fused, Error> {
///         let (h, z) = match self {
///             Reading::Position(p) => (Matrix1x2::new(1.0, 0.0), *p),
///             Reading::Speed(v) => (Matrix1x2::new(0.0, 1.0), *v),
///         };
///         let sensor = LinearSensor::new(h, Matrix1::new(0.1))?;
///         Ok(f.update(&sensor, &Vector1::new(z))?.fused())
///     }
/// }
///
/// let mut f = Ekf::new(Vector2::new(0.0, 0.0), Matrix2::identity()).unwrap();
/// assert!(Reading::Speed(2.0).fuse(&mut f).unwrap().accepted);
/// ```
pub trait Fuse<F> {
    /// Fuses this measurement into `filter`.
    ///
    /// # Errors
    ///
    /// As the filter's [`Update::update`]; the filter is unchanged on error.
    fn fuse(&self, filter: &mut F) -> Result<Fused, Error>;

    /// Checks the reading when it arrives, for a [`Horizon`] that fuses it
    /// only later: a bad reading is refused at once. The default accepts
    /// everything (the fusion still checks).
    ///
    /// # Errors
    ///
    /// What is wrong with the reading (usually [`Error::NonFinite`]).
    fn check(&self) -> Result<(), Error> {
        Ok(())
    }
}

impl<F, M, const D: usize, const MD: usize> Fuse<F> for (M, M::Output)
where
    F: Update<M>,
    F::State: State<Dim = Const<D>>,
    M: Measurement<F::State>,
    M::Output: State<Dim = Const<MD>>,
{
    fn fuse(&self, filter: &mut F) -> Result<Fused, Error> {
        filter.update(&self.0, &self.1).map(|r| r.fused())
    }
    fn check(&self) -> Result<(), Error> {
        if self.1.is_finite() { Ok(()) } else { Err(Error::NonFinite { what: "measurement z" }) }
    }
}

/// One prediction step in the window: the belief it produced (before that
/// instant's measurements) and how.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct Epoch<S: State, U> {
    /// The epoch's number, one more than the one before it: what a record
    /// is fused at (times can repeat: steps of `dt = 0`). Absent from older
    /// snapshots, numbered on read-back.
    #[serde(default)]
    seq: u64,
    /// The instant the step ended at.
    time: f64,
    /// The predicted belief at `time`.
    prior: Belief<S>,
    /// The input and step that led here from the previous epoch (`None` for
    /// the oldest epoch once its predecessor has left the window).
    step: Option<(U, f64)>,
}

/// A measurement fused at an epoch.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct Record<Z> {
    /// The number of the epoch it was fused at. Absent from older
    /// snapshots: found by `epoch` on read-back.
    #[serde(default)]
    seq: Option<u64>,
    /// The time of the epoch it was fused at (the last one at or before
    /// `valid`).
    epoch: f64,
    /// The time it was valid at.
    valid: f64,
    measurement: Z,
}

/// A filter with a window of its past, for delayed and out-of-order
/// measurements. See the [module documentation](self).
///
/// A snapshot is checked when it is read back (the window finite and not
/// negative, at least one epoch, epoch times finite and in order, steps
/// finite and not negative, the measurements in the window and in order;
/// the filter and every prior check their own): a bad one is refused.
#[derive(Clone, Debug, Serialize, Deserialize)]
// serde infers bounds for type parameters, not for their associated types
#[serde(
    bound(
        serialize = "F: Serialize, P: Serialize, Z: Serialize, F::State: Serialize, P::Input: Serialize",
        deserialize = "F: Deserialize<'de>, P: Deserialize<'de>, Z: Deserialize<'de>, F::State: Deserialize<'de>, \
                       P::Input: Deserialize<'de>"
    ),
    try_from = "Snapshot<F, P, Z>"
)]
pub struct History<F: Estimator, P: Process, Z> {
    filter: F,
    process: P,
    window: f64,
    /// The time the history started at: epoch and record times are
    /// relative to it.
    start: f64,
    /// The most epochs kept.
    max_epochs: usize,
    epochs: VecDeque<Epoch<F::State, P::Input>>,
    records: VecDeque<Record<Z>>,
    /// Reused for the replayed priors, so that a failed replay changes
    /// nothing.
    #[serde(skip)]
    scratch: Vec<Belief<F::State>>,
}

/// What a [`History`] snapshot holds, checked into one.
#[derive(Deserialize)]
#[serde(bound(deserialize = "F: Deserialize<'de>, P: Deserialize<'de>, Z: Deserialize<'de>, \
                             F::State: Deserialize<'de>, P::Input: Deserialize<'de>"))]
struct Snapshot<F: Estimator, P: Process, Z> {
    filter: F,
    process: P,
    window: f64,
    /// Absent from the snapshots of before it was kept: their times are
    /// absolute, that is relative to 0.
    #[serde(default)]
    start: f64,
    /// Absent from the snapshots of before the cap: the larger of the
    /// default and what it holds.
    #[serde(default)]
    max_epochs: Option<usize>,
    epochs: VecDeque<Epoch<F::State, P::Input>>,
    records: VecDeque<Record<Z>>,
}

impl<F: Estimator, P: Process, Z> TryFrom<Snapshot<F, P, Z>> for History<F, P, Z> {
    type Error = Error;
    fn try_from(s: Snapshot<F, P, Z>) -> Result<Self, Error> {
        let bad = |what, value| Err(Error::InvalidParameter { what, value, expected: "a history's own snapshot" });
        let (Some(first), Some(last)) = (s.epochs.front(), s.epochs.back()) else {
            return bad("epochs in the window", 0.0);
        };
        let (earliest, now) = (first.time, last.time);
        check_start(s.start, "window", s.window)?;
        if !now.is_finite() {
            return bad("epoch time", now);
        }
        let max_epochs = s.max_epochs.unwrap_or(DEFAULT_MAX_STEPS.max(s.epochs.len()));
        if max_epochs == 0 || s.epochs.len() > max_epochs {
            return bad("epochs in the window", s.epochs.len() as f64);
        }
        let same = same_time(s.start);
        let mut s = s;
        // older snapshots: epochs numbered in order, records by their time
        if s.epochs.len() > 1 && s.epochs.iter().all(|e| e.seq == 0) {
            for (i, e) in s.epochs.iter_mut().enumerate() {
                e.seq = i as u64;
            }
        }
        for r in s.records.iter_mut().filter(|r| r.seq.is_none()) {
            let at = s.epochs.partition_point(|e| e.time <= r.epoch + same).saturating_sub(1);
            r.seq = Some(s.epochs[at].seq);
        }
        let first_seq = s.epochs.front().map_or(0, |e| e.seq);
        let mut previous = f64::NEG_INFINITY;
        for (i, e) in s.epochs.iter().enumerate() {
            if !(e.time.is_finite() && e.time >= previous) {
                return bad("epoch time", e.time);
            }
            if e.seq != first_seq.wrapping_add(i as u64) {
                return bad("epoch number", e.seq as f64);
            }
            if let Some((_, dt)) = &e.step
                && !(dt.is_finite() && *dt >= 0.0)
            {
                return bad("epoch step dt", *dt);
            }
            previous = e.time;
        }
        // the measurements: in the window, at or after their epoch, sorted
        // by epoch and then by time (as `update` keeps them)
        let mut previous = (0, f64::NEG_INFINITY);
        for r in &s.records {
            let seq = r.seq.unwrap_or(0);
            let Some(at) = seq.checked_sub(first_seq).and_then(|i| s.epochs.get(i as usize)) else {
                return bad("measurement epoch", seq as f64);
            };
            let ordered = seq > previous.0 || (seq == previous.0 && r.valid >= previous.1);
            if !(r.epoch.is_finite()
                && (r.epoch - at.time).abs() <= same
                && r.valid.is_finite()
                && r.epoch >= earliest - same
                && r.valid >= r.epoch - same
                && r.valid <= now + same
                && ordered)
            {
                return bad("measurement time", r.valid);
            }
            previous = (seq, r.valid);
        }
        Ok(Self {
            filter: s.filter,
            process: s.process,
            window: s.window,
            start: s.start,
            max_epochs,
            epochs: s.epochs,
            records: s.records,
            scratch: Vec::new(),
        })
    }
}

impl<F, P, Z> History<F, P, Z>
where
    F: Predict<P> + Clone,
    P: Process,
    P::Input: Clone,
    Z: Fuse<F>,
{
    /// A history of `filter`, whose estimate is for time `now`, predicting
    /// with `process` and keeping `window` seconds of its past.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidParameter`] unless `now` is finite and `window`
    /// finite and not negative.
    pub fn new(filter: F, process: P, now: f64, window: f64) -> Result<Self, Error> {
        check_start(now, "window", window)?;
        let mut epochs = VecDeque::new();
        epochs.push_back(Epoch { seq: 0, time: 0.0, prior: filter.belief().clone(), step: None });
        Ok(Self {
            filter,
            process,
            window,
            start: now,
            max_epochs: DEFAULT_MAX_STEPS,
            epochs,
            records: VecDeque::new(),
            scratch: Vec::new(),
        })
    }

    /// Keeps at most `max_epochs` epochs from now on (the oldest leave
    /// first, before the window has passed them; default
    /// [`DEFAULT_MAX_STEPS`]). A cap below what the history holds forgets
    /// the oldest epochs and their measurements at once.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidParameter`] for 0; nothing changes.
    pub fn set_max_epochs(&mut self, max_epochs: usize) -> Result<(), Error> {
        if max_epochs == 0 {
            return Err(Error::InvalidParameter { what: "history max_epochs", value: 0.0, expected: "at least 1" });
        }
        self.max_epochs = max_epochs;
        self.forget();
        Ok(())
    }

    /// The filter, at the present.
    pub fn filter(&self) -> &F {
        &self.filter
    }

    /// The process model.
    pub fn process(&self) -> &P {
        &self.process
    }

    /// The present: the time of the filter's estimate.
    pub fn now(&self) -> f64 {
        self.start + self.epochs.back().map_or(f64::NAN, |e| e.time)
    }

    /// The oldest time a measurement can still be fused at.
    pub fn earliest(&self) -> f64 {
        self.start + self.epochs.front().map_or(f64::NAN, |e| e.time)
    }

    /// The history's window, seconds.
    pub fn window(&self) -> f64 {
        self.window
    }

    /// How many measurements the window holds.
    pub fn measurements(&self) -> usize {
        self.records.len()
    }

    /// Gives the filter back.
    pub fn into_filter(self) -> F {
        self.filter
    }

    /// Predicts the filter `dt` forward with input `u`, and remembers it.
    ///
    /// # Errors
    ///
    /// As [`Predict::predict`]; nothing changes on error.
    pub fn predict(&mut self, u: &P::Input, dt: f64) -> Result<(), Error> {
        self.filter.predict(&self.process, u, dt)?;
        let (seq, time) = self.epochs.back().map_or((0, 0.0), |e| (e.seq.wrapping_add(1), e.time + dt));
        self.epochs.push_back(Epoch { seq, time, prior: self.filter.belief().clone(), step: Some((u.clone(), dt)) });
        self.forget();
        Ok(())
    }

    /// Forgets what left the window (keeping the epoch at its start) or
    /// is past the count, and the measurements of forgotten epochs.
    fn forget(&mut self) {
        let time = self.epochs.back().map_or(0.0, |e| e.time);
        while self.epochs.len() > 1
            && (self.epochs[1].time <= time - self.window || self.epochs.len() > self.max_epochs)
        {
            self.epochs.pop_front();
            if let Some(first) = self.epochs.front_mut() {
                first.step = None;
            }
        }
        let first = self.epochs.front().map_or(0, |e| e.seq);
        while self.records.front().is_some_and(|r| r.seq.unwrap_or(0) < first) {
            self.records.pop_front();
        }
    }

    /// Fuses `z`, valid at time `t`: now if `t` is the present, otherwise at
    /// the last step at or before `t`, replaying everything after it.
    /// Returns the measurement's own report (at its time).
    ///
    /// # Errors
    ///
    /// [`Error::OutOfWindow`] for a time older than the window or later
    /// than the present (or not finite); otherwise as the measurement's
    /// [`Fuse::fuse`], or an error of a replayed step. The history and its
    /// filter are unchanged on error.
    pub fn update(&mut self, t: f64, z: Z) -> Result<Fused, Error> {
        self.update_all(t, [z]).map(|[report]| report)
    }

    /// Fuses several measurements valid at the same time `t`, in order:
    /// the same result as [`History::update`] on each in turn, with one
    /// replay instead of one per measurement (a GPS fix's position and
    /// velocity, 110 ms late at 400 Hz: 44 predictions saved). Returns
    /// their reports in order.
    ///
    /// # Errors
    ///
    /// As [`History::update`]; on error nothing changes, none of them is
    /// fused.
    pub fn update_all<const N: usize>(&mut self, t: f64, zs: [Z; N]) -> Result<[Fused; N], Error> {
        let (earliest, now) = (self.epochs.front().map_or(0.0, |e| e.time), self.epochs.back().map_or(0.0, |e| e.time));
        let same = same_time(self.start);
        // relative to the start, where the epochs are
        let t_abs = t;
        let t = t - self.start;
        if !(t.is_finite() && t >= earliest - same && t <= now + same) {
            return Err(Error::OutOfWindow { time: t_abs, earliest: self.earliest(), latest: self.now() });
        }
        // the epoch to fuse at: the last one at or before t
        let at = self.epochs.partition_point(|e| e.time <= t + same).saturating_sub(1);
        let (epoch, seq) = (self.epochs[at].time, self.epochs[at].seq);
        // where the new records go: after the records of earlier epochs and
        // of this epoch valid no later than t
        let slot = self.records.partition_point(|r| r.seq < Some(seq) || (r.seq == Some(seq) && r.valid <= t));
        let mut reports = [Fused { nis: 0.0, test_ratio: 0.0, accepted: false, dof: 0, log_likelihood: 0.0 }; N];
        if at + 1 == self.epochs.len() && slot == self.records.len() {
            // the present, and nothing fused here is later: no replay
            if N == 1 {
                // one: a failed fuse already leaves the filter as it was
                reports[0] = zs[0].fuse(&mut self.filter)?;
            } else {
                // the whole filter, not its belief: a back-end may hold
                // more than its belief (the UdEkf's factors), and a failed
                // call must leave all of it as it was
                let saved = self.filter.clone();
                for (z, report) in zs.iter().zip(reports.iter_mut()) {
                    match z.fuse(&mut self.filter) {
                        Ok(r) => *report = r,
                        Err(e) => {
                            self.filter = saved;
                            return Err(e);
                        }
                    }
                }
            }
            self.records.extend(zs.into_iter().map(|z| Record { seq: Some(seq), epoch, valid: t, measurement: z }));
            return Ok(reports);
        }
        let saved = self.filter.clone();
        match self.replay(at, slot, &zs, &mut reports) {
            Ok(()) => {
                // commit: the replayed priors, and the records
                for (e, prior) in self.epochs.iter_mut().skip(at + 1).zip(self.scratch.drain(..)) {
                    e.prior = prior;
                }
                for (i, z) in zs.into_iter().enumerate() {
                    self.records.insert(slot + i, Record { seq: Some(seq), epoch, valid: t, measurement: z });
                }
                Ok(reports)
            }
            Err(e) => {
                self.scratch.clear();
                self.filter = saved;
                Err(e)
            }
        }
    }

    /// Rewinds to epoch `at`, fuses its records with `zs` in place `slot`,
    /// and replays to the present; the new priors of later epochs go to
    /// `scratch`, the reports of `zs` to `reports`.
    fn replay(&mut self, at: usize, slot: usize, zs: &[Z], reports: &mut [Fused]) -> Result<(), Error> {
        self.scratch.clear();
        self.filter.restore(self.epochs[at].prior.clone());
        let start = self.epochs[at].seq;
        let mut next = self.records.partition_point(|r| r.seq < Some(start));
        for record in self.records.range(next..slot) {
            record.measurement.fuse(&mut self.filter)?;
        }
        for (z, report) in zs.iter().zip(reports.iter_mut()) {
            *report = z.fuse(&mut self.filter)?;
        }
        next = slot;
        for k in at..self.epochs.len() {
            let epoch = &self.epochs[k];
            if k > at
                && let Some((u, dt)) = &epoch.step
            {
                self.filter.predict(&self.process, u, *dt)?;
                self.scratch.push(self.filter.belief().clone());
            }
            while next < self.records.len() && self.records[next].seq <= Some(epoch.seq) {
                self.records[next].measurement.fuse(&mut self.filter)?;
                next += 1;
            }
        }
        Ok(())
    }
}

impl<F: Estimator, P: Process, Z> History<F, P, Z> {
    /// The beliefs predicted at each epoch of the window, oldest first, with
    /// their times (before each instant's measurements).
    pub fn priors(&self) -> impl Iterator<Item = (f64, &Belief<F::State>)> {
        self.epochs.iter().map(|e| (self.start + e.time, &e.prior))
    }
}
