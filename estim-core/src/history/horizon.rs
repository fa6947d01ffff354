//! The filter at a fixed delayed horizon: PX4 EKF2's way with late data.

use super::{DEFAULT_MAX_STEPS, Fused, check_start, same_time};
use crate::error::Error;
use crate::filter::Predict;
use crate::history::Fuse;
use crate::linalg::check_dt;
use crate::model::Process;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// A filter that runs `lag` seconds behind the present, so that every
/// measurement at most `lag` late has arrived by the time the filter
/// reaches the instant it describes: each one is fused at its own time
/// without rewinding anything, and each input is predicted exactly once.
///
/// Inputs are buffered until the filter's time (the *horizon*,
/// `now - lag`) reaches their end; measurements wait, in time order, until
/// the horizon reaches their step. A measurement is fused at the last step
/// at or before its time, after the measurements before it: the rule of
/// [`History`](super::History), so with every measurement on time the two
/// produce the same numbers (the tests compare them bit for bit).
///
/// The price is that the filter's own estimate is `lag` old (up to one
/// input interval more: it reaches an instant when an input ending there
/// has been predicted).
/// [`Horizon::forecast`] predicts a copy through the buffered inputs to the
/// present (costly: `lag / dt` predictions); a navigation system instead
/// runs a cheap output predictor on the inputs and pulls it towards the
/// delayed estimate, as `estim-drone`'s `Ins` does. Compared with a
/// history: one prediction per input instead of a replay per late
/// measurement (at 400 Hz with GPS 110 ms late at 10 Hz and two sensors at
/// 50 Hz a few ms late, about 2.8 predictions per input become 1), but a
/// measurement later than `lag` is refused ([`Error::OutOfWindow`]).
///
/// Inputs and readings are checked when they arrive
/// ([`Process::check_input`], [`Fuse::check`]), so a bad one is refused at
/// once with nothing changed; outcomes of fusions arrive through the
/// callback of [`Horizon::predict`], when the horizon reaches them.
///
/// # Example
///
/// ```
/// use estim_core::history::Horizon;
/// use estim_core::{Estimator, Kf, LinearModel, LinearSensor, NO_INPUT};
/// use nalgebra::{Matrix1, Vector1};
///
/// let walk = LinearModel::without_control(Matrix1::new(1.0), Matrix1::new(0.01)).unwrap();
/// let sensor = LinearSensor::new(Matrix1::new(1.0), Matrix1::new(0.1)).unwrap();
/// let kf = Kf::new(Vector1::new(0.0), Matrix1::new(1.0)).unwrap();
/// let mut h = Horizon::new(kf, walk, 0.0, 0.2).unwrap();
/// let mut fused = 0;
/// for k in 0..10 {
///     h.predict(&NO_INPUT, 0.05, |_, outcome| fused += usize::from(outcome.unwrap().accepted)).unwrap();
///     if k == 5 {
///         // at 0.3 s, a reading valid at 0.2 s: queued, fused once the horizon is there
///         h.update(0.2, (sensor.clone(), Vector1::new(1.0))).unwrap();
///     }
/// }
/// assert_eq!(fused, 1);
/// assert!((h.now() - 0.5).abs() < 1e-12 && (h.horizon() - 0.3).abs() < 1e-12);
/// assert!(h.filter().state()[0] > 0.5);
/// ```
///
/// A snapshot is checked when it is read back (times finite and in order,
/// the buffers in time order): a bad one is refused.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(
    bound(
        serialize = "F: Serialize, P: Serialize, Z: Serialize, P::Input: Serialize",
        deserialize = "F: Deserialize<'de>, P: Deserialize<'de>, Z: Deserialize<'de>, P::Input: Deserialize<'de>"
    ),
    try_from = "Snapshot<F, P, Z>"
)]
pub struct Horizon<F, P: Process, Z> {
    filter: F,
    process: P,
    lag: f64,
    /// The time the horizon started at: the times below are relative to it.
    start: f64,
    /// The most inputs buffered.
    max_inputs: usize,
    /// The filter's time.
    time: f64,
    /// The latest input's end.
    now: f64,
    /// Inputs not predicted yet: `(end, u, dt)`, oldest first.
    inputs: VecDeque<(f64, P::Input, f64)>,
    /// Measurements not fused yet: `(valid, z)`, in time order (equal times
    /// in arrival order).
    queue: VecDeque<(f64, Z)>,
    /// The outcomes of one call's fusions, reused.
    #[serde(skip)]
    outcomes: Vec<Result<Fused, Error>>,
}

/// What a [`Horizon`] snapshot holds, checked into one.
#[derive(Deserialize)]
#[serde(bound(
    deserialize = "F: Deserialize<'de>, P: Deserialize<'de>, Z: Deserialize<'de>, P::Input: Deserialize<'de>"
))]
struct Snapshot<F, P: Process, Z> {
    filter: F,
    process: P,
    lag: f64,
    /// Absent from the snapshots of before it was kept (times from 0).
    #[serde(default)]
    start: f64,
    /// Absent from the snapshots of before the cap: the larger of the
    /// default and what it holds.
    #[serde(default)]
    max_inputs: Option<usize>,
    time: f64,
    now: f64,
    inputs: VecDeque<(f64, P::Input, f64)>,
    queue: VecDeque<(f64, Z)>,
}

