//! Exact rectangular linear assignment.
//!
//! [`solve`] finds the cheapest way to pair every row (or every column, when
//! there are fewer) of a cost matrix, by shortest augmenting paths with dual
//! variables: the Jonker-Volgenant scheme in the form Crouse gives for
//! rectangular problems (the algorithm behind SciPy's
//! `linear_sum_assignment`). [`assign`] adds a price for leaving a row
//! unmatched, which is what a tracker wants: pairs costing more than
//! `max_cost` are never made, and among the rest the total is least.
//! [`assign_sparse`] takes only the pairs that passed a gate and solves each
//! connected group of tracks and detections on its own, so a scene of ten
//! thousand objects costs many tiny problems instead of one huge one.
//!
//! # References
//!
//! - R. Jonker and A. Volgenant, "A shortest augmenting path algorithm for
//!   dense and sparse linear assignment problems", Computing 38 (1987).
//! - D. F. Crouse, "On implementing 2D rectangular assignment algorithms",
//!   IEEE Trans. Aerospace and Electronic Systems 52(4) (2016), Algorithm 1.

use crate::error::TrackingError;

const NONE: usize = usize::MAX;

/// A dense cost matrix, row-major. Entries are finite or `+inf` (a pair that
/// must not be made).
#[derive(Clone, Debug, PartialEq)]
pub struct CostMatrix {
    rows: usize,
    cols: usize,
    data: Vec<f64>,
}

impl CostMatrix {
    /// A matrix from row-major values.
    ///
    /// # Errors
    ///
    /// [`TrackingError::CostShape`] when `data.len() != rows * cols`,
    /// [`TrackingError::InvalidCost`] for NaN or `-inf`.
    pub fn new(rows: usize, cols: usize, data: Vec<f64>) -> Result<Self, TrackingError> {
        if rows.checked_mul(cols) != Some(data.len()) {
            return Err(TrackingError::CostShape { rows, cols, len: data.len() });
        }
        if let Some(k) = data.iter().position(|v| v.is_nan() || *v == f64::NEG_INFINITY) {
            return Err(TrackingError::InvalidCost { row: k / cols, col: k % cols, value: data[k] });
        }
        Ok(Self { rows, cols, data })
    }

    /// A matrix with entry `(i, j)` equal to `f(i, j)`.
    ///
    /// # Errors
    ///
    /// As [`CostMatrix::new`].
    pub fn from_fn(rows: usize, cols: usize, mut f: impl FnMut(usize, usize) -> f64) -> Result<Self, TrackingError> {
        let mut data = Vec::with_capacity(rows * cols);
        for i in 0..rows {
            for j in 0..cols {
                data.push(f(i, j));
            }
        }
        Self::new(rows, cols, data)
    }

    /// The number of rows.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// The number of columns.
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Entry `(i, j)`, or `None` outside the matrix.
    pub fn get(&self, i: usize, j: usize) -> Option<f64> {
        (i < self.rows && j < self.cols).then(|| self.at(i, j))
    }

    fn at(&self, i: usize, j: usize) -> f64 {
        self.data[i * self.cols + j]
    }

    fn transposed(&self) -> CostMatrix {
        let mut data = Vec::with_capacity(self.data.len());
        for j in 0..self.cols {
            for i in 0..self.rows {
                data.push(self.at(i, j));
            }
        }
        CostMatrix { rows: self.cols, cols: self.rows, data }
    }
}

/// The outcome of an assignment: the pairs made and what was left.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Assignment {
    /// `(row, column)` pairs, sorted by row.
    pub pairs: Vec<(usize, usize)>,
    /// Rows left without a column, ascending.
    pub unmatched_rows: Vec<usize>,
    /// Columns left without a row, ascending.
    pub unmatched_cols: Vec<usize>,
}

impl Assignment {
    pub(crate) fn from_pairs(rows: usize, cols: usize, mut pairs: Vec<(usize, usize)>) -> Self {
        pairs.sort_unstable();
        let mut row_used = vec![false; rows];
        let mut col_used = vec![false; cols];
        for &(i, j) in &pairs {
            row_used[i] = true;
            col_used[j] = true;
        }
        Assignment {
            pairs,
            unmatched_rows: (0..rows).filter(|&i| !row_used[i]).collect(),
            unmatched_cols: (0..cols).filter(|&j| !col_used[j]).collect(),
        }
    }
}

