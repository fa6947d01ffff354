//! The growing covariance: one dense symmetric `n × n` matrix on faer, of
//! which only the lower triangle (diagonal included) is kept up to date.
//!
//! Column-major storage makes the lower part of column `j` (rows `j..n`) one
//! contiguous slice, so the `O(n²)` update streams through memory once and
//! touches half the matrix: at 1000 landmarks in 2-D the triangle is 16 MB
//! of the full 32. The strict upper triangle is never read (it holds stale
//! numbers); every read of an entry above the diagonal goes to its mirror.
//! Rows and columns are appended with capacity doubling, so adding a block
//! costs `O(n)` amortised, not a copy of the matrix.

use faer::Mat;

/// The lower triangle of a symmetric matrix that grows and shrinks.
#[derive(Clone, Debug)]
pub(crate) struct Lower {
    m: Mat<f64>,
    /// The rows and columns reserved (faer does not report its capacity).
    capacity: usize,
}

impl Lower {
    /// The zero matrix of size `n`.
    pub(crate) fn zeros(n: usize) -> Self {
        Self { m: Mat::zeros(n, n), capacity: n }
    }

    /// The size `n`.
    #[inline(always)]
    pub(crate) fn n(&self) -> usize {
        self.m.nrows()
    }

    /// Entry `(i, j)` of the symmetric matrix.
    #[inline(always)]
    pub(crate) fn get(&self, i: usize, j: usize) -> f64 {
        if i >= j { self.m[(i, j)] } else { self.m[(j, i)] }
    }

    /// Sets entry `(i, j)` and, implicitly, `(j, i)`.
    #[inline(always)]
    pub(crate) fn set(&mut self, i: usize, j: usize, v: f64) {
        if i >= j {
            self.m[(i, j)] = v;
        } else {
            self.m[(j, i)] = v;
        }
    }

    /// The stored matrix, to write through faer (only its lower triangle
    /// is meaningful).
    pub(crate) fn matrix_mut(&mut self) -> faer::MatMut<'_, f64> {
        self.m.as_mut()
    }

    /// Rows `j..n` of column `j`: the stored part of the column.
    #[inline(always)]
    pub(crate) fn lower_column(&self, j: usize) -> &[f64] {
        &self.m.col_as_slice(j)[j..]
    }

    /// Rows `j..n` of column `j`, to write.
    #[inline(always)]
    pub(crate) fn lower_column_mut(&mut self, j: usize) -> &mut [f64] {
        &mut self.m.col_as_slice_mut(j)[j..]
    }

    /// Rows `from..n` of column `j` (`from >= j`).
    #[inline(always)]
    pub(crate) fn column_from(&self, j: usize, from: usize) -> &[f64] {
        debug_assert!(from >= j);
        &self.m.col_as_slice(j)[from..]
    }

    /// Rows `from..n` of column `j` (`from >= j`), to write.
    #[inline(always)]
    pub(crate) fn column_from_mut(&mut self, j: usize, from: usize) -> &mut [f64] {
        debug_assert!(from >= j);
        &mut self.m.col_as_slice_mut(j)[from..]
    }

    /// Column `c` of the symmetric matrix, all `n` rows, into `out`: rows
    /// below `c` from row `c` of the earlier columns (one strided read
    /// each), the rest one slice copy.
    #[inline]
    pub(crate) fn column_into(&self, c: usize, out: &mut [f64]) {
        for (i, o) in out[..c].iter_mut().enumerate() {
            *o = self.m[(c, i)];
        }
        out[c..].copy_from_slice(self.lower_column(c));
    }

    /// `P -= K Uᵀ` on the lower triangle, for `n × m` column-major `k` and
    /// `u`: the rank-`m` part of an update. With `K = U S⁻¹` the product is
    /// symmetric, so the triangle is all of it; one pass over the stored
    /// half, `m` multiply-adds per entry. Inline, so that it is compiled
    /// with the optimisation of the crate that runs the filter (the
    /// workspace's dev profile optimises the model crates, not the core).
    #[inline]
    pub(crate) fn subtract_product(&mut self, k: &[f64], u: &[f64], m: usize) {
        let n = self.n();
        debug_assert!(k.len() == n * m && u.len() == n * m);
        for j in 0..n {
            let column = self.lower_column_mut(j);
            for c in 0..m {
                let ujc = u[c * n + j];
                let kc = &k[c * n + j..(c + 1) * n];
                for (p, kv) in column.iter_mut().zip(kc) {
                    *p -= kv * ujc;
                }
            }
        }
    }

    /// Appends `by` rows and columns of zeros, doubling the capacity when
    /// it runs out (the old entries are copied only then).
    pub(crate) fn grow(&mut self, by: usize) {
        let n = self.n() + by;
        if n > self.capacity {
            self.capacity = n.max(2 * self.n()).max(16);
            self.m.reserve(self.capacity, self.capacity);
        }
        self.m.resize_with(n, n, |_, _| 0.0);
    }

    /// Drops the last `by` rows and columns.
    pub(crate) fn shrink(&mut self, by: usize) {
        let n = self.n() - by;
        self.m.truncate(n, n);
    }

    /// The lower triangle packed column by column (`n (n + 1) / 2` values).
    pub(crate) fn packed(&self) -> Vec<f64> {
        let n = self.n();
        let mut out = Vec::with_capacity(n * (n + 1) / 2);
        for j in 0..n {
            out.extend_from_slice(self.lower_column(j));
        }
        out
    }

    /// The matrix of a packed lower triangle, or `None` when the length is
    /// not a triangle's of size `n`.
    pub(crate) fn from_packed(n: usize, values: &[f64]) -> Option<Self> {
        if values.len() != n * (n + 1) / 2 {
            return None;
        }
        let mut this = Self::zeros(n);
        let mut at = 0;
        for j in 0..n {
            let len = n - j;
            this.lower_column_mut(j).copy_from_slice(&values[at..at + len]);
            at += len;
        }
        Some(this)
    }

    /// The full symmetric matrix, both triangles written (an `n × n` copy).
    pub(crate) fn full(&self) -> Mat<f64> {
        let n = self.n();
        Mat::from_fn(n, n, |i, j| self.get(i, j))
    }

    /// Whether the symmetric matrix is positive semi-definite: a Cholesky
    /// factorisation of it plus a jitter of `1e-12` of its largest entry
    /// (the tolerance [`check_covariance`](crate::check_covariance) gives a
    /// semi-definite matrix) succeeds. `O(n³ / 3)` by faer.
    pub(crate) fn semi_definite(&self) -> bool {
        let n = self.n();
        let scale =
            (0..n).map(|j| self.lower_column(j).iter().fold(0.0_f64, |a, v| a.max(v.abs()))).fold(0.0, f64::max);
        let jitter = 1e-12 * scale.max(f64::MIN_POSITIVE);
        let a = Mat::from_fn(n, n, |i, j| {
            if i > j {
                self.m[(i, j)]
            } else if i == j {
                self.m[(i, i)] + jitter
            } else {
                0.0
            }
        });
        faer::linalg::solvers::Llt::new(a.as_ref(), faer::Side::Lower).is_ok()
    }
}