impl<F, P: Process, Z> TryFrom<Snapshot<F, P, Z>> for Horizon<F, P, Z> {
    type Error = Error;
    fn try_from(s: Snapshot<F, P, Z>) -> Result<Self, Error> {
        let bad = |what, value| Err(Error::InvalidParameter { what, value, expected: "a horizon's own snapshot" });
        check_start(s.start, "lag", s.lag)?;
        let same = same_time(s.start);
        let max_inputs = s.max_inputs.unwrap_or(DEFAULT_MAX_STEPS.max(s.inputs.len()));
        if max_inputs == 0 || s.inputs.len() > max_inputs {
            return bad("buffered inputs", s.inputs.len() as f64);
        }
        if !(s.now.is_finite() && s.time.is_finite() && s.time <= s.now + same) {
            return bad("horizon time", s.time);
        }
        // inputs end after the horizon, in order, by the present
        let mut last = s.time;
        for (end, _, dt) in &s.inputs {
            if !(end.is_finite() && *end >= last - same && *end <= s.now + same && dt.is_finite() && *dt >= 0.0) {
                return bad("buffered input end", *end);
            }
            last = *end;
        }
        let mut last = s.time - same;
        for (t, _) in &s.queue {
            if !(t.is_finite() && *t >= last && *t <= s.now + same) {
                return bad("queued reading time", *t);
            }
            last = *t;
        }
        Ok(Self {
            filter: s.filter,
            process: s.process,
            lag: s.lag,
            start: s.start,
            max_inputs,
            time: s.time,
            now: s.now,
            inputs: s.inputs,
            queue: s.queue,
            outcomes: Vec::new(),
        })
    }
}

