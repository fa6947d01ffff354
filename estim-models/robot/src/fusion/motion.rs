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
/// p' = p + R(q) (v dt + v̇ dt²/2)      q' = q ⊗ Exp(ω dt)
/// v' = v + v̇ dt,  v̇ = a - ω × v       ω' = ω        a' = a
/// ```
///
/// Two things differ from robot_localization, both where its model is
/// wrong for a turning vehicle. It integrates three Euler angles through
/// the body-rate-to-Euler-rate matrix (singular at ±90° pitch); this
/// composes the rotation exactly. And it integrates the body velocity as
/// `v' = v + a dt`, so that the acceleration an IMU reads in a turn (the
/// centripetal `ω × v`, 2 m/s² sideways at 5 m/s and 25°/s) becomes
/// sideways velocity; here `a` is the body-frame inertial acceleration, what
/// an accelerometer measures besides gravity, and the body velocity turns
/// with the body (`- ω × v`, the transport term of a rotating frame). Process noise is `Q dt` (robot_localization's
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

    #[inline]
    fn predict<T: Real>(&self, x: &Body<T>, _u: &(), dt: f64) -> Body<T> {
        let vdot = x.accel - x.rate.cross(&x.velocity);
        let d = x.velocity * T::from(dt) + vdot * T::from(0.5 * dt * dt);
        Body {
            position: x.position + x.orientation * d,
            orientation: x.orientation.oplus(&(x.rate * T::from(dt))),
            velocity: x.velocity + vdot * T::from(dt),
            rate: x.rate,
            accel: x.accel,
        }
    }

    #[inline]
    fn noise(&self, x: &Body<f64>, _u: &(), dt: f64) -> Cov<Body<f64>> {
        // scaled in place: `q * dt` and `map` each built the matrix aside
        // and copied it out
        let mut q = self.q;
        q.scale_mut(dt);
        if self.dynamic {
            let twist2 = x.velocity.norm_squared() + x.rate.norm_squared();
            q.fixed_view_mut::<6, 6>(0, 0).scale_mut(twist2);
        }
        q
    }

    #[inline]
    fn jacobian(&self, x: &Body<f64>, _u: &(), dt: f64) -> Option<Jacobian<Body<f64>, Body<f64>>> {
        let r = x.orientation.to_rotation_matrix().into_inner();
        let (w, v) = (x.rate.cross_matrix(), x.velocity.cross_matrix());
        let vdot = x.accel - x.rate.cross(&x.velocity);
        let d = x.velocity * dt + vdot * (0.5 * dt * dt);
        let phi = x.rate * dt;
        let h = 0.5 * dt * dt;
        let mut f = Matrix15::identity();
        // p' = p + R Exp(δθ) d: ∂/∂δθ = -R [d]×; v̇ = a - [ω]× v = a + [v]× ω
        f.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-r * d.cross_matrix()));
        f.fixed_view_mut::<3, 3>(0, 6).copy_from(&(r * (Matrix3::identity() * dt - w * h)));
        f.fixed_view_mut::<3, 3>(0, 9).copy_from(&(r * v * h));
        f.fixed_view_mut::<3, 3>(0, 12).copy_from(&(r * h));
        // q' = q Exp(δθ) Exp(φ + δω dt): δθ' = Exp(-φ) δθ + J_r(φ) dt δω
        let back: Matrix3<f64> = estim_core::space::exp_rotation(&phi).to_rotation_matrix().into_inner().transpose();
        f.fixed_view_mut::<3, 3>(3, 3).copy_from(&back);
        f.fixed_view_mut::<3, 3>(3, 9).copy_from(&(right_jacobian(&phi) * dt));
        f.fixed_view_mut::<3, 3>(6, 6).copy_from(&(Matrix3::identity() - w * dt));
        f.fixed_view_mut::<3, 3>(6, 9).copy_from(&(v * dt));
        f.fixed_view_mut::<3, 3>(6, 12).copy_from(&(Matrix3::identity() * dt));
        Some(f)
    }
}
