//! The U-D factorisation `P = U D Uᵀ` (unit upper triangular `U`,
//! diagonal `D ≥ 0`) and the square-root filter's two steps on it:
//! Thornton's modified weighted Gram-Schmidt prediction and Bierman's
//! scalar update. The factors of an `N × N` covariance are kept in one
//! matrix, as Bierman keeps them: `D` on the diagonal (where `U`'s unit
//! diagonal is implied), `U` above it, zeros below.
//!
//! A covariance carried as factors stays positive semi-definite whatever
//! the rounding (`D ≥ 0` by construction), and the update never subtracts
//! numbers of `P`'s size to leave one of `R`'s: the factors of a prior
//! `1e20` times the noise come out of an update exact to rounding.
//!
//! # References
//!
//! - Bierman, *Factorization Methods for Discrete Sequential Estimation*
//!   (1977), ch. V (the U-D update) and VI (the factorisation).
//! - Thornton and Bierman, "Gram-Schmidt algorithms for covariance
//!   propagation", Int. J. Control 25(2) (1977).
//! - Grewal and Andrews, *Kalman Filtering: Theory and Practice* (4th ed.,
//!   2015), sections 6.5.4 and 6.6.3.

use nalgebra::{SMatrix, SVector};

/// The factors of a positive semi-definite `p` (its upper triangle is
/// read), or `None` when `p` is not one. A matrix only semi-definite to
/// within the checks' tolerance (indefinite by up to `1e-12` of its largest
/// entry, which [`check_covariance`](crate::check_covariance) lets through)
/// is factored with the checks' jitter, `p + 1e-12 max|p| I`, as they
/// factor it; an exactly semi-definite one without (a zero pivot gives a
/// zero `D` entry and a zero column of `U` above it, so `R = 0` adds
/// nothing). `N³ / 6` multiply-adds, twice when the jitter is needed.
pub(crate) fn ud_factor<const N: usize>(p: &SMatrix<f64, N, N>) -> Option<SMatrix<f64, N, N>> {
    let jitter = 1e-12 * p.amax().max(f64::MIN_POSITIVE);
    factor_within(p, jitter).or_else(|| factor_within(&(p + SMatrix::<f64, N, N>::identity() * jitter), jitter))
}

/// [`ud_factor`]'s pass: `None` for a pivot below `-tolerance`, or a zero
/// pivot whose column is not zero to within `tolerance` (`p` indefinite).
/// Each term is formed as `U_jk (U_ik d_k)`, whose inner product is
/// bounded by `p`'s entries, so no intermediate overflows where `p` does
/// not.
fn factor_within<const N: usize>(p: &SMatrix<f64, N, N>, tolerance: f64) -> Option<SMatrix<f64, N, N>> {
    let mut ud = super::zeroed::<N, N>();
    for j in (0..N).rev() {
        // w_k = U_jk d_k, a residual of p's row j (bounded by it)
        let w: [f64; N] = std::array::from_fn(|k| if k > j { ud[(j, k)] * ud[(k, k)] } else { 0.0 });
        let mut dj = p[(j, j)];
        for k in j + 1..N {
            dj -= ud[(j, k)] * w[k];
        }
        if !dj.is_finite() || dj < -tolerance {
            return None;
        }
        for i in 0..j {
            let mut v = p[(i, j)];
            for k in j + 1..N {
                v -= ud[(i, k)] * w[k];
            }
            if dj > 0.0 {
                ud[(i, j)] = v / dj;
            } else if v.is_nan() || v.abs() > tolerance {
                // a zero pivot with a correlation left over: indefinite
                return None;
            }
        }
        ud[(j, j)] = dj.max(0.0);
    }
    Some(ud)
}

/// `P = U D Uᵀ` from the factors, exactly symmetric: `D`'s columns
/// summed as `P = Σₖ dₖ uₖ uₖᵀ` on the upper triangle (column `k` of `U`
/// reaches rows and columns up to `k` only), then mirrored. `N³ / 6`
/// multiply-adds.
pub(crate) fn ud_product<const N: usize>(ud: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    let mut p = super::zeroed::<N, N>();
    for k in 0..N {
        let dk = ud[(k, k)];
        if dk == 0.0 {
            continue;
        }
        let mut w: [f64; N] = std::array::from_fn(|i| if i < k { ud[(i, k)] } else { 0.0 });
        w[k] = 1.0;
        for j in 0..=k {
            let c = dk * w[j];
            let column = &mut p.as_mut_slice()[j * N..j * N + j + 1];
            for (v, &wi) in column.iter_mut().zip(&w) {
                *v += wi * c;
            }
        }
    }
    for j in 0..N {
        for i in 0..j {
            p[(j, i)] = p[(i, j)];
        }
    }
    p
}

