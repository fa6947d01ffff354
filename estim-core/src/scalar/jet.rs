//! [`Jet`]: the forward-mode dual number the derived Jacobians run on.
//!
//! # Why not num-dual's `DualSVec64`
//!
//! num-dual stores the derivative part as `Option<SVector<f64, N>>`, so a
//! constant costs no derivative arithmetic. But every operation matches on
//! the options, moves the whole `1 + N`-float value by memory (`memcpy` for
//! `N = 15`), and several of its arithmetic impls are not inlined into the
//! model: profiling the 15-DOF strapdown INS (`benches/ins.rs`) showed the
//! derived Jacobian spending its time in those calls and copies, about 25
//! times the instructions of the analytic one. Passes of fewer derivatives
//! each (chunked forward mode) made it slower still: the per-operation
//! overhead is paid once per pass, and it dominates.
//!
//! A `Jet` is a plain `Copy` struct, `re` and `[f64; N]`, with every
//! operation `#[inline(always)]`: the model, `⊞` and `⊟` inline into one
//! straight-line function whose derivative loops the compiler vectorises.
//! Constants carry zero derivatives and pay `N` multiply-adds where num-dual
//! paid a branch; on the models measured that trade wins by a wide margin.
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
// store whole SSE2 vectors at aligned addresses (the real part after them);
// measured 5-8 % on the 23-state INS prediction, whose packed jets are
// `Jet<12>` (104 bytes, padded to 112)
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

/// A real number that records which of up to 64 seeded directions it
/// depends on, instead of the derivatives along them: the sparsity pattern
/// of a model's Jacobian at one point, from one pass that costs little more
/// than an `f64` evaluation.
///
/// Its value is computed by the same `f64` operations as [`Jet`]'s, so a
/// model takes the same branches on both; where a `Jet`'s derivative along a
/// direction can be non-zero, the `Tracer` lists that direction (the rules
/// are the `Jet`'s with every coefficient taken as possibly non-zero, so
/// the pattern is a superset of the derivative's non-zeros: a product by an
/// exact zero still lists its directions). Functions that are piecewise
/// constant (`floor`, `signum`, ...) depend on nothing, as their `Jet`
/// derivative is zero. The derived Jacobians use it to pack the columns of
/// a sparse Jacobian into fewer derivatives ([`crate::jacobian`]).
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

macro_rules! assign_op {
    ([$($g:tt)*] $t:ty, $tr:ident $method:ident $op:tt) => {
        impl<$($g)*> $tr for $t {
            #[inline(always)]
            fn $method(&mut self, o: Self) {
                *self = *self $op o;
            }
        }
    };
}

