//! Redundant IMUs: one INS lane per IMU, scored by its innovations, the
//! vehicle's output taken from the best lane with hysteresis.
//!
//! Every lane fuses the same aiding data with its own IMU. A lane whose IMU
//! has gone bad explains the aiding data worse: its innovation test ratios
//! grow. Each lane's score is its test ratios averaged over the last
//! `readings` readings (an exponential average); the primary lane changes
//! only when another lane's score has been lower by the factor `margin` for
//! `hold` seconds, so that healthy lanes with similar scores do not
//! chatter. This follows ArduPilot EKF3's lane switching (an error score
//! from the innovation test ratios; a lane replaces the primary when its
//! accumulated error relative to the primary's passes a threshold), with
//! the accumulation as a leaky average.
//!
//! A lane drifting in a direction its aiding sensors hardly see (a yaw
//! drift a magnetometer attributes to the field) shows only a modest rise:
//! the margin is relative, so a lane doing a third worse than the best is
//! enough, while healthy lanes' scores agree to a few percent.
//! A switch is reported with the jump it causes in the output (the reset
//! deltas a controller needs to avoid a transient).
//!
//! The lanes run on either fusion engine ([`Fusion`]): through a
//! [`History`] a reading is scored when it is
//! fused, at once; at PX4's delayed horizon it is scored when the lanes'
//! filters reach it, during a later [`Lanes::imu`] (every lane has the same
//! lag and the same readings, so they fuse each one in the same call).

use crate::imu::Imu;
use crate::imu::Strapdown;
use crate::ins::{Fix, Fusion, Ins, NavFilter};
use crate::state::NavState;
use estim_core::history::History;
use estim_core::{Error, Space};
use nalgebra::SVector;
use serde::{Deserialize, Serialize};

/// How lanes are scored and switched.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LaneConfig {
    /// How many readings the score averages over.
    pub readings: f64,
    /// How much lower another lane's score must be: the primary's score
    /// must exceed `(1 + margin)` times it.
    pub margin: f64,
    /// For how long, s.
    pub hold: f64,
    /// Test ratios are clipped here before scoring, so one wild innovation
    /// cannot decide a switch alone.
    pub clip: f64,
}

impl Default for LaneConfig {
    /// 100 readings (about a second of GPS, baro and magnetometer), a
    /// margin of a third, held for 1 s, ratios clipped at 5 (five times a
    /// gate's edge). Healthy lanes' scores agree within about 5 % in the
    /// simulated flights, a third is well outside that.
    fn default() -> Self {
        Self { readings: 100.0, margin: 1.0 / 3.0, hold: 1.0, clip: 5.0 }
    }
}

/// A change of primary lane.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Switch {
    /// When, s.
    pub time: f64,
    /// The lane left.
    pub from: usize,
    /// The lane taken.
    pub to: usize,
    /// The jump in the output, new lane ⊟ old lane, on the tangent space
    /// (`NavState::<f64>::name(&delta)` names its fields).
    pub delta: SVector<f64, 23>,
}

/// Several INS lanes and the choice between them.
///
/// A snapshot is checked when it is read back (the lanes at one time, one
/// score per lane, the primary and the candidate among them, the
/// configuration valid): a bad one is refused, not a panic later.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(
    bound(serialize = "E: Serialize", deserialize = "E: Deserialize<'de> + Fusion<F>, F: NavFilter"),
    try_from = "Snapshot<F, E>"
)]
pub struct Lanes<F: estim_core::Estimator<State = NavState<f64>>, E = History<F, Strapdown, Fix>> {
    lanes: Vec<Ins<F, E>>,
    scores: Vec<f64>,
    /// The first error of each lane that failed (it is then scored at the
    /// clip and never chosen). Not serialised: a restored set of lanes
    /// starts with every lane working.
    #[serde(skip)]
    failed: Vec<Option<Error>>,
    primary: usize,
    /// A lane better than the primary by the margin, and since when.
    better: Option<(usize, f64)>,
    switches: Vec<Switch>,
    config: LaneConfig,
    /// The test ratios of the readings each lane's last step fused, reused.
    #[serde(skip)]
    fused: Vec<Vec<f64>>,
}

/// What a [`Lanes`] snapshot holds, checked into one.
#[derive(Deserialize)]
#[serde(bound(deserialize = "E: Deserialize<'de> + Fusion<F>, F: NavFilter"))]
struct Snapshot<F: estim_core::Estimator<State = NavState<f64>>, E> {
    lanes: Vec<Ins<F, E>>,
    scores: Vec<f64>,
    primary: usize,
    better: Option<(usize, f64)>,
    switches: Vec<Switch>,
    config: LaneConfig,
}

