//! Strapdown prediction from IMU delta-angle and delta-velocity samples.

use crate::state::{GRAVITY, NavState};
use estim_core::space::exp_rotation;
use estim_core::{Cov, Process, Real};
use nalgebra::{Matrix3, SMatrix, SVector, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// One IMU sample, integrated over its interval `dt` (the `dt` given to
/// `predict`): PX4's `delta_angle` and `delta_velocity`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Imu {
    /// Integrated angular rate, rad, body frame.
    pub delta_angle: Vector3<f64>,
    /// Integrated specific force, m/s, body frame.
    pub delta_velocity: Vector3<f64>,
}

impl Imu {
    /// The sample of a gyro reading `rate` (rad/s) and accelerometer
    /// reading `accel` (m/s²) held over `dt`.
    pub fn from_rates(rate: Vector3<f64>, accel: Vector3<f64>, dt: f64) -> Self {
        Self { delta_angle: rate * dt, delta_velocity: accel * dt }
    }
}

/// Which slowly varying states may change. An inhibited group keeps its
/// value and gets no process noise; filters that should also keep it out of
/// updates freeze it with `Eskf::freeze` (PX4 inhibits the same groups when
/// they are not observable, e.g. magnetic states on the ground).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Learning {
    /// Gyro bias.
    pub gyro_bias: bool,
    /// Accelerometer bias.
    pub accel_bias: bool,
    /// Earth field and magnetometer bias.
    pub magnetic: bool,
    /// Wind.
    pub wind: bool,
}

impl Default for Learning {
    fn default() -> Self {
        Self { gyro_bias: true, accel_bias: true, magnetic: true, wind: true }
    }
}

/// The strapdown mechanisation in NED, driven by [`Imu`] samples:
///
/// - `δθ = Δθ - b_g dt`, `δv = Δv - b_a dt` (bias-corrected increments);
/// - `q⁺ = q Exp(δθ)`;
/// - `v⁺ = v + R(q Exp(δθ / 2)) δv + g dt`, the increment rotated at
///   mid-interval and gravity `g = (0, 0, 9.80665)` (NED, down);
/// - `p⁺ = p + (v + v⁺) dt / 2`;
/// - biases, fields and wind random walks.
///
/// Process noise from the sensors' data-sheet densities: gyro white noise
/// `σ_g` (rad/s/√Hz) gives `σ_g² dt` on the attitude, accelerometer white
/// noise `σ_a` (m/s²/√Hz) `σ_a² dt` on the velocity (isotropic, so the
/// same in NED as in the body), each random walk `σ² dt` on its states.
///
/// The analytic Jacobian (right perturbation, `R_h = R(Exp(δθ/2))`,
/// `R_m = R(q) R_h`, `J = J_r`):
///
/// | row \ column | `δθ` | `δv` | `δb_g` | `δb_a` |
/// | --- | --- | --- | --- | --- |
/// | `θ⁺` | `R(δθ)ᵀ` | | `-J(δθ) dt` | |
/// | `v⁺` | `-R_m [δv]× R_hᵀ` | `I` | `R_m [δv]× J(δθ/2) dt/2` | `-R_m dt` |
/// | `p⁺` | `dt/2` × the `v⁺` row | `dt I` | `dt/2` × the `v⁺` row | `dt/2` × the `v⁺` row |
///
/// and the identity for `p` and the remaining states.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Strapdown {
    /// Gyro white noise, rad/s/√Hz.
    pub gyro_noise: f64,
    /// Accelerometer white noise, m/s²/√Hz.
    pub accel_noise: f64,
    /// Gyro bias random walk, rad/s²/√Hz.
    pub gyro_bias_walk: f64,
    /// Accelerometer bias random walk, m/s³/√Hz.
    pub accel_bias_walk: f64,
    /// Earth field random walk, gauss/√s.
    pub mag_earth_walk: f64,
    /// Magnetometer bias random walk, gauss/√s.
    pub mag_bias_walk: f64,
    /// Wind random walk, m/s/√s.
    pub wind_walk: f64,
    /// Which slow states may change.
    pub learning: Learning,
}

