//! The scalar a model is written over: `f64` for simulation and the UKF, dual
//! numbers for derived Jacobians ([`Jet`], this crate's own; num-dual's
//! work too).

mod jet;

pub use jet::Jet;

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

/// num-dual's dual number that carries `N` directional derivatives (the
/// derived Jacobians use [`Jet`], which is faster; this one remains for
/// models and tests that want num-dual).
pub type Dual<const N: usize> = DualSVec64<N>;
