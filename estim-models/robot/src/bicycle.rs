//! The kinematic bicycle: a car-like vehicle driven by its speed and its
//! steering angle, as in Tim Bailey's EKF-SLAM simulator.

use crate::unicycle::Pose;
use estim_core::{Cov, Error, Process, Real};
use nalgebra::{Matrix2, Matrix3, Matrix3x2};
use serde::{Deserialize, Serialize};

/// The controls of a car-like vehicle: speed (m/s, at the rear axle) and
/// steering angle (radians, positive to the left).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Steer {
    /// Speed, m/s.
    pub speed: f64,
    /// Steering angle, radians.
    pub steering: f64,
}

/// The kinematic bicycle model (Euler step), the one of Bailey's
/// simulator (`vehicle_model.m`):
/// `x += V dt cos(θ + G)`, `y += V dt sin(θ + G)`, `θ += V dt sin(G) / L`,
/// `L` the wheelbase. Noise enters through the controls: speed and steering
/// standard deviations mapped by `G_u = ∂f/∂(V, G)`.
///
/// # References
///
/// Tim Bailey, *EKF-SLAM simulator* (2004, ACFR), `vehicle_model.m` and
/// `predict.m`.
///
/// ```
/// use estim_core::Process;
/// use estim_robot::{Bicycle, Pose, Steer};
/// let car = Bicycle::new(4.0, 0.3, 3f64.to_radians()).unwrap();
/// let x = car.predict::<f64>(&Pose::new(0.0, 0.0, 0.0), &Steer { speed: 3.0, steering: 0.0 }, 0.025);
/// assert!((x.x - 0.075).abs() < 1e-12 && x.heading.abs() < 1e-12);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Bicycle {
    wheelbase: f64,
    speed_std: f64,
    steering_std: f64,
}

impl Bicycle {
    /// A vehicle with this wheelbase (metres) and control noise (m/s, rad).
    ///
    /// # Errors
    ///
    /// [`Error::InvalidParameter`] for a wheelbase that is not finite and
    /// positive, or a noise that is negative or not finite.
    pub fn new(wheelbase: f64, speed_std: f64, steering_std: f64) -> Result<Self, Error> {
        if !(wheelbase > 0.0 && wheelbase.is_finite()) {
            return Err(Error::InvalidParameter {
                what: "wheelbase",
                value: wheelbase,
                expected: "finite and positive",
            });
        }
        for (what, value) in [("speed noise std", speed_std), ("steering noise std", steering_std)] {
            if !(value >= 0.0 && value.is_finite()) {
                return Err(Error::InvalidParameter { what, value, expected: "finite and not negative" });
            }
        }
        Ok(Self { wheelbase, speed_std, steering_std })
    }

    /// The wheelbase, metres.
    pub fn wheelbase(&self) -> f64 {
        self.wheelbase
    }

    /// The covariance of the controls, `diag(σ_V², σ_G²)`.
    pub fn control_covariance(&self) -> Matrix2<f64> {
        Matrix2::new(self.speed_std.powi(2), 0.0, 0.0, self.steering_std.powi(2))
    }
}

impl Process for Bicycle {
    type State = Pose<f64>;
    type Input = Steer;

    fn predict<T: Real>(&self, x: &Pose<T>, u: &Steer, dt: f64) -> Pose<T> {
        let (s, c) = (x.heading + u.steering).sin_cos();
        let step = u.speed * dt;
        Pose { x: x.x + c * step, y: x.y + s * step, heading: x.heading + step * u.steering.sin() / self.wheelbase }
    }

    fn noise(&self, x: &Pose<f64>, u: &Steer, dt: f64) -> Cov<Pose<f64>> {
        let (s, c) = (x.heading + u.steering).sin_cos();
        let v = u.speed * dt;
        let gu = Matrix3x2::new(
            dt * c,
            -v * s,
            dt * s,
            v * c,
            dt * u.steering.sin() / self.wheelbase,
            v * u.steering.cos() / self.wheelbase,
        );
        gu * self.control_covariance() * gu.transpose()
    }

    fn jacobian(&self, x: &Pose<f64>, u: &Steer, dt: f64) -> Option<Matrix3<f64>> {
        let (s, c) = (x.heading + u.steering).sin_cos();
        let v = u.speed * dt;
        Some(Matrix3::new(1.0, 0.0, -v * s, 0.0, 1.0, v * c, 0.0, 0.0, 1.0))
    }

    fn check_input(&self, u: &Steer, dt: f64) -> Result<(), Error> {
        if !(u.speed.is_finite() && u.steering.is_finite() && dt.is_finite()) {
            return Err(Error::NonFinite { what: "bicycle control" });
        }
        Ok(())
    }
}
