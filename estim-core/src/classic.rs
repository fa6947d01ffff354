//! The seed story's first filters: the running average, the moving average
//! and the first-order low-pass, as streaming types.
//!
//! They come before the Kalman filter in every telling, and they are special
//! cases of it, which is why the examples put them side by side:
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

use crate::error::Error;
use nalgebra::SVector;
use serde::{Deserialize, Serialize};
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

/// The mean of every sample so far, updated recursively:
/// `x_n = x_{n-1} + (z_n - x_{n-1}) / n`.
///
/// The recursive form never holds the sum, so it cannot overflow and its
/// rounding stays at the level of the mean itself (the error of the update
/// is `O(ε |z_n - x_{n-1}| / n)`, Welford's argument), however long the run.
/// It is the Kalman filter of a constant (`F = 1`, `Q = 0`, `H = 1`) with
/// `P0 → ∞`: the gain `1/n` is that filter's `K_n` with the prior forgotten.
///
/// # References
///
/// Welford, "Note on a Method for Calculating Corrected Sums of Squares and
/// Products", Technometrics 4 (1962); the seed's first chapter (the average
/// filter).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RunningAverageSnapshot<S>")]
#[serde(bound(serialize = "S: Serialize", deserialize = "S: Sample + Deserialize<'de>"))]
pub struct RunningAverage<S = f64> {
    mean: Option<S>,
    count: u64,
}

/// A [`RunningAverage`] as deserialised, before its check.
#[derive(Deserialize)]
struct RunningAverageSnapshot<S> {
    mean: Option<S>,
    count: u64,
}

impl<S: Sample> TryFrom<RunningAverageSnapshot<S>> for RunningAverage<S> {
    type Error = Error;
    fn try_from(raw: RunningAverageSnapshot<S>) -> Result<Self, Error> {
        if raw.mean.is_some_and(|m| !m.all_finite()) {
            return Err(Error::NonFinite { what: "running average snapshot: mean" });
        }
        if raw.mean.is_some() != (raw.count > 0) {
            return Err(Error::InvalidParameter {
                what: "running average snapshot: count",
                value: raw.count as f64,
                expected: "0 exactly when there is no mean",
            });
        }
        Ok(Self { mean: raw.mean, count: raw.count })
    }
}

impl<S: Sample> RunningAverage<S> {
    /// An average of no samples yet.
    pub fn new() -> Self {
        Self { mean: None, count: 0 }
    }

    /// How many samples have been averaged since the start or the last reset.
    pub fn count(&self) -> u64 {
        self.count
    }
}

impl<S: Sample> Default for RunningAverage<S> {
    fn default() -> Self {
        Self::new()
    }
}

impl<S: Sample> StreamFilter for RunningAverage<S> {
    type Sample = S;

    fn push(&mut self, z: S) -> Result<S, Error> {
        check_sample(&z)?;
        let n = self.count.saturating_add(1);
        let mean = match self.mean {
            None => z,
            Some(m) => {
                let step = z - m;
                // z - m overflows only for opposite values near f64::MAX;
                // divided first, the difference fits (n ≥ 2)
                if step.all_finite() { m + step / n as f64 } else { m + (z / n as f64 - m / n as f64) }
            }
        };
        if !mean.all_finite() {
            return Err(Error::NonFinite { what: "running average" });
        }
        self.mean = Some(mean);
        self.count = n;
        Ok(mean)
    }

    fn estimate(&self) -> Option<S> {
        self.mean
    }

    fn reset(&mut self) {
        *self = Self::new();
    }
}

/// `a + b` as the rounded sum and its exact rounding error (Knuth's
/// branch-free TwoSum): `s + e == a + b` exactly, for any magnitudes.
fn two_sum<S: Sample>(a: S, b: S) -> (S, S) {
    let s = a + b;
    let b_virtual = s - a;
    let a_virtual = s - b_virtual;
    (s, (a - a_virtual) + (b - b_virtual))
}

/// A sum carried as `high + low`, `low` collecting the rounding error of
/// every addition (Kahan–Babuška–Neumaier summation, with TwoSum so that no
/// comparison of magnitudes is needed and vectors work component by
/// component). Its error is `ε |Σ| + O(n ε²) Σ |xᵢ|`, against `O(n ε) Σ |xᵢ|`
/// for the plain sum.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
struct CompensatedSum<S> {
    high: S,
    low: S,
}