/// The minimum-cost assignment that pairs `min(rows, cols)` rows and
/// columns: `col_for_row[i]` is row `i`'s column (`None` for the rows left
/// over when there are more rows than columns).
///
/// ```
/// use estim_tracking::assignment::{CostMatrix, solve};
/// let c = CostMatrix::new(2, 3, vec![4.0, 1.0, 3.0, 2.0, 3.0, 5.0]).unwrap();
/// assert_eq!(solve(&c).unwrap(), vec![Some(1), Some(0)]); // 1 + 2
/// ```
///
/// # Errors
///
/// [`TrackingError::InvalidParameter`] when `+inf` entries leave no
/// complete assignment (the problem is infeasible).
pub fn solve(costs: &CostMatrix) -> Result<Vec<Option<usize>>, TrackingError> {
    if costs.rows <= costs.cols {
        let col4row = solve_wide(costs)?;
        Ok(col4row.into_iter().map(Some).collect())
    } else {
        let row4col = solve_wide(&costs.transposed())?;
        let mut col4row = vec![None; costs.rows];
        for (j, i) in row4col.into_iter().enumerate() {
            col4row[i] = Some(j);
        }
        Ok(col4row)
    }
}

/// Crouse's Algorithm 1 for `rows <= cols`: every row gets a column.
fn solve_wide(c: &CostMatrix) -> Result<Vec<usize>, TrackingError> {
    let (nr, nc) = (c.rows, c.cols);
    let mut u = vec![0.0; nr];
    let mut v = vec![0.0; nc];
    let mut col4row = vec![NONE; nr];
    let mut row4col = vec![NONE; nc];
    let mut shortest = vec![f64::INFINITY; nc];
    let mut path = vec![NONE; nc];
    let mut in_sr = vec![false; nr];
    let mut in_sc = vec![false; nc];
    let mut remaining: Vec<usize> = Vec::with_capacity(nc);
    for cur_row in 0..nr {
        shortest.fill(f64::INFINITY);
        path.fill(NONE);
        in_sr.fill(false);
        in_sc.fill(false);
        remaining.clear();
        remaining.extend((0..nc).rev());
        let mut min_val = 0.0;
        let mut i = cur_row;
        let sink = loop {
            in_sr[i] = true;
            let mut index = NONE;
            let mut lowest = f64::INFINITY;
            let row = &c.data[i * nc..(i + 1) * nc];
            for (it, &j) in remaining.iter().enumerate() {
                let r = min_val + row[j] - u[i] - v[j];
                if r < shortest[j] {
                    path[j] = i;
                    shortest[j] = r;
                }
                // ties go to a free column: it ends the search sooner
                let s = shortest[j];
                if s < lowest || (s <= lowest && row4col[j] == NONE) {
                    lowest = s;
                    index = it;
                }
            }
            min_val = lowest;
            if index == NONE || !min_val.is_finite() {
                return Err(TrackingError::InvalidParameter {
                    what: "cost matrix",
                    value: f64::INFINITY,
                    expected: "a complete assignment with finite cost (too many forbidden pairs)",
                });
            }
            let j = remaining.swap_remove(index);
            in_sc[j] = true;
            if row4col[j] == NONE {
                break j;
            }
            i = row4col[j];
        };
        // dual update
        u[cur_row] += min_val;
        for r in 0..nr {
            if in_sr[r] && r != cur_row {
                u[r] += min_val - shortest[col4row[r]];
            }
        }
        for j in 0..nc {
            if in_sc[j] {
                v[j] -= min_val - shortest[j];
            }
        }
        // augment along the path back to cur_row
        let mut j = sink;
        loop {
            let r = path[j];
            row4col[j] = r;
            std::mem::swap(&mut col4row[r], &mut j);
            if r == cur_row {
                break;
            }
        }
    }
    Ok(col4row)
}

