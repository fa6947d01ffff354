//! [`Tracer`]: an `f64` that records which seeded directions it depends
//! on, the sparsity pattern of a derived Jacobian.

use nalgebra::{ComplexField, Field, RealField, SimdValue};
use num_traits::{FromPrimitive, Num, One, Signed, Zero};
use simba::scalar::SubsetOf;
use std::fmt;
use std::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Rem, RemAssign, Sub, SubAssign};

use super::dual_number::dual_number;

/// A real number that records which of up to 64 seeded directions it
/// depends on, instead of the derivatives along them: the sparsity pattern
/// of a model's Jacobian at one point, from one pass that costs little more
/// than an `f64` evaluation.
///
/// Its value is computed by the same `f64` operations as
/// [`Jet`](crate::Jet)'s, so a model takes the same branches on both; where a
/// `Jet`'s derivative along a direction can be non-zero, the `Tracer` lists
/// that direction (the rules are the `Jet`'s with every coefficient taken as
/// possibly non-zero, so the pattern is a superset of the derivative's
/// non-zeros: a product by an exact zero still lists its directions).
/// Functions that are piecewise constant (`floor`, `signum`, ...) depend on
/// nothing, as their `Jet` derivative is zero. The derived Jacobians use it
/// to pack the columns of a sparse Jacobian into fewer derivatives
/// ([`crate::jacobian`]).
///
/// # Example
///
/// ```
/// use estim_core::scalar::Tracer;
/// use nalgebra::{ComplexField, RealField};
/// // f(x, y, z) = x·y + sin(z) depends on all three; g = floor(x) + y on y only
/// let (x, y, z) = (Tracer::variable(1.5, 0), Tracer::variable(2.0, 1), Tracer::variable(0.3, 2));
/// let f = x * y + z.sin();
/// assert_eq!(f.dependencies(), 0b111);
/// assert_eq!((x.floor() + y).dependencies(), 0b010);
/// assert_eq!(f.re(), 1.5 * 2.0 + 0.3f64.sin());
/// assert_eq!(RealField::max(x, y).dependencies(), 0b010);
/// ```
#[derive(Clone, Copy, Debug)]
pub struct Tracer {
    re: f64,
    /// bit `k`: depends on direction `k`
    eps: u64,
}

impl Tracer {
    /// A constant: value `re`, depending on nothing.
    #[inline(always)]
    pub const fn constant(re: f64) -> Self {
        Tracer { re, eps: 0 }
    }

    /// Independent variable `index` (below 64; a larger index depends on
    /// nothing): value `re`, depending on itself.
    #[inline(always)]
    pub fn variable(re: f64, index: usize) -> Self {
        Tracer { re, eps: if index < 64 { 1 << index } else { 0 } }
    }

    /// Value `re` depending on the directions of mask `dependencies`.
    #[inline(always)]
    pub const fn depending(re: f64, dependencies: u64) -> Self {
        Tracer { re, eps: dependencies }
    }

    /// The value.
    #[inline(always)]
    pub const fn re(&self) -> f64 {
        self.re
    }

    /// The directions this value depends on, bit `k` for direction `k`.
    #[inline(always)]
    pub fn dependencies(&self) -> u64 {
        self.eps
    }

    #[inline(always)]
    fn chain(self, value: f64, _slope: f64) -> Self {
        Tracer { re: value, eps: self.eps }
    }

    #[inline(always)]
    fn combine(_a: f64, x: &u64, _b: f64, y: &u64) -> u64 {
        x | y
    }

    #[inline(always)]
    fn sum(x: &u64, y: &u64) -> u64 {
        x | y
    }

    #[inline(always)]
    fn difference(x: &u64, y: &u64) -> u64 {
        x | y
    }

    #[inline(always)]
    fn no_eps(eps: &u64) -> bool {
        *eps == 0
    }

    #[inline(always)]
    fn finite_eps(_eps: &u64) -> bool {
        true
    }
}

impl fmt::Display for Tracer {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} (depends on {:#b})", self.re, self.eps)
    }
}

dual_number!([] Tracer);
