//! The operations [`Jet`](super::Jet) and [`Tracer`](super::Tracer) share,
//! written once as macros over the helpers each type defines for its
//! derivative part (`constant`, `chain`, `combine`, `sum`, `difference`,
//! `no_eps`, `finite_eps`): comparisons and approx on the real part,
//! arithmetic with each other and with plain `f64` on the right,
//! num-traits and simba; the elementary functions are in
//! [`elementary`](super::elementary). The names in an expansion resolve
//! where the macro is invoked, so `jet.rs` and `tracer.rs` import the
//! traits it implements.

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

        $crate::scalar::dual_number::assign_op!([$($g)*] $t, AddAssign add_assign +);
        $crate::scalar::dual_number::assign_op!([$($g)*] $t, SubAssign sub_assign -);
        $crate::scalar::dual_number::assign_op!([$($g)*] $t, MulAssign mul_assign *);
        $crate::scalar::dual_number::assign_op!([$($g)*] $t, DivAssign div_assign /);
        $crate::scalar::dual_number::assign_op!([$($g)*] $t, RemAssign rem_assign %);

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

        $crate::scalar::elementary::elementary_functions!([$($g)*] $t);
    };
}

pub(super) use {assign_op, dual_number};
