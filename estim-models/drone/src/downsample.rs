//! IMU samples combined to a filter rate: the filter predicts at, say,
//! 100 Hz from a 400 Hz IMU, as PX4 EKF2 does (`EKF2_PREDICT_US`, 10 ms by
//! default), while the output predictor keeps the IMU's rate.
//!
//! The combined sample is the one whose single [`Strapdown`] step gives the
//! attitude and velocity change of the samples' own steps in turn:
//!
//! - **coning**: the delta angles compose as rotations,
//!   `A = Exp(Δθ₁) Exp(Δθ₂) ⋯ Exp(Δθₙ)`, and the combined delta angle is
//!   `Log(A)`. Summing the delta angles instead loses the non-commutative
//!   part, `½ Σ αₖ₋₁ × Δθₖ` to second order (`αₖ₋₁` the angle so far): the
//!   coning correction of Savage, *Strapdown inertial navigation integration
//!   algorithm design, part 1* (J. Guidance, Control, and Dynamics 21(1),
//!   1998), here kept whole rather than as its series;
//! - **sculling**: each delta velocity is rotated into the frame at the
//!   start of the interval by the attitude at its own mid-sample,
//!   `Σ A₍ₖ₋₁₎ Exp(Δθₖ / 2) Δvₖ`, which is where [`Strapdown`] rotates a
//!   single sample's; summing them unrotated loses the rotation–acceleration
//!   coupling (Savage's sculling term, part 1 §4). The sum is then expressed
//!   in the combined interval's mid frame, `Exp(-Log(A) / 2)`, because that
//!   is the frame the strapdown step rotates a delta velocity from.
//!
//! With the biases zero, the combined step's attitude and velocity are
//! those of the per-sample steps to rounding (a test checks it). What the
//! combined step does differently: the biases are removed as `b T` over
//! the whole interval (a difference of about half the interval's rotation
//! relative to `b T`, as in PX4; the samples are emitted early once they
//! have turned the body by [`MAX_ANGLE`], so it stays within 5 %),
//! the position is integrated by one trapezoid over the interval instead of
//! one per sample (exact while the acceleration is constant over it; the
//! difference grows with the jerk, `~ j T³ / 12`), and the covariance is
//! propagated once, with the noise of the whole interval (densities times
//! `T`: the same total).
//!
//! Readings: the samples not yet predicted are kept, so that a reading
//! among them splits them at the last sample's end at or before its time
//! (where the filter at every sample fuses it) without moving the periods'
//! grid ([`DownSampler::split`], [`Ins::set_filter_period`]). A reading
//! older than the filter's last step is fused at the start of the step it
//! falls in, up to a period early, as PX4 EKF2 fuses at its filter steps;
//! a sensor whose instants lie on the IMU's grid of periods (the simulator's
//! do) loses nothing. Cutting those steps too would need the raw samples
//! kept until the delayed horizon predicts them.
//!
//! [`Ins::set_filter_period`]: crate::Ins::set_filter_period
//!
//! [`Strapdown`]: crate::Strapdown

use crate::imu::Imu;
use estim_core::Error;
use estim_core::space::{exp_rotation, log_rotation};
use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Combines IMU samples to a filter period, with coning and sculling
/// corrections (see the [module](self) docs).
///
/// A period of `T` emits the combined sample once the samples span at
/// least `T` less half of the last sample's interval, so that the filter's
/// step is the whole number of samples nearest to `T` (PX4's rule): at
/// 400 Hz and 10 ms, every four samples; at 250 Hz, every two (8 ms, the
/// nearest to 10 ms of 8 and 12). A period of 0 emits every sample as it
/// came.
///
/// Cost: one quaternion exponential and product and one rotation per
/// sample, and the sample kept (a push onto a vector that keeps its
/// capacity); a logarithm per emitted sample; a split sums the samples
/// pending again.
///
/// ```
/// use estim_drone::{DownSampler, Imu};
/// use nalgebra::Vector3;
///
/// let mut down = DownSampler::new(0.01).unwrap();
/// let sample = Imu::from_rates(Vector3::new(0.0, 0.0, 1.0), Vector3::new(0.0, 0.0, -9.8), 0.0025);
/// let mut emitted = Vec::new();
/// for _ in 0..8 {
///     if let Some(combined) = down.push(&sample, 0.0025).unwrap() {
///         emitted.push(combined);
///     }
/// }
/// // 400 Hz into a 10 ms filter step: two steps of four samples each
/// assert_eq!(emitted.len(), 2);
/// let (imu, dt) = emitted[0];
/// assert!((dt - 0.01).abs() < 1e-15);
/// // a rotation about one axis: the delta angles simply add
/// assert!((imu.delta_angle.z - 0.01).abs() < 1e-15);
/// ```
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DownSampler {
    period: f64,
    /// The samples since the last emitted step, each with its interval:
    /// kept so that a reading inside them can split them at its time
    /// ([`DownSampler::split`]).
    samples: Vec<(Imu, f64)>,
    /// The time since the last step that completed a period, s: a step a
    /// reading split off does not move the periods' grid.
    #[serde(default)]
    phase: f64,
    /// Their combination so far (derived from them: not in a snapshot).
    #[serde(skip)]
    sum: Sum,
}

