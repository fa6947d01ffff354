//! The product of two spaces, `F × B`: the space a model of two parts of a
//! larger state is written on (a robot's pose and one landmark of its map).

use super::{Field, FieldKind, Slots, Space};
use crate::scalar::{Derivatives, Real};
use nalgebra::{Const, SVector};

/// A value of `F` and a value of `B` side by side: the product manifold
/// `F × B`, of tangent dimension `D = dim F + dim B` (`⊞` and `⊟` act on
/// each part). `D` is written out because stable Rust cannot add the two
/// dimensions in a type; a `D` other than their sum does not compile.
///
/// This is the space of a measurement that sees the fixed part of a
/// growing state (`estim_core::growing::GrowingEkf`, feature `growing`) and
/// one of its blocks: a
/// range-bearing sighting of a landmark is a `Measurement<Joint<Pose<f64>,
/// Vector2<f64>, 5>>`, and its `H` is derived on those 5 directions.
///
/// ```
/// use estim_core::{Space, space::Joint};
/// use nalgebra::{Vector1, Vector2, Vector3};
///
/// let x = Joint::<Vector2<f64>, f64, 3>::new(Vector2::new(1.0, 2.0), 3.0);
/// let moved = x.oplus(&Vector3::new(0.5, 0.0, -1.0));
/// assert_eq!((moved.fixed, moved.block), (Vector2::new(1.5, 2.0), 2.0));
/// assert_eq!(moved.ominus(&x), Vector3::new(0.5, 0.0, -1.0));
/// # let _ = Vector1::new(0.0);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Joint<F, B, const D: usize> {
    /// The first part (the fixed part of a growing state).
    pub fixed: F,
    /// The second part (one block).
    pub block: B,
}

impl<F, B, const D: usize> Joint<F, B, D> {
    /// The pair.
    pub fn new(fixed: F, block: B) -> Self {
        Self { fixed, block }
    }
}

/// Refuses, at compile time, a `Joint` whose `D` is not the sum of its
/// parts' dimensions.
pub(crate) struct Sum<const DF: usize, const DB: usize, const D: usize>;

impl<const DF: usize, const DB: usize, const D: usize> Sum<DF, DB, D> {
    pub(crate) const HOLDS: () = assert!(D == DF + DB, "Joint<F, B, D>: D must be dim F + dim B");
}

/// `(a, b)` as one vector.
#[inline(always)]
fn concat<T: Real, const DF: usize, const DB: usize, const D: usize>(
    a: &SVector<T, DF>,
    b: &SVector<T, DB>,
) -> SVector<T, D> {
    let () = Sum::<DF, DB, D>::HOLDS;
    SVector::<T, D>::from_fn(|i, _| if i < DF { a[i] } else { b[i - DF] })
}

/// The parts of a vector of `D = DF + DB` entries.
#[inline(always)]
fn split<T: Real, const DF: usize, const DB: usize, const D: usize>(
    d: &SVector<T, D>,
) -> (SVector<T, DF>, SVector<T, DB>) {
    let () = Sum::<DF, DB, D>::HOLDS;
    (SVector::<T, DF>::from_fn(|i, _| d[i]), SVector::<T, DB>::from_fn(|i, _| d[DF + i]))
}

impl<F, B, const DF: usize, const DB: usize, const D: usize> Space for Joint<F, B, D>
where
    F: Space<Dim = Const<DF>>,
    B: Space<Dim = Const<DB>, Scalar = F::Scalar>,
{
    type Scalar = F::Scalar;
    type Dim = Const<D>;
    type With<U: Real> = Joint<F::With<U>, B::With<U>, D>;
    type Named = (F::Named, B::Named);
    const FIELDS: &'static [Field] = &[
        Field { name: "fixed", offset: 0, dim: DF, kind: FieldKind::Nested },
        Field { name: "block", offset: DF, dim: DB, kind: FieldKind::Nested },
    ];

    #[inline(always)]
    fn lift<U: Real>(&self) -> Self::With<U> {
        Joint { fixed: self.fixed.lift::<U>(), block: self.block.lift::<U>() }
    }
    #[inline(always)]
    fn oplus(&self, d: &SVector<F::Scalar, D>) -> Self {
        let (a, b) = split::<_, DF, DB, D>(d);
        Joint { fixed: self.fixed.oplus(&a), block: self.block.oplus(&b) }
    }
    #[inline(always)]
    fn ominus(&self, other: &Self) -> SVector<F::Scalar, D> {
        concat(&self.fixed.ominus(&other.fixed), &self.block.ominus(&other.block))
    }
    #[inline(always)]
    fn seed<J: Derivatives>(&self, slots: Slots<'_>, first: usize) -> Self::With<J> {
        Joint { fixed: self.fixed.seed::<J>(slots, first), block: self.block.seed::<J>(slots, first + DF) }
    }
    #[inline(always)]
    fn tangent_jets<J: Derivatives>(y: &Self::With<J>, at: &Self) -> SVector<J, D> {
        concat(&F::tangent_jets::<J>(&y.fixed, &at.fixed), &B::tangent_jets::<J>(&y.block, &at.block))
    }
    fn origin() -> Self {
        Joint { fixed: F::origin(), block: B::origin() }
    }
    fn normalize(&mut self) {
        self.fixed.normalize();
        self.block.normalize();
    }
    fn is_finite(&self) -> bool {
        self.fixed.is_finite() && self.block.is_finite()
    }
    fn name(v: &SVector<f64, D>) -> Self::Named {
        let (a, b) = split::<f64, DF, DB, D>(v);
        (F::name(&a), B::name(&b))
    }
    fn unname(n: &Self::Named) -> SVector<f64, D> {
        concat(&F::unname(&n.0), &B::unname(&n.1))
    }
}
