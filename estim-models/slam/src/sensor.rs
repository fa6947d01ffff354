//! Range and bearing to a point landmark in the plane: the observation
//! model of planar EKF-SLAM and its inverse.

use estim_core::growing::{InverseJacobian, InverseMeasurement};
use estim_core::space::Joint;
use estim_core::{Cov, Error, Gate, Measurement, Real, wrap_angle};
use estim_robot::{Pose, RangeBearing};
use nalgebra::{Matrix2, Matrix2x3, SMatrix, Vector2};
use serde::{Deserialize, Serialize};

/// A planar point landmark, metres.
pub type Point = Vector2<f64>;

/// The joint space a planar sighting sees: the robot's pose (3) and one
/// landmark (2).
pub type PoseAndPoint = Joint<Pose<f64>, Point, 5>;

/// A range-bearing sensor at the robot's origin, pointing along its heading:
/// `h(x, l) = [‖l - p‖, wrap(atan2(l_y - y, l_x - x) - θ)]`, with noise
/// `R = diag(σ_r², σ_b²)`, and its inverse
/// `g(x, z) = p + r (cos(θ + b), sin(θ + b))` for a new landmark. The
/// Jacobians are derived by default (5 columns); [`analytic`](Self::analytic)
/// gives Bailey's closed forms instead (the tests hold the two together).
///
/// # References
///
/// Bailey, Nieto, Guivant, Stevens and Nebot, *Consistency of the EKF-SLAM
/// algorithm*, IROS 2006; Tim Bailey's EKF-SLAM simulator (2004),
/// `observe_model` and `add_one_z`.
///
/// ```
/// use estim_core::Measurement;
/// use estim_robot::Pose;
/// use estim_slam::{PoseAndPoint, RangeBearingSensor};
/// use nalgebra::Vector2;
/// let sensor = RangeBearingSensor::new(0.1, 1f64.to_radians()).unwrap();
/// let z = sensor.measure::<f64>(&PoseAndPoint::new(Pose::new(0.0, 0.0, 0.0), Vector2::new(3.0, 4.0)));
/// assert!((z.range - 5.0).abs() < 1e-12 && (z.bearing - (4f64).atan2(3.0)).abs() < 1e-12);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RangeBearingSensor {
    r: Matrix2<f64>,
    gate: Gate,
    analytic: bool,
}

impl RangeBearingSensor {
    /// A sensor with range and bearing standard deviations (metres, radians).
    ///
    /// # Errors
    ///
    /// [`Error::InvalidParameter`] unless both are finite and positive.
    pub fn new(range_std: f64, bearing_std: f64) -> Result<Self, Error> {
        for (what, value) in [("range std", range_std), ("bearing std", bearing_std)] {
            if !(value > 0.0 && value.is_finite()) {
                return Err(Error::InvalidParameter { what, value, expected: "finite and positive" });
            }
        }
        Ok(Self {
            r: Matrix2::new(range_std * range_std, 0.0, 0.0, bearing_std * bearing_std),
            gate: Gate::Off,
            analytic: false,
        })
    }

    /// The same sensor giving its Jacobians in closed form instead of
    /// deriving them.
    pub fn analytic(mut self) -> Self {
        self.analytic = true;
        self
    }

    /// The same sensor behind a gate on every update.
    pub fn with_gate(mut self, gate: Gate) -> Self {
        self.gate = gate;
        self
    }

    /// The noise covariance `R` on (range, bearing).
    pub fn noise_covariance(&self) -> Matrix2<f64> {
        self.r
    }
}

impl Measurement<PoseAndPoint> for RangeBearingSensor {
    type Output = RangeBearing<f64>;

    fn measure<T: Real>(&self, j: &Joint<Pose<T>, Vector2<T>, 5>) -> RangeBearing<T> {
        let dx = j.block.x - j.fixed.x;
        let dy = j.block.y - j.fixed.y;
        RangeBearing { range: (dx * dx + dy * dy).sqrt(), bearing: wrap_angle(dy.atan2(dx) - j.fixed.heading) }
    }

    fn noise(&self, _x: &PoseAndPoint) -> Cov<RangeBearing<f64>> {
        self.r
    }

    fn jacobian(&self, j: &PoseAndPoint) -> Option<SMatrix<f64, 2, 5>> {
        if !self.analytic {
            return None;
        }
        let (dx, dy) = (j.block.x - j.fixed.x, j.block.y - j.fixed.y);
        let q = dx * dx + dy * dy;
        let d = q.sqrt();
        #[rustfmt::skip]
        let h = SMatrix::<f64, 2, 5>::new(
            -dx / d, -dy / d, 0.0, dx / d, dy / d,
            dy / q, -dx / q, -1.0, -dy / q, dx / q,
        );
        Some(h)
    }

    fn gate(&self) -> Gate {
        self.gate
    }
}

impl InverseMeasurement<Pose<f64>, Point> for RangeBearingSensor {
    type Reading = RangeBearing<f64>;