impl<S: Sample> CompensatedSum<S> {
    fn zero() -> Self {
        Self { high: S::zero(), low: S::zero() }
    }
    fn add(&mut self, x: S) {
        let (s, e) = two_sum(self.high, x);
        self.high = s;
        self.low = self.low + e;
    }
    fn value(&self) -> S {
        self.high + self.low
    }
}

/// `block_total - evicted + fresh`, each part with its compensation.
fn window_sum<S: Sample>(block_total: &CompensatedSum<S>, evicted: &CompensatedSum<S>, fresh: &CompensatedSum<S>) -> S {
    let mut total = *block_total;
    total.add(evicted.high * -1.0);
    total.add(evicted.low * -1.0);
    total.add(fresh.high);
    total.add(fresh.low);
    total.value()
}

/// The mean of the last `N` samples (fewer at the start: the mean of all so
/// far until `N` have arrived), in O(1) time per sample with a ring buffer.
///
/// # Why it does not drift
///
/// The textbook recursion `sum += z_new - z_oldest` adds and subtracts every
/// sample once, and each operation rounds: the error of the sum is a random
/// walk that grows with the length of the stream, not the window. After a
/// burst of large values has left the window, the rounding it caused stays in
/// the sum for ever (a burst at 10¹⁵ leaves an error of order 1 behind it).
///
/// Here no accumulator lives longer than one window. The stream is cut into
/// blocks of `N` samples (the ring buffer's laps). The window is always the
/// tail of the previous block plus the head of the current one, so its sum is
///
/// `block_total - evicted + fresh`
///
/// where `block_total` is the sum of the whole previous block, `evicted` the
/// sum of that block's samples that have left the window, and `fresh` the
/// sum of the current block's samples so far. `evicted` and `fresh` only ever
/// add (compensated: Knuth's TwoSum error terms carried alongside), and
/// when a lap completes, `fresh` is the whole window: it becomes the next
/// `block_total` and the other two restart from zero. So every figure in the
/// state is a sum of at most `N` samples, its error bounded by the window
/// alone, and a sample more than `2N` steps old has no trace left in the
/// state at all. Each step costs a handful of additions, with no periodic
/// re-summation and so no O(N) spike.
///
/// # Example
///
/// ```
/// use estim_core::classic::{MovingAverage, StreamFilter};
///
/// let mut f = MovingAverage::new(3).unwrap();
/// for z in [1.0, 2.0, 3.0, 10.0] {
///     f.push(z).unwrap();
/// }
/// assert!((f.estimate().unwrap() - 5.0).abs() < 1e-12); // (2 + 3 + 10) / 3
/// ```
///
/// # References
///
/// Knuth, TAOCP vol. 2, 4.2.2 (TwoSum); Neumaier, "Rundungsfehleranalyse
/// einiger Verfahren zur Summation endlicher Summen", ZAMM 54 (1974).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "MovingAverageSnapshot<S>")]
#[serde(bound(serialize = "S: Serialize", deserialize = "S: Sample + Deserialize<'de>"))]
pub struct MovingAverage<S = f64> {
    window: usize,
    /// The last `min(count, window)` samples; once full, `next` is the oldest.
    buffer: Vec<S>,
    next: usize,
    block_total: CompensatedSum<S>,
    evicted: CompensatedSum<S>,
    fresh: CompensatedSum<S>,
}

/// A [`MovingAverage`] as deserialised, before its check.
#[derive(Deserialize)]
struct MovingAverageSnapshot<S> {
    window: usize,
    buffer: Vec<S>,
    next: usize,
    block_total: CompensatedSum<S>,
    evicted: CompensatedSum<S>,
    fresh: CompensatedSum<S>,
}

