//! [`LowPass`]: the first-order low-pass filter (exponential moving
//! average), from a smoothing factor or a time constant.

use super::{Sample, StreamFilter, check_sample};
use crate::error::Error;
use serde::{Deserialize, Serialize};

/// The first-order low-pass filter (exponential moving average):
/// `x_n = x_{n-1} + α (z_n - x_{n-1})`, `0 < α ≤ 1`.
///
/// A unit step from `x_0 = 0` reaches `1 - (1 - α)^n` after `n` samples; the
/// weight of a sample `k` steps old is `α (1 - α)^k`. Built from a time
/// constant `τ` and sample period `dt`, `α = 1 - e^{-dt/τ}`, the filter's
/// step response at `t = n dt` equals the continuous RC filter's
/// `1 - e^{-t/τ}` exactly (for an input held between samples); the common
/// `α = dt / (τ + dt)` is the first-order approximation of it. With
/// `α = K∞`, the steady-state gain of the Kalman filter of a random walk, it
/// is that filter once converged.
///
/// By default the first sample seeds the estimate (no transient from an
/// arbitrary start); [`LowPass::starting_at`] gives a starting value instead.
///
/// # Example
///
/// ```
/// use estim_core::classic::{LowPass, StreamFilter};
///
/// let mut f = LowPass::new(0.5).unwrap().starting_at(0.0).unwrap();
/// for _ in 0..3 {
///     f.push(1.0).unwrap();
/// }
/// assert!((f.estimate().unwrap() - 0.875).abs() < 1e-12); // 1 - 0.5³
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "LowPassSnapshot<S>")]
#[serde(bound(serialize = "S: Serialize", deserialize = "S: Sample + Deserialize<'de>"))]
pub struct LowPass<S = f64> {
    alpha: f64,
    start: Option<S>,
    x: Option<S>,
}

/// A [`LowPass`] as deserialised, before its check.
#[derive(Deserialize)]
struct LowPassSnapshot<S> {
    alpha: f64,
    start: Option<S>,
    x: Option<S>,
}

impl<S: Sample> TryFrom<LowPassSnapshot<S>> for LowPass<S> {
    type Error = Error;
    fn try_from(raw: LowPassSnapshot<S>) -> Result<Self, Error> {
        let mut restored = Self::new(raw.alpha)?;
        if let Some(x0) = raw.start {
            restored = restored.starting_at(x0)?;
        }
        match raw.x {
            Some(x) if !x.all_finite() => return Err(Error::NonFinite { what: "low-pass snapshot: estimate" }),
            // a filter with a starting value always has an estimate
            None if raw.start.is_some() => {
                return Err(Error::InvalidParameter {
                    what: "low-pass snapshot: estimate",
                    value: f64::NAN,
                    expected: "present when a starting value is",
                });
            }
            _ => {}
        }
        restored.x = raw.x;
        Ok(restored)
    }
}

impl<S: Sample> LowPass<S> {
    /// A low-pass with smoothing factor `alpha` (the weight of each new
    /// sample), seeded by its first sample.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidParameter`] unless `0 < alpha ≤ 1` (NaN is refused).
    pub fn new(alpha: f64) -> Result<Self, Error> {
        // NaN fails both comparisons
        if !(alpha > 0.0 && alpha <= 1.0) {
            return Err(Error::InvalidParameter { what: "alpha", value: alpha, expected: "in (0, 1]" });
        }
        Ok(Self { alpha, start: None, x: None })
    }

    /// A low-pass with time constant `tau` at sample period `dt` (the same
    /// unit for both): `α = 1 - e^{-dt/τ}`.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidParameter`] unless `tau` and `dt` are finite and
    /// positive, and when `dt/τ` is so small that `α` underflows to zero.
    pub fn from_time_constant(tau: f64, dt: f64) -> Result<Self, Error> {
        if !(tau.is_finite() && tau > 0.0) {
            return Err(Error::InvalidParameter { what: "time constant tau", value: tau, expected: "finite and > 0" });
        }
        if !(dt.is_finite() && dt > 0.0) {
            return Err(Error::InvalidParameter { what: "sample period dt", value: dt, expected: "finite and > 0" });
        }
        // -expm1(-x) = 1 - e^{-x} without cancellation for small x
        Self::new(-(-dt / tau).exp_m1())
    }

    /// The same filter starting at `x0` instead of at its first sample
    /// (`reset` then returns to `x0`).
    ///
    /// # Errors
    ///
    /// [`Error::NonFinite`] when `x0` is not finite.
    pub fn starting_at(mut self, x0: S) -> Result<Self, Error> {
        if !x0.all_finite() {
            return Err(Error::NonFinite { what: "starting value" });
        }
        self.start = Some(x0);
        self.x = Some(x0);
        Ok(self)
    }

    /// The smoothing factor `α`.
    pub fn alpha(&self) -> f64 {
        self.alpha
    }

    /// The time constant this filter has at sample period `dt`:
    /// `τ = -dt / ln(1 - α)`, the inverse of
    /// [`from_time_constant`](LowPass::from_time_constant); zero for `α = 1`,
    /// which forgets instantly.
    pub fn time_constant(&self, dt: f64) -> f64 {
        // ln_1p(-α) = ln(1 - α), accurate for small α; -inf for α = 1
        -dt / (-self.alpha).ln_1p()
    }
}

impl<S: Sample> StreamFilter for LowPass<S> {
    type Sample = S;

    fn push(&mut self, z: S) -> Result<S, Error> {
        check_sample(&z)?;
        let x = match self.x {
            None => z,
            Some(x) => {
                let step = z - x;
                // z - x overflows only for opposite values near f64::MAX;
                // the weighted form cannot
                if step.all_finite() { x + step * self.alpha } else { x * (1.0 - self.alpha) + z * self.alpha }
            }
        };
        if !x.all_finite() {
            return Err(Error::NonFinite { what: "low-pass estimate" });
        }
        self.x = Some(x);
        Ok(x)
    }

    fn estimate(&self) -> Option<S> {
        self.x
    }

    fn reset(&mut self) {
        self.x = self.start;
    }
}
