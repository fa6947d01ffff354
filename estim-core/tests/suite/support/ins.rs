//! A 15-DOF strapdown inertial navigation model and a GPS position +
//! velocity fix: the framework's speed proof for derived Jacobians on a state
//! of realistic size, with hand-written analytic Jacobians to compare against.
//!
//! It lives with the test support because estim-core knows no model; the
//! integration tests reach it as `crate::support::ins` and the facade's bench
//! `benches/ins.rs` includes it with
//! `#[path = "../estim-core/tests/suite/support/ins.rs"] mod ins;`. (The drone
//! crate will have its own, richer 23-DOF model.)
//!
//! Conventions: the attitude `q` rotates body vectors into the navigation
//! frame (north-east-down, gravity `+g` along down); the tangent of `q` is the
//! core's right (body-frame) perturbation `q ⊞ δθ = q ⊗ Exp(δθ)`; every other
//! field is a plain vector with `x ⊞ δ = x + δ`.
//!
//! # References
//!
//! Solà, "Quaternion kinematics for the error-state Kalman filter" (2017):
//! nominal kinematics eq. 260, error-state Jacobian eqs. 269-270, the right
//! Jacobian of SO(3) eqs. 143-145.
#![allow(dead_code)]

use estim_core::{Cov, Measurement, Process, Real, Space, State};
use nalgebra::{Matrix3, SMatrix, UnitQuaternion, Vector3};

/// The strapdown state, 15 DOF.
#[derive(State, Clone, Copy, Debug)]
pub struct Nav<T> {
    /// Body to navigation (NED) rotation; 3 DOF, body-frame error.
    pub attitude: UnitQuaternion<T>,
    /// Velocity in the navigation frame, m/s.
    pub velocity: Vector3<T>,
    /// Position in the navigation frame (NED from a local origin), m.
    pub position: Vector3<T>,
    /// Gyro bias, rad/s.
    pub gyro_bias: Vector3<T>,
    /// Accelerometer bias, m/s².
    pub accel_bias: Vector3<T>,
}

/// Where each field's tangent block starts.
const ATT: usize = Nav::<f64>::ATTITUDE.start;
const VEL: usize = Nav::<f64>::VELOCITY.start;
const POS: usize = Nav::<f64>::POSITION.start;
const BG: usize = Nav::<f64>::GYRO_BIAS.start;
const BA: usize = Nav::<f64>::ACCEL_BIAS.start;

/// One IMU sample: body angular rate and specific force, held over the step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Imu {
    /// Gyro reading, rad/s, body frame.
    pub gyro: Vector3<f64>,
    /// Accelerometer reading (specific force), m/s², body frame.
    pub accel: Vector3<f64>,
}

/// Strapdown mechanisation over one IMU step (Solà 2017, eq. 260, in the
/// navigation frame without Earth rate):
///
/// ```text
/// ω = ω_m - b_g,  a = a_m - b_a,  aₙ = R(q) a + g
/// p' = p + v dt + ½ aₙ dt²,  v' = v + aₙ dt,  q' = q ⊗ Exp(ω dt),  b' = b
/// ```
#[derive(Clone, Debug)]
pub struct Strapdown {
    /// Gravity in the navigation frame, m/s² (`[0, 0, 9.81]` in NED).
    pub gravity: Vector3<f64>,
    /// Gyro white noise density, rad/s/√Hz.
    pub gyro_noise: f64,
    /// Accelerometer white noise density, m/s²/√Hz.
    pub accel_noise: f64,
    /// Gyro bias random walk, rad/s²/√Hz.
    pub gyro_bias_walk: f64,
    /// Accelerometer bias random walk, m/s³/√Hz.
    pub accel_bias_walk: f64,
}

impl Strapdown {
    /// A tactical-grade MEMS IMU in NED.
    pub fn new() -> Self {
        Self {
            gravity: Vector3::new(0.0, 0.0, 9.81),
            gyro_noise: 1e-3,
            accel_noise: 2e-2,
            gyro_bias_walk: 1e-5,
            accel_bias_walk: 1e-4,
        }
    }
}

/// `[v]×`, with `[v]× w = v × w`.
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// The right Jacobian of SO(3), `Exp(φ + δ) ≈ Exp(φ) Exp(J_r(φ) δ)`:
/// `J_r(φ) = I - (1 - cos θ)/θ² [φ]× + (θ - sin θ)/θ³ [φ]×²`, θ = |φ|
/// (Solà 2017, eq. 143), with its series below θ = 1e-4.
pub fn right_jacobian(phi: &Vector3<f64>) -> Matrix3<f64> {
    let theta2 = phi.norm_squared();
    let k = skew(phi);
    let (a, b) = if theta2 < 1e-8 {
        (0.5 - theta2 / 24.0, 1.0 / 6.0 - theta2 / 120.0)
    } else {
        let theta = theta2.sqrt();
        ((1.0 - theta.cos()) / theta2, (theta - theta.sin()) / (theta2 * theta))
    };
    Matrix3::identity() - k * a + k * k * b
}

