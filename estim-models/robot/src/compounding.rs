//! Motion given as a pose increment in the robot's own frame, with its
//! covariance: how a pose graph's odometry edges, scan matchers and visual
//! odometry report motion.

use crate::unicycle::Pose;
use estim_core::{Cov, Error, Process, Real, check_covariance};
use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};

/// A pose increment `(dx, dy, dθ)` measured in the frame of the pose it
/// starts from, with the covariance of its error (on `dx, dy, dθ`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Increment {
    /// Forward motion in the start frame, metres.
    pub dx: f64,
    /// Leftward motion in the start frame, metres.
    pub dy: f64,
    /// Heading change, radians.
    pub dtheta: f64,
    /// The covariance of `(dx, dy, dθ)`.
    pub covariance: Matrix3<f64>,
}

/// The pose compounded with an increment, `x ⊕ u` (Smith, Self and
/// Cheeseman, 1990): `p += R(θ) (dx, dy)`, `θ += dθ`, the increment's
/// covariance rotated into the world, `Q = J Σ Jᵀ` with
/// `J = ∂(x ⊕ u)/∂u = diag(R(θ), 1)`. The step's `dt` is not used.
///
/// # Example
///
/// ```
/// use estim_core::Process;
/// use estim_robot::{Compounding, Increment, Pose};
/// use nalgebra::Matrix3;
/// let u = Increment { dx: 1.0, dy: 0.0, dtheta: 0.1, covariance: Matrix3::identity() * 1e-4 };
/// let x = Compounding.predict::<f64>(&Pose::new(0.0, 0.0, std::f64::consts::FRAC_PI_2), &u, 0.0);
/// assert!(x.x.abs() < 1e-12 && (x.y - 1.0).abs() < 1e-12);
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Compounding;

impl Process for Compounding {
    type State = Pose<f64>;
    type Input = Increment;

    fn predict<T: Real>(&self, x: &Pose<T>, u: &Increment, _dt: f64) -> Pose<T> {
        let (s, c) = x.heading.sin_cos();
        Pose { x: x.x + c * u.dx - s * u.dy, y: x.y + s * u.dx + c * u.dy, heading: x.heading + u.dtheta }
    }

    fn noise(&self, x: &Pose<f64>, u: &Increment, _dt: f64) -> Cov<Pose<f64>> {
        let (s, c) = x.heading.sin_cos();
        let j = Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
        j * u.covariance * j.transpose()
    }

    fn jacobian(&self, x: &Pose<f64>, u: &Increment, _dt: f64) -> Option<Matrix3<f64>> {
        let (s, c) = x.heading.sin_cos();
        Some(Matrix3::new(1.0, 0.0, -s * u.dx - c * u.dy, 0.0, 1.0, c * u.dx - s * u.dy, 0.0, 0.0, 1.0))
    }

    /// The increment must be finite and its covariance a covariance
    /// (semi-definite allowed).
    fn check_input(&self, u: &Increment, _dt: f64) -> Result<(), Error> {
        if ![u.dx, u.dy, u.dtheta].iter().all(|v| v.is_finite()) {
            return Err(Error::NonFinite { what: "pose increment" });
        }
        check_covariance("pose increment covariance", &u.covariance, true)
    }
}