fn check_max_cost(max_cost: f64) -> Result<(), TrackingError> {
    if max_cost.is_finite() {
        Ok(())
    } else {
        Err(TrackingError::InvalidParameter { what: "max_cost", value: max_cost, expected: "finite" })
    }
}

/// The assignment that minimises `Σ (cost - max_cost)` over the pairs it
/// makes, never making a pair that costs more than `max_cost`: each match is
/// worth `max_cost - cost`, so leaving a row unmatched costs `max_cost`.
/// This is the `cost_limit` of `lapjv` that ByteTrack and OC-SORT use.
///
/// ```
/// use estim_tracking::assignment::{CostMatrix, assign};
/// // row 0 prefers column 0, row 1 may only take column 0
/// let c = CostMatrix::new(2, 2, vec![0.1, 0.4, 0.2, f64::INFINITY]).unwrap();
/// let a = assign(&c, 0.6).unwrap(); // (0.6 - 0.4) + (0.6 - 0.2) beats 0.6 - 0.1
/// assert_eq!(a.pairs, vec![(0, 1), (1, 0)]);
/// let a = assign(&c, 0.3).unwrap(); // (0, 1) costs too much: row 1 loses out
/// assert_eq!(a.pairs, vec![(0, 0)]);
/// assert_eq!(a.unmatched_rows, vec![1]);
/// ```
///
/// # Errors
///
/// [`TrackingError::InvalidParameter`] for a non-finite `max_cost`.
pub fn assign(costs: &CostMatrix, max_cost: f64) -> Result<Assignment, TrackingError> {
    check_max_cost(max_cost)?;
    let capped = CostMatrix {
        rows: costs.rows,
        cols: costs.cols,
        data: costs.data.iter().map(|&c| if c > max_cost { max_cost } else { c }).collect(),
    };
    let col4row = solve(&capped)?;
    let pairs = col4row
        .iter()
        .enumerate()
        .filter_map(|(i, j)| j.filter(|&j| costs.at(i, j) <= max_cost).map(|j| (i, j)))
        .collect();
    Ok(Assignment::from_pairs(costs.rows, costs.cols, pairs))
}

