//! The streaming filters that come before the Kalman filter: the running
//! average, the moving average and the first-order low-pass.
//!
//! Two of them are special cases of the Kalman filter, which is why the
//! examples put them side by side with it:
//!
//! - [`RunningAverage`], `x_n = x_{n-1} + (z_n - x_{n-1}) / n`, is the
//!   Kalman filter of a constant (`F = 1`, `Q = 0`) started from no
//!   knowledge (`P0 → ∞`): its gain is exactly `1/n`.
//! - [`LowPass`], `x_n = x_{n-1} + α (z_n - x_{n-1})`, is the steady state of
//!   the Kalman filter of a random walk (`F = 1`, `Q > 0`): the gain settles
//!   on the Riccati fixed point `K∞`, and `α = K∞` is the same filter.
//! - [`MovingAverage`], the mean of the last `N` samples, has finite memory
//!   and no Kalman counterpart: it forgets a sample completely after `N`
//!   steps, which a recursive filter with one state cannot do.
//!
//! Each implements [`StreamFilter`] (`push` a sample, read the estimate,
//! `reset`) over any [`Sample`]: `f64` or a fixed-size vector
//! (`SVector<f64, N>`, filtered component by component). A NaN or infinite
//! sample is refused with [`Error::NonFinite`] and leaves the filter as it
//! was; a bad parameter is refused by the constructor with
//! [`Error::InvalidParameter`].
//!
//! Each serialises with serde, and a restored filter continues bit for bit;
//! restoring checks the snapshot as the constructors check their arguments,
//! so a corrupt one is an error, not a filter that misbehaves later.

mod low_pass;
mod moving_average;
mod running_average;

pub use low_pass::LowPass;
pub use moving_average::MovingAverage;
pub use running_average::RunningAverage;

use crate::error::Error;
use nalgebra::SVector;
use std::fmt::Debug;
use std::ops::{Add, Div, Mul, Sub};

/// A value a [`StreamFilter`] averages: closed under addition, subtraction
/// and scaling by `f64`, with a zero. Implemented for `f64` and
/// `SVector<f64, N>` (component by component).
///
/// # Example
///
/// ```
/// use estim_core::classic::{MovingAverage, Sample, StreamFilter};
/// use std::ops::{Add, Div, Mul, Sub};
///
/// /// A reading of temperature and pressure, averaged field by field.
/// #[derive(Clone, Copy, Debug)]
/// struct Weather { celsius: f64, hpa: f64 }
///
/// impl Add for Weather {
///     type Output = Self;
///     fn add(self, o: Self) -> Self { Weather { celsius: self.celsius + o.celsius, hpa: self.hpa + o.hpa } }
/// }
/// impl Sub for Weather {
///     type Output = Self;
///     fn sub(self, o: Self) -> Self { Weather { celsius: self.celsius - o.celsius, hpa: self.hpa - o.hpa } }
/// }
/// impl Mul<f64> for Weather {
///     type Output = Self;
///     fn mul(self, k: f64) -> Self { Weather { celsius: self.celsius * k, hpa: self.hpa * k } }
/// }
/// impl Div<f64> for Weather {
///     type Output = Self;
///     fn div(self, k: f64) -> Self { Weather { celsius: self.celsius / k, hpa: self.hpa / k } }
/// }
/// impl Sample for Weather {
///     fn zero() -> Self { Weather { celsius: 0.0, hpa: 0.0 } }
///     fn all_finite(&self) -> bool { self.celsius.is_finite() && self.hpa.is_finite() }
/// }
///
/// let mut f = MovingAverage::new(2).unwrap();
/// f.push(Weather { celsius: 20.0, hpa: 1010.0 }).unwrap();
/// let mean = f.push(Weather { celsius: 22.0, hpa: 1012.0 }).unwrap();
/// assert!((mean.celsius - 21.0).abs() < 1e-12 && (mean.hpa - 1011.0).abs() < 1e-12);
/// assert!(f.push(Weather { celsius: f64::NAN, hpa: 1000.0 }).is_err());
/// ```
pub trait Sample:
    Copy + Debug + Add<Output = Self> + Sub<Output = Self> + Mul<f64, Output = Self> + Div<f64, Output = Self>
{
    /// The additive identity.
    fn zero() -> Self;

    /// Whether every component is finite (neither NaN nor infinite).
    fn all_finite(&self) -> bool;
}

impl Sample for f64 {
    fn zero() -> Self {
        0.0
    }
    fn all_finite(&self) -> bool {
        self.is_finite()
    }
}

impl<const N: usize> Sample for SVector<f64, N> {
    fn zero() -> Self {
        Self::zeros()
    }
    fn all_finite(&self) -> bool {
        self.iter().all(|v| v.is_finite())
    }
}

/// A filter over a stream of samples: push one, get the estimate.
///
/// A small core: [`push`](StreamFilter::push), [`estimate`](StreamFilter::estimate)
/// and [`reset`](StreamFilter::reset). Code written against it runs any of
/// the classic filters (and, behind a wrapper, a Kalman filter); it is object
/// safe, so `Vec<Box<dyn StreamFilter<Sample = f64>>>` holds several.
///
/// # Example
///
/// ```
/// use estim_core::classic::{LowPass, MovingAverage, RunningAverage, StreamFilter};
///
/// let mut filters: Vec<Box<dyn StreamFilter<Sample = f64>>> = vec![
///     Box::new(RunningAverage::new()),
///     Box::new(MovingAverage::new(2).unwrap()),
///     Box::new(LowPass::new(0.5).unwrap()),
/// ];
/// for f in &mut filters {
///     for z in [1.0, 2.0, 3.0] {
///         f.push(z).unwrap();
///     }
/// }
/// let last: Vec<f64> = filters.iter().filter_map(|f| f.estimate()).collect();
/// // mean of 1, 2, 3; mean of 2, 3; 1 → 1.5 → 2.25 (the first sample seeds the low-pass)
/// for (got, want) in last.iter().zip([2.0, 2.5, 2.25]) {
///     assert!((got - want).abs() < 1e-12);
/// }
/// // a NaN is refused and changes nothing
/// assert!(filters[0].push(f64::NAN).is_err());
/// assert_eq!(filters[0].estimate(), Some(2.0));
/// ```
pub trait StreamFilter {
    /// The value filtered.
    type Sample: Sample;

    /// Takes sample `z` and returns the new estimate.
    ///
    /// # Errors
    ///
    /// [`Error::NonFinite`] when `z` has a NaN or infinite component, or
    /// when the new estimate would not be finite (a moving average whose
    /// window sums beyond `f64`'s range); the filter is then exactly as
    /// before the call.
    fn push(&mut self, z: Self::Sample) -> Result<Self::Sample, Error>;

    /// The current estimate; `None` before the first sample (unless the
    /// filter was given a starting value).
    fn estimate(&self) -> Option<Self::Sample>;

    /// Forgets every sample: back to the state the constructor made.
    fn reset(&mut self);
}

fn check_sample<S: Sample>(z: &S) -> Result<(), Error> {
    if z.all_finite() { Ok(()) } else { Err(Error::NonFinite { what: "sample" }) }
}
