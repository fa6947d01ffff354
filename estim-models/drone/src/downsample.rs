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
//! the whole interval (a second-order difference in `b × Δθ`, as in PX4),
//! the position is integrated by one trapezoid over the interval instead of
//! one per sample (exact while the acceleration is constant over it; the
//! difference grows with the jerk, `~ j T³ / 12`), and the covariance is
//! propagated once, with the noise of the whole interval (densities times
//! `T`: the same total).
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
/// sample; a logarithm per emitted sample.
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
    /// `A`: the rotation from the body at the interval's start to the body
    /// now.
    rotation: UnitQuaternion<f64>,
    /// The delta velocities so far, in the start frame.
    velocity: Vector3<f64>,
    /// The time so far, s.
    dt: f64,
    /// The samples so far.
    samples: usize,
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
        self.dt
    }

    /// How many samples were taken since the last emitted one.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// Takes one sample of interval `dt`; returns the combined sample and
    /// its interval when the period is complete.
    ///
    /// # Errors
    ///
    /// [`Error::NonFinite`] for a non-finite sample and
    /// [`Error::InvalidTimeStep`] for a negative or non-finite `dt`; the
    /// down-sampler is unchanged on error.
    pub fn push(&mut self, imu: &Imu, dt: f64) -> Result<Option<(Imu, f64)>, Error> {
        Self::check(imu, dt)?;
        if self.samples == 0 && dt >= self.period - 0.5 * dt - 1e-9 {
            // a sample that is a whole step by itself, as it came (its
            // combination is itself, but the exponential and logarithm
            // would change it by rounding)
            return Ok(Some((*imu, dt)));
        }
        self.add(imu, dt);
        // within a nanosecond: sums of the intervals may fall an ulp short of
        // a tie (250 Hz into 10 ms is one: two samples or three)
        if self.dt >= self.period - 0.5 * dt - 1e-9 { Ok(self.flush()) } else { Ok(None) }
    }

    /// The samples taken since the last emitted one, combined, and a fresh
    /// start; `None` when there are none.
    pub fn flush(&mut self) -> Option<(Imu, f64)> {
        if self.samples == 0 {
            return None;
        }
        let combined = self.combined();
        self.rotation = UnitQuaternion::identity();
        self.velocity = Vector3::zeros();
        self.dt = 0.0;
        self.samples = 0;
        Some(combined)
    }

    /// The samples taken so far, combined (without starting afresh).
    pub fn combined(&self) -> (Imu, f64) {
        let delta_angle = log_rotation(&self.rotation);
        // the start frame's sum seen from the mid frame Exp(φ/2), which the
        // strapdown step rotates it back from
        let delta_velocity = exp_rotation(&(delta_angle * 0.5)).inverse_transform_vector(&self.velocity);
        (Imu { delta_angle, delta_velocity }, self.dt)
    }

    fn check(imu: &Imu, dt: f64) -> Result<(), Error> {
        if !(dt.is_finite() && dt >= 0.0) {
            return Err(Error::InvalidTimeStep { dt });
        }
        let finite = imu.delta_angle.iter().chain(imu.delta_velocity.iter()).all(|v| v.is_finite());
        if finite { Ok(()) } else { Err(Error::NonFinite { what: "IMU sample" }) }
    }

    fn add(&mut self, imu: &Imu, dt: f64) {
        let half = exp_rotation(&(imu.delta_angle * 0.5));
        let mid = self.rotation * half;
        self.velocity += mid.transform_vector(&imu.delta_velocity);
        self.rotation = mid * half;
        // long intervals of many samples: keep the quaternion on the sphere
        self.rotation.renormalize_fast();
        self.dt += dt;
        self.samples += 1;
    }
}

impl Default for DownSampler {
    /// Every sample as it came (a period of 0).
    fn default() -> Self {
        Self { period: 0.0, rotation: UnitQuaternion::identity(), velocity: Vector3::zeros(), dt: 0.0, samples: 0 }
    }
}

/// What a snapshot holds, checked before it becomes a [`DownSampler`].
#[derive(Deserialize)]
struct Snapshot {
    period: f64,
    rotation: UnitQuaternion<f64>,
    velocity: Vector3<f64>,
    dt: f64,
    samples: usize,
}

impl<'de> Deserialize<'de> for DownSampler {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = Snapshot::deserialize(d)?;
        let mut out = DownSampler::new(s.period).map_err(serde::de::Error::custom)?;
        let q = s.rotation.as_ref();
        let finite = q.coords.iter().chain(s.velocity.iter()).all(|v| v.is_finite());
        if !(finite && (q.norm() - 1.0).abs() < 1e-6 && s.dt.is_finite() && s.dt >= 0.0) {
            return Err(serde::de::Error::custom("a down-sampler's snapshot with a non-finite or non-unit sum"));
        }
        #[allow(clippy::float_cmp)] // a fresh sum is exactly empty
        let empty = s.dt == 0.0 && s.velocity == Vector3::zeros() && q.imag() == Vector3::zeros();
        if s.samples == 0 && !empty {
            return Err(serde::de::Error::custom("a down-sampler's snapshot with a sum but no samples"));
        }
        out.rotation = s.rotation;
        out.velocity = s.velocity;
        out.dt = s.dt;
        out.samples = s.samples;
        Ok(out)
    }
}