impl Strapdown {
    /// PX4 EKF2's default noise parameters (`EKF2_GYR_NOISE` 0.015 rad/s,
    /// `EKF2_ACC_NOISE` 0.35 m/s², `EKF2_GYR_B_NOISE` 1e-3 rad/s²,
    /// `EKF2_ACC_B_NOISE` 3e-3 m/s³, `EKF2_MAG_E_NOISE` 1e-3 gauss/s,
    /// `EKF2_MAG_B_NOISE` 1e-4 gauss/s, `EKF2_WIND_NSD` 0.05 m/s²/√Hz), taken
    /// as densities.
    pub fn px4() -> Self {
        Self {
            gyro_noise: 0.015,
            accel_noise: 0.35,
            gyro_bias_walk: 1e-3,
            accel_bias_walk: 3e-3,
            mag_earth_walk: 1e-3,
            mag_bias_walk: 1e-4,
            wind_walk: 0.05,
            learning: Learning::default(),
        }
    }

    /// PX4 EKF2's default noise parameters as EKF2 itself applies them, for
    /// IMU samples `dt` apart. EKF2 takes each parameter as the deviation of
    /// the rate (or of a bias's change) over one IMU step: its covariance
    /// prediction adds `(σ dt)²` per step to the delta angle (`d_ang_var`
    /// in its `covariance.cpp`), `σ² dt²` in rate terms, not the `σ² dt` of
    /// a density. The densities that add the same per step are `σ √dt`:
    /// at 250 Hz (`dt` = 4 ms) `EKF2_GYR_NOISE` 0.015 rad/s is 9.5e-4
    /// rad/s/√Hz, `EKF2_ACC_NOISE` 0.35 m/s² is 0.022 m/s²/√Hz, 16 times
    /// less than [`Strapdown::px4`], which reads the parameters as
    /// densities. A non-positive or non-finite `dt` gives [`Strapdown::px4`].
    pub fn px4_per_step(dt: f64) -> Self {
        let d = Self::px4();
        if !(dt > 0.0 && dt.is_finite()) {
            return d;
        }
        let s = dt.sqrt();
        Self {
            gyro_noise: d.gyro_noise * s,
            accel_noise: d.accel_noise * s,
            gyro_bias_walk: d.gyro_bias_walk * s,
            accel_bias_walk: d.accel_bias_walk * s,
            mag_earth_walk: d.mag_earth_walk * s,
            mag_bias_walk: d.mag_bias_walk * s,
            wind_walk: d.wind_walk * s,
            learning: d.learning,
        }
    }

    /// The same with other learning flags.
    pub fn with_learning(self, learning: Learning) -> Self {
        Self { learning, ..self }
    }
}

/// `[v]×`.
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// The right Jacobian of SO(3) (estim-core's, re-exported).
pub use estim_core::space::right_jacobian;

fn rotation(phi: &Vector3<f64>) -> Matrix3<f64> {
    *UnitQuaternion::from_scaled_axis(*phi).to_rotation_matrix().matrix()
}

impl Process for Strapdown {
    type State = NavState<f64>;
    type Input = Imu;

    fn predict<T: Real>(&self, x: &NavState<T>, imu: &Imu, dt: f64) -> NavState<T> {
        // the biases times plain f64s: over jets a product by a constant
        // costs half of one by a constant jet
        let dang = Vector3::from_fn(|i, _| -(x.gyro_bias[i] * dt) + imu.delta_angle[i]);
        let dvel = Vector3::from_fn(|i, _| -(x.accel_bias[i] * dt) + imu.delta_velocity[i]);
        // q Exp(δθ) = (q Exp(δθ/2)) Exp(δθ/2): one exponential gives the
        // mid-interval attitude and the end one
        let half = exp_rotation(&dang.map(|v| v * 0.5));
        let mid = x.attitude * half;
        let mut velocity = x.velocity + mid.transform_vector(&dvel);
        velocity.z = velocity.z + GRAVITY * dt;
        let position = x.position + (x.velocity + velocity).map(|v| v * (0.5 * dt));
        NavState { attitude: mid * half, velocity, position, ..*x }
    }

