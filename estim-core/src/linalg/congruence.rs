//! `A P Aᵀ (+ Q)` for symmetric `P`, computed on the upper triangle and
//! mirrored so that the result is exactly symmetric: as row and column
//! additions when `A` is the identity but for a few known entries
//! ([`Structure::NearIdentity`]), skipping the zeros of `A` by a row
//! [`Pattern`] from [`SPARSE_FROM`] columns up, densely below.

use nalgebra::SMatrix;

/// `P` made exactly symmetric: the upper triangle mirrored onto the lower.
/// (Mirroring, not averaging with the transpose: the two halves differ only
/// by rounding, and copying keeps the additions off the step's dependency
/// chain, which is what bounds a small filter's step time.)
#[inline(always)]
pub(crate) fn symmetrize<const N: usize>(p: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    let mut out = *p;
    for j in 0..N {
        for i in j + 1..N {
            out[(i, j)] = p[(j, i)];
        }
    }
    out
}

/// `A P Aᵀ` for symmetric `P`, exactly symmetric: only the upper triangle
/// is computed and then mirrored, which also saves the products the lower
/// half would repeat. From [`SPARSE_FROM`] columns up, the zeros of `A` are skipped (see
/// [`sparse_congruence_plus`]).
#[inline(always)]
pub(crate) fn congruence<const R: usize, const C: usize>(
    a: &SMatrix<f64, R, C>,
    p: &SMatrix<f64, C, C>,
) -> SMatrix<f64, R, R> {
    congruence_plus(a, p, None)
}

/// `A P Aᵀ + Q` for symmetric `P`, exactly symmetric: the upper triangle of
/// the sum, mirrored (the same numbers as mirroring `A P Aᵀ + Q` after
/// the sum, without the two temporaries). `Q` need not be symmetric; its
/// upper triangle is what counts.
#[inline(always)]
pub(crate) fn congruence_plus<const R: usize, const C: usize>(
    a: &SMatrix<f64, R, C>,
    p: &SMatrix<f64, C, C>,
    q: Option<&SMatrix<f64, R, R>>,
) -> SMatrix<f64, R, R> {
    let mut out = super::zeroed::<R, R>();
    congruence_plus_into(a, p, q, Structure::Unknown, &mut out);
    out
}

/// [`congruence_plus`] written into `out`: the step's hot path, so that the
/// result is not copied through each layer of the step.
/// `structure` is what is known of `A`'s non-zeros.
#[inline(always)]
pub(crate) fn congruence_plus_into<const R: usize, const C: usize>(
    a: &SMatrix<f64, R, C>,
    p: &SMatrix<f64, C, C>,
    q: Option<&SMatrix<f64, R, R>>,
    structure: Structure<'_, R>,
    out: &mut SMatrix<f64, R, R>,
) {
    if let Structure::NearIdentity(positions) = structure {
        return near_identity_congruence_plus(a, positions, p, q, out);
    }
    if C >= SPARSE_FROM {
        let pattern = match structure {
            Structure::Rows(rows) if C <= 64 => Some(Pattern::from_rows(rows)),
            _ => Pattern::new(a),
        };
        if let Some(pattern) = pattern {
            return sparse_congruence_plus(a, &pattern, p, q, out);
        }
    }
    let ap = a * p;
    for j in 0..R {
        for i in 0..=j {
            let mut v = 0.0;
            for k in 0..C {
                v += ap[(i, k)] * a[(j, k)];
            }
            if let Some(q) = q {
                v += q[(i, j)];
            }
            out[(i, j)] = v;
            out[(j, i)] = v;
        }
    }
}

/// From this many columns on, products with a Jacobian skip its zeros by a
/// [`Pattern`] (the Jacobians of bigger models are mostly structure: an
/// INS's `F` is the identity on its bias rows); below, the dense product is
/// cheaper than reading the pattern for the denser Jacobians small models
/// have (a 6-state attitude filter's, measured: docs/performance.md).
pub(crate) const SPARSE_FROM: usize = 8;