/// What taking a sample would do ([`DownSampler::completed_by`]).
pub(crate) enum Next {
    /// The sample completes a step: this one.
    Step(Imu, f64),
    /// The sample stays pending, the combination then this.
    Pending(Sum),
}

impl DownSampler {
    /// A down-sampler to `period` seconds (0: every sample).
    ///
    /// # Errors
    ///
    /// [`Error::InvalidParameter`] for a negative or non-finite period.
    pub fn new(period: f64) -> Result<Self, Error> {
        if !(period.is_finite() && period >= 0.0) {
            return Err(Error::InvalidParameter {
                what: "filter period",
                value: period,
                expected: "finite and >= 0 s",
            });
        }
        Ok(Self { period, ..Self::default() })
    }

    /// The period, s.
    pub fn period(&self) -> f64 {
        self.period
    }

    /// Sets the period (checked by [`DownSampler::new`]); the samples taken
    /// so far stay in the sum.
    pub(crate) fn set_period(&mut self, period: f64) {
        self.period = period;
    }

    /// The time the samples taken since the last emitted one span, s.
    pub fn pending(&self) -> f64 {
        self.sum.dt
    }

    /// How many samples were taken since the last emitted one.
    pub fn samples(&self) -> usize {
        self.samples.len()
    }

    /// Takes one sample of interval `dt`; returns the combined sample and
    /// its interval when the period is complete, or earlier, once the
    /// samples have turned the body by [`MAX_ANGLE`].
    ///
    /// # Errors
    ///
    /// [`Error::NonFinite`] for a non-finite sample and
    /// [`Error::InvalidTimeStep`] for a negative or non-finite `dt`; a
    /// sample to be combined with others (not one that is a step by
    /// itself) beyond what an IMU can read, more than [`MAX_SAMPLE_ANGLE`]
    /// rad or [`MAX_SAMPLE_VELOCITY`] m/s, is [`Error::InvalidParameter`]:
    /// taken into a sum, it would make every later step fail. The
    /// down-sampler is unchanged on error.
    pub fn push(&mut self, imu: &Imu, dt: f64) -> Result<Option<(Imu, f64)>, Error> {
        Ok(match self.completed_by(imu, dt)? {
            Next::Step(imu, step) => {
                self.stepped(dt);
                Some((imu, step))
            }
            Next::Pending(sum) => {
                self.keep(sum, imu, dt);
                None
            }
        })
    }

    /// Whether a sample of interval `dt` ends the current period.
    fn ends_period(&self, dt: f64) -> bool {
        // within a nanosecond: sums of the intervals may fall an ulp short of
        // a tie (250 Hz into 10 ms is one: two samples or three)
        self.phase + dt >= self.period - 0.5 * dt - 1e-9
    }

    /// The step [`DownSampler::completed_by`] gave for a sample of
    /// interval `dt` was taken: the samples start afresh, and so does the
    /// period if the step ended it.
    pub(crate) fn stepped(&mut self, dt: f64) {
        self.phase = if self.ends_period(dt) { 0.0 } else { self.phase + dt };
        self.clear();
    }

