//! The elementary functions of [`Jet`](super::Jet) and
//! [`Tracer`](super::Tracer) (nalgebra's `ComplexField` and `RealField`),
//! written once as a macro that [`dual_number`](super::dual_number)
//! invokes: each value by the `f64` function, its derivative by the chain
//! rule of the first derivative; piecewise constant functions (`floor`,
//! `round`, `signum`, ...) have zero derivative.

/// `ComplexField` and `RealField` for a dual number `$t` with generics `$g`,
/// over the same helpers as `dual_number!`.
macro_rules! elementary_functions {
    ([$($g:tt)*] $t:ty) => {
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

pub(super) use elementary_functions;
