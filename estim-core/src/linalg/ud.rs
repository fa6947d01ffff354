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
/// read), or `None` when a pivot is not finite or negative beyond
/// rounding (below `-1e-9` of the largest variance: `p` is not a
/// covariance). A zero pivot, of a semi-definite `p`, gives a zero `D`
/// entry and a zero column of `U` above it. `N³ / 6` multiply-adds.
pub(crate) fn ud_factor<const N: usize>(p: &SMatrix<f64, N, N>) -> Option<SMatrix<f64, N, N>> {
    let scale = (0..N).map(|i| p[(i, i)]).fold(0.0, f64::max);
    let mut ud = SMatrix::<f64, N, N>::zeros();
    for j in (0..N).rev() {
        let mut dj = p[(j, j)];
        for k in j + 1..N {
            dj -= ud[(j, k)] * ud[(j, k)] * ud[(k, k)];
        }
        if !dj.is_finite() || dj < -1e-9 * scale {
            return None;
        }
        if dj > 0.0 {
            ud[(j, j)] = dj;
            for i in 0..j {
                let mut v = p[(i, j)];
                for k in j + 1..N {
                    v -= ud[(i, k)] * ud[(j, k)] * ud[(k, k)];
                }
                ud[(i, j)] = v / dj;
            }
        }
    }
    Some(ud)
}

/// `P = U D Uᵀ` from the factors, exactly symmetric: `D`'s columns
/// summed as `P = Σₖ dₖ uₖ uₖᵀ` on the upper triangle (column `k` of `U`
/// reaches rows and columns up to `k` only), then mirrored. `N³ / 6`
/// multiply-adds.
pub(crate) fn ud_product<const N: usize>(ud: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    let mut p = SMatrix::<f64, N, N>::zeros();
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
/// zeros below the diagonal.
pub(crate) fn ud_valid<const N: usize>(ud: &SMatrix<f64, N, N>) -> bool {
    (0..N).all(|j| ud[(j, j)] >= 0.0 && (0..N).all(|i| ud[(i, j)].is_finite() && (i <= j || ud[(i, j)] == 0.0)))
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
    let mut out = SMatrix::<f64, N, N>::zeros();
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
/// stay non-negative and `r` is never lost against `h P hᵀ`. A reading
/// that sees nothing (`h P hᵀ + r = 0`) changes nothing and has zero gain.
/// `1.5 N²` multiply-adds.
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
            ud[(j, j)] *= before / alpha;
        }
        // with nothing seen before j (r = 0 and the earlier terms zero) the
        // gain's earlier entries are zero and U's column stays as it is
        let lambda = if before > 0.0 { -f[j] / before } else { 0.0 };
        let column = &mut ud.as_mut_slice()[j * N..j * N + j];
        for (u, ki) in column.iter_mut().zip(k.iter_mut()) {
            let old = *u;
            *u = old + lambda * *ki;
            *ki += old * v[j];
        }
        k[j] = v[j];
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
fn unit_upper<const N: usize>(ud: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    SMatrix::<f64, N, N>::from_fn(|i, j| match i.cmp(&j) {
        std::cmp::Ordering::Less => ud[(i, j)],
        std::cmp::Ordering::Equal => 1.0,
        std::cmp::Ordering::Greater => 0.0,
    })
}

#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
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