/// [`assign`] on a sparse set of allowed pairs `(row, column, cost)`; pairs
/// not listed are forbidden. Rows and columns linked by allowed pairs form
/// independent groups, each solved densely, so the work grows with the
/// groups' sizes, not with `rows * cols`. The result is the same optimum as
/// [`assign`] on the full matrix with `+inf` for the missing pairs.
///
/// # Errors
///
/// [`TrackingError::InvalidParameter`] for a non-finite `max_cost` or a
/// pair outside the matrix; [`TrackingError::InvalidCost`] for a NaN cost.
pub fn assign_sparse(
    rows: usize,
    cols: usize,
    edges: &[(usize, usize, f64)],
    max_cost: f64,
) -> Result<Assignment, TrackingError> {
    check_max_cost(max_cost)?;
    // union-find over rows (0..rows) and columns (rows..rows + cols)
    let mut parent: Vec<usize> = (0..rows + cols).collect();
    fn find(parent: &mut [usize], mut a: usize) -> usize {
        while parent[a] != a {
            parent[a] = parent[parent[a]];
            a = parent[a];
        }
        a
    }
    let mut kept = Vec::with_capacity(edges.len());
    for &(i, j, c) in edges {
        if i >= rows || j >= cols {
            return Err(TrackingError::InvalidParameter {
                what: "pair index",
                value: i.max(j) as f64,
                expected: "inside the matrix",
            });
        }
        if c.is_nan() {
            return Err(TrackingError::InvalidCost { row: i, col: j, value: c });
        }
        if c <= max_cost {
            kept.push((i, j, c));
            let (a, b) = (find(&mut parent, i), find(&mut parent, rows + j));
            if a != b {
                parent[a] = b;
            }
        }
    }
    // size every component; most (one track, one detection, or one side
    // alone) are solved by their cheapest pair without building a matrix
    let mut row_count = vec![0u32; rows + cols];
    let mut col_count = vec![0u32; rows + cols];
    let mut row_seen = vec![false; rows];
    let mut col_seen = vec![false; cols];
    let mut root_of_edge = Vec::with_capacity(kept.len());
    for &(i, j, _) in &kept {
        let root = find(&mut parent, i);
        root_of_edge.push(root);
        if !row_seen[i] {
            row_seen[i] = true;
            row_count[root] += 1;
        }
        if !col_seen[j] {
            col_seen[j] = true;
            col_count[root] += 1;
        }
    }
    let mut best: Vec<Option<(usize, usize, f64)>> = vec![None; rows + cols];
    // bigger components, with rows and columns given local indices
    let mut group_of_root = vec![NONE; rows + cols];
    /// A connected group: its rows, its columns and its pairs in local indices.
    type Group = (Vec<usize>, Vec<usize>, Vec<(usize, usize, f64)>);
    let mut groups: Vec<Group> = Vec::new();
    let mut local = vec![NONE; rows + cols];
    for (&(i, j, c), &root) in kept.iter().zip(&root_of_edge) {
        if row_count[root] == 1 || col_count[root] == 1 {
            let b = &mut best[root];
            if b.is_none_or(|(_, _, bc)| c < bc) {
                *b = Some((i, j, c));
            }
            continue;
        }
        if group_of_root[root] == NONE {
            group_of_root[root] = groups.len();
            groups.push((Vec::new(), Vec::new(), Vec::new()));
        }
        let g = &mut groups[group_of_root[root]];
        if local[i] == NONE {
            local[i] = g.0.len();
            g.0.push(i);
        }
        if local[rows + j] == NONE {
            local[rows + j] = g.1.len();
            g.1.push(j);
        }
        g.2.push((local[i], local[rows + j], c));
    }
    let mut pairs: Vec<(usize, usize)> = best.into_iter().flatten().map(|(i, j, _)| (i, j)).collect();
    for (grows, gcols, gedges) in groups {
        let mut data = vec![f64::INFINITY; grows.len() * gcols.len()];
        for &(a, b, c) in &gedges {
            let e = &mut data[a * gcols.len() + b];
            *e = e.min(c);
        }
        let m = CostMatrix { rows: grows.len(), cols: gcols.len(), data };
        for (a, b) in assign(&m, max_cost)?.pairs {
            pairs.push((grows[a], gcols[b]));
        }
    }
    Ok(Assignment::from_pairs(rows, cols, pairs))
}

