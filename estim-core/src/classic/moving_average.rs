//! [`MovingAverage`]: the mean of the last `N` samples in O(1) time per
//! sample, with compensated block sums so that its rounding error is
//! bounded by the window, not the length of the stream.

use super::{Sample, StreamFilter, check_sample};
use crate::error::Error;
use serde::{Deserialize, Serialize};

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
