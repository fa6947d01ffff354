//! The inverse of a measurement of a block: where a reading puts a new
//! block, as a model written once and differentiated like the others.

use crate::model::Measurement;
use crate::scalar::Real;
use crate::space::{Cov, Jacobian, Joint, State, With};
use nalgebra::{Const, SMatrix};
use std::marker::PhantomData;

/// `(∂g/∂f, ∂g/∂z)` of an inverse model `b = g(f, z)`: what
/// [`InverseMeasurement::inverse_jacobian`] gives.
pub type InverseJacobian<F, B, Z> = (Jacobian<B, F>, Jacobian<B, Z>);

/// The inverse observation model of a sensor that sees the fixed part of a
/// [`GrowingEkf`](super::GrowingEkf) and one block: `b = g(f, z)`, the block
/// a reading `z` taken from `f` puts it at, so that `h(f, g(f, z)) = z`.
/// What initialises a landmark from its first sighting
/// ([`GrowingEkf::augment`](super::GrowingEkf::augment)).
///
/// Like [`Measurement::measure`], `invert` is written once over any scalar
/// and must branch on real parts only: the filter derives
/// `G = [∂g/∂f  ∂g/∂z]` by autodiff on the joint space `(f, z)` unless
/// [`inverse_jacobian`](Self::inverse_jacobian) gives it.
///
/// # Example
///
/// ```
/// use estim_core::growing::InverseMeasurement;
/// use estim_core::{Cov, Measurement, Real, space::Joint};
/// use nalgebra::{Matrix2, Vector2};
///
/// /// A landmark on a line seen at an offset from a 1-D robot position.
/// struct Offset;
/// impl Measurement<Joint<f64, f64, 2>> for Offset {
///     type Output = f64;
///     fn measure<T: Real>(&self, x: &Joint<T, T, 2>) -> T {
///         x.block - x.fixed
///     }
///     fn noise(&self, _x: &Joint<f64, f64, 2>) -> Cov<f64> {
///         nalgebra::Matrix1::new(0.01)
///     }
/// }
/// impl InverseMeasurement<f64, f64> for Offset {
///     type Reading = f64;
///     fn invert<T: Real>(&self, robot: &T, z: &T) -> T {
///         *robot + *z
///     }
/// }
/// assert_eq!(Offset.invert(&2.0, &3.0), 5.0);
/// # let _ = (Matrix2::<f64>::zeros(), Vector2::<f64>::zeros());
/// ```
pub trait InverseMeasurement<F: State, B: State> {
    /// The reading the block is made from (the sensor's measurement space).
    type Reading: State;

    /// `g(f, z)`: the block a reading `z` from the fixed part `f` puts it at.
    fn invert<T: Real>(&self, fixed: &With<F, T>, z: &With<Self::Reading, T>) -> With<B, T>;

    /// An analytic `(∂g/∂f, ∂g/∂z)`, when the model has one. `None`, the
    /// default, derives them.
    fn inverse_jacobian(&self, _fixed: &F, _z: &Self::Reading) -> Option<InverseJacobian<F, B, Self::Reading>> {
        None
    }
}

/// `g` seen as a measurement of the joint space `(f, z)`, so that the
/// core's Jacobian machinery derives `G` (its noise is never read).
pub(super) struct Inverted<'a, M, B>(pub &'a M, pub PhantomData<B>);

impl<F, B, Z, M, const DF: usize, const DB: usize, const D: usize> Measurement<Joint<F, Z, D>> for Inverted<'_, M, B>
where
    F: State<Dim = Const<DF>>,
    B: State<Dim = Const<DB>>,
    Z: State<Dim = Const<DB>>,
    M: InverseMeasurement<F, B, Reading = Z>,
{
    type Output = B;

    #[inline(always)]
    fn measure<T: Real>(&self, x: &Joint<With<F, T>, With<Z, T>, D>) -> With<B, T> {
        self.0.invert::<T>(&x.fixed, &x.block)
    }

    fn noise(&self, _x: &Joint<F, Z, D>) -> Cov<B> {
        SMatrix::<f64, DB, DB>::zeros()
    }

    fn jacobian(&self, x: &Joint<F, Z, D>) -> Option<SMatrix<f64, DB, D>> {
        let (gf, gz) = self.0.inverse_jacobian(&x.fixed, &x.block)?;
        Some(SMatrix::<f64, DB, D>::from_fn(|i, k| if k < DF { gf[(i, k)] } else { gz[(i, k - DF)] }))
    }
}
