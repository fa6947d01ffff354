//! Snapshots of a [`GrowingEkf`]: written as the estimates and the packed
//! lower triangle of the covariance, checked when read back.

use super::GrowingEkf;
use super::lower::Lower;
use crate::error::Error;
use crate::linalg::all_finite;
use crate::space::{Space, State};
use nalgebra::Const;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// What is written: the covariance as its lower triangle, column by
/// column (`n (n + 1) / 2` numbers), the only part the filter keeps.
#[derive(Serialize)]
struct Written<'a, F, B> {
    fixed: &'a F,
    blocks: &'a [B],
    covariance: Vec<f64>,
}

/// What is read, before it is checked.
#[derive(Deserialize)]
struct Read<F, B> {
    fixed: F,
    blocks: Vec<B>,
    covariance: Vec<f64>,
}

impl<F: State + Serialize, B: State + Serialize> Serialize for GrowingEkf<F, B> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        Written { fixed: &self.fixed, blocks: &self.blocks, covariance: self.p.packed() }.serialize(serializer)
    }
}

impl<'de, F, B, const DF: usize, const DB: usize> Deserialize<'de> for GrowingEkf<F, B>
where
    F: State<Dim = Const<DF>> + Deserialize<'de>,
    B: State<Dim = Const<DB>> + Deserialize<'de>,
{
    /// Reads a snapshot and refuses what no filter could have written
    /// ([`GrowingEkf::from_snapshot`]'s checks).
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let read = Read::<F, B>::deserialize(deserializer)?;
        GrowingEkf::from_snapshot(read.fixed, read.blocks, &read.covariance).map_err(serde::de::Error::custom)
    }
}

impl<F, B, const DF: usize, const DB: usize> GrowingEkf<F, B>
where
    F: State<Dim = Const<DF>>,
    B: State<Dim = Const<DB>>,
{
    /// A filter from the parts of a snapshot: the estimates, and the lower
    /// triangle of the covariance packed column by column, as serde writes
    /// it. Checked as a fixed-size [`Belief`](crate::Belief)'s snapshot is:
    /// finite, no negative variance, and positive semi-definite (a
    /// Cholesky factorisation with a jitter of `1e-12` of the largest
    /// entry, `O(n³ / 3)`: about 0.2 s at 1000 landmarks in 2-D).
    ///
    /// # Errors
    ///
    /// [`Error::NonFinite`] for a non-finite estimate or covariance entry,
    /// [`Error::Dimension`] when the covariance is not the triangle of the
    /// state's size, [`Error::NegativeVariance`], or
    /// [`Error::NotPositiveDefinite`] when it is not semi-definite.
    pub fn from_snapshot(fixed: F, blocks: Vec<B>, covariance: &[f64]) -> Result<Self, Error> {
        let what = "snapshot covariance P";
        if !fixed.is_finite() || !blocks.iter().all(Space::is_finite) {
            return Err(Error::NonFinite { what: "snapshot state" });
        }
        let n = DF + DB * blocks.len();
        let p = Lower::from_packed(n, covariance).ok_or(Error::Dimension {
            what: "snapshot covariance P (packed lower triangle)",
            expected: n * (n + 1) / 2,
            found: covariance.len(),
        })?;
        if !all_finite(covariance) {
            return Err(Error::NonFinite { what });
        }
        if let Some(index) = (0..n).find(|&i| p.get(i, i) < 0.0) {
            return Err(Error::NegativeVariance { what, index, value: p.get(index, index) });
        }
        if !p.semi_definite() {
            return Err(Error::NotPositiveDefinite { what });
        }
        Ok(Self { fixed, blocks, p, work: Vec::new() })
    }
}