    /// What [`DownSampler::push`] would do, without taking the sample: the
    /// step it completes, or the combination it leaves pending (an
    /// [`Ins`](crate::Ins) takes it with [`DownSampler::stepped`] only once
    /// the step has been predicted, or with [`DownSampler::keep`]).
    ///
    /// # Errors
    ///
    /// As [`DownSampler::push`].
    pub(crate) fn completed_by(&self, imu: &Imu, dt: f64) -> Result<Next, Error> {
        Self::check(imu, dt)?;
        let turned = |q: &UnitQuaternion<f64>| q.imag().norm_squared() >= SIN_HALF_MAX_ANGLE * SIN_HALF_MAX_ANGLE;
        if self.samples.is_empty() && (self.ends_period(dt) || turned(&exp_rotation(&(imu.delta_angle * 0.5)))) {
            // a sample that is a whole step by itself, as it came (its
            // combination is itself, but the exponential and logarithm
            // would change it by rounding)
            return Ok(Next::Step(*imu, dt));
        }
        Self::check_combinable(imu)?;
        let mut sum = self.sum;
        sum.add(imu, dt);
        if self.ends_period(dt) || turned(&sum.rotation) {
            let (imu, step) = sum.combined();
            Ok(Next::Step(imu, step))
        } else {
            Ok(Next::Pending(sum))
        }
    }

    /// Takes `imu`, pending, with `sum` the combination
    /// [`DownSampler::completed_by`] gave for it.
    pub(crate) fn keep(&mut self, sum: Sum, imu: &Imu, dt: f64) {
        self.sum = sum;
        self.samples.push((*imu, dt));
        self.phase += dt;
    }

    /// Takes `imu` into the sum (checked as [`DownSampler::completed_by`]
    /// checks it).
    fn add(&mut self, imu: &Imu, dt: f64) {
        let mut sum = self.sum;
        sum.add(imu, dt);
        self.keep(sum, imu, dt);
    }

    /// The samples so far dropped (the period's phase kept).
    fn clear(&mut self) {
        self.samples.clear();
        self.sum = Sum::default();
    }

    /// The samples taken since the last emitted one, combined, and a fresh
    /// start (a new period); `None` when there are none.
    pub fn flush(&mut self) -> Option<(Imu, f64)> {
        if self.samples.is_empty() {
            return None;
        }
        let combined = self.combined();
        self.clear();
        self.phase = 0.0;
        Some(combined)
    }

    /// The leading samples that end within `until` seconds of the last
    /// emitted step, combined, the others kept; `None` when the first
    /// sample ends later. A reading valid `until` after the filter's last
    /// step is then fused where the filter at every sample would fuse it:
    /// at the last sample's end at or before its time. `tolerance`: how
    /// close (s) a sample's end to `until` counts as at it (a run's
    /// [`same_time`](estim_core::history::same_time)). The periods' grid
    /// stays where it was: the next step ends the current period.
    pub fn split(&mut self, until: f64, tolerance: f64) -> Option<(Imu, f64)> {
        let mut end = 0.0;
        let n = self.samples.iter().take_while(|(_, dt)| {
            end += dt;
            end <= until + tolerance
        });
        let n = n.count();
        if n == 0 {
            return None;
        }
        let phase = self.phase;
        // the running sum holds every pending sample: the head's and the
        // rest's are summed again apart
        let rest = self.samples.split_off(n);
        let head = std::mem::take(&mut self.samples);
        self.clear();
        for (imu, dt) in &head {
            self.add(imu, *dt);
        }
        let combined = self.combined();
        self.clear();
        for (imu, dt) in &rest {
            self.add(imu, *dt);
        }
        self.phase = phase;
        Some(combined)
    }

    /// The samples taken so far, combined (without starting afresh).
    pub fn combined(&self) -> (Imu, f64) {
        self.sum.combined()
    }

    /// A sample within what an IMU reads, to be summed with others.
    fn check_combinable(imu: &Imu) -> Result<(), Error> {
        for (what, v, most) in [
            ("IMU delta angle", imu.delta_angle.norm(), MAX_SAMPLE_ANGLE),
            ("IMU delta velocity", imu.delta_velocity.norm(), MAX_SAMPLE_VELOCITY),
        ] {
            if v > most {
                return Err(Error::InvalidParameter {
                    what,
                    value: v,
                    expected: "within what an IMU reads in a sample",
                });
            }
        }
        Ok(())
    }

