//! The unicycle: a planar pose driven by forward speed and turn rate.

use estim_core::{Cov, Error, Process, Real, State, check_covariance};
use nalgebra::{Matrix2, Matrix3, Matrix3x2};
use serde::{Deserialize, Serialize};

/// A planar pose: position in metres and heading in radians, wrapped to
/// [-pi, pi). 3 DOF.
#[derive(State, Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pose<T> {
    /// East (or map x), metres.
    pub x: T,
    /// North (or map y), metres.
    pub y: T,
    /// Heading from the x axis, counter-clockwise, radians.
    #[angle]
    pub heading: T,
}

impl Pose<f64> {
    /// A pose.
    pub fn new(x: f64, y: f64, heading: f64) -> Self {
        Pose { x, y, heading }
    }
}

/// The control of a unicycle: forward speed (m/s) and turn rate (rad/s).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Twist {
    /// Forward speed, m/s.
    pub v: f64,
    /// Turn rate, rad/s (counter-clockwise positive).
    pub w: f64,
}

/// How process noise enters the unicycle.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum UnicycleNoise {
    /// A fixed covariance per step on (x, y, heading).
    PerStep(Matrix3<f64>),
    /// Noise on the controls: speed and turn-rate standard deviations, mapped
    /// into the state through `G = ∂f/∂(v, w)` (Thrun, Burgard and Fox,
    /// *Probabilistic Robotics*, 2005, eq. 5.13 with the velocity model
    /// linearised the same way).
    Control {
        /// Speed noise std, m/s.
        speed: f64,
        /// Turn-rate noise std, rad/s.
        turn: f64,
    },
}

/// The unicycle motion model (Euler step):
/// `x += v dt cos θ, y += v dt sin θ, θ += w dt`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Unicycle {
    noise: UnicycleNoise,
}

impl Unicycle {
    /// A unicycle with a fixed process noise `q` per step.
    ///
    /// # Errors
    ///
    /// When `q` is not a covariance ([`check_covariance`]).
    pub fn with_step_noise(q: Matrix3<f64>) -> Result<Self, Error> {
        check_covariance("unicycle process noise Q", &q, true)?;
        Ok(Self { noise: UnicycleNoise::PerStep(q) })
    }

    /// A unicycle whose noise comes from its controls.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidParameter`] for a negative or non-finite std.
    pub fn with_control_noise(speed: f64, turn: f64) -> Result<Self, Error> {
        for (what, value) in [("speed noise std", speed), ("turn-rate noise std", turn)] {
            if !(value >= 0.0 && value.is_finite()) {
                return Err(Error::InvalidParameter { what, value, expected: "finite and not negative" });
            }
        }
        Ok(Self { noise: UnicycleNoise::Control { speed, turn } })
    }

    /// How the noise enters.
    pub fn noise_model(&self) -> UnicycleNoise {
        self.noise
    }
}

impl Process for Unicycle {
    type State = Pose<f64>;
    type Input = Twist;

    fn predict<T: Real>(&self, x: &Pose<T>, u: &Twist, dt: f64) -> Pose<T> {
        let (s, c) = x.heading.sin_cos();
        Pose { x: x.x + c * (u.v * dt), y: x.y + s * (u.v * dt), heading: x.heading + u.w * dt }
    }

    fn noise(&self, x: &Pose<f64>, _u: &Twist, dt: f64) -> Cov<Pose<f64>> {
        match self.noise {
            UnicycleNoise::PerStep(q) => q,
            UnicycleNoise::Control { speed, turn } => {
                let (s, c) = x.heading.sin_cos();
                let g = Matrix3x2::new(c * dt, 0.0, s * dt, 0.0, 0.0, dt);
                let m = Matrix2::new(speed * speed, 0.0, 0.0, turn * turn);
                g * m * g.transpose()
            }
        }
    }

    fn jacobian(&self, x: &Pose<f64>, u: &Twist, dt: f64) -> Option<Matrix3<f64>> {
        let (s, c) = x.heading.sin_cos();
        Some(Matrix3::new(1.0, 0.0, -s * u.v * dt, 0.0, 1.0, c * u.v * dt, 0.0, 0.0, 1.0))
    }
}
