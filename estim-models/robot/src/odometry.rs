//! Motion driven by wheel odometry: the distance travelled and the heading
//! change over each step, as a robot's encoders report them.

use crate::unicycle::Pose;
use estim_core::{Cov, Error, Process, Real};
use nalgebra::{Matrix2, Matrix3, Matrix3x2};
use serde::{Deserialize, Serialize};

/// One odometry increment: the distance travelled (metres, negative when
/// reversing) and the heading change (radians, counter-clockwise) since the
/// last one.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Odometry {
    /// Distance travelled, metres.
    pub distance: f64,
    /// Heading change, radians.
    pub dheading: f64,
}

impl Odometry {
    /// The share `fraction` (0 to 1) of this increment, for a step that ends
    /// part-way through it (a range read between two odometry samples). The
    /// motion is taken as uniform over the increment.
    pub fn part(&self, fraction: f64) -> Self {
        Self { distance: self.distance * fraction, dheading: self.dheading * fraction }
    }
}

/// How odometry's errors grow: each a variance per metre travelled or per
/// radian turned, so that they accumulate as a random walk along the path
/// (a robot standing still gains no uncertainty).
///
/// # References
///
/// Thrun, Burgard and Fox, *Probabilistic Robotics* (2005), 5.4: the
/// odometry motion model, whose error variances grow with the translation
/// and rotation of each step.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct OdometryNoise {
    /// Distance error std per √metre travelled (m/√m).
    pub distance_per_sqrt_m: f64,
    /// Heading error std per √metre travelled (rad/√m): wheel slip, uneven
    /// wheel radii.
    pub heading_per_sqrt_m: f64,
    /// Heading error std per √radian turned (rad/√rad).
    pub heading_per_sqrt_rad: f64,
}

impl OdometryNoise {
    /// Checks every std is finite and not negative.
    fn check(&self) -> Result<(), Error> {
        for (what, value) in [
            ("odometry distance noise", self.distance_per_sqrt_m),
            ("odometry heading noise per metre", self.heading_per_sqrt_m),
            ("odometry heading noise per radian", self.heading_per_sqrt_rad),
        ] {
            if !(value >= 0.0 && value.is_finite()) {
                return Err(Error::InvalidParameter { what, value, expected: "finite and not negative" });
            }
        }
        Ok(())
    }

    /// The variances of (distance, heading change) for one increment.
    pub fn variances(&self, u: &Odometry) -> (f64, f64) {
        let (d, w) = (u.distance.abs(), u.dheading.abs());
        (
            self.distance_per_sqrt_m.powi(2) * d,
            self.heading_per_sqrt_m.powi(2) * d + self.heading_per_sqrt_rad.powi(2) * w,
        )
    }
}

/// The pose moved by an odometry increment along its mid-step heading
/// (second order in the turn):
/// `x += d cos(θ + δθ/2)`, `y += d sin(θ + δθ/2)`, `θ += δθ`.
pub fn odometry_step<T: Real>(x: &Pose<T>, u: &Odometry) -> Pose<T> {
    let (s, c) = (x.heading + u.dheading / 2.0).sin_cos();
    Pose { x: x.x + c * u.distance, y: x.y + s * u.distance, heading: x.heading + u.dheading }
}

/// `∂ step / ∂ (x, y, θ)` and `∂ step / ∂ (d, δθ)` of [`odometry_step`].
pub(crate) fn odometry_jacobians(x: &Pose<f64>, u: &Odometry) -> (Matrix3<f64>, Matrix3x2<f64>) {
    let (s, c) = (x.heading + u.dheading / 2.0).sin_cos();
    let d = u.distance;
    let f = Matrix3::new(1.0, 0.0, -s * d, 0.0, 1.0, c * d, 0.0, 0.0, 1.0);
    let g = Matrix3x2::new(c, -s * d / 2.0, s, c * d / 2.0, 0.0, 1.0);
    (f, g)
}

/// A planar pose moved by wheel odometry ([`odometry_step`]), its noise
/// mapped from the increments through `G = ∂ step / ∂ (d, δθ)`. The step's
/// `dt` is not used: the increment carries the motion.
///
/// # Example
///
/// ```
/// use estim_core::Process;
/// use estim_robot::{Odometry, OdometryMotion, OdometryNoise, Pose};
/// let m = OdometryMotion::new(OdometryNoise { distance_per_sqrt_m: 0.05, heading_per_sqrt_m: 0.01, heading_per_sqrt_rad: 0.05 }).unwrap();
/// let x = m.predict::<f64>(&Pose::new(0.0, 0.0, 0.0), &Odometry { distance: 1.0, dheading: 0.0 }, 0.2);
/// assert!((x.x - 1.0).abs() < 1e-12);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct OdometryMotion {
    noise: OdometryNoise,
}

impl OdometryMotion {
    /// Odometry motion with these error growth rates.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidParameter`] for a negative or non-finite std.
    pub fn new(noise: OdometryNoise) -> Result<Self, Error> {
        noise.check()?;
        Ok(Self { noise })
    }

    /// The error growth rates.
    pub fn noise_model(&self) -> OdometryNoise {
        self.noise
    }
}

/// `G diag(σ_d², σ_θ²) Gᵀ` for one increment.
pub(crate) fn odometry_covariance(noise: &OdometryNoise, x: &Pose<f64>, u: &Odometry) -> Matrix3<f64> {
    let (_, g) = odometry_jacobians(x, u);
    let (vd, vh) = noise.variances(u);
    g * Matrix2::new(vd, 0.0, 0.0, vh) * g.transpose()
}

impl Process for OdometryMotion {
    type State = Pose<f64>;
    type Input = Odometry;

    fn predict<T: Real>(&self, x: &Pose<T>, u: &Odometry, _dt: f64) -> Pose<T> {
        odometry_step(x, u)
    }

    fn noise(&self, x: &Pose<f64>, u: &Odometry, _dt: f64) -> Cov<Pose<f64>> {
        odometry_covariance(&self.noise, x, u)
    }

    fn jacobian(&self, x: &Pose<f64>, u: &Odometry, _dt: f64) -> Option<Matrix3<f64>> {
        Some(odometry_jacobians(x, u).0)
    }
}
