//! Range-only localisation with a ranger that needs calibrating: the pose
//! together with the ranger's scale and offset, moved by odometry and seen
//! through `range = scale · ‖b - p‖ + offset`.
//!
//! A time-of-flight radio ranger turns a measured delay into metres with an
//! assumed propagation speed and a fixed electronic delay; an error in the
//! first scales every range, an error in the second offsets it. Both are
//! observable from ranges to beacons at known, well-spread positions as the
//! distances change, so the filter estimates them alongside the pose.

use crate::odometry::{Odometry, OdometryNoise, odometry_covariance, odometry_jacobians, odometry_step};
use crate::unicycle::Pose;
use estim_core::{Cov, Error, Gate, Measurement, Process, Real, State};
use nalgebra::{Matrix1, Matrix1x5, Matrix5, Vector2};
use serde::{Deserialize, Serialize};

/// A planar pose with the range calibration: 5 DOF.
#[derive(State, Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RangingPose<T> {
    /// East (or map x), metres.
    pub x: T,
    /// North (or map y), metres.
    pub y: T,
    /// Heading from the x axis, counter-clockwise, radians.
    #[angle]
    pub heading: T,
    /// Range scale: 1 for a ranger that needs no calibration.
    pub range_scale: T,
    /// Range offset, metres.
    pub range_offset: T,
}

impl RangingPose<f64> {
    /// A pose with its range calibration.
    pub fn new(pose: Pose<f64>, range_scale: f64, range_offset: f64) -> Self {
        Self { x: pose.x, y: pose.y, heading: pose.heading, range_scale, range_offset }
    }

    /// The pose alone.
    pub fn pose(&self) -> Pose<f64> {
        Pose::new(self.x, self.y, self.heading)
    }
}

/// Odometry motion ([`OdometryMotion`](crate::OdometryMotion)'s step and
/// noise) for the pose; the calibration is constant up to a slow random walk
/// (temperature drift), `σ² dt` per step.
///
/// # Example
///
/// ```
/// use estim_core::Process;
/// use estim_robot::{Odometry, OdometryNoise, Pose, RangingOdometry, RangingPose};
/// let noise = OdometryNoise { distance_per_sqrt_m: 0.05, heading_per_sqrt_m: 0.01, heading_per_sqrt_rad: 0.05 };
/// let m = RangingOdometry::new(noise, 1e-4, 1e-3).unwrap();
/// let x0 = RangingPose::new(Pose::new(0.0, 0.0, 0.0), 1.07, 0.2);
/// let x = m.predict::<f64>(&x0, &Odometry { distance: 2.0, dheading: 0.0 }, 0.2);
/// assert!((x.x - 2.0).abs() < 1e-12 && (x.range_scale - 1.07).abs() < 1e-12);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RangingOdometry {
    noise: OdometryNoise,
    scale_walk: f64,
    offset_walk: f64,
}

impl RangingOdometry {
    /// Odometry motion with these error growth rates, the range scale
    /// drifting by `scale_walk` per √s and the offset by `offset_walk` m/√s.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidParameter`] for a negative or non-finite std.
    pub fn new(noise: OdometryNoise, scale_walk: f64, offset_walk: f64) -> Result<Self, Error> {
        crate::OdometryMotion::new(noise)?;
        for (what, value) in [("range scale walk", scale_walk), ("range offset walk", offset_walk)] {
            if !(value >= 0.0 && value.is_finite()) {
                return Err(Error::InvalidParameter { what, value, expected: "finite and not negative" });
            }
        }
        Ok(Self { noise, scale_walk, offset_walk })
    }
}

impl Process for RangingOdometry {
    type State = RangingPose<f64>;
    type Input = Odometry;

    fn predict<T: Real>(&self, x: &RangingPose<T>, u: &Odometry, _dt: f64) -> RangingPose<T> {
        let p = odometry_step(&Pose { x: x.x, y: x.y, heading: x.heading }, u);
        RangingPose { x: p.x, y: p.y, heading: p.heading, range_scale: x.range_scale, range_offset: x.range_offset }
    }

    fn noise(&self, x: &RangingPose<f64>, u: &Odometry, dt: f64) -> Cov<RangingPose<f64>> {
        let mut q = Matrix5::zeros();
        q.fixed_view_mut::<3, 3>(0, 0).copy_from(&odometry_covariance(&self.noise, &x.pose(), u));
        q[(3, 3)] = self.scale_walk * self.scale_walk * dt;
        q[(4, 4)] = self.offset_walk * self.offset_walk * dt;
        q
    }

    fn jacobian(&self, x: &RangingPose<f64>, u: &Odometry, _dt: f64) -> Option<Matrix5<f64>> {
        let mut f = Matrix5::identity();
        f.fixed_view_mut::<3, 3>(0, 0).copy_from(&odometry_jacobians(&x.pose(), u).0);
        Some(f)
    }
}

/// A beacon at a known position ranged by a ranger with a scale and an
/// offset: `h(x) = scale · ‖b - p‖ + offset`, noise std `std` metres.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CalibratedRangeBeacon {
    at: Vector2<f64>,
    std: f64,
    gate: Gate,
}

impl CalibratedRangeBeacon {
    /// A beacon at `at` ranged with noise std `std` (metres).
    ///
    /// # Errors
    ///
    /// [`Error::NonFinite`] for a non-finite position,
    /// [`Error::InvalidParameter`] for a negative or non-finite std.
    pub fn new(at: Vector2<f64>, std: f64) -> Result<Self, Error> {
        if !at.iter().all(|v| v.is_finite()) {
            return Err(Error::NonFinite { what: "beacon position" });
        }
        if !(std >= 0.0 && std.is_finite()) {
            return Err(Error::InvalidParameter { what: "range std", value: std, expected: "finite and not negative" });
        }
        Ok(Self { at, std, gate: Gate::Off })
    }

    /// The same beacon behind a gate.
    pub fn with_gate(mut self, gate: Gate) -> Self {
        self.gate = gate;
        self
    }

    /// Where the beacon is.
    pub fn position(&self) -> Vector2<f64> {
        self.at
    }
}

impl Measurement<RangingPose<f64>> for CalibratedRangeBeacon {
    type Output = f64;

    fn measure<T: Real>(&self, x: &RangingPose<T>) -> T {
        let dx = -x.x + self.at.x;
        let dy = -x.y + self.at.y;
        x.range_scale * (dx * dx + dy * dy).sqrt() + x.range_offset
    }

    fn noise(&self, _x: &RangingPose<f64>) -> Matrix1<f64> {
        Matrix1::new(self.std * self.std)
    }

    fn jacobian(&self, x: &RangingPose<f64>) -> Option<Matrix1x5<f64>> {
        let (dx, dy) = (self.at.x - x.x, self.at.y - x.y);
        let r = (dx * dx + dy * dy).sqrt();
        let s = x.range_scale;
        Some(Matrix1x5::new(-s * dx / r, -s * dy / r, 0.0, r, 1.0))
    }

    fn gate(&self) -> Gate {
        self.gate
    }
}