    #[inline]
    fn noise(&self, _x: &NavState<f64>, _imu: &Imu, dt: f64) -> Cov<NavState<f64>> {
        let l = &self.learning;
        let on = |flag: bool, density: f64| if flag { density * density * dt } else { 0.0 };
        let blocks = [
            (NavState::<f64>::ATTITUDE, self.gyro_noise.powi(2) * dt),
            (NavState::<f64>::VELOCITY, self.accel_noise.powi(2) * dt),
            (NavState::<f64>::GYRO_BIAS, on(l.gyro_bias, self.gyro_bias_walk)),
            (NavState::<f64>::ACCEL_BIAS, on(l.accel_bias, self.accel_bias_walk)),
            (NavState::<f64>::MAG_EARTH, on(l.magnetic, self.mag_earth_walk)),
            (NavState::<f64>::MAG_BIAS, on(l.magnetic, self.mag_bias_walk)),
            (NavState::<f64>::WIND, on(l.wind, self.wind_walk)),
        ];
        let mut variances = SVector::<f64, 23>::zeros();
        for (range, variance) in blocks {
            for i in range {
                variances[i] = variance;
            }
        }
        estim_core::linalg::diagonal(&variances)
    }

    fn jacobian(&self, x: &NavState<f64>, imu: &Imu, dt: f64) -> Option<SMatrix<f64, 23, 23>> {
        Some(self.transition(x, imu, dt))
    }

    fn check_input(&self, imu: &Imu, _dt: f64) -> Result<(), estim_core::Error> {
        let finite = imu.delta_angle.iter().chain(imu.delta_velocity.iter()).all(|v| v.is_finite());
        if finite { Ok(()) } else { Err(estim_core::Error::NonFinite { what: "IMU sample" }) }
    }
}

impl Strapdown {
    /// The error-state transition `F` of one sample (the table above): what
    /// [`Process::jacobian`] returns.
    pub fn transition(&self, x: &NavState<f64>, imu: &Imu, dt: f64) -> SMatrix<f64, 23, 23> {
        let dang = imu.delta_angle - x.gyro_bias * dt;
        let dvel = imu.delta_velocity - x.accel_bias * dt;
        let half = rotation(&(dang * 0.5));
        let mid = x.attitude.to_rotation_matrix().matrix() * half;
        let (a, v, p, bg, ba) = (0, 3, 6, 9, 12);
        let mut f = estim_core::linalg::diagonal(&SVector::<f64, 23>::repeat(1.0));
        f.fixed_view_mut::<3, 3>(a, a).copy_from(&rotation(&dang).transpose());
        f.fixed_view_mut::<3, 3>(a, bg).copy_from(&(-right_jacobian(&dang) * dt));
        let dv_dtheta = -mid * skew(&dvel) * half.transpose();
        let dv_dbg = mid * skew(&dvel) * right_jacobian(&(dang * 0.5)) * (0.5 * dt);
        let dv_dba = -mid * dt;
        f.fixed_view_mut::<3, 3>(v, a).copy_from(&dv_dtheta);
        f.fixed_view_mut::<3, 3>(v, bg).copy_from(&dv_dbg);
        f.fixed_view_mut::<3, 3>(v, ba).copy_from(&dv_dba);
        f.fixed_view_mut::<3, 3>(p, a).copy_from(&(dv_dtheta * (0.5 * dt)));
        f.fixed_view_mut::<3, 3>(p, v).copy_from(&(Matrix3::identity() * dt));
        f.fixed_view_mut::<3, 3>(p, bg).copy_from(&(dv_dbg * (0.5 * dt)));
        f.fixed_view_mut::<3, 3>(p, ba).copy_from(&(dv_dba * (0.5 * dt)));
        f
    }
}