impl<F: NavFilter, E: Fusion<F>> TryFrom<Snapshot<F, E>> for Lanes<F, E> {
    type Error = Error;
    fn try_from(s: Snapshot<F, E>) -> Result<Self, Error> {
        let n = s.lanes.len();
        if s.scores.len() != n {
            return Err(Error::Dimension { what: "lane scores", expected: n, found: s.scores.len() });
        }
        // a score is a running average of test ratios: finite, not negative
        if let Some(&bad) = s.scores.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
            return Err(Error::InvalidParameter {
                what: "lane score",
                value: bad,
                expected: "finite and not negative",
            });
        }
        if let Some((_, since)) = s.better
            && !since.is_finite()
        {
            return Err(Error::NonFinite { what: "time a better lane was first seen" });
        }
        for (what, lane) in [("primary lane", Some(s.primary)), ("better lane", s.better.map(|b| b.0))] {
            if let Some(lane) = lane
                && lane >= n
            {
                return Err(Error::InvalidParameter { what, value: lane as f64, expected: "a lane's index" });
            }
        }
        let mut lanes = Self::new(s.lanes, s.config)?;
        lanes.scores = s.scores;
        lanes.primary = s.primary;
        lanes.better = s.better;
        lanes.switches = s.switches;
        Ok(lanes)
    }
}

