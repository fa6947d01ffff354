//! The scalar a model is written over: `f64` for simulation and the UKF, dual
//! numbers for derived Jacobians ([`Jet`], this crate's own; num-dual's
//! work too), and [`Tracer`], which finds a Jacobian's sparsity pattern.
//! The operations `Jet` and `Tracer` share are written once, as macros
//! (`scalar/dual_number.rs`, `scalar/elementary.rs`).

mod dual_number;
mod elementary;
mod jet;
mod tracer;

pub use jet::Jet;
pub use tracer::Tracer;

use nalgebra::RealField;
use num_dual::{Dual64, DualSVec64};
use std::fmt::Debug;
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Sub, SubAssign};

/// A real scalar that models are generic over.
///
/// `f64`, [`Jet`] (the dual number the derived Jacobians use) and num-dual's
/// forward-mode dual numbers implement it, so one model definition is
/// evaluated in plain floats (UKF, simulation) and in duals (EKF Jacobians). All of nalgebra's [`RealField`] is available
/// (`sin_cos`, `atan2`, `sqrt`, `T::pi()` ...), plus arithmetic with plain
/// `f64` on the right: write `x * 2.0` and `-x + 1.0`, not `2.0 * x`.
///
/// `Real` deliberately does not include num-dual's `DualNum` as a
/// supertrait: both traits define `sin`, `sqrt` and friends, and having both
/// in scope makes every such call ambiguous in generic code.
///
/// # Example
///
/// ```
/// use estim_core::Real;
/// fn range<T: Real>(dx: T, dy: T) -> T {
///     (dx * dx + dy * dy).sqrt()
/// }
/// assert!((range(3.0, 4.0) - 5.0).abs() < 1e-12);
/// ```
pub trait Real:
    RealField
    + Copy
    + Debug
    + From<f64>
    + Add<f64, Output = Self>
    + Sub<f64, Output = Self>
    + Mul<f64, Output = Self>
    + Div<f64, Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + Send
    + Sync
    + 'static
{
    /// The real part: the value itself for `f64`, the non-derivative part of
    /// a dual number.
    fn re(&self) -> f64;
}

impl Real for f64 {
    #[inline(always)]
    fn re(&self) -> f64 {
        *self
    }
}

impl<const N: usize> Real for DualSVec64<N> {
    #[inline(always)]
    fn re(&self) -> f64 {
        self.re
    }
}

impl Real for Dual64 {
    #[inline(always)]
    fn re(&self) -> f64 {
        self.re
    }
}

impl<const N: usize> Real for Jet<N> {
    #[inline(always)]
    fn re(&self) -> f64 {
        self.re
    }
}

impl Real for Tracer {
    #[inline(always)]
    fn re(&self) -> f64 {
        Tracer::re(self)
    }
}

/// A dual number a state is seeded with for a derived Jacobian
/// ([`Space::seed`](crate::Space::seed)): [`Jet`] carries the derivatives
/// along its `N` slots, [`Tracer`] which of 64 directions a value depends on
/// (its slot `k` is direction `k`).
///
/// # Example
///
/// ```
/// use estim_core::scalar::{Derivatives, Jet, Tracer};
/// // y = 2 a - b from a (slot 0) and b (slot 1)
/// let (a, b) = (Jet::<2>::seeded_at(1.0, Some(0)), Jet::<2>::seeded_at(3.0, Some(1)));
/// let y = Jet::<2>::linear(-1.0, [(2.0, &a), (-1.0, &b)]);
/// assert_eq!((y.re, y.eps), (-1.0, [2.0, -1.0]));
/// let t = Tracer::linear(-1.0, [(2.0, &Tracer::seeded_at(1.0, Some(0))), (1.0, &Tracer::seeded_at(3.0, Some(5)))]);
/// assert_eq!(t.dependencies(), 0b100001);
/// ```
pub trait Derivatives: Real {
    /// Value `re`, no derivatives.
    fn value(re: f64) -> Self;

    /// Adds `d` to the derivative in slot `slot`; a slot beyond the
    /// number's capacity is left out (that direction stays constant).
    fn add_derivative(&mut self, slot: usize, d: f64);

    /// Value `re` with derivative 1 in `slot`, a constant for `None`.
    #[inline(always)]
    fn seeded_at(re: f64, slot: Option<usize>) -> Self {
        let mut v = Self::value(re);
        if let Some(s) = slot {
            v.add_derivative(s, 1.0);
        }
        v
    }

    /// Value `re` with derivatives `Σ c ∂y` over `terms = [(c, y), ...]`:
    /// a linear map of other numbers' derivatives.
    fn linear<const K: usize>(re: f64, terms: [(f64, &Self); K]) -> Self;

    /// `self - c` for a constant `c`: the derivatives kept as they are
    /// (what `self - Self::value(c)` gives, without the subtraction of
    /// zeros), the read-back of a flat output.
    fn minus_constant(&self, c: f64) -> Self;
}

impl<const N: usize> Derivatives for Jet<N> {
    #[inline(always)]
    fn value(re: f64) -> Self {
        Jet::constant(re)
    }
    #[inline(always)]
    fn add_derivative(&mut self, slot: usize, d: f64) {
        if let Some(e) = self.eps.get_mut(slot) {
            *e += d;
        }
    }
    /// Built whole, without a store to a variable index: a write of one
    /// lane read back as vectors stalls store forwarding, and a state
    /// seeds a jet per number.
    #[inline(always)]
    fn seeded_at(re: f64, slot: Option<usize>) -> Self {
        let slot = slot.unwrap_or(usize::MAX);
        Jet { re, eps: std::array::from_fn(|i| if i == slot { 1.0 } else { 0.0 }) }
    }
    #[inline(always)]
    fn linear<const K: usize>(re: f64, terms: [(f64, &Self); K]) -> Self {
        let mut eps = [0.0; N];
        for (c, y) in terms {
            for (e, d) in eps.iter_mut().zip(&y.eps) {
                *e += c * d;
            }
        }
        Jet { re, eps }
    }
    #[inline(always)]
    fn minus_constant(&self, c: f64) -> Self {
        Jet { re: self.re - c, eps: self.eps }
    }
}

impl Derivatives for Tracer {
    #[inline(always)]
    fn value(re: f64) -> Self {
        Tracer::constant(re)
    }
    #[inline(always)]
    fn add_derivative(&mut self, slot: usize, _d: f64) {
        *self = Tracer::depending(self.re(), self.dependencies() | Tracer::variable(0.0, slot).dependencies());
    }
    #[inline(always)]
    fn linear<const K: usize>(re: f64, terms: [(f64, &Self); K]) -> Self {
        Tracer::depending(re, terms.iter().fold(0, |m, (_, y)| m | y.dependencies()))
    }
    #[inline(always)]
    fn minus_constant(&self, c: f64) -> Self {
        Tracer::depending(self.re() - c, self.dependencies())
    }
}

/// num-dual's dual number that carries `N` directional derivatives (the
/// derived Jacobians use [`Jet`], which is faster; this one remains for
/// models and tests that want num-dual).
pub type Dual<const N: usize> = DualSVec64<N>;