impl Process for Strapdown {
    type State = Nav<f64>;
    type Input = Imu;

    fn predict<T: Real>(&self, x: &Nav<T>, u: &Imu, dt: f64) -> Nav<T> {
        let rate = Vector3::from_fn(|i, _| (-x.gyro_bias[i] + u.gyro[i]) * dt);
        let accel = Vector3::from_fn(|i, _| -x.accel_bias[i] + u.accel[i]);
        let a = x.attitude.transform_vector(&accel);
        let a = Vector3::from_fn(|i, _| a[i] + self.gravity[i]);
        let (h, h2) = (T::from(dt), T::from(0.5 * dt * dt));
        Nav {
            attitude: x.attitude.oplus(&rate),
            velocity: x.velocity + a * h,
            position: x.position + x.velocity * h + a * h2,
            gyro_bias: x.gyro_bias,
            accel_bias: x.accel_bias,
        }
    }

    /// White gyro and accelerometer noise and bias random walks integrated
    /// over the step: `σ_g² dt I` on the attitude, the continuous
    /// white-noise-acceleration block `σ_a² [dt³/3, dt²/2; dt²/2, dt]` on
    /// position and velocity (`R R ᵀ = I`, so the body-frame noise is
    /// isotropic in the navigation frame too), `σ_b² dt I` on each bias.
    fn noise(&self, _x: &Nav<f64>, _u: &Imu, dt: f64) -> Cov<Nav<f64>> {
        let mut q = SMatrix::<f64, 15, 15>::zeros();
        let (g, a) = (self.gyro_noise.powi(2), self.accel_noise.powi(2));
        for i in 0..3 {
            let (att, vel, pos) = (ATT + i, VEL + i, POS + i);
            q[(att, att)] = g * dt;
            q[(vel, vel)] = a * dt;
            q[(pos, pos)] = a * dt.powi(3) / 3.0;
            q[(pos, vel)] = a * dt.powi(2) / 2.0;
            q[(vel, pos)] = a * dt.powi(2) / 2.0;
            q[(BG + i, BG + i)] = self.gyro_bias_walk.powi(2) * dt;
            q[(BA + i, BA + i)] = self.accel_bias_walk.powi(2) * dt;
        }
        q
    }

    /// By hand, for the right perturbation (Solà 2017, eqs. 269-270, which
    /// are written for the same body-frame attitude error). With
    /// `R = R(q)`, `a = a_m - b_a`, `φ = (ω_m - b_g) dt`:
    ///
    /// - `R(q Exp(δθ)) (a - δb_a) ≈ R a - R [a]× δθ - R δb_a`, so
    ///   `∂v'/∂δθ = -R [a]× dt`, `∂v'/∂δb_a = -R dt`, and for `p'` the same
    ///   times `dt / 2`, plus `∂p'/∂δv = I dt`;
    /// - `Exp(φ)⁻¹ Exp(δθ) Exp(φ - δb_g dt) ≈ Exp(R(Exp φ)ᵀ δθ - J_r(φ) δb_g dt)`
    ///   (conjugation moves a rotation vector by the rotation, and the right
    ///   Jacobian linearises `Exp` of a sum), so `∂θ'/∂δθ = R(Exp φ)ᵀ` and
    ///   `∂θ'/∂δb_g = -J_r(φ) dt`: exact, where Solà's `-I dt` is its
    ///   first-order approximation;
    /// - the biases pass through: identity.
    fn jacobian(&self, x: &Nav<f64>, u: &Imu, dt: f64) -> Option<SMatrix<f64, 15, 15>> {
        let r = *x.attitude.to_rotation_matrix().matrix();
        let phi = (u.gyro - x.gyro_bias) * dt;
        let ra = r * skew(&(u.accel - x.accel_bias));
        let mut f = SMatrix::<f64, 15, 15>::identity();
        let e = UnitQuaternion::from_scaled_axis(phi).to_rotation_matrix();
        f.fixed_view_mut::<3, 3>(ATT, ATT).copy_from(&e.matrix().transpose());
        f.fixed_view_mut::<3, 3>(ATT, BG).copy_from(&(right_jacobian(&phi) * -dt));
        f.fixed_view_mut::<3, 3>(VEL, ATT).copy_from(&(ra * -dt));
        f.fixed_view_mut::<3, 3>(VEL, BA).copy_from(&(r * -dt));
        f.fixed_view_mut::<3, 3>(POS, ATT).copy_from(&(ra * (-0.5 * dt * dt)));
        f.fixed_view_mut::<3, 3>(POS, VEL).copy_from(&(Matrix3::identity() * dt));
        f.fixed_view_mut::<3, 3>(POS, BA).copy_from(&(r * (-0.5 * dt * dt)));
        Some(f)
    }
}

