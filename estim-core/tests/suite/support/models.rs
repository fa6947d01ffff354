//! Nonlinear models shared by the integration tests, each with a hand-written
//! analytic Jacobian (derived on paper, stated next to it) so that the tests
//! can hold the autodiff Jacobian, the analytic one and central finite
//! differences against each other.
//!
//! Every test module uses a different subset, hence the `dead_code`
//! allowance.
#![allow(dead_code)]

use estim_core::{Angle, Cov, Measurement, Process, Real, Space, wrap_angle};
use nalgebra::{Matrix1, Matrix2, Matrix2x1, Matrix3, UnitQuaternion, Vector2, Vector3};

/// A damped, driven pendulum `[θ, ω]`, one explicit Euler step of
/// `θ̇ = ω`, `ω̇ = -(g/L) sin θ - b ω + u`:
///
/// `θ' = θ + ω dt`, `ω' = ω + (-(g/L) sin θ - b ω + u) dt`.
#[derive(Clone, Debug)]
pub struct Pendulum {
    /// `g / L` in 1/s².
    pub g_over_l: f64,
    /// Viscous damping `b` in 1/s.
    pub damping: f64,
    /// Spectral density of the white angular-acceleration noise.
    pub accel_psd: f64,
}

impl Pendulum {
    pub fn new() -> Self {
        Self { g_over_l: 9.81, damping: 0.3, accel_psd: 0.05 }
    }
}

impl Process for Pendulum {
    type State = Vector2<f64>;
    type Input = f64;

    fn predict<T: Real>(&self, x: &Vector2<T>, u: &f64, dt: f64) -> Vector2<T> {
        let (theta, omega) = (x[0], x[1]);
        let accel = -theta.sin() * self.g_over_l - omega * self.damping + *u;
        Vector2::new(theta + omega * dt, omega + accel * dt)
    }

    /// White acceleration noise integrated over the step (the continuous
    /// white-noise-acceleration model, Bar-Shalom et al. 2001, eq. 6.2.2-12).
    fn noise(&self, _x: &Vector2<f64>, _u: &f64, dt: f64) -> Cov<Vector2<f64>> {
        Matrix2::new(dt.powi(3) / 3.0, dt.powi(2) / 2.0, dt.powi(2) / 2.0, dt) * self.accel_psd
    }

    /// `∂θ'/∂θ = 1`, `∂θ'/∂ω = dt`, `∂ω'/∂θ = -(g/L) cos θ dt`,
    /// `∂ω'/∂ω = 1 - b dt`.
    fn jacobian(&self, x: &Vector2<f64>, _u: &f64, dt: f64) -> Option<Matrix2<f64>> {
        Some(Matrix2::new(1.0, dt, -self.g_over_l * x[0].cos() * dt, 1.0 - self.damping * dt))
    }
}

/// The bob's horizontal position and velocity, `z = [L sin θ, L ω cos θ]`.
#[derive(Clone, Debug)]
pub struct BobSensor {
    pub length: f64,
    pub position_std: f64,
    pub velocity_std: f64,
}

impl BobSensor {
    pub fn new() -> Self {
        Self { length: 1.5, position_std: 0.05, velocity_std: 0.2 }
    }
}

impl Measurement<Vector2<f64>> for BobSensor {
    type Output = Vector2<f64>;

    fn measure<T: Real>(&self, x: &Vector2<T>) -> Vector2<T> {
        let (s, c) = x[0].sin_cos();
        Vector2::new(s * self.length, x[1] * c * self.length)
    }

    fn noise(&self, _x: &Vector2<f64>) -> Cov<Vector2<f64>> {
        Matrix2::from_diagonal(&Vector2::new(self.position_std.powi(2), self.velocity_std.powi(2)))
    }

    /// `∂(L sin θ)/∂θ = L cos θ`, `∂(L ω cos θ)/∂θ = -L ω sin θ`,
    /// `∂(L ω cos θ)/∂ω = L cos θ`.
    fn jacobian(&self, x: &Vector2<f64>) -> Option<Matrix2<f64>> {
        let (s, c) = x[0].sin_cos();
        let l = self.length;
        Some(Matrix2::new(l * c, 0.0, -l * x[1] * s, l * c))
    }
}

/// The skew-symmetric matrix `[v]×` with `[v]× w = v × w`.
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Attitude driven by a gyro: `q' = q ⊗ Exp(ω dt)`, body rate `ω` as input.
///
/// Analytic Jacobian for the right perturbation `q ⊞ δ = q ⊗ Exp(δ)` of
/// `space/rotation.rs`. With `E = Exp(ω dt)`:
///
/// `f(q ⊞ δ) ⊟ f(q) = Log((q E)⁻¹ q Exp(δ) E) = Log(E⁻¹ Exp(δ) E)`,
///
/// and conjugation moves a rotation vector by the rotation matrix,
/// `E⁻¹ Exp(δ) E = Exp(R(E⁻¹) δ) = Exp(R(E)ᵀ δ)`, so `F = R(Exp(ω dt))ᵀ`
/// exactly (not only to first order). The rotation matrix is nalgebra's, an
/// implementation independent of estim's `Exp`.
#[derive(Clone, Debug)]
pub struct Gyro {
    /// Angular random walk, rad²/s.
    pub rate_psd: f64,
}