/// Whether `ud` holds factors as this module keeps them: finite, `D ≥ 0`,
/// zeros below the diagonal, and a zero column of `U` above every zero
/// entry of `D` (such a column multiplies nothing; every step here writes
/// it zero, so that nothing in it can overflow a later product).
pub(crate) fn ud_valid<const N: usize>(ud: &SMatrix<f64, N, N>) -> bool {
    (0..N).all(|j| {
        let dj = ud[(j, j)];
        dj >= 0.0
            && dj.is_finite()
            && (0..N).all(|i| {
                let v = ud[(i, j)];
                i == j || (v.is_finite() && (i < j || v == 0.0) && (i > j || dj > 0.0 || v == 0.0))
            })
    })
}

/// Thornton's prediction: the factors of `F P Fᵀ + Q` from those of `P`
/// (`ud`) and of `Q` (`q`), by modified weighted Gram-Schmidt
/// orthogonalisation of the rows of `W = [F U | U_Q]` weighted by
/// `diag(D, D_Q)`: `F P Fᵀ + Q = W diag(D, D_Q) Wᵀ`, and the rows taken
/// from the last up give `U⁺` and `D⁺` with `D⁺ ≥ 0` by construction (each
/// is a weighted sum of squares). `N³` for `F U` and `2 N³` for the
/// orthogonalisation.
pub(crate) fn thornton<const N: usize>(
    ud: &SMatrix<f64, N, N>,
    f: &SMatrix<f64, N, N>,
    q: &SMatrix<f64, N, N>,
) -> SMatrix<f64, N, N> {
    let d: [f64; N] = std::array::from_fn(|i| ud[(i, i)]);
    let dq: [f64; N] = std::array::from_fn(|i| q[(i, i)]);
    // the rows of W as the columns of Wᵀ = [(F U)ᵀ; U_Qᵀ], contiguous
    let mut a = (f * unit_upper(ud)).transpose();
    let mut b = unit_upper(q).transpose();
    let mut out = super::zeroed::<N, N>();
    for j in (0..N).rev() {
        let (ca, cb): ([f64; N], [f64; N]) = {
            let (aj, bj) = (a.column(j), b.column(j));
            (std::array::from_fn(|k| d[k] * aj[k]), std::array::from_fn(|k| dq[k] * bj[k]))
        };
        let dj = dot(a.column(j).as_slice(), &ca) + dot(b.column(j).as_slice(), &cb);
        out[(j, j)] = dj;
        if dj.is_nan() || dj <= 0.0 {
            // a direction with no weight (or a NaN the caller's check
            // names): U⁺'s column is zero, D⁺'s entry as computed
            continue;
        }
        let (aj, bj): ([f64; N], [f64; N]) = (std::array::from_fn(|k| a[(k, j)]), std::array::from_fn(|k| b[(k, j)]));
        for i in 0..j {
            let (ai, bi) = (&mut a.as_mut_slice()[i * N..(i + 1) * N], &mut b.as_mut_slice()[i * N..(i + 1) * N]);
            let uij = (dot(ai, &ca) + dot(bi, &cb)) / dj;
            out[(i, j)] = uij;
            for (v, w) in ai.iter_mut().zip(&aj) {
                *v -= uij * w;
            }
            for (v, w) in bi.iter_mut().zip(&bj) {
                *v -= uij * w;
            }
        }
    }
    out
}

/// Bierman's update of the factors by one scalar reading of `h δ` with
/// noise variance `r ≥ 0`: the factors of `P - P hᵀ h P / (h P hᵀ + r)` in
/// place, and the gain `k = P hᵀ / (h P hᵀ + r)` returned. `D`'s entries
/// are scaled by ratios in `[0, 1]` of sums of non-negative terms, so they
/// stay non-negative and `r` is not lost against `h P hᵀ`. A reading
/// that sees nothing (`h P hᵀ + r = 0`) changes nothing and has zero gain.
/// (Exact to rounding down to `r / (h P hᵀ)` of about `1e-300`, where
/// `r` itself nears the subnormals.) `1.5 N²` multiply-adds.
pub(crate) fn bierman<const N: usize>(ud: &mut SMatrix<f64, N, N>, h: &SVector<f64, N>, r: f64) -> SVector<f64, N> {
    // f = Uᵀ hᵀ, v = D f
    let f: [f64; N] = std::array::from_fn(|j| h[j] + dot(&ud.column(j).as_slice()[..j], &h.as_slice()[..j]));
    let v: [f64; N] = std::array::from_fn(|j| ud[(j, j)] * f[j]);
    let mut k = SVector::<f64, N>::zeros();
    let mut alpha = r;
    for j in 0..N {
        let before = alpha;
        alpha += f[j] * v[j];
        if alpha > 0.0 {
            // d before / alpha, the ratio first unless it underflows (a
            // reading 1e-300 against a prior 1e30: the ratio is below the
            // smallest normal, the product is not)
            let ratio = before / alpha;
            let dj = ud[(j, j)];
            ud[(j, j)] = if ratio >= 1e-200 { dj * ratio } else { (dj * before) / alpha };
        }
        // with nothing seen before j (r = 0 and the earlier terms zero) the
        // gain's earlier entries are zero and U's column stays as it is
        let lambda = if before > 0.0 { -f[j] / before } else { 0.0 };
        let column = &mut ud.as_mut_slice()[j * N..j * N + j];
        for (u, ki) in column.iter_mut().zip(k.iter_mut()) {
            let old = *u;
            // a zero gain entry leaves U as it is, whatever lambda (which
            // overflows when the reading's noise is tiny and nothing before
            // j was seen: inf times 0 would be NaN)
            if *ki != 0.0 {
                *u = old + lambda * *ki;
            }
            *ki += old * v[j];
        }
        k[j] = v[j];
        if ud[(j, j)] == 0.0 {
            // a direction now known exactly: its column multiplies nothing
            ud.as_mut_slice()[j * N..j * N + j].fill(0.0);
        }
    }
    if alpha > 0.0 { k / alpha } else { SVector::zeros() }
}

