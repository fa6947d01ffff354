//! Unit quaternions: SO(3) with 3 DOF and a rotation vector in the tangent.
//!
//! The perturbation is on the right (local, body-frame error):
//! `q ⊞ δ = q ⊗ Exp(δ)` and `q1 ⊟ q0 = Log(q0⁻¹ ⊗ q1)`, as in Solà,
//! "Quaternion kinematics for the error-state Kalman filter" (2017), eqs. 100
//! and 101. Near the identity both maps switch to their Taylor series so that
//! dual numbers differentiate them at δ = 0 without dividing by zero.

use super::{Field, FieldKind, Slots, Space};
use crate::scalar::{Derivatives, Real};
use nalgebra::{Const, Quaternion, SVector, UnitQuaternion, Vector3};

/// Below this squared angle the series forms are used (their truncation error
/// is then far below f64 resolution).
const SMALL_ANGLE_SQUARED: f64 = 1e-10;

/// `θ²` below which [`exp_rotation`] takes its series (θ < 0.032 rad).
const EXP_SERIES: f64 = 1e-3;

/// `θ²` below which [`right_jacobian`] takes its series (θ < 0.032 rad).
const RIGHT_JACOBIAN_SERIES: f64 = 1e-3;

/// `Exp(δ)`: the unit quaternion of rotation vector `d`.
#[inline]
pub fn exp_rotation<T: Real>(d: &Vector3<T>) -> UnitQuaternion<T> {
    let theta2 = d.dot(d);
    let (w, s) = if theta2.re() == 0.0 {
        // δ = 0 (the point every derived Jacobian seeds): the series below
        // with its θ² terms dropped, which are zero in value and, for a
        // first-order dual δ with zero real part, in derivative too
        // (∂θ² = 2 δ·∂δ = 0); skipping them keeps `w` a constant
        (T::one(), T::from(0.5))
    } else if theta2.re() < EXP_SERIES {
        // cos(θ/2) = 1 - θ²/8 + θ⁴/384 - θ⁶/46080 + ... and
        // sin(θ/2)/θ = 1/2 - θ²/48 + θ⁴/3840 - θ⁶/645120 + ..., cut where
        // the next term is below 1e-19 of the sum at the bound: an IMU
        // step's angle (0.002 rad at 0.1 rad/s and 50 Hz) pays no sine and
        // cosine, and the derived Jacobians differentiate the polynomial
        (
            theta2 * (theta2 * (-theta2 / 46080.0 + 1.0 / 384.0) - 0.125) + 1.0,
            theta2 * (theta2 * (-theta2 / 645120.0 + 1.0 / 3840.0) - 1.0 / 48.0) + 0.5,
        )
    } else {
        let theta = theta2.sqrt();
        let (sin, cos) = (theta * 0.5).sin_cos();
        (cos, sin / theta)
    };
    UnitQuaternion::new_unchecked(Quaternion::new(w, d[0] * s, d[1] * s, d[2] * s))
}

/// The right Jacobian of SO(3), `J_r(φ)`, with
/// `Exp(φ + ε) ≈ Exp(φ) Exp(J_r(φ) ε)`:
/// `J_r = I - (1 - cos θ)/θ² [φ]× + (θ - sin θ)/θ³ [φ]×²` (Solà 2017,
/// eq. 183), by its series for small angles. With the right perturbation
/// it is also the ESKF's reset Jacobian of a rotation,
/// `(q ⊞ (δ̂ + ε)) ⊟ (q ⊞ δ̂) ≈ J_r(δ̂) ε`.
///
/// ```
/// use estim_core::space::right_jacobian;
/// use nalgebra::{Matrix3, Vector3};
/// assert_eq!(right_jacobian(&Vector3::zeros()), Matrix3::identity());
/// ```
pub fn right_jacobian(phi: &Vector3<f64>) -> nalgebra::Matrix3<f64> {
    let t2 = phi.norm_squared();
    let k = nalgebra::Matrix3::new(0.0, -phi.z, phi.y, phi.z, 0.0, -phi.x, -phi.y, phi.x, 0.0);
    let (a, b) = if t2 < RIGHT_JACOBIAN_SERIES {
        // (1 - cos θ)/θ² = 1/2 - θ²/24 + θ⁴/720 - θ⁶/40320 and
        // (θ - sin θ)/θ³ = 1/6 - θ²/120 + θ⁴/5040 - θ⁶/362880, each cut
        // where the next term (θ⁸/10!, θ⁸/11!) is below 6e-19 of the sum
        // at the bound, far below f64's 1.1e-16: the closed forms cancel there (1 - cos θ loses as many
        // digits as θ² has below 1), and an IMU step's angle is in this
        // range, so no sine or cosine is paid per step
        (
            0.5 + t2 * (-1.0 / 24.0 + t2 * (1.0 / 720.0 - t2 / 40320.0)),
            1.0 / 6.0 + t2 * (-1.0 / 120.0 + t2 * (1.0 / 5040.0 - t2 / 362880.0)),
        )
    } else {
        let t = t2.sqrt();
        let (sin, cos) = t.sin_cos();
        ((1.0 - cos) / t2, (t - sin) / (t2 * t))
    };
    nalgebra::Matrix3::identity() - k * a + k * k * b
}

