//! The 23-DOF navigation state and its conventions.

use estim_core::State;
use nalgebra::{UnitQuaternion, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// Standard gravity, m/s².
pub const GRAVITY: f64 = 9.80665;

/// The navigation state of a vehicle, PX4 EKF2's 23 states on a manifold.
///
/// Frames: the navigation frame is **NED** (x north, y east, z down, metres
/// from the origin), the body frame FRD (x forward, y right, z down). The
/// attitude rotates body vectors into NED (`v_ned = q v_body`) and is
/// perturbed on the right, `q ⊞ δθ = q Exp(δθ)` with `δθ` in the body frame,
/// so the tangent space has 3 + 3 + 3 + 3 + 3 + 3 + 3 + 2 = 23 dimensions
/// (PX4 keeps 24 numbers with the quaternion's four).
#[derive(State, Clone, Copy, Debug, Serialize, Deserialize)]
#[serde(bound(serialize = "T: nalgebra::Scalar + Serialize", deserialize = "T: nalgebra::Scalar + Deserialize<'de>"))]
pub struct NavState<T> {
    /// Body (FRD) to NED.
    pub attitude: UnitQuaternion<T>,
    /// Velocity in NED, m/s.
    pub velocity: Vector3<T>,
    /// Position in NED from the origin, m.
    pub position: Vector3<T>,
    /// Gyro bias, rad/s, body frame (added to the true rate).
    pub gyro_bias: Vector3<T>,
    /// Accelerometer bias, m/s², body frame (added to the true specific force).
    pub accel_bias: Vector3<T>,
    /// The earth's magnetic field in NED, gauss.
    pub mag_earth: Vector3<T>,
    /// The magnetometer's bias (hard iron), gauss, body frame.
    pub mag_bias: Vector3<T>,
    /// Horizontal wind, north and east, m/s.
    pub wind: Vector2<T>,
}

impl NavState<f64> {
    /// At rest at the origin with attitude `attitude`, biases and wind zero,
    /// in the earth field `mag_earth`.
    pub fn at_rest(attitude: UnitQuaternion<f64>, mag_earth: Vector3<f64>) -> Self {
        Self {
            attitude,
            velocity: Vector3::zeros(),
            position: Vector3::zeros(),
            gyro_bias: Vector3::zeros(),
            accel_bias: Vector3::zeros(),
            mag_earth,
            mag_bias: Vector3::zeros(),
            wind: Vector2::zeros(),
        }
    }
}

// by hand: the derive would ask only `T: PartialEq`, and a quaternion's
// equality needs nalgebra's scalar bound
impl<T: nalgebra::Scalar + PartialEq + std::ops::Neg<Output = T>> PartialEq for NavState<T> {
    fn eq(&self, o: &Self) -> bool {
        self.attitude == o.attitude
            && self.velocity == o.velocity
            && self.position == o.position
            && self.gyro_bias == o.gyro_bias
            && self.accel_bias == o.accel_bias
            && self.mag_earth == o.mag_earth
            && self.mag_bias == o.mag_bias
            && self.wind == o.wind
    }
}