impl<F, P, Z> Horizon<F, P, Z>
where
    F: Predict<P> + Clone,
    P: Process,
    P::Input: Clone,
    Z: Fuse<F>,
{
    /// A horizon around `filter`, whose estimate is for time `now`,
    /// predicting with `process` and running `lag` seconds behind the
    /// inputs (the longest delay of any measurement it will take).
    ///
    /// # Errors
    ///
    /// [`Error::InvalidParameter`] unless `now` is finite and `lag` finite
    /// and not negative.
    pub fn new(filter: F, process: P, now: f64, lag: f64) -> Result<Self, Error> {
        check_start(now, "lag", lag)?;
        Ok(Self {
            filter,
            process,
            lag,
            start: now,
            max_inputs: DEFAULT_MAX_STEPS,
            time: 0.0,
            now: 0.0,
            inputs: VecDeque::new(),
            queue: VecDeque::new(),
            outcomes: Vec::new(),
        })
    }

    /// The filter, at the horizon.
    pub fn filter(&self) -> &F {
        &self.filter
    }

    /// The process model.
    pub fn process(&self) -> &P {
        &self.process
    }

    /// Buffers at most `max_inputs` inputs from now on: past it, the
    /// oldest is predicted before the lag has passed it (default
    /// [`DEFAULT_MAX_STEPS`]). Unlike
    /// [`History::set_max_epochs`](super::History::set_max_epochs), which
    /// can forget at once, a cap below what is buffered is refused:
    /// bringing the filter forward is a prediction that could fail, which
    /// the next [`predict`](Self::predict) makes, with its errors.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidParameter`] for 0 or fewer than the inputs
    /// buffered; nothing changes.
    pub fn set_max_inputs(&mut self, max_inputs: usize) -> Result<(), Error> {
        if max_inputs == 0 || self.inputs.len() > max_inputs {
            return Err(Error::InvalidParameter {
                what: "horizon max_inputs",
                value: max_inputs as f64,
                expected: "at least 1 and at least the inputs already buffered",
            });
        }
        self.max_inputs = max_inputs;
        Ok(())
    }

    /// The present: the end of the latest input.
    pub fn now(&self) -> f64 {
        self.start + self.now
    }

    /// The filter's time: `lag` behind the present once enough inputs have
    /// arrived, and the oldest time a measurement can be fused at.
    pub fn horizon(&self) -> f64 {
        self.start + self.time
    }

    /// How far behind the present the filter runs, s.
    pub fn lag(&self) -> f64 {
        self.lag
    }

    /// Inputs buffered, not predicted yet.
    pub fn buffered(&self) -> usize {
        self.inputs.len()
    }

    /// Measurements waiting for the horizon.
    pub fn pending(&self) -> usize {
        self.queue.len()
    }

    /// Takes input `u` over the next `dt` seconds, and brings the filter up
    /// to `now - lag`: each input that ends by then (usually one, several
    /// when the intervals vary) is predicted, after the measurements of the
    /// step it starts from are fused, and each fusion's outcome goes to
    /// `fused` (with the measurement). A fusion that fails leaves the
    /// filter as it was and is reported, not returned: the measurement was
    /// taken when it arrived.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidTimeStep`] for a negative or non-finite `dt`, the
    /// model's [`Process::check_input`] error for a bad `u`; and, since the
    /// prediction that runs is of an input taken up to `lag` earlier, the
    /// error of that prediction when it fails (the filter itself has
    /// broken down: a non-finite covariance). Nothing changes on error (and
    /// `fused` is not called).
    pub fn predict(
        &mut self,
        u: &P::Input,
        dt: f64,
        mut fused: impl FnMut(&Z, Result<Fused, Error>),
    ) -> Result<(), Error> {
        check_dt(dt)?;
        self.process.check_input(u, dt)?;
        let end = self.now + dt;
        let same = same_time(self.start);
        let until = end - self.lag + same;
        // due: what the lag has passed, and past the count the oldest
        let by_time = self.inputs.iter().take_while(|(e, ..)| *e <= until).count() + usize::from(end <= until);
        let due = by_time.max((self.inputs.len() + 1).saturating_sub(self.max_inputs));
        // the queue fused up to the last due input's end
        let until = if by_time == due { until } else { self.inputs.get(due - 1).map_or(end, |(e, ..)| *e) + same };
        if due == 0 {
            self.inputs.push_back((end, u.clone(), dt));
            self.now = end;
            return Ok(());
        }
        // Advance a copy of the belief only when something could fail after
        // a change (a fusion before a prediction, or several predictions):
        // on the common path (one prediction, nothing to fuse) the filter's
        // own atomic predict is the whole step.
        let fusing = self.queue.front().is_some_and(|(t, _)| *t < until);
        // the whole filter (see History::update_all)
        let saved = (fusing || due > 1).then(|| self.filter.clone());
        let mut outcomes = std::mem::take(&mut self.outcomes);
        outcomes.clear();
        let mut time = self.time;
        let mut next = 0;
        for k in 0..due {
            let (step_end, step_u, step_dt) = match self.inputs.get(k) {
                Some((e, u, dt)) => (*e, u, *dt),
                None => (end, u, dt),
            };
            while next < self.queue.len() && self.queue[next].0 + same < step_end {
                outcomes.push(self.queue[next].1.fuse(&mut self.filter));
                next += 1;
            }
            if let Err(e) = self.filter.predict(&self.process, step_u, step_dt) {
                if let Some(saved) = saved {
                    self.filter = saved;
                }
                self.outcomes = outcomes;
                return Err(e);
            }
            time = step_end;
        }
        // commit
        self.inputs.push_back((end, u.clone(), dt));
        self.inputs.drain(..due);
        self.time = time;
        self.now = end;
        for ((_, z), outcome) in self.queue.drain(..next).zip(outcomes.drain(..)) {
            fused(&z, outcome);
        }
        self.outcomes = outcomes;
        Ok(())
    }

    /// Queues `z`, valid at time `t`, to be fused when the horizon reaches
    /// it.
    ///
    /// # Errors
    ///
    /// [`Error::OutOfWindow`] for a time before the horizon (later than the
    /// lag allows) or after the present, or not finite; the reading's
    /// [`Fuse::check`] error for a bad reading; nothing changes.
    pub fn update(&mut self, t: f64, z: Z) -> Result<(), Error> {
        self.update_all(t, [z])
    }

    /// Queues several readings valid at the same time `t`, in order; all or
    /// none.
    ///
    /// # Errors
    ///
    /// As [`Horizon::update`] for any of them; then none is queued.
    pub fn update_all<const N: usize>(&mut self, t: f64, zs: [Z; N]) -> Result<(), Error> {
        let same = same_time(self.start);
        let t_abs = t;
        let t = t - self.start;
        if !(t.is_finite() && t >= self.time - same && t <= self.now + same) {
            return Err(Error::OutOfWindow { time: t_abs, earliest: self.horizon(), latest: self.now() });
        }
        for z in &zs {
            z.check()?;
        }
        let at = self.queue.partition_point(|(q, _)| *q <= t);
        for (i, z) in zs.into_iter().enumerate() {
            self.queue.insert(at + i, (t, z));
        }
        Ok(())
    }

    /// The estimate at the present: a copy of the filter predicted through
    /// the buffered inputs, fusing the queued measurements at their steps
    /// (the filter a [`History`](super::History) would hold now, at the
    /// cost of `lag / dt` predictions). A fusion that fails is passed over,
    /// as [`Horizon::predict`] would (the filter is unchanged by it).
    ///
    /// # Errors
    ///
    /// The first error of a prediction.
    pub fn forecast(&self) -> Result<F, Error>
    where
        F: Clone,
    {
        let mut f = self.filter.clone();
        let (mut next, same) = (0, same_time(self.start));
        for (end, u, dt) in &self.inputs {
            while next < self.queue.len() && self.queue[next].0 + same < *end {
                // a failed fusion leaves `f` as it was: passed over
                let _ = self.queue[next].1.fuse(&mut f);
                next += 1;
            }
            f.predict(&self.process, u, *dt)?;
        }
        for (_, z) in self.queue.range(next..) {
            let _ = z.fuse(&mut f);
        }
        Ok(f)
    }
}