/// `Log(q)`: the rotation vector of unit quaternion `q`, angle in [0, pi].
#[inline]
pub fn log_rotation<T: Real>(q: &UnitQuaternion<T>) -> Vector3<T> {
    let q = q.as_ref();
    // the double cover: q and -q are the same rotation; take the short way
    let (w, v) = if q.w.re() < 0.0 { (-q.w, -q.imag()) } else { (q.w, q.imag()) };
    let n2 = v.dot(&v);
    let scale = if n2.re() < SMALL_ANGLE_SQUARED {
        // θ/n = 2 atan2(n, w)/n ≈ (2/w)(1 - n²/(3w²))
        let w2 = w * w;
        (-n2 / (w2 * 3.0) + 1.0) * 2.0 / w
    } else {
        let n = n2.sqrt();
        n.atan2(w) * 2.0 / n
    };
    v * scale
}

impl<T: Real> Space for UnitQuaternion<T> {
    type Scalar = T;
    type Dim = Const<3>;
    type With<U: Real> = UnitQuaternion<U>;
    type Named = Vector3<f64>;
    const FIELDS: &'static [Field] = &[Field { name: "rotation", offset: 0, dim: 3, kind: FieldKind::Rotation }];

    fn lift<U: Real>(&self) -> UnitQuaternion<U> {
        let q = self.as_ref();
        UnitQuaternion::new_unchecked(Quaternion::new(
            U::from(q.w.re()),
            U::from(q.i.re()),
            U::from(q.j.re()),
            U::from(q.k.re()),
        ))
    }
    #[inline]
    fn oplus(&self, d: &SVector<T, 3>) -> Self {
        self * exp_rotation(d)
    }
    #[inline]
    fn ominus(&self, other: &Self) -> SVector<T, 3> {
        log_rotation(&(other.inverse() * self))
    }
    /// `q ⊗ Exp(δ)` at `δ = 0`: the value `q`, and along `δ_a` the
    /// derivative `q ⊗ ∂Exp/∂δ_a = q ⊗ (0, e_a / 2) = ½ (-v_a, w e_a + v × e_a)`
    /// for `q = (w, v)`, written down instead of taken through 16 jet
    /// products.
    #[inline]
    fn seed<J: Derivatives>(&self, slots: Slots<'_>, first: usize) -> UnitQuaternion<J> {
        let q = self.as_ref();
        let (w, v) = (q.w.re(), Vector3::new(q.i.re(), q.j.re(), q.k.re()));
        let mut c = [J::value(w), J::value(v.x), J::value(v.y), J::value(v.z)];
        for a in 0..3 {
            let Some(slot) = slots.of(first + a) else { continue };
            let e = Vector3::<f64>::ith(a, 1.0);
            let d = e * w + v.cross(&e);
            c[0].add_derivative(slot, -0.5 * v[a]);
            c[1].add_derivative(slot, 0.5 * d.x);
            c[2].add_derivative(slot, 0.5 * d.y);
            c[3].add_derivative(slot, 0.5 * d.z);
        }
        let [w, i, j, k] = c;
        UnitQuaternion::new_unchecked(Quaternion::new(w, i, j, k))
    }
    /// With `r = at⁻¹ ⊗ y` at the identity, `Log(r) = 2 r_v / r_w` to first
    /// order (the terms in `|r_v|²` of the series `Log` vanish with their
    /// derivatives there), so the derivatives are `2 vec(at⁻¹ ⊗ ∂y) / r_w`:
    /// a constant linear map of `y`'s derivatives, no jet products. When
    /// `at` is not the value of `y` this falls back to the jet `⊟`.
    #[inline]
    fn tangent_jets<J: Derivatives>(y: &UnitQuaternion<J>, at: &Self) -> Vector3<J> {
        let q = at.as_ref();
        // at⁻¹ = conj(at) for a unit quaternion: (w, -v)
        let (w, v) = (q.w.re(), -Vector3::new(q.i.re(), q.j.re(), q.k.re()));
        let y = y.as_ref();
        // r = at⁻¹ ⊗ value(y)
        let b = Vector3::new(y.i.re(), y.j.re(), y.k.re());
        let rv = b * w + v * y.w.re() + v.cross(&b);
        let rw = w * y.w.re() - v.dot(&b);
        // `at` is y's value when r is the identity to rounding (|r_v|² ~ 1e-32);
        // anywhere farther the neglected |r_v|² terms would show
        if !(rw > 0.0 && rv.norm_squared() < 1e-24) {
            return log_rotation(&(at.lift::<J>().inverse() * UnitQuaternion::new_unchecked(*y)));
        }
        // vec((w, v) ⊗ (∂y_w, ∂y_v)) = w ∂y_v + ∂y_w v + v × ∂y_v, times 2 / r_w
        let s = 2.0 / rw;
        let (ws, vs) = (w * s, v * s);
        Vector3::new(
            J::linear(rv.x * s, [(vs.x, &y.w), (ws, &y.i), (-vs.z, &y.j), (vs.y, &y.k)]),
            J::linear(rv.y * s, [(vs.y, &y.w), (vs.z, &y.i), (ws, &y.j), (-vs.x, &y.k)]),
            J::linear(rv.z * s, [(vs.z, &y.w), (-vs.y, &y.i), (vs.x, &y.j), (ws, &y.k)]),
        )
    }
    fn origin() -> Self {
        UnitQuaternion::identity()
    }
    fn normalize(&mut self) {
        self.renormalize();
    }
    fn is_finite(&self) -> bool {
        self.as_ref().coords.iter().all(|v| v.re().is_finite())
    }
    fn name(v: &SVector<f64, 3>) -> Vector3<f64> {
        *v
    }
    fn unname(n: &Vector3<f64>) -> SVector<f64, 3> {
        *n
    }
}