    fn check(imu: &Imu, dt: f64) -> Result<(), Error> {
        if !(dt.is_finite() && dt >= 0.0) {
            return Err(Error::InvalidTimeStep { dt });
        }
        let finite = imu.delta_angle.iter().chain(imu.delta_velocity.iter()).all(|v| v.is_finite());
        if finite { Ok(()) } else { Err(Error::NonFinite { what: "IMU sample" }) }
    }
}

/// A running combination of samples (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Sum {
    /// `A`: the rotation from the body at the interval's start to the body
    /// now.
    rotation: UnitQuaternion<f64>,
    /// The delta velocities in the start frame.
    velocity: Vector3<f64>,
    /// The time, s.
    dt: f64,
}

impl Default for Sum {
    fn default() -> Self {
        Self { rotation: UnitQuaternion::identity(), velocity: Vector3::zeros(), dt: 0.0 }
    }
}

impl Sum {
    fn add(&mut self, imu: &Imu, dt: f64) {
        let half = exp_rotation(&(imu.delta_angle * 0.5));
        let mid = self.rotation * half;
        self.velocity += mid.transform_vector(&imu.delta_velocity);
        self.rotation = mid * half;
        // long intervals of many samples: keep the quaternion on the sphere
        self.rotation.renormalize_fast();
        self.dt += dt;
    }

    fn combined(&self) -> (Imu, f64) {
        let delta_angle = log_rotation(&self.rotation);
        // the start frame's sum seen from the mid frame Exp(φ/2), which the
        // strapdown step rotates it back from
        let delta_velocity = exp_rotation(&(delta_angle * 0.5)).inverse_transform_vector(&self.velocity);
        (Imu { delta_angle, delta_velocity }, self.dt)
    }
}

impl Default for DownSampler {
    /// Every sample as it came (a period of 0).
    fn default() -> Self {
        Self { period: 0.0, samples: Vec::new(), phase: 0.0, sum: Sum::default() }
    }
}

/// What a snapshot holds, checked before it becomes a [`DownSampler`].
#[derive(Deserialize)]
struct Snapshot {
    period: f64,
    samples: Vec<(Imu, f64)>,
    #[serde(default)]
    phase: f64,
}

impl<'de> Deserialize<'de> for DownSampler {
    /// The samples are checked as [`DownSampler::push`] checks a sample to
    /// be combined, and the sum rebuilt from them. (They may span more
    /// than the period: one set shorter than the samples pending takes
    /// effect at the next sample.)
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = Snapshot::deserialize(d)?;
        let mut out = DownSampler::new(s.period).map_err(serde::de::Error::custom)?;
        for (imu, dt) in &s.samples {
            Self::check(imu, *dt).and_then(|()| Self::check_combinable(imu)).map_err(serde::de::Error::custom)?;
            out.add(imu, *dt);
        }
        // the phase spans at least the samples pending
        if !(s.phase.is_finite() && s.phase >= out.sum.dt - 1e-9) {
            return Err(serde::de::Error::custom(format!("a down-sampler's snapshot with phase {} s", s.phase)));
        }
        out.phase = s.phase;
        Ok(out)
    }
}

/// The rotation after which the samples are emitted whatever the period,
/// rad. The biases are removed over the whole interval, `b T`, where the
/// samples' own steps remove `b dt` from each in its own frame: the two
/// differ by about half the interval's rotation, relative (a vehicle
/// turning at 10 rad/s turns 0.1 rad in PX4's 10 ms). At 0.1 rad that is
/// 5 % of one step's `b T`, and the filter steps faster only while the
/// vehicle turns faster than `MAX_ANGLE / period`.
pub const MAX_ANGLE: f64 = 0.1;
/// `sin(MAX_ANGLE / 2)`: a unit quaternion's vector part has this length at
/// `MAX_ANGLE` (`sin(0.05)`).
const SIN_HALF_MAX_ANGLE: f64 = 0.049_979_169_270_678_33;
/// The largest delta angle of a sample that is combined with others, rad:
/// 35 rad is a second at a 2000 deg/s gyro's full scale.
pub const MAX_SAMPLE_ANGLE: f64 = 1e3;
/// The largest delta velocity of a sample that is combined with others,
/// m/s: 2000 m/s is a second at a 200 g accelerometer's full scale.
pub const MAX_SAMPLE_VELOCITY: f64 = 1e6;
