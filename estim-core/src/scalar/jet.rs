//! [`Jet`]: the forward-mode dual number the derived Jacobians run on.
//!
//! A `Jet` is a plain `Copy` struct, `[f64; N]` derivatives and a real part,
//! with every operation `#[inline(always)]`: the model, `⊞` and `⊟` inline
//! into one straight-line function whose derivative loops the compiler
//! vectorises. Each operation costs its `f64` counterpart plus `O(N)`
//! multiply-adds on the derivatives, constants included (they carry zero
//! derivatives instead of a branch). Why this shape and not num-dual's
//! `DualSVec64`: `docs/performance.md`.
//!
//! Its real part is computed by the same `f64` operations as a plain `f64`
//! evaluation, so the value a derived Jacobian's pass returns is the model's
//! `f64` result to the bit.
//!
//! It is first-order only, like num-dual's `DualSVec64`: the derivative of
//! every operation is the chain rule of its first derivative, and the
//! functions that are piecewise constant (`floor`, `round`, `signum`, ...)
//! have zero derivative instead of panicking.

use nalgebra::{ComplexField, Field, RealField, SimdValue};
use num_traits::{FromPrimitive, Num, One, Signed, Zero};
use simba::scalar::SubsetOf;
use std::fmt;
use std::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Rem, RemAssign, Sub, SubAssign};

use super::dual_number::dual_number;

/// A first-order dual number with `N` directional derivatives:
/// `re + Σ eps[i] ε_i`, `ε_i ε_j = 0`.
///
/// Comparisons (`==`, `<`, `max`, approx's `relative_eq` ...) look at the
/// real part only, as branches in a model should.
///
/// # Example
///
/// ```
/// use estim_core::{Jet, Real};
/// // f(x, y) = x² y at (3, 2): value 18, gradient (2xy, x²) = (12, 9)
/// let x = Jet::<2>::variable(3.0, 0);
/// let y = Jet::<2>::variable(2.0, 1);
/// let f = x * x * y;
/// assert_eq!(f.re(), 18.0);
/// assert_eq!(f.eps, [12.0, 9.0]);
/// ```
// derivatives first and 16-byte aligned: the derivative loops then load and
// store whole SSE2 vectors at aligned addresses (the real part after them)
#[derive(Clone, Copy, Debug)]
#[repr(C, align(16))]
pub struct Jet<const N: usize> {
    /// The derivatives along the `N` seeded directions.
    pub eps: [f64; N],
    /// The real part.
    pub re: f64,
}

impl<const N: usize> Jet<N> {
    /// A constant: value `re`, zero derivatives.
    #[inline(always)]
    pub const fn constant(re: f64) -> Self {
        Jet { re, eps: [0.0; N] }
    }

    /// Independent variable `index`: value `re`, derivative the unit vector
    /// `e_index`.
    ///
    /// # Panics
    ///
    /// When `index >= N`.
    #[inline(always)]
    pub fn variable(re: f64, index: usize) -> Self {
        let mut eps = [0.0; N];
        eps[index] = 1.0;
        Jet { re, eps }
    }

    /// Value `re` with derivative `e_index` when `index < N`, a constant
    /// otherwise (what [`Derivatives::seeded_at`](crate::Derivatives::seeded_at)
    /// gives for slot `index`, which [`Space::seed`](crate::Space::seed)
    /// uses).
    #[inline(always)]
    pub fn seeded(re: f64, index: usize) -> Self {
        let mut eps = [0.0; N];
        if index < N {
            eps[index] = 1.0;
        }
        Jet { re, eps }
    }

    /// `g(self)` by the chain rule, given `g(re)` and `g'(re)`.
    #[inline(always)]
    fn chain(self, value: f64, slope: f64) -> Self {
        let mut eps = self.eps;
        for e in &mut eps {
            *e *= slope;
        }
        Jet { re: value, eps }
    }

    /// `a · self.eps + b · other.eps`, the derivative of a product or
    /// quotient.
    #[inline(always)]
    fn combine(a: f64, x: &[f64; N], b: f64, y: &[f64; N]) -> [f64; N] {
        let mut eps = [0.0; N];
        for i in 0..N {
            eps[i] = a * x[i] + b * y[i];
        }
        eps
    }

    #[inline(always)]
    fn sum(x: &[f64; N], y: &[f64; N]) -> [f64; N] {
        let mut eps = *x;
        for (e, d) in eps.iter_mut().zip(y) {
            *e += d;
        }
        eps
    }

    #[inline(always)]
    fn difference(x: &[f64; N], y: &[f64; N]) -> [f64; N] {
        let mut eps = *x;
        for (e, d) in eps.iter_mut().zip(y) {
            *e -= d;
        }
        eps
    }

    #[inline(always)]
    fn no_eps(eps: &[f64; N]) -> bool {
        eps.iter().all(|e| *e == 0.0)
    }

    #[inline(always)]
    fn finite_eps(eps: &[f64; N]) -> bool {
        eps.iter().all(|e| e.is_finite())
    }
}

impl<const N: usize> fmt::Display for Jet<N> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} + {:?}ε", self.re, self.eps)
    }
}

dual_number!([const N: usize] Jet<N>);
