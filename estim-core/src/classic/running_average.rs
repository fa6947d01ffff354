//! [`RunningAverage`]: the mean of every sample so far, updated
//! recursively in O(1) time and memory.

use super::{Sample, StreamFilter, check_sample};
use crate::error::Error;
use serde::{Deserialize, Serialize};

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
/// Products", Technometrics 4 (1962).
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
