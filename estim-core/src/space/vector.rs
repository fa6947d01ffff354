//! Plain real scalars and fixed-size vectors: the flat spaces.

use super::{Field, FieldKind, Slots, Space};
use crate::scalar::{Derivatives, Real};
use nalgebra::{Const, SVector};

const SCALAR_FIELDS: &[Field] = &[Field { name: "value", offset: 0, dim: 1, kind: FieldKind::Scalar }];

/// A real scalar is a 1-DOF space.
impl<T: Real> Space for T {
    type Scalar = T;
    type Dim = Const<1>;
    type With<U: Real> = U;
    type Named = f64;
    const FIELDS: &'static [Field] = SCALAR_FIELDS;

    #[inline(always)]
    fn lift<U: Real>(&self) -> U {
        U::from(self.re())
    }
    #[inline(always)]
    fn oplus(&self, d: &SVector<T, 1>) -> T {
        *self + d[0]
    }
    #[inline(always)]
    fn ominus(&self, other: &T) -> SVector<T, 1> {
        SVector::<T, 1>::new(*self - *other)
    }
    #[inline(always)]
    fn seed<J: Derivatives>(&self, slots: Slots<'_>, first: usize) -> J {
        J::seeded_at(self.re(), slots.of(first))
    }
    /// `y - at` with `y`'s derivatives as they are.
    #[inline(always)]
    fn tangent_jets<J: Derivatives>(y: &J, at: &T) -> SVector<J, 1> {
        SVector::<J, 1>::new(y.minus_constant(at.re()))
    }
    fn origin() -> T {
        T::zero()
    }
    fn is_finite(&self) -> bool {
        self.re().is_finite()
    }
    fn name(v: &SVector<f64, 1>) -> f64 {
        v[0]
    }
    fn unname(n: &f64) -> SVector<f64, 1> {
        SVector::<f64, 1>::new(*n)
    }
}

/// A fixed-size vector is an N-DOF flat space.
impl<T: Real, const N: usize> Space for SVector<T, N> {
    type Scalar = T;
    type Dim = Const<N>;
    type With<U: Real> = SVector<U, N>;
    type Named = SVector<f64, N>;
    const FIELDS: &'static [Field] = &[Field { name: "value", offset: 0, dim: N, kind: FieldKind::Vector }];

    #[inline(always)]
    fn lift<U: Real>(&self) -> SVector<U, N> {
        self.map(|v| U::from(v.re()))
    }
    #[inline(always)]
    fn oplus(&self, d: &SVector<T, N>) -> Self {
        self + d
    }
    #[inline(always)]
    fn ominus(&self, other: &Self) -> SVector<T, N> {
        self - other
    }
    #[inline(always)]
    fn seed<J: Derivatives>(&self, slots: Slots<'_>, first: usize) -> SVector<J, N> {
        SVector::<J, N>::from_fn(|i, _| J::seeded_at(self[i].re(), slots.of(first + i)))
    }
    /// `y - at` with `y`'s derivatives as they are.
    #[inline(always)]
    fn tangent_jets<J: Derivatives>(y: &SVector<J, N>, at: &Self) -> SVector<J, N> {
        SVector::<J, N>::from_fn(|i, _| y[i].minus_constant(at[i].re()))
    }
    fn origin() -> Self {
        SVector::<T, N>::zeros()
    }
    fn is_finite(&self) -> bool {
        self.iter().all(|v| v.re().is_finite())
    }
    fn name(v: &SVector<f64, N>) -> SVector<f64, N> {
        *v
    }
    fn unname(n: &SVector<f64, N>) -> SVector<f64, N> {
        *n
    }
}
