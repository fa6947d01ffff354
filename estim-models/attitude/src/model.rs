//! The attitude state, the gyro-driven process and the vector sensors.

use estim_core::{Cov, Gate, Measurement, Process, Real, Space, State};
use nalgebra::{Matrix3, Matrix6, SMatrix, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Attitude and gyro bias: 6 DOF (a rotation vector and a 3-vector in the
/// tangent space).
#[derive(State, Clone, Copy, Debug, Serialize, Deserialize)]
#[serde(bound(serialize = "T: nalgebra::Scalar + Serialize", deserialize = "T: nalgebra::Scalar + Deserialize<'de>"))]
pub struct Attitude<T> {
    /// Body to navigation frame (ENU).
    pub orientation: UnitQuaternion<T>,
    /// The gyro's additive bias, rad/s, body frame.
    pub gyro_bias: Vector3<T>,
}

// by hand: the derive would ask only `T: PartialEq`, and a quaternion's
// equality needs nalgebra's scalar bound
impl<T: nalgebra::Scalar + PartialEq + std::ops::Neg<Output = T>> PartialEq for Attitude<T> {
    fn eq(&self, other: &Self) -> bool {
        self.orientation == other.orientation && self.gyro_bias == other.gyro_bias
    }
}

/// `[v]×`, the matrix with `[v]× w = v × w`.
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// The right Jacobian of SO(3) (estim-core's, re-exported).
pub use estim_core::space::right_jacobian;

/// The attitude integrated from gyro readings, the bias a random walk:
/// `q⁺ = q Exp((ω_m - b) dt)`, `b⁺ = b`.
///
/// Noise from the gyro's data sheet: white rate noise of density
/// `σ_g` (rad/s/√Hz, the angle random walk) gives `σ_g² dt` on the
/// attitude per step; a bias random walk of density `σ_b` (rad/s²/√Hz)
/// gives `σ_b² dt` on the bias.
///
/// Analytic Jacobian, with `φ = (ω_m - b) dt`: perturbing the attitude,
/// `q Exp(δθ) Exp(φ) = q Exp(φ) Exp(R(φ)ᵀ δθ)`; perturbing the bias,
/// `Exp(φ - δb dt) ≈ Exp(φ) Exp(-J_r(φ) dt δb)`. So
/// `F = [[R(φ)ᵀ, -J_r(φ) dt], [0, I]]`, the right-perturbation form of Solà
/// (2017) eq. 269 with its `-I dt` made exact.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GyroDriven {
    /// Rate noise density `σ_g`, rad/s/√Hz.
    pub rate_noise: f64,
    /// Bias random-walk density `σ_b`, rad/s²/√Hz.
    pub bias_walk: f64,
}

impl GyroDriven {
    /// The process with the gyro's rate noise and bias random-walk
    /// densities.
    pub fn new(rate_noise: f64, bias_walk: f64) -> Self {
        Self { rate_noise, bias_walk }
    }
}

impl Process for GyroDriven {
    type State = Attitude<f64>;
    /// The gyro reading, rad/s, body frame.
    type Input = Vector3<f64>;

    fn predict<T: Real>(&self, x: &Attitude<T>, gyro: &Vector3<f64>, dt: f64) -> Attitude<T> {
        let phi: Vector3<T> = (gyro.map(T::from) - x.gyro_bias) * T::from(dt);
        Attitude { orientation: x.orientation.oplus(&phi), gyro_bias: x.gyro_bias }
    }

    fn noise(&self, _x: &Attitude<f64>, _gyro: &Vector3<f64>, dt: f64) -> Cov<Attitude<f64>> {
        let mut q = Matrix6::zeros();
        q.fixed_view_mut::<3, 3>(0, 0).fill_diagonal(self.rate_noise.powi(2) * dt);
        q.fixed_view_mut::<3, 3>(3, 3).fill_diagonal(self.bias_walk.powi(2) * dt);
        q
    }

    fn jacobian(&self, x: &Attitude<f64>, gyro: &Vector3<f64>, dt: f64) -> Option<Matrix6<f64>> {
        let phi = (gyro - x.gyro_bias) * dt;
        let mut f = Matrix6::identity();
        let turn = UnitQuaternion::from_scaled_axis(phi).to_rotation_matrix();
        f.fixed_view_mut::<3, 3>(0, 0).copy_from(&turn.matrix().transpose());
        f.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-right_jacobian(&phi) * dt));
        Some(f)
    }
}

/// A sensor that sees a known navigation-frame vector in the body frame:
/// `h(x) = q⁻¹ v`. The accelerometer of a body that is not accelerating
/// sees gravity's reaction this way, a magnetometer the earth's field.
///
/// Analytic Jacobian: `(q Exp(δ))⁻¹ v = Exp(-δ) q⁻¹ v ≈ (I - [δ]×) w` with
/// `w = q⁻¹ v`, and `-δ × w = w × δ`, so `H = [[w]×, 0]`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct VectorSensor {
    /// The vector in the navigation frame.
    pub reference: Vector3<f64>,
    /// Noise standard deviation per axis, in the reference's units.
    pub std: f64,
    /// The gate applied to each reading.
    pub gate: Gate,
}

impl VectorSensor {
    /// A sensor of `reference` with noise `std` per axis, ungated.
    pub fn new(reference: Vector3<f64>, std: f64) -> Self {
        Self { reference, std, gate: Gate::Off }
    }

    /// An accelerometer at rest in ENU: it reads `(0, 0, +g)` rotated into
    /// the body.
    pub fn gravity(g: f64, std: f64) -> Self {
        Self::new(Vector3::new(0.0, 0.0, g), std)
    }

    /// The same sensor with a gate on its readings.
    pub fn with_gate(self, gate: Gate) -> Self {
        Self { gate, ..self }
    }
}

impl Measurement<Attitude<f64>> for VectorSensor {
    type Output = Vector3<f64>;

    fn measure<T: Real>(&self, x: &Attitude<T>) -> Vector3<T> {
        x.orientation.inverse_transform_vector(&self.reference.map(T::from))
    }

    fn noise(&self, _x: &Attitude<f64>) -> Matrix3<f64> {
        Matrix3::identity() * self.std.powi(2)
    }

    fn jacobian(&self, x: &Attitude<f64>) -> Option<SMatrix<f64, 3, 6>> {
        let mut h = SMatrix::<f64, 3, 6>::zeros();
        h.fixed_view_mut::<3, 3>(0, 0).copy_from(&skew(&x.orientation.inverse_transform_vector(&self.reference)));
        Some(h)
    }

    fn gate(&self) -> Gate {
        self.gate
    }
}
