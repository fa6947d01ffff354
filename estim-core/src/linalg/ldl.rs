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

    /// `ln det S`.
    pub fn log_det(&self) -> f64 {
        self.d.iter().map(|d| d.ln()).sum()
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
