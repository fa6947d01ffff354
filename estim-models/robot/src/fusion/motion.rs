//! robot_localization's omnidirectional motion model, on the manifold.

use super::state::Body;
use estim_core::space::right_jacobian;
use estim_core::{Cov, Error, Jacobian, Process, Real, Space, check_covariance};
use nalgebra::{Matrix3, SMatrix};
use serde::{Deserialize, Serialize};

/// A 15×15 matrix over [`Body`]'s tangent (robot_localization's order).
pub type Matrix15 = SMatrix<f64, 15, 15>;

/// robot_localization's default `process_noise_covariance` diagonal
/// (`params/ekf.yaml`), per second: x y z roll pitch yaw vx vy vz vroll
/// vpitch vyaw ax ay az.
pub const DEFAULT_PROCESS_NOISE: [f64; 15] =
    [0.05, 0.05, 0.06, 0.03, 0.03, 0.06, 0.025, 0.025, 0.04, 0.01, 0.01, 0.02, 0.01, 0.01, 0.015];

/// robot_localization's default `initial_estimate_covariance` diagonal.
pub const DEFAULT_INITIAL_COVARIANCE: [f64; 15] = [1e-9; 15];

/// The omnidirectional model of robot_localization's EKF and UKF: constant
/// body-frame acceleration and angular velocity over a step,
///
/// ```text
/// p' = p + R(q) (v dt + a dt²/2)      q' = q ⊗ Exp(ω dt)
/// v' = v + a dt                       ω' = ω        a' = a
/// ```
///
/// where robot_localization integrates three Euler angles through the
/// body-rate-to-Euler-rate matrix (singular at ±90° pitch), this composes
/// the rotation exactly. Process noise is `Q dt` (robot_localization's
/// `process_noise_covariance`, a rate); with `dynamic` noise its pose block
/// (the first 6 rows and columns) is scaled by `|(v, ω)|²`, the squared
/// norm of the body twist, as robot_localization's
/// `dynamic_process_noise_covariance` does, so a robot at rest does not
/// grow pose uncertainty. The orientation rows of `Q` are taken for the
/// body rotation vector, which equals roll, pitch, yaw to first order when
/// level.
///
/// The Jacobian is analytic (the model's tests hold it against the derived
/// one and against central differences).
///
/// Cost: a prediction of the state is a few dozen flops; under the
/// [`Ekf`](estim_core::Ekf) the covariance step dominates.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Omnidirectional {
    q: Matrix15,
    dynamic: bool,
}

impl Omnidirectional {
    /// The model with process noise rate `q` (variance per second over
    /// [`Body`]'s tangent).
    ///
    /// # Errors
    ///
    /// When `q` is not a symmetric positive semi-definite matrix of finite
    /// numbers ([`check_covariance`]).
    pub fn new(q: Matrix15) -> Result<Self, Error> {
        check_covariance("process_noise_covariance", &q, true)?;
        Ok(Self { q, dynamic: false })
    }

    /// robot_localization's defaults ([`DEFAULT_PROCESS_NOISE`], static).
    pub fn robot_localization() -> Self {
        Self { q: Matrix15::from_diagonal(&DEFAULT_PROCESS_NOISE.into()), dynamic: false }
    }

    /// Turns robot_localization's `dynamic_process_noise_covariance` on or
    /// off.
    pub fn with_dynamic_noise(mut self, dynamic: bool) -> Self {
        self.dynamic = dynamic;
        self
    }

    /// The process noise rate.
    pub fn noise_rate(&self) -> &Matrix15 {
        &self.q
    }

    /// Whether the pose block's noise scales with the twist.
    pub fn dynamic(&self) -> bool {
        self.dynamic
    }
}

impl Process for Omnidirectional {
    type State = Body<f64>;
    type Input = ();

    fn predict<T: Real>(&self, x: &Body<T>, _u: &(), dt: f64) -> Body<T> {
        let d = x.velocity * T::from(dt) + x.accel * T::from(0.5 * dt * dt);
        Body {
            position: x.position + x.orientation * d,
            orientation: x.orientation.oplus(&(x.rate * T::from(dt))),
            velocity: x.velocity + x.accel * T::from(dt),
            rate: x.rate,
            accel: x.accel,
        }
    }

    fn noise(&self, x: &Body<f64>, _u: &(), dt: f64) -> Cov<Body<f64>> {
        let mut q = self.q * dt;
        if self.dynamic {
            let twist2 = x.velocity.norm_squared() + x.rate.norm_squared();
            q.fixed_view_mut::<6, 6>(0, 0).scale_mut(twist2);
        }
        q
    }

    fn jacobian(&self, x: &Body<f64>, _u: &(), dt: f64) -> Option<Jacobian<Body<f64>, Body<f64>>> {
        let r = x.orientation.to_rotation_matrix().into_inner();
        let d = x.velocity * dt + x.accel * (0.5 * dt * dt);
        let phi = x.rate * dt;
        let mut f = Matrix15::identity();
        // p' = p + R Exp(δθ) d: ∂/∂δθ = -R [d]×
        f.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-r * d.cross_matrix()));
        f.fixed_view_mut::<3, 3>(0, 6).copy_from(&(r * dt));
        f.fixed_view_mut::<3, 3>(0, 12).copy_from(&(r * (0.5 * dt * dt)));
        // q' = q Exp(δθ) Exp(φ + δω dt): δθ' = Exp(-φ) δθ + J_r(φ) dt δω
        let back: Matrix3<f64> = estim_core::space::exp_rotation(&phi).to_rotation_matrix().into_inner().transpose();
        f.fixed_view_mut::<3, 3>(3, 3).copy_from(&back);
        f.fixed_view_mut::<3, 3>(3, 9).copy_from(&(right_jacobian(&phi) * dt));
        f.fixed_view_mut::<3, 3>(6, 12).copy_from(&(Matrix3::identity() * dt));
        Some(f)
    }
}