impl<F, E> Lanes<F, E>
where
    F: NavFilter,
    E: Fusion<F>,
{
    /// Lanes from INS instances (one per IMU); lane 0 starts as primary.
    ///
    /// # Errors
    ///
    /// [`Error::Dimension`] with no lanes, [`Error::InvalidParameter`] for
    /// a negative or non-finite parameter.
    pub fn new(lanes: Vec<Ins<F, E>>, config: LaneConfig) -> Result<Self, Error> {
        if lanes.is_empty() {
            return Err(Error::Dimension { what: "lanes", expected: 1, found: 0 });
        }
        for (what, v) in [
            ("readings", config.readings - 1.0),
            ("margin", config.margin),
            ("hold", config.hold),
            ("clip", config.clip),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::InvalidParameter { what, value: v, expected: "finite and >= 0 (readings >= 1)" });
            }
        }
        // the lanes must be at one time (and, at a horizon, one lag): a
        // reading is then fused by every lane in the same step, which is
        // how the horizon's scores line up
        let (now, at) = (lanes[0].now(), lanes[0].filter_time());
        if let Some(l) = lanes.iter().find(|l| (l.now() - now).abs() > 1e-9 || (l.filter_time() - at).abs() > 1e-9) {
            return Err(Error::InvalidParameter {
                what: "lane time",
                value: l.filter_time(),
                expected: "every lane at the same time and filter time",
            });
        }
        // and step their filters together: the same period, at the same
        // point of it
        let (period, pending) = (lanes[0].filter_period(), lanes[0].pending_samples());
        if let Some(l) = lanes.iter().find(|l| l.filter_period() != period || l.pending_samples() != pending) {
            return Err(Error::InvalidParameter {
                what: "lane filter period",
                value: l.filter_period(),
                expected: "every lane at the same filter period, with the same samples pending",
            });
        }
        let n = lanes.len();
        Ok(Self {
            lanes,
            scores: vec![0.0; n],
            failed: vec![None; n],
            primary: 0,
            better: None,
            switches: Vec::new(),
            config,
            fused: Vec::new(),
        })
    }

    /// The lanes.
    pub fn lanes(&self) -> &[Ins<F, E>] {
        &self.lanes
    }

    /// The primary lane's index.
    pub fn primary(&self) -> usize {
        self.primary
    }

    /// Each lane's score (lower is better).
    pub fn scores(&self) -> &[f64] {
        &self.scores
    }

    /// Every switch so far.
    pub fn switches(&self) -> &[Switch] {
        &self.switches
    }

    /// The vehicle's output: the primary lane's.
    pub fn output(&self) -> &NavState<f64> {
        self.lanes[self.primary].output()
    }

    /// The error that took each lane out, if one did.
    pub fn failures(&self) -> &[Option<Error>] {
        &self.failed
    }

    /// One sample per lane, in lane order, of interval `dt`.
    ///
    /// A lane whose step fails (its filter has broken down) is taken out of
    /// the choice and the others go on: that is what the redundancy is for.
    ///
    /// # Errors
    ///
    /// [`Error::Dimension`] unless there is one sample per lane,
    /// [`Error::NonFinite`] for a non-finite sample and
    /// [`Error::InvalidTimeStep`] for a bad `dt`, with nothing changed; and
    /// the last lane's error when every lane has failed.
    pub fn imu(&mut self, samples: &[Imu], dt: f64) -> Result<(), Error> {
        if samples.len() != self.lanes.len() {
            return Err(Error::Dimension { what: "IMU samples", expected: self.lanes.len(), found: samples.len() });
        }
        if !(dt.is_finite() && dt >= 0.0) {
            return Err(Error::InvalidTimeStep { dt });
        }
        if samples.iter().any(|s| s.delta_angle.iter().chain(s.delta_velocity.iter()).any(|v| !v.is_finite())) {
            return Err(Error::NonFinite { what: "IMU sample" });
        }
        // the test ratios of the readings each lane's step fused (at a
        // horizon; none through a history)
        let mut fused = std::mem::take(&mut self.fused);
        fused.resize_with(self.lanes.len(), Vec::new);
        fused.iter_mut().for_each(Vec::clear);
        for (i, s) in samples.iter().enumerate() {
            if self.is_failed(i) {
                continue;
            }
            let ratios = &mut fused[i];
            let step = self.lanes[i].imu_with(s, dt, |_, outcome| {
                ratios.push(outcome.as_ref().map_or(f64::INFINITY, |r| r.test_ratio));
            });
            if let Err(e) = step {
                self.mark_failed(i, e);
            }
        }
        let readings = fused.iter().map(Vec::len).max().unwrap_or(0);
        if readings > 0 {
            let now = self.lanes[self.primary].now();
            let mut ratios = vec![f64::INFINITY; self.lanes.len()];
            for k in 0..readings {
                for (r, lane) in ratios.iter_mut().zip(&fused) {
                    *r = lane.get(k).copied().unwrap_or(f64::INFINITY);
                }
                self.score(&ratios);
            }
            self.consider_switch(now);
        }
        self.fused = fused;
        self.after_failures()
    }

    /// Fuses `fix` (valid at `t`) into every working lane, scores them and
    /// switches if a lane has been better for long enough. Returns the
    /// number of lanes that accepted it: through a history; at a horizon
    /// the lanes only queue it (0 is returned), and it is fused and scored
    /// in a later [`Lanes::imu`].
    ///
    /// # Errors
    ///
    /// When the fix itself is refused (a time outside the window, a
    /// non-finite reading) by the primary lane, with nothing changed; and
    /// when every lane has failed.
    pub fn fuse(&mut self, t: f64, fix: Fix) -> Result<usize, Error> {
        // the primary first: an error there is the fix's fault, and nothing
        // has changed yet
        let order: Vec<usize> =
            std::iter::once(self.primary).chain((0..self.lanes.len()).filter(|&i| i != self.primary)).collect();
        let mut accepted = 0;
        let mut ratios = vec![self.config.clip; self.lanes.len()];
        let mut reported = false;
        for i in order {
            if self.is_failed(i) {
                continue;
            }
            match self.lanes[i].fuse(t, fix) {
                Ok(receipt) => {
                    if let Some(r) = E::report(&receipt) {
                        accepted += usize::from(r.accepted);
                        ratios[i] = r.test_ratio;
                        reported = true;
                    }
                }
                Err(e) if i == self.primary => return Err(e),
                Err(e) => self.mark_failed(i, e),
            }
        }
        if reported {
            let now = self.lanes[self.primary].now();
            self.score(&ratios);
            self.consider_switch(now);
        }
        self.after_failures()?;
        Ok(accepted)
    }

    /// One reading's test ratio per lane into the scores (a failed lane,
    /// or a ratio that is not finite, scores the clip).
    fn score(&mut self, ratios: &[f64]) {
        let alpha = 1.0 / self.config.readings;
        for (i, &ratio) in ratios.iter().enumerate() {
            let r =
                if ratio.is_finite() && !self.is_failed(i) { ratio.min(self.config.clip) } else { self.config.clip };
            self.scores[i] += alpha * (r - self.scores[i]);
        }
    }

    /// Leaves a failed primary at once, for the best working lane.
    fn after_failures(&mut self) -> Result<(), Error> {
        if !self.is_failed(self.primary) {
            return Ok(());
        }
        let working = (0..self.lanes.len())
            .filter(|&i| !self.is_failed(i))
            .min_by(|&a, &b| self.scores[a].total_cmp(&self.scores[b]));
        match working {
            Some(best) => {
                let now = self.lanes[best].now();
                self.switch_to(best, now);
                Ok(())
            }
            None => {
                Err(self.failed.get(self.primary).cloned().flatten().unwrap_or(Error::NonFinite { what: "every lane" }))
            }
        }
    }

    fn is_failed(&self, lane: usize) -> bool {
        self.failed.get(lane).is_some_and(Option::is_some)
    }

    fn mark_failed(&mut self, lane: usize, e: Error) {
        if self.failed.len() < self.lanes.len() {
            self.failed.resize(self.lanes.len(), None);
        }
        self.failed[lane] = Some(e);
    }

    fn switch_to(&mut self, lane: usize, now: f64) {
        let old = *self.lanes[self.primary].output();
        let new = *self.lanes[lane].output();
        let delta = new.ominus(&old);
        self.switches.push(Switch { time: now, from: self.primary, to: lane, delta });
        self.primary = lane;
        self.better = None;
    }

    fn consider_switch(&mut self, now: f64) {
        let (best, best_score) = self
            .scores
            .iter()
            .copied()
            .enumerate()
            .filter(|(i, _)| !self.is_failed(*i))
            .fold((self.primary, self.scores[self.primary]), |b, (i, s)| if s < b.1 { (i, s) } else { b });
        if best == self.primary || self.scores[self.primary] <= (1.0 + self.config.margin) * best_score {
            self.better = None;
            return;
        }
        match self.better {
            Some((lane, since)) if lane == best => {
                if now - since >= self.config.hold {
                    self.switch_to(best, now);
                }
            }
            _ => self.better = Some((best, now)),
        }
    }
}