/// The operations shared by [`Jet`] and [`Tracer`], written once over the
/// helpers each type defines for its derivative part (`constant`, `chain`,
/// `combine`, `sum`, `difference`, `no_eps`, `finite_eps`).
macro_rules! dual_number {
    ([$($g:tt)*] $t:ty) => {
        impl<$($g)*> From<f64> for $t {
            #[inline(always)]
            fn from(re: f64) -> Self {
                <$t>::constant(re)
            }
        }

        impl<$($g)*> PartialEq for $t {
            #[inline(always)]
            fn eq(&self, other: &Self) -> bool {
                self.re == other.re
            }
        }

        impl<$($g)*> PartialOrd for $t {
            #[inline(always)]
            fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
                self.re.partial_cmp(&other.re)
            }
        }

        // ---- arithmetic between jets -------------------------------------------

        impl<$($g)*> Add for $t {
            type Output = Self;
            #[inline(always)]
            fn add(self, o: Self) -> Self {
                Self { re: self.re + o.re, eps: Self::sum(&self.eps, &o.eps) }
            }
        }

        impl<$($g)*> Sub for $t {
            type Output = Self;
            #[inline(always)]
            fn sub(self, o: Self) -> Self {
                Self { re: self.re - o.re, eps: Self::difference(&self.eps, &o.eps) }
            }
        }

        impl<$($g)*> Mul for $t {
            type Output = Self;
            #[inline(always)]
            fn mul(self, o: Self) -> Self {
                Self { re: self.re * o.re, eps: Self::combine(o.re, &self.eps, self.re, &o.eps) }
            }
        }

        impl<$($g)*> Div for $t {
            type Output = Self;
            #[inline(always)]
            fn div(self, o: Self) -> Self {
                // (a/b)' = (a' - (a/b) b') / b; the value by a true division, so that
                // it is the f64 evaluation's to the bit
                let inv = 1.0 / o.re;
                let re = self.re / o.re;
                Self { re, eps: Self::combine(inv, &self.eps, -re * inv, &o.eps) }
            }
        }

        impl<$($g)*> Rem for $t {
            type Output = Self;
            #[inline(always)]
            fn rem(self, o: Self) -> Self {
                // a % b = a - trunc(a/b) b, trunc piecewise constant
                let k = (self.re / o.re).trunc();
                Self { re: self.re % o.re, eps: Self::combine(1.0, &self.eps, -k, &o.eps) }
            }
        }

        impl<$($g)*> Neg for $t {
            type Output = Self;
            #[inline(always)]
            fn neg(self) -> Self {
                self.chain(-self.re, -1.0)
            }
        }

        assign_op!([$($g)*] $t, AddAssign add_assign +);
        assign_op!([$($g)*] $t, SubAssign sub_assign -);
        assign_op!([$($g)*] $t, MulAssign mul_assign *);
        assign_op!([$($g)*] $t, DivAssign div_assign /);
        assign_op!([$($g)*] $t, RemAssign rem_assign %);

        // ---- arithmetic with plain f64 on the right ----------------------------

        impl<$($g)*> Add<f64> for $t {
            type Output = Self;
            #[inline(always)]
            fn add(self, o: f64) -> Self {
                Self { re: self.re + o, eps: self.eps }
            }
        }

        impl<$($g)*> Sub<f64> for $t {
            type Output = Self;
            #[inline(always)]
            fn sub(self, o: f64) -> Self {
                Self { re: self.re - o, eps: self.eps }
            }
        }

        impl<$($g)*> Mul<f64> for $t {
            type Output = Self;
            #[inline(always)]
            fn mul(self, o: f64) -> Self {
                self.chain(self.re * o, o)
            }
        }

        impl<$($g)*> Div<f64> for $t {
            type Output = Self;
            #[inline(always)]
            fn div(self, o: f64) -> Self {
                self.chain(self.re / o, 1.0 / o)
            }
        }

        // ---- num-traits ----------------------------------------------------------

        impl<$($g)*> Zero for $t {
            #[inline(always)]
            fn zero() -> Self {
                <$t>::constant(0.0)
            }
            /// Zero in value and in every derivative (nalgebra may skip a term on it).
            #[inline(always)]
            fn is_zero(&self) -> bool {
                self.re == 0.0 && Self::no_eps(&self.eps)
            }
        }

        impl<$($g)*> One for $t {
            #[inline(always)]
            fn one() -> Self {
                <$t>::constant(1.0)
            }
        }

        impl<$($g)*> Num for $t {
            type FromStrRadixErr = <f64 as Num>::FromStrRadixErr;
            fn from_str_radix(s: &str, radix: u32) -> Result<Self, Self::FromStrRadixErr> {
                <f64 as Num>::from_str_radix(s, radix).map(<$t>::constant)
            }
        }

        impl<$($g)*> Signed for $t {
            #[inline(always)]
            fn abs(&self) -> Self {
                if self.re < 0.0 { -*self } else { *self }
            }
            fn abs_sub(&self, other: &Self) -> Self {
                if self.re <= other.re { <$t>::zero() } else { *self - *other }
            }
            #[inline(always)]
            fn signum(&self) -> Self {
                <$t>::constant(self.re.signum())
            }
            fn is_positive(&self) -> bool {
                self.re > 0.0
            }
            fn is_negative(&self) -> bool {
                self.re < 0.0
            }
        }

        impl<$($g)*> FromPrimitive for $t {
            fn from_i64(n: i64) -> Option<Self> {
                Some(<$t>::constant(n as f64))
            }
            fn from_u64(n: u64) -> Option<Self> {
                Some(<$t>::constant(n as f64))
            }
            fn from_f64(n: f64) -> Option<Self> {
                Some(<$t>::constant(n))
            }
        }

        // ---- approx: on the real part ---------------------------------------------

        impl<$($g)*> approx::AbsDiffEq for $t {
            type Epsilon = Self;
            fn default_epsilon() -> Self {
                <$t>::constant(f64::EPSILON)
            }
            fn abs_diff_eq(&self, other: &Self, epsilon: Self) -> bool {
                self.re.abs_diff_eq(&other.re, epsilon.re)
            }
        }

        impl<$($g)*> approx::RelativeEq for $t {
            fn default_max_relative() -> Self {
                <$t>::constant(f64::EPSILON)
            }
            fn relative_eq(&self, other: &Self, epsilon: Self, max_relative: Self) -> bool {
                self.re.relative_eq(&other.re, epsilon.re, max_relative.re)
            }
        }

        impl<$($g)*> approx::UlpsEq for $t {
            fn default_max_ulps() -> u32 {
                4
            }
            fn ulps_eq(&self, other: &Self, epsilon: Self, max_ulps: u32) -> bool {
                self.re.ulps_eq(&other.re, epsilon.re, max_ulps)
            }
        }

        // ---- simba: one SIMD lane, subsets ----------------------------------------

        impl<$($g)*> SimdValue for $t {
            const LANES: usize = 1;
            type Element = Self;
            type SimdBool = bool;
            #[inline(always)]
            fn splat(val: Self) -> Self {
                val
            }
            #[inline(always)]
            fn extract(&self, _: usize) -> Self {
                *self
            }
            #[inline(always)]
            unsafe fn extract_unchecked(&self, _: usize) -> Self {
                *self
            }
            #[inline(always)]
            fn replace(&mut self, _: usize, val: Self) {
                *self = val;
            }
            #[inline(always)]
            unsafe fn replace_unchecked(&mut self, _: usize, val: Self) {
                *self = val;
            }
            #[inline(always)]
            fn select(self, cond: bool, other: Self) -> Self {
                if cond { self } else { other }
            }
        }

        impl<$($g)*> Field for $t {}

        impl<$($g)*> SubsetOf<$t> for $t {
            fn to_superset(&self) -> $t {
                *self
            }
            fn from_superset_unchecked(element: &$t) -> Self {
                *element
            }
            fn is_in_subset(_: &$t) -> bool {
                true
            }
        }

        impl<$($g)*> SubsetOf<$t> for f64 {
            fn to_superset(&self) -> $t {
                <$t>::constant(*self)
            }
            fn from_superset_unchecked(element: &$t) -> Self {
                element.re
            }
            fn is_in_subset(_: &$t) -> bool {
                true
            }
        }

        impl<$($g)*> SubsetOf<$t> for f32 {
            fn to_superset(&self) -> $t {
                <$t>::constant(f64::from(*self))
            }
            fn from_superset_unchecked(element: &$t) -> Self {
                element.re as f32
            }
            fn is_in_subset(_: &$t) -> bool {
                true
            }
        }

        // ---- the elementary functions: value and first derivative -----------------

        impl<$($g)*> ComplexField for $t {
            type RealField = Self;

            #[inline(always)]
            fn from_real(re: Self) -> Self {
                re
            }
            #[inline(always)]
            fn real(self) -> Self {
                self
            }
            #[inline(always)]
            fn imaginary(self) -> Self {
                <$t>::zero()
            }
            #[inline(always)]
            fn modulus(self) -> Self {
                Signed::abs(&self)
            }
            #[inline(always)]
            fn modulus_squared(self) -> Self {
                self * self
            }
            #[inline(always)]
            fn argument(self) -> Self {
                <$t>::constant(if self.re < 0.0 { std::f64::consts::PI } else { 0.0 })
            }
            #[inline(always)]
            fn norm1(self) -> Self {
                Signed::abs(&self)
            }
            #[inline(always)]
            fn scale(self, factor: Self) -> Self {
                self * factor
            }
            #[inline(always)]
            fn unscale(self, factor: Self) -> Self {
                self / factor
            }
            #[inline(always)]
            fn floor(self) -> Self {
                <$t>::constant(self.re.floor())
            }
            #[inline(always)]
            fn ceil(self) -> Self {
                <$t>::constant(self.re.ceil())
            }
            #[inline(always)]
            fn round(self) -> Self {
                <$t>::constant(self.re.round())
            }
            #[inline(always)]
            fn trunc(self) -> Self {
                <$t>::constant(self.re.trunc())
            }
            #[inline(always)]
            fn fract(self) -> Self {
                Self { re: self.re.fract(), eps: self.eps }
            }
            #[inline(always)]
            fn mul_add(self, a: Self, b: Self) -> Self {
                // fused in the value, as f64's
                Self { re: self.re.mul_add(a.re, b.re), ..self * a + b }
            }
            #[inline(always)]
            fn abs(self) -> Self {
                Signed::abs(&self)
            }
            #[inline(always)]
            fn hypot(self, other: Self) -> Self {
                let h = self.re.hypot(other.re);
                if h == 0.0 {
                    return <$t>::zero();
                }
                Self { re: h, eps: Self::combine(self.re / h, &self.eps, other.re / h, &other.eps) }
            }
            #[inline(always)]
            fn recip(self) -> Self {
                let r = 1.0 / self.re;
                self.chain(r, -r * r)
            }
            #[inline(always)]
            fn conjugate(self) -> Self {
                self
            }
            #[inline(always)]
            fn sin(self) -> Self {
                let (s, c) = self.re.sin_cos();
                self.chain(s, c)
            }
            #[inline(always)]
            fn cos(self) -> Self {
                let (s, c) = self.re.sin_cos();
                self.chain(c, -s)
            }
            #[inline(always)]
            fn sin_cos(self) -> (Self, Self) {
                let (s, c) = self.re.sin_cos();
                (self.chain(s, c), self.chain(c, -s))
            }
            #[inline(always)]
            fn tan(self) -> Self {
                let t = self.re.tan();
                self.chain(t, 1.0 + t * t)
            }
            #[inline(always)]
            fn asin(self) -> Self {
                self.chain(self.re.asin(), 1.0 / (1.0 - self.re * self.re).sqrt())
            }
            #[inline(always)]
            fn acos(self) -> Self {
                self.chain(self.re.acos(), -1.0 / (1.0 - self.re * self.re).sqrt())
            }
            #[inline(always)]
            fn atan(self) -> Self {
                self.chain(self.re.atan(), 1.0 / (1.0 + self.re * self.re))
            }
            #[inline(always)]
            fn sinh(self) -> Self {
                self.chain(self.re.sinh(), self.re.cosh())
            }
            #[inline(always)]
            fn cosh(self) -> Self {
                self.chain(self.re.cosh(), self.re.sinh())
            }
            #[inline(always)]
            fn tanh(self) -> Self {
                let t = self.re.tanh();
                self.chain(t, 1.0 - t * t)
            }
            #[inline(always)]
            fn asinh(self) -> Self {
                self.chain(self.re.asinh(), 1.0 / (self.re * self.re + 1.0).sqrt())
            }
            #[inline(always)]
            fn acosh(self) -> Self {
                self.chain(self.re.acosh(), 1.0 / (self.re * self.re - 1.0).sqrt())
            }
            #[inline(always)]
            fn atanh(self) -> Self {
                self.chain(self.re.atanh(), 1.0 / (1.0 - self.re * self.re))
            }
            #[inline(always)]
            fn log(self, base: Self) -> Self {
                self.ln() / base.ln()
            }
            #[inline(always)]
            fn log2(self) -> Self {
                self.chain(self.re.log2(), 1.0 / (self.re * std::f64::consts::LN_2))
            }
            #[inline(always)]
            fn log10(self) -> Self {
                self.chain(self.re.log10(), 1.0 / (self.re * std::f64::consts::LN_10))
            }
            #[inline(always)]
            fn ln(self) -> Self {
                self.chain(self.re.ln(), 1.0 / self.re)
            }
            #[inline(always)]
            fn ln_1p(self) -> Self {
                self.chain(self.re.ln_1p(), 1.0 / (1.0 + self.re))
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                let s = self.re.sqrt();
                self.chain(s, 0.5 / s)
            }
            #[inline(always)]
            fn exp(self) -> Self {
                let e = self.re.exp();
                self.chain(e, e)
            }
            #[inline(always)]
            fn exp2(self) -> Self {
                let e = self.re.exp2();
                self.chain(e, e * std::f64::consts::LN_2)
            }
            #[inline(always)]
            fn exp_m1(self) -> Self {
                self.chain(self.re.exp_m1(), self.re.exp())
            }
            #[inline(always)]
            fn powi(self, n: i32) -> Self {
                if n == 0 {
                    return <$t>::one();
                }
                self.chain(self.re.powi(n), f64::from(n) * self.re.powi(n - 1))
            }
            #[inline(always)]
            fn powf(self, n: Self) -> Self {
                // d(x^n) = n x^(n-1) dx + ln(x) x^n dn; the second term only where
                // ln(x) exists, and only when the exponent varies at all
                let v = self.re.powf(n.re);
                let dx = if n.re == 0.0 { 0.0 } else { n.re * self.re.powf(n.re - 1.0) };
                let dn = if self.re > 0.0 { self.re.ln() * v } else { 0.0 };
                Self { re: v, eps: Self::combine(dx, &self.eps, dn, &n.eps) }
            }
            #[inline(always)]
            fn powc(self, n: Self) -> Self {
                self.powf(n)
            }
            #[inline(always)]
            fn cbrt(self) -> Self {
                let c = self.re.cbrt();
                self.chain(c, 1.0 / (3.0 * c * c))
            }
            #[inline(always)]
            fn is_finite(&self) -> bool {
                self.re.is_finite() && Self::finite_eps(&self.eps)
            }
            #[inline(always)]
            fn try_sqrt(self) -> Option<Self> {
                (self.re >= 0.0).then(|| ComplexField::sqrt(self))
            }
        }

        impl<$($g)*> RealField for $t {
            #[inline(always)]
            fn is_sign_positive(&self) -> bool {
                self.re.is_sign_positive()
            }
            #[inline(always)]
            fn is_sign_negative(&self) -> bool {
                self.re.is_sign_negative()
            }
            #[inline(always)]
            fn copysign(self, sign: Self) -> Self {
                if self.re.is_sign_negative() == sign.re.is_sign_negative() { self } else { -self }
            }
            #[inline(always)]
            fn max(self, other: Self) -> Self {
                if other.re > self.re || self.re.is_nan() { other } else { self }
            }
            #[inline(always)]
            fn min(self, other: Self) -> Self {
                if other.re < self.re || self.re.is_nan() { other } else { self }
            }
            #[inline(always)]
            fn clamp(self, min: Self, max: Self) -> Self {
                RealField::min(RealField::max(self, min), max)
            }
            #[inline(always)]
            fn atan2(self, other: Self) -> Self {
                // ∂atan2(y, x) = (x dy - y dx) / (x² + y²)
                let (y, x) = (self.re, other.re);
                let r2 = x * x + y * y;
                Self { re: y.atan2(x), eps: Self::combine(x / r2, &self.eps, -y / r2, &other.eps) }
            }
            fn min_value() -> Option<Self> {
                Some(<$t>::constant(f64::MIN))
            }
            fn max_value() -> Option<Self> {
                Some(<$t>::constant(f64::MAX))
            }
            fn pi() -> Self {
                <$t>::constant(std::f64::consts::PI)
            }
            fn two_pi() -> Self {
                <$t>::constant(std::f64::consts::TAU)
            }
            fn frac_pi_2() -> Self {
                <$t>::constant(std::f64::consts::FRAC_PI_2)
            }
            fn frac_pi_3() -> Self {
                <$t>::constant(std::f64::consts::FRAC_PI_3)
            }
            fn frac_pi_4() -> Self {
                <$t>::constant(std::f64::consts::FRAC_PI_4)
            }
            fn frac_pi_6() -> Self {
                <$t>::constant(std::f64::consts::FRAC_PI_6)
            }
            fn frac_pi_8() -> Self {
                <$t>::constant(std::f64::consts::FRAC_PI_8)
            }
            fn frac_1_pi() -> Self {
                <$t>::constant(std::f64::consts::FRAC_1_PI)
            }
            fn frac_2_pi() -> Self {
                <$t>::constant(std::f64::consts::FRAC_2_PI)
            }
            fn frac_2_sqrt_pi() -> Self {
                <$t>::constant(std::f64::consts::FRAC_2_SQRT_PI)
            }
            fn e() -> Self {
                <$t>::constant(std::f64::consts::E)
            }
            fn log2_e() -> Self {
                <$t>::constant(std::f64::consts::LOG2_E)
            }
            fn log10_e() -> Self {
                <$t>::constant(std::f64::consts::LOG10_E)
            }
            fn ln_2() -> Self {
                <$t>::constant(std::f64::consts::LN_2)
            }
            fn ln_10() -> Self {
                <$t>::constant(std::f64::consts::LN_10)
            }
        }
    };
}

dual_number!([const N: usize] Jet<N>);
dual_number!([] Tracer);