/// The classical Hungarian method (Munkres' starred and primed zeros, on
/// the matrix padded to square with zeros), the same optimum as [`solve`]
/// by an independent route. Kept as the benchmark's alternative and as a
/// second method in the tests: it is `O(n⁴)` as written and far slower than
/// [`solve`] beyond a few dozen rows, which is why the trackers use the
/// shortest-augmenting-path solver.
///
/// # References
///
/// J. Munkres, "Algorithms for the Assignment and Transportation
/// Problems", J. SIAM 5(1) (1957); F. Bourgeois and J.-C. Lassalle, "An
/// extension of the Munkres algorithm for the assignment problem to
/// rectangular matrices", Comm. ACM 14(12) (1971).
///
/// # Errors
///
/// [`TrackingError::InvalidParameter`] for a `+inf` entry (the method
/// needs every cost finite).
pub fn solve_munkres(costs: &CostMatrix) -> Result<Vec<Option<usize>>, TrackingError> {
    if costs.data.iter().any(|v| !v.is_finite()) {
        return Err(TrackingError::InvalidParameter {
            what: "cost matrix",
            value: f64::INFINITY,
            expected: "finite costs for the Munkres method",
        });
    }
    let k = costs.rows.max(costs.cols);
    let mut c = vec![0.0; k * k];
    for i in 0..costs.rows {
        for j in 0..costs.cols {
            c[i * k + j] = costs.at(i, j);
        }
    }
    // step 1: subtract each row's minimum (then each column's)
    for i in 0..k {
        let m = c[i * k..(i + 1) * k].iter().copied().fold(f64::INFINITY, f64::min);
        c[i * k..(i + 1) * k].iter_mut().for_each(|v| *v -= m);
    }
    for j in 0..k {
        let m = (0..k).map(|i| c[i * k + j]).fold(f64::INFINITY, f64::min);
        (0..k).for_each(|i| c[i * k + j] -= m);
    }
    // step 2: star independent zeros
    let mut star_in_row = vec![NONE; k];
    let mut star_in_col = vec![NONE; k];
    for i in 0..k {
        for j in 0..k {
            if c[i * k + j] <= 0.0 && star_in_row[i] == NONE && star_in_col[j] == NONE {
                star_in_row[i] = j;
                star_in_col[j] = i;
            }
        }
    }
    let mut prime_in_row = vec![NONE; k];
    let mut row_cov = vec![false; k];
    let mut col_cov = vec![false; k];
    loop {
        // step 3: cover the columns of starred zeros; done when all are
        row_cov.fill(false);
        prime_in_row.fill(NONE);
        for j in 0..k {
            col_cov[j] = star_in_col[j] != NONE;
        }
        if col_cov.iter().all(|&c| c) {
            break;
        }
        // steps 4 and 6: prime uncovered zeros until one starts a path
        let (mut zi, mut zj) = loop {
            let found = (0..k).find_map(|i| {
                if row_cov[i] {
                    return None;
                }
                (0..k).find(|&j| !col_cov[j] && c[i * k + j] <= 0.0).map(|j| (i, j))
            });
            match found {
                Some((i, j)) => {
                    prime_in_row[i] = j;
                    if star_in_row[i] == NONE {
                        break (i, j);
                    }
                    row_cov[i] = true;
                    col_cov[star_in_row[i]] = false;
                }
                None => {
                    let mut m = f64::INFINITY;
                    for i in (0..k).filter(|&i| !row_cov[i]) {
                        for j in (0..k).filter(|&j| !col_cov[j]) {
                            m = m.min(c[i * k + j]);
                        }
                    }
                    for i in 0..k {
                        for j in 0..k {
                            if row_cov[i] {
                                c[i * k + j] += m;
                            }
                            if !col_cov[j] {
                                c[i * k + j] -= m;
                            }
                        }
                    }
                }
            }
        };
        // step 5: flip the alternating path of primes and stars
        loop {
            let starred_row = star_in_col[zj];
            star_in_row[zi] = zj;
            star_in_col[zj] = zi;
            if starred_row == NONE {
                break;
            }
            zi = starred_row;
            zj = prime_in_row[zi];
            star_in_row[zi] = NONE;
        }
    }
    Ok((0..costs.rows).map(|i| Some(star_in_row[i]).filter(|&j| j < costs.cols)).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    /// Every injective map from the smaller side into the larger: the
    /// brute-force optimum the solver must match.
    fn brute_force_full(c: &CostMatrix) -> f64 {
        fn go(c: &CostMatrix, i: usize, used: &mut Vec<bool>, acc: f64, best: &mut f64) {
            if i == c.rows() {
                *best = best.min(acc);
                return;
            }
            for j in 0..c.cols() {
                if !used[j] {
                    used[j] = true;
                    go(c, i + 1, used, acc + c.at(i, j), best);
                    used[j] = false;
                }
            }
        }
        let t = if c.rows() <= c.cols() { c.clone() } else { c.transposed() };
        let mut best = f64::INFINITY;
        go(&t, 0, &mut vec![false; t.cols()], 0.0, &mut best);
        best
    }

    /// Every partial matching with pairs of cost <= lambda, each row matched
    /// or not: the brute-force optimum of `Σ (c - λ)`.
    fn brute_force_partial(c: &CostMatrix, lambda: f64) -> f64 {
        fn go(c: &CostMatrix, lambda: f64, i: usize, used: &mut Vec<bool>, acc: f64, best: &mut f64) {
            if i == c.rows() {
                *best = best.min(acc);
                return;
            }
            go(c, lambda, i + 1, used, acc, best);
            for j in 0..c.cols() {
                if !used[j] && c.at(i, j) <= lambda {
                    used[j] = true;
                    go(c, lambda, i + 1, used, acc + c.at(i, j) - lambda, best);
                    used[j] = false;
                }
            }
        }
        let mut best = f64::INFINITY;
        go(c, lambda, 0, &mut vec![false; c.cols()], 0.0, &mut best);
        best
    }

    fn matrix() -> impl Strategy<Value = CostMatrix> {
        (1usize..=5, 1usize..=5).prop_flat_map(|(r, c)| {
            proptest::collection::vec(0.0f64..10.0, r * c).prop_map(move |d| CostMatrix::new(r, c, d).unwrap())
        })
    }

    proptest! {
        #[test]
        fn solve_equals_brute_force(c in matrix()) {
            let col4row = solve(&c).unwrap();
            let total: f64 = col4row.iter().enumerate().filter_map(|(i, j)| j.map(|j| c.at(i, j))).sum();
            prop_assert_eq!(col4row.iter().flatten().count(), c.rows().min(c.cols()));
            let mut seen = col4row.iter().flatten().collect::<Vec<_>>();
            seen.sort();
            seen.dedup();
            prop_assert_eq!(seen.len(), c.rows().min(c.cols()));
            prop_assert!((total - brute_force_full(&c)).abs() < 1e-9);
        }

        #[test]
        fn assign_equals_brute_force_and_sparse_equals_dense(c in matrix(), lambda in 0.5f64..9.0) {
            let a = assign(&c, lambda).unwrap();
            let objective: f64 = a.pairs.iter().map(|&(i, j)| c.at(i, j) - lambda).sum();
            prop_assert!((objective - brute_force_partial(&c, lambda)).abs() < 1e-9);
            let edges: Vec<_> = (0..c.rows())
                .flat_map(|i| (0..c.cols()).map(move |j| (i, j)))
                .map(|(i, j)| (i, j, c.at(i, j)))
                .filter(|e| e.2 <= lambda)
                .collect();
            let s = assign_sparse(c.rows(), c.cols(), &edges, lambda).unwrap();
            let sparse_objective: f64 = s.pairs.iter().map(|&(i, j)| c.at(i, j) - lambda).sum();
            prop_assert!((sparse_objective - objective).abs() < 1e-9);
            prop_assert_eq!(s.pairs.len() + s.unmatched_rows.len(), c.rows());
        }
    }

    fn total(c: &CostMatrix, col4row: &[Option<usize>]) -> f64 {
        col4row.iter().enumerate().filter_map(|(i, j)| j.map(|j| c.at(i, j))).sum()
    }

    proptest! {
        /// A second method on matrices too big for brute force: the
        /// classical Munkres reaches the same optimum.
        #[test]
        fn solve_equals_munkres(r in 1usize..16, k in 1usize..16, seed in any::<u64>()) {
            let mut rng = crate::synthetic::SplitMix64::new(seed);
            let c = CostMatrix::from_fn(r, k, |_, _| (rng.uniform() * 20.0).floor()).unwrap();
            let (a, b) = (solve(&c).unwrap(), solve_munkres(&c).unwrap());
            prop_assert_eq!(b.iter().flatten().count(), r.min(k));
            prop_assert!((total(&c, &a) - total(&c, &b)).abs() < 1e-9);
        }
    }

    #[test]
    fn textbook_case_and_bad_input() {
        // the 3 x 3 example of scipy's linear_sum_assignment docs: optimum 5
        let c = CostMatrix::new(3, 3, vec![4.0, 1.0, 3.0, 2.0, 0.0, 5.0, 3.0, 2.0, 2.0]).unwrap();
        let col4row = solve(&c).unwrap();
        let total: f64 = col4row.iter().enumerate().map(|(i, j)| c.at(i, j.unwrap())).sum();
        assert_relative_eq!(total, 5.0);
        assert!(CostMatrix::new(2, 2, vec![1.0; 3]).is_err());
        assert!(CostMatrix::new(1, 1, vec![f64::NAN]).is_err());
        let impossible = CostMatrix::new(2, 2, vec![1.0, f64::INFINITY, 1.0, f64::INFINITY]).unwrap();
        assert!(solve(&impossible).is_err());
        assert!(assign(&impossible, 2.0).unwrap().pairs.len() == 1);
        assert!(assign_sparse(1, 1, &[(3, 0, 1.0)], 1.0).is_err());
        let empty = CostMatrix::new(0, 4, vec![]).unwrap();
        assert!(solve(&empty).unwrap().is_empty());
    }
}