/// `Some(k)` when every row `m` of `h` is the unit vector `e_{k[m]}`: a
/// sensor that reads states directly (a position fix, a box detection's
/// `H = [I 0]`), whose `P Hᵀ` and `H P Hᵀ` are reads of `P`. At most
/// `M D` comparisons, stopping at the first entry that is neither 0 nor
/// the row's single 1 (for the small states below [`SPARSE_FROM`]; larger
/// ones ask their [`Pattern`], which they build anyway).
#[inline(always)]
pub(crate) fn selection<const M: usize, const D: usize>(h: &SMatrix<f64, M, D>) -> Option<[usize; M]> {
    let mut k = [0; M];
    for (m, k) in k.iter_mut().enumerate() {
        let mut found = None;
        for d in 0..D {
            let v = h[(m, d)];
            #[allow(clippy::float_cmp)] // exactly a unit row is what is read instead of multiplied
            let (zero, one) = (v == 0.0, v == 1.0);
            if one && found.is_none() {
                found = Some(d);
            } else if !zero {
                return None;
            }
        }
        *k = found?;
    }
    Some(k)
}

/// What a congruence knows beforehand of where `A` is not zero.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Structure<'a, const R: usize> {
    /// Nothing: from [`SPARSE_FROM`] columns up, `A` is scanned.
    Unknown,
    /// A superset of `A`'s non-zeros by rows (bit `k` of row `i`), as a
    /// packed derived Jacobian's traced pattern gives it.
    Rows(&'a [u64; R]),
    /// `A = I + E`, square, with `E`'s non-zeros at these off-diagonal
    /// `(row, column)` positions only, as [`near_identity_holds`] found (a
    /// linear model's
    /// [`transition_pattern`](crate::LinearProcess::transition_pattern)).
    NearIdentity(&'a [(usize, usize)]),
}

/// Whether `A = I + E` with `E` non-zero only at `positions`: `A` square
/// (at most 64 rows), the positions inside it, off the diagonal and each
/// listed once, and every other entry of `A` exactly the identity's (a NaN
/// anywhere else fails). `R C` comparisons without branches; for a
/// model's fixed positions and an `A` it builds in the same inlined code,
/// the compiler can decide most of them.
#[inline(always)]
pub(crate) fn near_identity_holds<const R: usize, const C: usize>(
    a: &SMatrix<f64, R, C>,
    positions: &[(usize, usize)],
) -> bool {
    if R != C || R > 64 {
        return false;
    }
    // the listed entries of each column, as a mask of rows
    let mut listed = [0u64; C];
    for &(i, c) in positions {
        if i >= R || c >= C || i == c || listed[c] >> i & 1 == 1 {
            return false;
        }
        listed[c] |= 1 << i;
    }
    let mut stray = 0u64;
    for (j, column) in a.as_slice().chunks_exact(R).enumerate() {
        let mut nonzero = 0u64;
        for (i, &v) in column.iter().enumerate() {
            let e = if i == j { v - 1.0 } else { v };
            #[allow(clippy::float_cmp)] // exactly the identity is what is skipped
            let keep = e != 0.0;
            nonzero |= u64::from(keep) << i;
        }
        stray |= nonzero & !listed[j];
    }
    stray == 0
}

/// `A P Aᵀ (+ Q)` for symmetric `P` and `A = I + E`, `E` non-zero only at
/// the off-diagonal `positions` ([`near_identity_holds`]): `B = P Aᵀ = P + P Eᵀ`
/// column by column (column `i` gains `e_ic P[:, c]`, contiguous), then
/// `A B = B + E B` on the upper triangle (row `i` gains `e_ic B[c, :]`),
/// mirrored. `2 nnz(E) C` products and a few copies of `P`.
#[inline(always)]
fn near_identity_congruence_plus<const R: usize, const C: usize>(
    a: &SMatrix<f64, R, C>,
    positions: &[(usize, usize)],
    p: &SMatrix<f64, C, C>,
    q: Option<&SMatrix<f64, R, R>>,
    out: &mut SMatrix<f64, R, R>,
) {
    // B = P Aᵀ = P + P Eᵀ differs from P only in the columns E has rows
    // in: those are built here (column i gains e_ic P[:, c]), the others
    // read from P where they are (a copy of all of P, then read back in
    // parts, waits on the copy's wide stores)
    let ps = p.as_slice();
    let mut changed = [[0.0; C]; C];
    let mut is_changed = 0u64;
    for &(i, c) in positions {
        let e = a[(i, c)];
        let column = &mut changed[i];
        if is_changed >> i & 1 == 0 {
            for (x, v) in column.iter_mut().enumerate() {
                *v = ps[i * C + x];
            }
            is_changed |= 1 << i;
        }
        for (x, v) in column.iter_mut().enumerate() {
            *v += e * ps[c * C + x];
        }
    }
    let b = |x: usize, j: usize| if is_changed >> j & 1 == 1 { changed[j][x] } else { ps[j * C + x] };
    // R = C: B's upper triangle is the result's before E's row additions
    for j in 0..R {
        for i in 0..=j {
            out[(i, j)] = b(i, j);
        }
    }
    for &(i, c) in positions {
        let e = a[(i, c)];
        for j in i..R {
            out[(i, j)] += e * b(c, j);
        }
    }
    for j in 0..R {
        for i in 0..=j {
            let v = match q {
                Some(q) => out[(i, j)] + q[(i, j)],
                None => out[(i, j)],
            };
            out[(i, j)] = v;
            out[(j, i)] = v;
        }
    }
}

/// The non-zero columns of each row of a matrix `A` of at most 64 columns
/// (NaN counts as non-zero, so that it reaches any product and the step's
/// finiteness check), as one bit mask per row: what the sparse products
/// below skip by. Read off `A` on every call (`R C` comparisons that
/// vectorise, nothing to declare or cache), so it is right for any model
/// and any step; or, for a packed derived `F`, taken from the pattern its
/// jets were traced with ([`Pattern::from_rows`]). The products walk a
/// mask's set bits, so there are no index lists to build: building them
/// was, for a 15-state `F` of 90 non-zeros, a sixth of the prediction
/// (docs/performance.md). Wider matrices take the dense products
/// ([`Pattern::new`] is `None`).
pub(crate) struct Pattern<const R: usize, const C: usize> {
    /// Bit `k` of `masks[i]`: `a_ik` is not zero.
    masks: [u64; R],
}

/// The set bits of a mask, lowest first.
#[derive(Clone, Copy)]
pub(crate) struct Bits(u64);

impl Iterator for Bits {
    type Item = usize;
    #[inline(always)]
    fn next(&mut self) -> Option<usize> {
        if self.0 == 0 {
            return None;
        }
        let k = self.0.trailing_zeros() as usize;
        self.0 &= self.0 - 1;
        Some(k)
    }
}

impl<const R: usize, const C: usize> Pattern<R, C> {
    /// `A`'s pattern, or `None` when it has more than 64 columns.
    #[inline(always)]
    pub(crate) fn new(a: &SMatrix<f64, R, C>) -> Option<Self> {
        if C > 64 {
            return None;
        }
        let mut masks = [0u64; R];
        // column by column (contiguous): each row's bit for this column,
        // compares and ORs the compiler packs two or four to a register
        for (k, column) in a.as_slice().chunks_exact(R).enumerate() {
            for (mask, &v) in masks.iter_mut().zip(column) {
                #[allow(clippy::float_cmp)] // an exact zero is what can be skipped
                let keep = v != 0.0;
                *mask |= u64::from(keep) << k;
            }
        }
        Some(Self { masks })
    }

    /// The pattern of a matrix whose non-zeros are known to lie in
    /// `rows` (bit `k` of row `i`; `C` ≤ 64): a packed derived Jacobian's,
    /// which the jets' tracer pass already found, so `A` is not scanned.
    /// Its entries outside the pattern are exact zeros, so skipping them
    /// changes no sum; the ones inside that happen to be zero add `0`.
    #[inline(always)]
    fn from_rows(rows: &[u64; R]) -> Self {
        Self { masks: *rows }
    }

    /// The non-zero columns of row `i`, in increasing order.
    #[inline(always)]
    fn row(&self, i: usize) -> Bits {
        Bits(self.masks[i])
    }

    /// [`selection`] from the masks: `Some(k)` when every row `m` of `a`
    /// is the unit vector `e_{k[m]}` (no scan of `a`; a branchy scan was a
    /// tenth of a 15-state update).
    #[inline(always)]
    pub(crate) fn selection(&self, a: &SMatrix<f64, R, C>) -> Option<[usize; R]> {
        let mut k = [0; R];
        for (m, k) in k.iter_mut().enumerate() {
            *k = self.unit(a, m)?;
        }
        Some(k)
    }

    /// `Some(k)` when row `i` of `a` is the unit vector `e_k`.
    #[inline(always)]
    fn unit(&self, a: &SMatrix<f64, R, C>, i: usize) -> Option<usize> {
        let m = self.masks[i];
        let k = m.trailing_zeros() as usize;
        #[allow(clippy::float_cmp)] // exactly one is what makes a copy exact
        (m.count_ones() == 1 && a[(i, k)] == 1.0).then_some(k)
    }

    /// `A B` by the rows of `A`: row `i` is `Σ_k a_ik B[k, :]` over the
    /// row's non-zeros, a copy for a unit row (the numbers of the dense
    /// product for finite `B`).
    #[inline(always)]
    pub(crate) fn times<const K: usize>(&self, a: &SMatrix<f64, R, C>, b: &SMatrix<f64, C, K>) -> SMatrix<f64, R, K> {
        SMatrix::from_fn(|i, j| match self.unit(a, i) {
            Some(k) => b[(k, j)],
            None => {
                let mut v = 0.0;
                for k in self.row(i) {
                    v += a[(i, k)] * b[(k, j)];
                }
                v
            }
        })
    }

    /// `P Aᵀ` for symmetric `P`: column `i` is `Σ_k a_ik P[:, k]`
    /// (contiguous columns), a copy for a unit row (multiplying by 1 is
    /// exact, so the numbers are those of the dense product).
    #[inline(always)]
    pub(crate) fn p_at(&self, a: &SMatrix<f64, R, C>, p: &SMatrix<f64, C, C>) -> SMatrix<f64, C, R> {
        // zeroed, then each column written where it stays (built from an
        // array of columns, the matrix was copied twice into place: a
        // sixth of a 15-state prediction's time)
        let mut pa = super::zeroed::<C, R>();
        for (i, column) in pa.as_mut_slice().chunks_exact_mut(C).enumerate() {
            if let Some(column) = column.first_chunk_mut::<C>() {
                self.p_at_column(a, p, i, column);
            }
        }
        pa
    }

    /// Column `i` of `P Aᵀ`, into `out` (zeroed).
    #[inline(always)]
    fn p_at_column(&self, a: &SMatrix<f64, R, C>, p: &SMatrix<f64, C, C>, i: usize, out: &mut [f64; C]) {
        let p = p.as_slice();
        match self.unit(a, i) {
            Some(k) => out.copy_from_slice(&p[k * C..(k + 1) * C]),
            // a column of at most 16 entries summed whole in registers (an
            // 8-entry block and a scalar tail of 7 were a third of a
            // 15-state prediction's instructions)
            None if C <= 16 => {
                for k in self.row(i) {
                    let aik = a[(i, k)];
                    let Some(column) = p[k * C..].first_chunk::<C>() else { continue };
                    for (s, v) in out.iter_mut().zip(column) {
                        *s += aik * v;
                    }
                }
            }
            None => {
                // in blocks of BLOCK entries summed in registers over the
                // row's non-zeros, then stored once: each entry is
                // 0 + a_ik1 P[., k1] + a_ik2 P[., k2] + ..., in the row's
                // order, the numbers of the plain product (a sum kept in
                // memory instead paid a load and a store per term, and the
                // stores bounded the product)
                const BLOCK: usize = 8;
                let row = self.row(i);
                let full = C / BLOCK * BLOCK;
                // the last block overlaps the one before when BLOCK does not
                // divide C: its first entries are summed twice, the same
                // terms in the same order, so to the same numbers (a scalar
                // tail of 7 for 23 states was 7 % of the prediction, perf)
                let last = (full < C).then_some(C - BLOCK);
                for start in (0..full).step_by(BLOCK).chain(last) {
                    let mut sum = [0.0; BLOCK];
                    for k in row {
                        let aik = a[(i, k)];
                        // a fixed-size block: the compiler unrolls it (always
                        // there: start + BLOCK <= C)
                        let Some(column) = p[k * C + start..].first_chunk::<BLOCK>() else { continue };
                        for (s, v) in sum.iter_mut().zip(column) {
                            *s += aik * v;
                        }
                    }
                    out[start..start + BLOCK].copy_from_slice(&sum);
                }
            }
        }
    }
}

/// `A P Aᵀ (+ Q)` skipping the zeros of `A`. The Jacobians of bigger models
/// are mostly structure: an INS's `F` is the identity on its 14 bias, field
/// and wind rows and has a few 3×3 blocks elsewhere, about 100 non-zeros of
/// 529, so the product costs `2 nnz(A) C` instead of `~1.5 R C²`: a third of
/// the dense cost there; a dense `A` costs only the scan more.
#[inline(always)]
fn sparse_congruence_plus<const R: usize, const C: usize>(
    a: &SMatrix<f64, R, C>,
    pattern: &Pattern<R, C>,
    p: &SMatrix<f64, C, C>,
    q: Option<&SMatrix<f64, R, R>>,
    out: &mut SMatrix<f64, R, R>,
) {
    let pa = pattern.p_at(a, p);
    sparse_times_transpose(a, pattern, &pa, q, out);
}

/// `A B + Q` for `B = P Aᵀ` (so symmetric): the second half of
/// [`sparse_congruence_plus`], on the upper triangle, mirrored.
/// `(A P Aᵀ)_ij = Σ_k a_jk (P Aᵀ)_ki`.
#[inline(always)]
fn sparse_times_transpose<const R: usize, const C: usize>(
    a: &SMatrix<f64, R, C>,
    pattern: &Pattern<R, C>,
    pa: &SMatrix<f64, C, R>,
    q: Option<&SMatrix<f64, R, R>>,
    out: &mut SMatrix<f64, R, R>,
) {
    let mut column = [0.0; R];
    for j in 0..R {
        let column = &mut column[..=j];
        match pattern.unit(a, j) {
            Some(k) => {
                for (i, v) in column.iter_mut().enumerate() {
                    *v = pa[(k, i)];
                }
            }
            None => {
                // k outside, i inside: the i are independent sums, so
                // they overlap instead of waiting on one chain of additions
                // (the same terms in the same order per entry)
                column.fill(0.0);
                for k in pattern.row(j) {
                    let ajk = a[(j, k)];
                    for (i, v) in column.iter_mut().enumerate() {
                        *v += ajk * pa[(k, i)];
                    }
                }
            }
        }
        for (i, &c) in column.iter().enumerate() {
            let v = match q {
                Some(q) => c + q[(i, j)],
                None => c,
            };
            out[(i, j)] = v;
            out[(j, i)] = v;
        }
    }
}

/// `P ← G P Gᵀ` in place, for `G` the identity but for the block `b` at
/// rows and columns `at..at + B`: only those rows and columns change
/// (`B` rows of `D` products of `B` terms, instead of a `D×D` congruence),
/// and the result is exactly symmetric (the block by [`congruence`], the
/// rest mirrored).
pub(crate) fn block_congruence<const D: usize, const B: usize>(
    p: &mut SMatrix<f64, D, D>,
    at: usize,
    b: &SMatrix<f64, B, B>,
) {
    if at + B > D {
        return;
    }
    let corner = congruence(b, &p.fixed_view::<B, B>(at, at).into_owned());
    // the block's rows outside the block: b times P's rows at..at + B
    for j in (0..D).filter(|j| !(at..at + B).contains(j)) {
        let old = p.fixed_view::<B, 1>(at, j).into_owned();
        let new = b * old;
        for a in 0..B {
            p[(at + a, j)] = new[a];
            p[(j, at + a)] = new[a];
        }
    }
    p.fixed_view_mut::<B, B>(at, at).copy_from(&corner);
}

#[cfg(test)]
mod congruence_tests {
    use super::*;

    /// The sparse path against nalgebra's plain `A P Aᵀ` (a second method),
    /// on a structured `A` like an INS's (identity rows, a row that copies
    /// another state, `e_6` in row 3) and on a dense one; a NaN in `A`
    /// reaches the result.
    #[test]
    fn sparse_congruence_is_the_product() {
        let mut a = SMatrix::<f64, 10, 10>::identity();
        for (i, j, v) in [(0, 3, 0.5), (1, 7, -2.0), (4, 4, 3.0), (9, 0, 1.5), (5, 8, 0.25), (3, 3, 0.0), (3, 6, 1.0)] {
            a[(i, j)] = v;
        }
        let b = SMatrix::<f64, 10, 10>::from_fn(|i, j| ((i * 7 + j * 3) % 11) as f64 / 11.0 - 0.4);
        let p = b * b.transpose() + SMatrix::<f64, 10, 10>::identity();
        for m in [a, b] {
            let plain = m * p * m.transpose();
            let ours = congruence(&m, &p);
            assert!((ours - plain).amax() < 1e-12 * plain.amax(), "{}", (ours - plain).amax());
            assert_eq!(ours, ours.transpose());
        }
        a[(2, 5)] = f64::NAN;
        assert!(congruence(&a, &p).iter().any(|v| v.is_nan()));
    }
}
