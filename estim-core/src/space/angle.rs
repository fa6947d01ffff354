//! Wrapped angles: SO(2) with 1 DOF.

use super::{Field, FieldKind, Slots, Space};
use crate::scalar::{Derivatives, Real};
use nalgebra::{Const, SVector};
use serde::{Deserialize, Serialize};

/// Wraps an angle to [-pi, pi).
///
/// Uses the real part to count the turns, so it is safe on dual numbers
/// (num-dual's `floor` panics) and leaves the derivative untouched: the wrap
/// is a shift by a constant multiple of 2 pi.
///
/// ```
/// use estim_core::wrap_angle;
/// use std::f64::consts::PI;
/// assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
/// assert!((wrap_angle(PI) + PI).abs() < 1e-12);
/// ```
#[inline(always)]
pub fn wrap_angle<T: Real>(a: T) -> T {
    use std::f64::consts::{PI, TAU};
    let r = a.re();
    if (-PI..PI).contains(&r) {
        return a;
    }
    let turns = ((r + PI) / TAU).floor();
    let w = a - turns * TAU;
    // near odd multiples of pi the subtraction can round to just below -pi;
    // fold that back so the result stays in [-pi, pi)
    let wr = w.re();
    if wr < -PI {
        w + TAU
    } else if wr >= PI {
        w - TAU
    } else {
        w
    }
}

/// An angle as a space of its own: `oplus` and `ominus` wrap to [-pi, pi).
///
/// Inside a `#[derive(State)]` struct, mark a scalar field `#[angle]`
/// instead; this type is for a space that is a single angle (a bearing-only
/// measurement, a heading).
///
/// ```
/// use estim_core::{Angle, Space};
/// let a = Angle(3.0_f64);
/// let b = Angle(-3.0_f64);
/// // the short way round, through pi
/// assert!((b.ominus(&a)[0] - (2.0 * std::f64::consts::PI - 6.0)).abs() < 1e-12);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Angle<T>(pub T);

impl<T: Real> Space for Angle<T> {
    type Scalar = T;
    type Dim = Const<1>;
    type With<U: Real> = Angle<U>;
    type Named = f64;
    const FIELDS: &'static [Field] = &[Field { name: "angle", offset: 0, dim: 1, kind: FieldKind::Angle }];

    #[inline(always)]
    fn lift<U: Real>(&self) -> Angle<U> {
        Angle(U::from(self.0.re()))
    }
    #[inline(always)]
    fn oplus(&self, d: &SVector<T, 1>) -> Self {
        Angle(wrap_angle(self.0 + d[0]))
    }
    #[inline(always)]
    fn ominus(&self, other: &Self) -> SVector<T, 1> {
        SVector::<T, 1>::new(wrap_angle(self.0 - other.0))
    }
    #[inline(always)]
    fn seed<J: Derivatives>(&self, slots: Slots<'_>, first: usize) -> Angle<J> {
        Angle(wrap_angle(J::seeded_at(self.0.re(), slots.of(first))))
    }
    fn origin() -> Self {
        Angle(T::zero())
    }
    fn normalize(&mut self) {
        self.0 = wrap_angle(self.0);
    }
    fn is_finite(&self) -> bool {
        self.0.re().is_finite()
    }
    fn name(v: &SVector<f64, 1>) -> f64 {
        v[0]
    }
    fn unname(n: &f64) -> SVector<f64, 1> {
        SVector::<f64, 1>::new(*n)
    }
}