/// A GPS fix: antenna position and velocity in the navigation frame. 6 DOF.
#[derive(State, Clone, Copy, Debug, PartialEq)]
pub struct Fix<T> {
    /// Antenna position, m.
    pub position: Vector3<T>,
    /// Antenna velocity, m/s.
    pub velocity: Vector3<T>,
}

/// A GPS receiver whose antenna sits at lever arm `l` in the body frame:
///
/// `h_p = p + R l`, `h_v = v + R (ω × l)` with `ω = ω_m - b_g`, the latest
/// gyro reading corrected by the bias (the antenna's velocity includes the
/// rotation's lever-arm term).
#[derive(Clone, Debug)]
pub struct Gps {
    /// Antenna position in the body frame, m.
    pub lever_arm: Vector3<f64>,
    /// The latest gyro reading, rad/s.
    pub gyro: Vector3<f64>,
    /// Position noise, m (std per axis).
    pub position_std: f64,
    /// Velocity noise, m/s (std per axis).
    pub velocity_std: f64,
}

impl Gps {
    /// A receiver with its antenna 0.5 m forward and 0.2 m up.
    pub fn new(gyro: Vector3<f64>) -> Self {
        Self { lever_arm: Vector3::new(0.5, 0.0, -0.2), gyro, position_std: 1.5, velocity_std: 0.1 }
    }
}

impl Measurement<Nav<f64>> for Gps {
    type Output = Fix<f64>;

    fn measure<T: Real>(&self, x: &Nav<T>) -> Fix<T> {
        let l = self.lever_arm.map(T::from);
        let w = Vector3::from_fn(|i, _| -x.gyro_bias[i] + self.gyro[i]);
        Fix {
            position: x.position + x.attitude.transform_vector(&l),
            velocity: x.velocity + x.attitude.transform_vector(&w.cross(&l)),
        }
    }

    fn noise(&self, _x: &Nav<f64>) -> Cov<Fix<f64>> {
        let mut r = SMatrix::<f64, 6, 6>::zeros();
        for i in 0..3 {
            r[(i, i)] = self.position_std.powi(2);
            r[(i + 3, i + 3)] = self.velocity_std.powi(2);
        }
        r
    }

    /// `R(q Exp(δθ)) c ≈ R c - R [c]× δθ` for any body vector `c`, so
    /// `∂h_p/∂δθ = -R [l]×`, `∂h_v/∂δθ = -R [ω × l]×`; and
    /// `(ω - δb_g) × l = ω × l + l × δb_g`, so `∂h_v/∂δb_g = R [l]×`;
    /// identities on position and velocity.
    fn jacobian(&self, x: &Nav<f64>) -> Option<SMatrix<f64, 6, 15>> {
        let r = *x.attitude.to_rotation_matrix().matrix();
        let w = self.gyro - x.gyro_bias;
        let mut h = SMatrix::<f64, 6, 15>::zeros();
        h.fixed_view_mut::<3, 3>(0, ATT).copy_from(&(-r * skew(&self.lever_arm)));
        h.fixed_view_mut::<3, 3>(0, POS).copy_from(&Matrix3::identity());
        h.fixed_view_mut::<3, 3>(3, ATT).copy_from(&(-r * skew(&w.cross(&self.lever_arm))));
        h.fixed_view_mut::<3, 3>(3, VEL).copy_from(&Matrix3::identity());
        h.fixed_view_mut::<3, 3>(3, BG).copy_from(&(r * skew(&self.lever_arm)));
        Some(h)
    }
}

/// A state in flight: level-ish attitude, cruising, with small biases.
pub fn cruising() -> Nav<f64> {
    Nav {
        attitude: UnitQuaternion::from_euler_angles(0.05, -0.03, 1.2),
        velocity: Vector3::new(12.0, -3.0, 0.4),
        position: Vector3::new(120.0, -45.0, -30.0),
        gyro_bias: Vector3::new(2e-3, -1e-3, 5e-4),
        accel_bias: Vector3::new(0.02, -0.01, 0.05),
    }
}

/// An IMU sample in a gentle banked turn.
pub fn turning() -> Imu {
    Imu { gyro: Vector3::new(0.02, -0.01, 0.15), accel: Vector3::new(0.3, 1.8, -9.7) }
}

/// A prior covariance for [`cruising`]: 0.1 rad, 1 m/s, 5 m, small biases.
pub fn prior() -> SMatrix<f64, 15, 15> {
    let mut s = SMatrix::<f64, 15, 1>::zeros();
    for i in 0..3 {
        s[ATT + i] = 0.1;
        s[VEL + i] = 1.0;
        s[POS + i] = 5.0;
        s[BG + i] = 1e-2;
        s[BA + i] = 0.1;
    }
    SMatrix::<f64, 15, 15>::from_diagonal(&s.component_mul(&s))
}