    fn invert<T: Real>(&self, p: &Pose<T>, z: &RangeBearing<T>) -> Vector2<T> {
        let (s, c) = (p.heading + z.bearing).sin_cos();
        Vector2::new(p.x + z.range * c, p.y + z.range * s)
    }

    fn inverse_jacobian(
        &self,
        p: &Pose<f64>,
        z: &RangeBearing<f64>,
    ) -> Option<InverseJacobian<Pose<f64>, Point, RangeBearing<f64>>> {
        if !self.analytic {
            return None;
        }
        let (s, c) = (p.heading + z.bearing).sin_cos();
        let gf = Matrix2x3::new(1.0, 0.0, -z.range * s, 0.0, 1.0, z.range * c);
        let gz = Matrix2::new(c, -z.range * s, s, z.range * c);
        Some((gf, gz))
    }
}

/// A sensor that gives a landmark's position in the robot's frame (a tree
/// centre from a laser scan, a marker from a camera with depth):
/// `h(x, l) = R(θ)ᵀ (l - p)` with a full 2×2 noise covariance `R`, and its
/// inverse `g(x, z) = p + R(θ) z`. GTSAM's planar SLAM files give their
/// sightings this way (a vehicle-frame point and its covariance); range
/// and bearing ([`RangeBearingSensor`]) is the same geometry in polar
/// coordinates. No angle is wrapped and the model is smooth everywhere
/// (range and bearing is singular at the robot's own origin). Jacobians
/// are derived. A snapshot is checked on read-back as
/// [`new`](Self::new) checks.
///
/// ```
/// use estim_core::Measurement;
/// use estim_robot::Pose;
/// use estim_slam::{PointSensor, PoseAndPoint};
/// use nalgebra::{Matrix2, Vector2};
/// let sensor = PointSensor::new(Matrix2::identity() * 0.04).unwrap();
/// // a tree 3 m ahead of a robot at (1, 0) facing +y
/// let x = PoseAndPoint::new(Pose::new(1.0, 0.0, std::f64::consts::FRAC_PI_2), Vector2::new(1.0, 3.0));
/// let z = sensor.measure::<f64>(&x);
/// assert!((z - Vector2::new(3.0, 0.0)).norm() < 1e-12);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "PointSensorSnapshot")]
pub struct PointSensor {
    r: Matrix2<f64>,
    gate: Gate,
}

/// What a [`PointSensor`] snapshot holds, checked into one.
#[derive(Deserialize)]
struct PointSensorSnapshot {
    r: Matrix2<f64>,
    gate: Gate,
}

impl TryFrom<PointSensorSnapshot> for PointSensor {
    type Error = Error;
    fn try_from(s: PointSensorSnapshot) -> Result<Self, Error> {
        Ok(PointSensor::new(s.r)?.with_gate(s.gate))
    }
}

impl PointSensor {
    /// A sensor with noise covariance `r` on the robot-frame point.
    ///
    /// # Errors
    ///
    /// [`Error::NonFinite`] for a non-finite entry,
    /// [`Error::NotPositiveDefinite`] unless `r` is symmetric positive
    /// definite.
    pub fn new(r: Matrix2<f64>) -> Result<Self, Error> {
        if !r.iter().all(|v| v.is_finite()) {
            return Err(Error::NonFinite { what: "point sensor noise" });
        }
        if r[(0, 1)] != r[(1, 0)] || !(r[(0, 0)] > 0.0 && r.determinant() > 0.0) {
            return Err(Error::NotPositiveDefinite { what: "point sensor noise" });
        }
        Ok(Self { r, gate: Gate::Off })
    }

    /// The same sensor behind a gate on every update.
    pub fn with_gate(mut self, gate: Gate) -> Self {
        self.gate = gate;
        self
    }

    /// The noise covariance `R` on the robot-frame point.
    pub fn noise_covariance(&self) -> Matrix2<f64> {
        self.r
    }
}

impl Measurement<PoseAndPoint> for PointSensor {
    type Output = Vector2<f64>;

    fn measure<T: Real>(&self, j: &Joint<Pose<T>, Vector2<T>, 5>) -> Vector2<T> {
        let (dx, dy) = (j.block.x - j.fixed.x, j.block.y - j.fixed.y);
        let (s, c) = j.fixed.heading.sin_cos();
        Vector2::new(c * dx + s * dy, c * dy - s * dx)
    }

    fn noise(&self, _x: &PoseAndPoint) -> Cov<Vector2<f64>> {
        self.r
    }

    fn gate(&self) -> Gate {
        self.gate
    }
}

impl InverseMeasurement<Pose<f64>, Point> for PointSensor {
    type Reading = Vector2<f64>;

    fn invert<T: Real>(&self, p: &Pose<T>, z: &Vector2<T>) -> Vector2<T> {
        let (s, c) = p.heading.sin_cos();
        Vector2::new(p.x + c * z.x - s * z.y, p.y + s * z.x + c * z.y)
    }
}