impl Process for Gyro {
    type State = UnitQuaternion<f64>;
    type Input = Vector3<f64>;

    fn predict<T: Real>(&self, q: &UnitQuaternion<T>, w: &Vector3<f64>, dt: f64) -> UnitQuaternion<T> {
        let step: Vector3<T> = w.map(|v| T::from(v * dt));
        q.oplus(&step)
    }

    fn noise(&self, _q: &UnitQuaternion<f64>, _w: &Vector3<f64>, dt: f64) -> Matrix3<f64> {
        Matrix3::identity() * (self.rate_psd * dt)
    }

    fn jacobian(&self, _q: &UnitQuaternion<f64>, w: &Vector3<f64>, dt: f64) -> Option<Matrix3<f64>> {
        let e = UnitQuaternion::from_scaled_axis(w * dt);
        Some(e.to_rotation_matrix().matrix().transpose())
    }
}

/// An accelerometer at rest seeing a known world vector in the body frame:
/// `h(q) = q⁻¹ g`.
///
/// Analytic Jacobian: `h(q ⊞ δ) = (q Exp(δ))⁻¹ g = Exp(-δ) q⁻¹ g
/// ≈ (I - [δ]×) v` with `v = q⁻¹ g`, and `-[δ]× v = -δ × v = v × δ = [v]× δ`,
/// so `H = [q⁻¹ g]×` (plus sign: the body-frame vector's own skew matrix).
#[derive(Clone, Debug)]
pub struct Accelerometer {
    /// The world vector seen (gravity's reaction, m/s²).
    pub world: Vector3<f64>,
    pub std: f64,
}

impl Accelerometer {
    pub fn new() -> Self {
        Self { world: Vector3::new(0.0, 0.0, 9.81), std: 0.05 }
    }
}

impl Measurement<UnitQuaternion<f64>> for Accelerometer {
    type Output = Vector3<f64>;

    fn measure<T: Real>(&self, q: &UnitQuaternion<T>) -> Vector3<T> {
        q.inverse_transform_vector(&self.world.map(T::from))
    }

    fn noise(&self, _q: &UnitQuaternion<f64>) -> Matrix3<f64> {
        Matrix3::identity() * self.std.powi(2)
    }

    fn jacobian(&self, q: &UnitQuaternion<f64>) -> Option<Matrix3<f64>> {
        Some(skew(&q.inverse_transform_vector(&self.world)))
    }
}

/// A heading that turns at the input rate: `θ' = wrap(θ + w dt)`. `F = 1`.
#[derive(Clone, Debug)]
pub struct Heading {
    pub rate_psd: f64,
}

impl Process for Heading {
    type State = Angle<f64>;
    type Input = f64;

    fn predict<T: Real>(&self, x: &Angle<T>, w: &f64, dt: f64) -> Angle<T> {
        Angle(wrap_angle(x.0 + *w * dt))
    }

    fn noise(&self, _x: &Angle<f64>, _w: &f64, dt: f64) -> Matrix1<f64> {
        Matrix1::new(self.rate_psd * dt)
    }

    fn jacobian(&self, _x: &Angle<f64>, _w: &f64, _dt: f64) -> Option<Matrix1<f64>> {
        Some(Matrix1::new(1.0))
    }
}

/// The bearing of a landmark seen from a robot at a known position with
/// heading `θ`: `b = wrap(atan2(ly - py, lx - px) - θ)`. `H = -1`.
#[derive(Clone, Debug)]
pub struct Bearing {
    pub robot: Vector2<f64>,
    pub landmark: Vector2<f64>,
    pub std: f64,
}

impl Measurement<Angle<f64>> for Bearing {
    type Output = Angle<f64>;

    fn measure<T: Real>(&self, x: &Angle<T>) -> Angle<T> {
        let d = self.landmark - self.robot;
        Angle(wrap_angle(-x.0 + d.y.atan2(d.x)))
    }

    fn noise(&self, _x: &Angle<f64>) -> Matrix1<f64> {
        Matrix1::new(self.std.powi(2))
    }

    fn jacobian(&self, _x: &Angle<f64>) -> Option<Matrix1<f64>> {
        Some(Matrix1::new(-1.0))
    }
}

/// A 2-D compass: the unit vector of the heading, `[cos θ, sin θ]`.
/// `H = [-sin θ, cos θ]ᵀ`.
#[derive(Clone, Debug)]
pub struct Compass {
    pub std: f64,
}

impl Measurement<Angle<f64>> for Compass {
    type Output = Vector2<f64>;

    fn measure<T: Real>(&self, x: &Angle<T>) -> Vector2<T> {
        let (s, c) = x.0.sin_cos();
        Vector2::new(c, s)
    }

    fn noise(&self, _x: &Angle<f64>) -> Matrix2<f64> {
        Matrix2::identity() * self.std.powi(2)
    }

    fn jacobian(&self, x: &Angle<f64>) -> Option<Matrix2x1<f64>> {
        let (s, c) = x.0.sin_cos();
        Some(Matrix2x1::new(-s, c))
    }
}