impl<S: Sample> TryFrom<MovingAverageSnapshot<S>> for MovingAverage<S> {
    type Error = Error;
    fn try_from(raw: MovingAverageSnapshot<S>) -> Result<Self, Error> {
        let what = "moving average snapshot";
        let mut restored = Self::new(raw.window)?;
        if raw.buffer.len() > raw.window {
            return Err(Error::Dimension { what, expected: raw.window, found: raw.buffer.len() });
        }
        // filling, the cursor is unused and 0; full, it points into the ring
        let filling = raw.buffer.len() < raw.window;
        if (filling && raw.next != 0) || raw.next >= raw.window {
            return Err(Error::InvalidParameter {
                what: "moving average snapshot: next",
                value: raw.next as f64,
                expected: "0 while filling, below the window once full",
            });
        }
        let sums = [raw.block_total, raw.evicted, raw.fresh];
        if !raw.buffer.iter().all(Sample::all_finite) || !sums.iter().all(|c| c.high.all_finite() && c.low.all_finite())
        {
            return Err(Error::NonFinite { what });
        }
        restored.buffer.extend_from_slice(&raw.buffer);
        restored.next = raw.next;
        restored.block_total = raw.block_total;
        restored.evicted = raw.evicted;
        restored.fresh = raw.fresh;
        Ok(restored)
    }
}

impl<S: Sample> MovingAverage<S> {
    /// The mean of the last `window` samples. The buffer is allocated here,
    /// once; pushing never allocates.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidParameter`] for a window of 0, or one too large to
    /// allocate.
    pub fn new(window: usize) -> Result<Self, Error> {
        if window == 0 {
            return Err(Error::InvalidParameter { what: "window", value: 0.0, expected: "at least 1 sample" });
        }
        let mut buffer = Vec::new();
        buffer.try_reserve_exact(window).map_err(|_| Error::InvalidParameter {
            what: "window",
            value: window as f64,
            expected: "a buffer that fits in memory",
        })?;
        Ok(Self {
            window,
            buffer,
            next: 0,
            block_total: CompensatedSum::zero(),
            evicted: CompensatedSum::zero(),
            fresh: CompensatedSum::zero(),
        })
    }

    /// The window length `N`.
    pub fn window(&self) -> usize {
        self.window
    }

    /// How many samples the current mean is over: `min(count, N)`.
    pub fn len(&self) -> usize {
        self.buffer.len()
    }

    /// Whether no sample has arrived since the start or the last reset.
    pub fn is_empty(&self) -> bool {
        self.buffer.is_empty()
    }

    /// Whether `N` samples have arrived, so the mean is over a full window.
    pub fn is_full(&self) -> bool {
        self.buffer.len() == self.window
    }

    /// The sum of the samples in the window.
    fn sum(&self) -> S {
        window_sum(&self.block_total, &self.evicted, &self.fresh)
    }

    /// A lap of the ring is complete: the current block becomes the previous.
    fn start_block(&mut self) {
        self.block_total = self.fresh;
        self.evicted = CompensatedSum::zero();
        self.fresh = CompensatedSum::zero();
        self.next = 0;
    }
}

impl<S: Sample> StreamFilter for MovingAverage<S> {
    type Sample = S;

    fn push(&mut self, z: S) -> Result<S, Error> {
        check_sample(&z)?;
        // the new sums first, committed only once the mean is known finite
        let filling = self.buffer.len() < self.window;
        let mut fresh = self.fresh;
        fresh.add(z);
        let mut evicted = self.evicted;
        if !filling {
            // `next < window` always holds once full; `get` keeps that
            // reasoning out of the panic path
            if let Some(&oldest) = self.buffer.get(self.next) {
                evicted.add(oldest);
            }
        }
        let len = if filling { self.buffer.len() + 1 } else { self.window };
        let mean = window_sum(&self.block_total, &evicted, &fresh) / len as f64;
        if !mean.all_finite() {
            return Err(Error::NonFinite { what: "moving average (the window's sum is beyond f64's range)" });
        }
        self.fresh = fresh;
        self.evicted = evicted;
        if filling {
            // capacity was reserved: no allocation
            self.buffer.push(z);
            if self.buffer.len() == self.window {
                self.start_block();
            }
        } else {
            if let Some(slot) = self.buffer.get_mut(self.next) {
                *slot = z;
            }
            self.next += 1;
            if self.next == self.window {
                self.start_block();
            }
        }
        Ok(mean)
    }

    fn estimate(&self) -> Option<S> {
        if self.buffer.is_empty() { None } else { Some(self.sum() / self.buffer.len() as f64) }
    }

    fn reset(&mut self) {
        // keeps the allocation
        self.buffer.clear();
        self.next = 0;
        self.block_total = CompensatedSum::zero();
        self.evicted = CompensatedSum::zero();
        self.fresh = CompensatedSum::zero();
    }
}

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
