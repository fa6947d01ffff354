//! Checks of the numbers that enter and leave a step: covariances, time
//! steps, finiteness. Each failure names what was wrong.

use crate::error::Error;
use nalgebra::SMatrix;

/// Checks that `m` is a covariance: finite, symmetric (to 1e-9 of its largest
/// entry), with a non-negative diagonal, and positive definite (or only
/// semi-definite when `semi` is set, as process and sensor noise may be).
///
/// # Errors
///
/// [`Error::NonFinite`], [`Error::NotSymmetric`], [`Error::NegativeVariance`]
/// or [`Error::NotPositiveDefinite`], naming `what`.
pub fn check_covariance<const N: usize>(what: &'static str, m: &SMatrix<f64, N, N>, semi: bool) -> Result<(), Error> {
    if m.iter().any(|v| !v.is_finite()) {
        return Err(Error::NonFinite { what });
    }
    let scale = m.amax().max(f64::MIN_POSITIVE);
    for i in 0..N {
        if m[(i, i)] < 0.0 {
            return Err(Error::NegativeVariance { what, index: i, value: m[(i, i)] });
        }
        for j in 0..i {
            let difference = (m[(i, j)] - m[(j, i)]).abs();
            if difference > 1e-9 * scale {
                return Err(Error::NotSymmetric { what, row: i, col: j, difference });
            }
        }
    }
    let factored = if semi { cholesky_semi(m).is_some() } else { m.cholesky().is_some() };
    if factored { Ok(()) } else { Err(Error::NotPositiveDefinite { what }) }
}

/// The lower Cholesky factor of `m`, or, when `m` is only semi-definite,
/// of `m` plus `1e-12` of its largest entry on the diagonal: zero
/// eigenvalues pass once a jitter far below the matrix's scale lifts them,
/// negative ones do not. The tolerance [`check_covariance`] gives a
/// semi-definite matrix.
fn cholesky_semi<const N: usize>(m: &SMatrix<f64, N, N>) -> Option<SMatrix<f64, N, N>> {
    let jitter = 1e-12 * m.amax().max(f64::MIN_POSITIVE);
    m.cholesky().or_else(|| (m + SMatrix::<f64, N, N>::identity() * jitter).cholesky()).map(|c| c.l())
}

pub(crate) fn check_dt(dt: f64) -> Result<(), Error> {
    // NaN is in no range
    if (0.0..f64::INFINITY).contains(&dt) { Ok(()) } else { Err(Error::InvalidTimeStep { dt }) }
}

/// Whether every entry of the upper triangle of `p` is finite: all of a
/// matrix that was mirrored from it, in half the reads.
#[inline(always)]
pub(crate) fn upper_finite<const N: usize>(p: &SMatrix<f64, N, N>) -> bool {
    let mut bad = false;
    for (j, column) in p.as_slice().chunks_exact(N).enumerate() {
        bad |= !all_finite(&column[..=j]);
    }
    !bad
}

/// A covariance a step produced: finite with a non-negative diagonal.
#[inline]
#[cfg_attr(not(feature = "growing"), allow(dead_code))] // the growing state's small blocks
pub(crate) fn check_result<const N: usize>(what: &'static str, p: &SMatrix<f64, N, N>) -> Result<(), Error> {
    check_finite(what, p.as_slice())?;
    check_diagonal(what, p)
}

/// `Err(NonFinite { what })` unless every value is finite.
#[inline(always)]
pub(crate) fn check_finite(what: &'static str, values: &[f64]) -> Result<(), Error> {
    if all_finite(values) { Ok(()) } else { Err(Error::NonFinite { what }) }
}

#[inline(always)]
pub(crate) fn all_finite(values: &[f64]) -> bool {
    // one pass, no early exit and no chain of float additions (a sum of
    // `v * 0` waits on every addition): the or of independent comparisons
    // vectorises
    !values.iter().fold(false, |bad, v| bad | !v.is_finite())
}

/// Whether every value is at most `limit` in size (so finite, not NaN),
/// by the same vectorisable fold as [`all_finite`].
#[inline(always)]
#[allow(clippy::neg_cmp_op_on_partial_ord)] // a NaN must count as out of bounds
pub(crate) fn all_within(values: &[f64], limit: f64) -> bool {
    !values.iter().fold(false, |bad, v| bad | !(v.abs() <= limit))
}

/// Checks the noise covariance's diagonal before a step: a negative variance
/// can hide in a result that looks fine.
#[inline(always)]
pub(crate) fn check_diagonal<const N: usize>(what: &'static str, m: &SMatrix<f64, N, N>) -> Result<(), Error> {
    for i in 0..N {
        let v = m[(i, i)];
        if v < 0.0 {
            return Err(Error::NegativeVariance { what, index: i, value: v });
        }
    }
    Ok(())
}

/// Checks the process noise a model returned for a step: finite,
/// symmetric and positive semi-definite, as [`check_covariance`] with
/// `semi` (an indefinite `Q` would make `P` indefinite).
///
/// Cheap for the common diagonal `Q`: the bits of every off-diagonal entry
/// but the sign OR-ed together (zero exactly when each is `±0`; a NaN or an
/// infinity is not; integer ORs vectorise where a float sum, in its fixed
/// order, would not), then the variances; a `Q` with off-diagonal terms
/// passes Gershgorin's sufficient test (`q_ii ≥ Σ_j |q_ij|`, `O(D²)`) or a
/// Cholesky factorisation (`O(D³)`).
#[inline]
pub(crate) fn check_process_noise<const D: usize>(q: &SMatrix<f64, D, D>) -> Result<(), Error> {
    check_noise("process noise Q", q)
}

/// [`check_process_noise`] for any noise covariance (`R` too), named `what`.
#[inline]
#[allow(clippy::float_cmp)] // exact symmetry is Gershgorin's premise
pub(crate) fn check_noise<const D: usize>(what: &'static str, q: &SMatrix<f64, D, D>) -> Result<(), Error> {
    let entries = q.as_slice();
    // Column-major, the diagonal is every (D + 1)-th entry: in chunks of
    // D + 1 from the start, each chunk's first entry is the diagonal and
    // the D after it are off it (the last diagonal entry is left over),
    // so the off-diagonal OR runs in fixed-length loops that vectorise.
    let mut off = 0u64;
    if D >= 8 {
        for chunk in entries.chunks_exact(D + 1) {
            for v in &chunk[1..] {
                off |= v.to_bits() << 1;
            }
        }
    } else {
        // a small matrix's columns either side of the diagonal (measured
        // faster there than the chunks)
        for (j, column) in entries.chunks_exact(D).enumerate() {
            for v in column[..j].iter().chain(&column[j + 1..]) {
                off |= v.to_bits() << 1;
            }
        }
    }
    if off == 0 && (0..D).all(|i| q[(i, i)].is_finite()) {
        return check_diagonal(what, q);
    }
    // Gershgorin's test passes no NaN, no negative variance and nothing
    // asymmetric; all else, and the errors' names, from check_covariance
    let gershgorin = all_finite(entries)
        && (0..D).all(|i| {
            let off: f64 = (0..D).filter(|&j| j != i).map(|j| q[(i, j)].abs()).sum();
            q[(i, i)] >= off && (0..i).all(|j| q[(i, j)] == q[(j, i)])
        });
    if gershgorin { Ok(()) } else { check_covariance(what, q, true) }
}
