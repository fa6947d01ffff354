//! The aiding sensors, each its own [`Measurement`] with its own noise and
//! gate. Their Jacobians are derived by the filter (the tests hold them to
//! finite differences).
//!
//! Defaults follow PX4 EKF2's parameters: noise `EKF2_GPS_P_NOISE` 0.5 m,
//! `EKF2_GPS_V_NOISE` 0.3 m/s, `EKF2_BARO_NOISE` 3.5 m, `EKF2_MAG_NOISE`
//! 0.05 gauss, `EKF2_HEAD_NOISE` 0.3 rad, `EKF2_EAS_NOISE` 1.4 m/s; gates of
//! 5 σ for GPS, baro and airspeed and 3 σ for the magnetometer (PX4's
//! innovation test ratio, `Gate::Sigma`).

use crate::state::NavState;
use estim_core::{Angle, Cov, Gate, Measurement, Real};
use nalgebra::{Matrix2, Matrix3, SMatrix, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// A diagonal 3×3 covariance from horizontal and vertical deviations.
fn horizontal_vertical(h: f64, v: f64) -> Matrix3<f64> {
    Matrix3::from_diagonal(&Vector3::new(h * h, h * h, v * v))
}

/// GPS position in NED, of an antenna `lever_arm` from the IMU (body frame):
/// `h = p + R(q) l`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GpsPosition {
    /// Antenna position in the body frame, m.
    pub lever_arm: Vector3<f64>,
    /// Horizontal noise, m.
    pub horizontal_std: f64,
    /// Vertical noise, m.
    pub vertical_std: f64,
    /// The gate.
    pub gate: Gate,
}

impl GpsPosition {
    /// PX4's defaults: 0.5 m (1.5 m vertically, PX4 scales it by 1.5 ×
    /// 2 for altitude), gate 5 σ, no lever arm.
    pub fn px4() -> Self {
        Self { lever_arm: Vector3::zeros(), horizontal_std: 0.5, vertical_std: 1.5, gate: Gate::Sigma { sigmas: 5.0 } }
    }
}

impl Measurement<NavState<f64>> for GpsPosition {
    type Output = Vector3<f64>;
    fn measure<T: Real>(&self, x: &NavState<T>) -> Vector3<T> {
        x.position + x.attitude.transform_vector(&self.lever_arm.map(T::from))
    }
    fn noise(&self, _x: &NavState<f64>) -> Cov<Vector3<f64>> {
        horizontal_vertical(self.horizontal_std, self.vertical_std)
    }
    fn gate(&self) -> Gate {
        self.gate
    }
}

/// GPS velocity in NED: `h = v` (the lever arm's rotational velocity is
/// left out: at 0.1 m and 1 rad/s it is 0.1 m/s, below the noise).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GpsVelocity {
    /// Horizontal noise, m/s.
    pub horizontal_std: f64,
    /// Vertical noise, m/s.
    pub vertical_std: f64,
    /// The gate.
    pub gate: Gate,
}

impl GpsVelocity {
    /// PX4's defaults: 0.3 m/s (0.45 m/s vertically), gate 5 σ.
    pub fn px4() -> Self {
        Self { horizontal_std: 0.3, vertical_std: 0.45, gate: Gate::Sigma { sigmas: 5.0 } }
    }
}

impl Measurement<NavState<f64>> for GpsVelocity {
    type Output = Vector3<f64>;
    fn measure<T: Real>(&self, x: &NavState<T>) -> Vector3<T> {
        x.velocity
    }
    fn noise(&self, _x: &NavState<f64>) -> Cov<Vector3<f64>> {
        horizontal_vertical(self.horizontal_std, self.vertical_std)
    }
    fn gate(&self) -> Gate {
        self.gate
    }
}

/// Barometric height above the origin: `h = -p_d`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Baro {
    /// Noise, m.
    pub std: f64,
    /// The gate.
    pub gate: Gate,
}

impl Baro {
    /// PX4's defaults: 3.5 m, gate 5 σ.
    pub fn px4() -> Self {
        Self { std: 3.5, gate: Gate::Sigma { sigmas: 5.0 } }
    }
}

impl Measurement<NavState<f64>> for Baro {
    type Output = f64;
    fn measure<T: Real>(&self, x: &NavState<T>) -> T {
        -x.position.z
    }
    fn noise(&self, _x: &NavState<f64>) -> Cov<f64> {
        nalgebra::Matrix1::new(self.std * self.std)
    }
    fn gate(&self) -> Gate {
        self.gate
    }
}

/// The 3-axis magnetometer: the earth field seen in the body, plus the
/// sensor's bias, `h = R(q)ᵀ m + b_m`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Magnetometer {
    /// Noise per axis, gauss.
    pub std: f64,
    /// The gate.
    pub gate: Gate,
}