/// `x = U⁻¹ b` for the unit upper triangular `U` of `ud` (its diagonal is
/// not read), by back substitution.
pub(crate) fn unit_upper_solve<const N: usize, const C: usize>(
    ud: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, C>,
) -> SMatrix<f64, N, C> {
    let mut x = *b;
    for c in 0..C {
        for i in (0..N).rev() {
            let mut v = x[(i, c)];
            for k in i + 1..N {
                v -= ud[(i, k)] * x[(k, c)];
            }
            x[(i, c)] = v;
        }
    }
    x
}

/// `U` of the factors: the strict upper triangle, a unit diagonal.
pub(crate) fn unit_upper<const N: usize>(ud: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    SMatrix::<f64, N, N>::from_fn(|i, j| match i.cmp(&j) {
        std::cmp::Ordering::Less => ud[(i, j)],
        std::cmp::Ordering::Equal => 1.0,
        std::cmp::Ordering::Greater => 0.0,
    })
}

/// `a · b` in four interleaved partial sums (a sum in one chain waits on
/// each addition; four vectorise), then the remainder.
#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut lanes = [0.0; 4];
    let (ac, bc) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = ac.remainder().iter().zip(bc.remainder()).map(|(x, y)| x * y).sum();
    for (x, y) in ac.zip(bc) {
        for l in 0..4 {
            lanes[l] += x[l] * y[l];
        }
    }
    (lanes[0] + lanes[2]) + (lanes[1] + lanes[3]) + tail
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Vector3};

    /// A correlated covariance and a semi-definite one.
    fn covariances() -> [Matrix3<f64>; 2] {
        let l = Matrix3::new(2.0, 0.0, 0.0, 0.5, 1.0, 0.0, -0.3, 0.8, 0.7);
        // rank 2: the sum of two outer products
        let (a, b) = (Vector3::new(1.0, 2.0, -1.0), Vector3::new(0.5, -1.0, 3.0));
        [l * l.transpose(), a * a.transpose() + b * b.transpose()]
    }

    /// The factors multiply back to the matrix (to rounding), and are as
    /// this module keeps them.
    #[test]
    fn factor_then_product_is_the_matrix() {
        for p in covariances() {
            let ud = ud_factor(&p).unwrap();
            assert!(ud_valid(&ud));
            assert!((ud_product(&ud) - p).amax() < 1e-12 * p.amax(), "{}", ud_product(&ud) - p);
        }
        // an indefinite matrix is refused
        assert!(ud_factor(&Matrix3::new(1.0, 5.0, 0.0, 5.0, 1.0, 0.0, 0.0, 0.0, 1.0)).is_none());
    }

    /// Thornton's factors are those of the dense `F P Fᵀ + Q`.
    #[test]
    fn thornton_is_the_congruence_plus_noise() {
        let f = Matrix3::new(1.0, 0.1, 0.0, 0.0, 1.0, 0.1, 0.2, -0.3, 0.9);
        for p in covariances() {
            for q in covariances().into_iter().chain([Matrix3::from_diagonal(&Vector3::new(0.1, 0.0, 2.0))]) {
                let got = ud_product(&thornton(&ud_factor(&p).unwrap(), &f, &ud_factor(&q).unwrap()));
                let want = f * p * f.transpose() + q;
                assert!((got - want).amax() < 1e-12 * want.amax(), "{}", got - want);
            }
        }
    }

    /// Bierman's factors and gain are the textbook update's,
    /// `P - P hᵀ h P / (h P hᵀ + r)`, including a noiseless reading.
    #[test]
    fn bierman_is_the_textbook_update() {
        let h = Vector3::new(0.5, -1.0, 2.0);
        for p in covariances() {
            for r in [0.3, 0.0] {
                let mut ud = ud_factor(&p).unwrap();
                let k = bierman(&mut ud, &h, r);
                let s = (h.transpose() * p * h)[0] + r;
                let want_k = p * h / s;
                let want = p - want_k * (h.transpose() * p);
                assert!((k - want_k).amax() < 1e-12 * want_k.amax());
                assert!((ud_product(&ud) - want).amax() < 1e-12 * p.amax(), "{}", ud_product(&ud) - want);
            }
        }
    }
}