#[cfg(test)]
mod series_tests {
    use super::*;
    use nalgebra::Matrix3;

    /// The closed form in double-double arithmetic would be the reference;
    /// instead the series is held to the closed form where the closed form
    /// is accurate (at the series' bound, θ ≈ 0.032, `1 - cos θ` keeps
    /// all but three digits: agreement to 1e-13), and to `Exp` by central
    /// differences (Solà 2017, eq. 183: `Exp(φ + ε) ≈ Exp(φ) Exp(J_r ε)`).
    /// `exp_rotation`'s series against the closed form (cos θ/2, sin θ/2 / θ)
    /// either side of its bound, where the closed form is accurate to a
    /// few ulps: the two meet within 1e-15.
    #[test]
    fn the_exponential_series_meets_the_closed_form_at_its_bound() {
        let axis = Vector3::new(0.48, -0.6, 0.64);
        for scale in [0.999, 1.001, 0.5, 1e-3] {
            let theta = EXP_SERIES.sqrt() * scale;
            let q = exp_rotation(&(axis * theta));
            let (sin, cos) = (theta * 0.5).sin_cos();
            let closed = Quaternion::new(cos, axis.x * sin, axis.y * sin, axis.z * sin);
            assert!((q.into_inner() - closed).norm() < 1e-15, "θ = {theta}");
        }
    }

    #[test]
    fn the_series_meets_the_closed_form_at_its_bound_and_differentiates_exp() {
        let closed = |phi: &Vector3<f64>| {
            let t2 = phi.norm_squared();
            let t = t2.sqrt();
            let k = Matrix3::new(0.0, -phi.z, phi.y, phi.z, 0.0, -phi.x, -phi.y, phi.x, 0.0);
            Matrix3::identity() - k * ((1.0 - t.cos()) / t2) + k * k * ((t - t.sin()) / (t2 * t))
        };
        let axis = Vector3::new(0.48, -0.6, 0.64);
        for scale in [0.999, 1.001] {
            let phi = axis * (RIGHT_JACOBIAN_SERIES.sqrt() * scale);
            assert!((right_jacobian(&phi) - closed(&phi)).amax() < 1e-13);
        }
        for theta in [1e-6, 1e-3, 0.02, 0.5] {
            let phi = axis * theta;
            let j = right_jacobian(&phi);
            let h = 1e-6;
            for c in 0..3 {
                let mut e = Vector3::zeros();
                e[c] = h;
                let r0 = exp_rotation(&phi).inverse();
                let plus = log_rotation(&(r0 * exp_rotation(&(phi + e))));
                let minus = log_rotation(&(r0 * exp_rotation(&(phi - e))));
                let numeric = (plus - minus) / (2.0 * h);
                assert!((numeric - j.column(c)).amax() < 1e-8, "θ = {theta}, column {c}");
            }
        }
    }
}