impl Magnetometer {
    /// PX4's defaults: 0.05 gauss, gate 3 σ.
    pub fn px4() -> Self {
        Self { std: 0.05, gate: Gate::Sigma { sigmas: 3.0 } }
    }
}

impl Measurement<NavState<f64>> for Magnetometer {
    type Output = Vector3<f64>;
    fn measure<T: Real>(&self, x: &NavState<T>) -> Vector3<T> {
        x.attitude.inverse_transform_vector(&x.mag_earth) + x.mag_bias
    }
    fn noise(&self, _x: &NavState<f64>) -> Cov<Vector3<f64>> {
        Matrix3::identity() * (self.std * self.std)
    }
    fn gate(&self) -> Gate {
        self.gate
    }
}

/// Magnetic heading: the yaw of the attitude (ZYX Euler), an angle. The
/// reading is usually the heading of the magnetometer's field projected on
/// the horizontal ([`MagHeading::heading_of`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MagHeading {
    /// Noise, rad.
    pub std: f64,
    /// The gate.
    pub gate: Gate,
}

impl MagHeading {
    /// PX4's defaults: 0.3 rad, gate 3 σ (the magnetometer's).
    pub fn px4() -> Self {
        Self { std: 0.3, gate: Gate::Sigma { sigmas: 3.0 } }
    }

    /// The heading a body-frame field reading `mag` gives when levelled by
    /// the roll and pitch of `attitude`, east of north, with the local
    /// `declination` (rad, east positive) added.
    pub fn heading_of(attitude: &nalgebra::UnitQuaternion<f64>, mag: &Vector3<f64>, declination: f64) -> f64 {
        let (roll, pitch, _) = attitude.euler_angles();
        let level = nalgebra::UnitQuaternion::from_euler_angles(roll, pitch, 0.0);
        let m = level.transform_vector(mag);
        estim_core::wrap_angle(-m.y.atan2(m.x) + declination)
    }
}

impl Measurement<NavState<f64>> for MagHeading {
    type Output = Angle<f64>;
    fn measure<T: Real>(&self, x: &NavState<T>) -> Angle<T> {
        let q = x.attitude.quaternion();
        let (w, i, j, k) = (q.w, q.i, q.j, q.k);
        let two = T::from(2.0);
        let one = T::from(1.0);
        Angle(((w * k + i * j) * two).atan2(one - (j * j + k * k) * two))
    }
    fn noise(&self, _x: &NavState<f64>) -> Cov<Angle<f64>> {
        nalgebra::Matrix1::new(self.std * self.std)
    }
    fn gate(&self) -> Gate {
        self.gate
    }
}

/// True airspeed: the speed of the air past the body,
/// `h = |v - (w_n, w_e, 0)|` (the wind states make it informative).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Airspeed {
    /// Noise, m/s.
    pub std: f64,
    /// The gate.
    pub gate: Gate,
}

impl Airspeed {
    /// PX4's defaults: 1.4 m/s, gate 5 σ.
    pub fn px4() -> Self {
        Self { std: 1.4, gate: Gate::Sigma { sigmas: 5.0 } }
    }
}

impl Measurement<NavState<f64>> for Airspeed {
    type Output = f64;
    fn measure<T: Real>(&self, x: &NavState<T>) -> T {
        let air = Vector3::new(x.velocity.x - x.wind.x, x.velocity.y - x.wind.y, x.velocity.z);
        air.norm()
    }
    fn noise(&self, _x: &NavState<f64>) -> Cov<f64> {
        nalgebra::Matrix1::new(self.std * self.std)
    }
    fn gate(&self) -> Gate {
        self.gate
    }
}

/// A zero-velocity update for a vehicle known to be still (on the ground):
/// `h = v`, measured as zero.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ZeroVelocity {
    /// How still, m/s.
    pub std: f64,
}

impl Measurement<NavState<f64>> for ZeroVelocity {
    type Output = Vector3<f64>;
    fn measure<T: Real>(&self, x: &NavState<T>) -> Vector3<T> {
        x.velocity
    }
    fn noise(&self, _x: &NavState<f64>) -> Cov<Vector3<f64>> {
        Matrix3::identity() * (self.std * self.std)
    }
}

/// A zero-rotation update for a vehicle known to be still: the gyro's mean
/// reading over a stretch at rest is its bias, `h = b_g`, measured as that
/// mean (rad/s). PX4 EKF2's `ZeroGyroUpdate` fuses it every 0.2 s at rest
/// with the gyro noise `EKF2_GYR_NOISE` (0.015 rad/s) as its deviation.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ZeroRotation {
    /// Noise of the mean rate, rad/s.
    pub std: f64,
}

