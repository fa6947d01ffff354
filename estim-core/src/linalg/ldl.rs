//! The `L D Lᵀ` factorisation of a small symmetric positive definite matrix.

use nalgebra::{SMatrix, SVector};

/// The factorisation `S = L D Lᵀ` (unit lower `L`, diagonal `D`) of a small
/// symmetric matrix, without square roots; `None` unless every pivot is
/// positive (the matrix is positive definite). Every update's gain and NIS,
/// and an [`Innovation`](crate::Innovation)'s likelihood and whitened
/// residual, come from it: code that needs the same numbers from an
/// innovation covariance (a Mahalanobis distance, say) uses it too. Cost:
/// `M³ / 6` multiply-adds, a solve `M²`.
///
/// ```
/// use estim_core::Ldl;
/// use nalgebra::{Matrix2, Vector2};
/// let s = Matrix2::new(4.0, 2.0, 2.0, 3.0);
/// let f = Ldl::new(&s).unwrap();
/// let x = f.solve(&Vector2::new(2.0, 1.0));
/// assert!((s * x - Vector2::new(2.0, 1.0)).amax() < 1e-12);
/// assert!((f.quadratic(&Vector2::new(2.0, 1.0)) - Vector2::new(2.0, 1.0).dot(&x)).abs() < 1e-12);
/// assert!(Ldl::new(&Matrix2::new(1.0, 2.0, 2.0, 1.0)).is_none());
/// ```
pub struct Ldl<const M: usize> {
    l: SMatrix<f64, M, M>,
    d: SVector<f64, M>,
    /// `1 / d`, so that solves multiply instead of divide
    d_inv: SVector<f64, M>,
}

impl<const M: usize> Ldl<M> {
    /// The factorisation of `s` (its lower triangle is read), or `None`
    /// when a pivot is not positive.
    #[inline(always)]
    pub fn new(s: &SMatrix<f64, M, M>) -> Option<Self> {
        let mut l = SMatrix::<f64, M, M>::identity();
        let mut d = SVector::<f64, M>::zeros();
        let mut d_inv = SVector::<f64, M>::zeros();
        for j in 0..M {
            let mut dj = s[(j, j)];
            for k in 0..j {
                dj -= l[(j, k)] * l[(j, k)] * d[k];
            }
            if dj.is_nan() || dj <= 0.0 {
                return None;
            }
            d[j] = dj;
            d_inv[j] = 1.0 / dj;
            for i in j + 1..M {
                let mut v = s[(i, j)];
                for k in 0..j {
                    v -= l[(i, k)] * l[(j, k)] * d[k];
                }
                l[(i, j)] = v * d_inv[j];
            }
        }
        Some(Ldl { l, d, d_inv })
    }

    /// `L⁻¹ b`.
    #[inline(always)]
    pub fn forward(&self, b: &SVector<f64, M>) -> SVector<f64, M> {
        let mut w = *b;
        for i in 0..M {
            for k in 0..i {
                w[i] -= self.l[(i, k)] * w[k];
            }
        }
        w
    }

    /// `S⁻¹ b`.
    #[inline(always)]
    pub fn solve(&self, b: &SVector<f64, M>) -> SVector<f64, M> {
        let mut x = self.forward(b);
        for i in 0..M {
            x[i] *= self.d_inv[i];
        }
        for i in (0..M).rev() {
            for k in i + 1..M {
                x[i] -= self.l[(k, i)] * x[k];
            }
        }
        x
    }

    /// `B S⁻¹` for a `D × M` matrix `B`: row `r` is [`Ldl::solve`] of row
    /// `r` (`S` is symmetric), by the same operations in the same order,
    /// so the same numbers; done a column of `B` at a time, so the
    /// substitutions run down contiguous columns for all rows together
    /// (a gain `K = U S⁻¹` of 15 rows in one pass instead of 15 solves).
    /// Cost `D M²`.
    #[inline(always)]
    pub fn solve_rows<const D: usize>(&self, b: &SMatrix<f64, D, M>) -> SMatrix<f64, D, M> {
        let mut x = *b;
        let xs = x.as_mut_slice();
        // forward: column i of L⁻¹ applied to each row
        for i in 0..M {
            let (done, rest) = xs.split_at_mut(i * D);
            let column = &mut rest[..D];
            for k in 0..i {
                let l = self.l[(i, k)];
                for (v, w) in column.iter_mut().zip(&done[k * D..(k + 1) * D]) {
                    *v -= l * w;
                }
            }
        }
        // D⁻¹, after all of L⁻¹ (as solve does)
        for (column, &d_inv) in xs.chunks_exact_mut(D).zip(self.d_inv.iter()) {
            for v in column.iter_mut() {
                *v *= d_inv;
            }
        }
        // backward: Lᵀ⁻¹
        for i in (0..M).rev() {
            let (head, done) = xs.split_at_mut((i + 1) * D);
            let column = &mut head[i * D..];
            for k in i + 1..M {
                let l = self.l[(k, i)];
                for (v, w) in column.iter_mut().zip(&done[(k - i - 1) * D..(k - i) * D]) {
                    *v -= l * w;
                }
            }
        }
        x
    }

    /// `ln det S`.
    pub fn log_det(&self) -> f64 {
        // one logarithm of the pivots' product while it is a normal number
        // (the pivots are positive), a sum of logarithms when it would
        // overflow or underflow
        let product: f64 = self.d.iter().product();
        if product.is_normal() { product.ln() } else { self.d.iter().map(|d| d.ln()).sum() }
    }

    /// `C⁻¹ b` for the Cholesky factor `C = L √D` of `S`: white with unit
    /// variance when `b ~ N(0, S)`.
    pub fn whiten(&self, b: &SVector<f64, M>) -> SVector<f64, M> {
        self.forward(b).component_div(&self.d.map(f64::sqrt))
    }

    /// `bᵀ S⁻¹ b`.
    #[inline(always)]
    pub fn quadratic(&self, b: &SVector<f64, M>) -> f64 {
        let w = self.forward(b);
        (0..M).map(|i| w[i] * w[i] * self.d_inv[i]).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix4, SMatrix};

    /// `solve_rows` is `solve` row by row, to the bit (the same operations
    /// in the same order), and `B S⁻¹` by nalgebra's inverse to 1e-12.
    #[test]
    fn rows_solve_as_each_row_does() {
        let a = Matrix4::from_fn(|i, j| ((i * 7 + j * 3) % 5) as f64 - 2.0);
        let s = a * a.transpose() + Matrix4::identity();
        let b = SMatrix::<f64, 9, 4>::from_fn(|i, j| (i as f64 - 4.0) * 0.3 + j as f64);
        let f = Ldl::new(&s).unwrap();
        let x = f.solve_rows(&b);
        for r in 0..9 {
            assert_eq!(x.row(r).transpose(), f.solve(&b.row(r).transpose()));
        }
        let want = b * s.try_inverse().unwrap();
        assert!((x - want).amax() < 1e-12 * want.amax());
    }
}