impl ZeroRotation {
    /// PX4's default: 0.015 rad/s.
    pub fn px4() -> Self {
        Self { std: 0.015 }
    }
}

impl Measurement<NavState<f64>> for ZeroRotation {
    type Output = Vector3<f64>;
    fn measure<T: Real>(&self, x: &NavState<T>) -> Vector3<T> {
        x.gyro_bias
    }
    fn noise(&self, _x: &NavState<f64>) -> Cov<Vector3<f64>> {
        Matrix3::identity() * (self.std * self.std)
    }
}

/// A loose horizontal position constraint for flight without position
/// aiding (PX4's "fake position", `EKF2_NOAID_NOISE` 10 m): `h = (p_n, p_e)`
/// measured at the last known position. It keeps the velocity from
/// drifting without bound, which keeps the tilt observable through the
/// accelerometer.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FakePosition {
    /// Noise, m.
    pub std: f64,
}

impl Measurement<NavState<f64>> for FakePosition {
    type Output = Vector2<f64>;
    fn measure<T: Real>(&self, x: &NavState<T>) -> Vector2<T> {
        Vector2::new(x.position.x, x.position.y)
    }
    fn noise(&self, _x: &NavState<f64>) -> Cov<Vector2<f64>> {
        Matrix2::identity() * (self.std * self.std)
    }
}

/// The non-holonomic constraint of a wheeled ground vehicle: its wheels
/// neither slip sideways nor leave the road, so the velocity in the body
/// frame has no lateral and no vertical part, `h = [(R(q)ᵀ v)_y,
/// (R(q)ᵀ v)_z]`, measured as zero (Dissanayake et al., "The aiding of a
/// low-cost strapdown inertial measurement unit using vehicle model
/// constraints for land vehicle applications", IEEE T-RA 17(5), 2001).
///
/// The noise stands for what breaks the constraint: sideslip in turns, the
/// body's rotation seen at an IMU ahead of or behind the rear axle,
/// suspension travel, a mounting misalignment. Those errors last for
/// seconds, so fusing the constraint at every IMU sample with its plain σ
/// would count them many times over: fuse it at a modest rate with σ
/// inflated by `√(τ / period)` for a correlation time `τ`
/// ([`NonHolonomic::fused_every`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct NonHolonomic {
    /// Lateral (body y) velocity noise, m/s.
    pub lateral_std: f64,
    /// Vertical (body z) velocity noise, m/s.
    pub vertical_std: f64,
    /// The gate.
    pub gate: Gate,
}

impl NonHolonomic {
    /// The constraint with errors of `lateral_std` and `vertical_std` (m/s)
    /// correlated over `tau` seconds, fused once every `period` seconds:
    /// each σ scaled by `√(τ / period)` (at least 1), so that the fusions in
    /// one correlation time carry the information of one.
    pub fn fused_every(lateral_std: f64, vertical_std: f64, tau: f64, period: f64) -> Self {
        let k = if period > 0.0 && tau > period { (tau / period).sqrt() } else { 1.0 };
        Self { lateral_std: lateral_std * k, vertical_std: vertical_std * k, gate: Gate::Sigma { sigmas: 5.0 } }
    }
}

impl Measurement<NavState<f64>> for NonHolonomic {
    type Output = Vector2<f64>;
    fn measure<T: Real>(&self, x: &NavState<T>) -> Vector2<T> {
        let body = x.attitude.inverse_transform_vector(&x.velocity);
        Vector2::new(body.y, body.z)
    }
    fn noise(&self, _x: &NavState<f64>) -> Cov<Vector2<f64>> {
        Matrix2::from_diagonal(&Vector2::new(self.lateral_std.powi(2), self.vertical_std.powi(2)))
    }
    /// With `b = R(q)ᵀ v` and `q ⊞ δθ = q Exp(δθ)`: `∂b/∂δθ = [b]×`,
    /// `∂b/∂v = R(q)ᵀ`; `H` is the y and z rows of `[[b]× | R(q)ᵀ | 0]`.
    fn jacobian(&self, x: &NavState<f64>) -> Option<SMatrix<f64, 2, 23>> {
        let b = x.attitude.inverse_transform_vector(&x.velocity);
        let rt = x.attitude.to_rotation_matrix().matrix().transpose();
        let full = crate::imu::skew(&b);
        let mut h = SMatrix::<f64, 2, 23>::zeros();
        h.fixed_view_mut::<2, 3>(0, 0).copy_from(&full.fixed_rows::<2>(1));
        h.fixed_view_mut::<2, 3>(0, 3).copy_from(&rt.fixed_rows::<2>(1));
        Some(h)
    }
    fn gate(&self) -> Gate {
        self.gate
    }
}
