//! The interface every back-end implements, and the numerics they share.
//!
//! A back-end holds a [`Belief`] (the estimate and its covariance on the
//! tangent space) and implements [`Estimator`] plus [`Predict`] for the
//! process models it can run and [`Update`] for the measurement models it can
//! fuse. Each back-end states what it needs as bounds: [`Kf`] takes linear
//! models only, [`Ekf`] any model (deriving Jacobians it is not given),
//! [`Ukf`] any model and never differentiates. Code written against these
//! traits runs under any back-end.

/// `Estimator` for a back-end whose whole state is a field `belief`: the
/// same four lines in `Kf`, `Ekf`, `Eskf` and `Ukf` (defined before the
/// modules that use it).
macro_rules! estimator_over_belief {
    ($filter:ident) => {
        impl<S: Space<Scalar = f64, Dim = Const<D>, With<f64> = S>, const D: usize> Estimator for $filter<S> {
            type State = S;
            fn belief(&self) -> &Belief<S> {
                &self.belief
            }
            fn reset(&mut self, x: S, p: SMatrix<f64, D, D>) -> Result<(), Error> {
                self.belief = Belief::new(x, p)?;
                Ok(())
            }
            fn restore(&mut self, belief: Belief<S>) {
                self.belief = belief;
            }
        }
    };
}

mod bounded;
pub(crate) mod ekf;
pub(crate) mod eskf;
mod kf;
pub mod sigma_points;
mod ukf;

pub use bounded::Bounded;
pub use ekf::Ekf;
pub use eskf::{Eskf, derived_reset_jacobian, reset_jacobian};
pub use kf::Kf;
pub use ukf::Ukf;

use crate::error::Error;
use crate::innovation::{Gate, Innovation};
use crate::model::{Measurement, Process};
use crate::space::{Cov, Dimension, Manifold, Named, Space};
use nalgebra::{ArrayStorage, Const, SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// A Gaussian belief on a manifold: the estimate `x` and the covariance `P`
/// of the error `δ` in `x_true = x ⊞ δ`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(bound(
    serialize = "S: Serialize, Cov<S>: Serialize",
    deserialize = "S: Deserialize<'de>, Cov<S>: Deserialize<'de>"
))]
pub struct Belief<S: Space> {
    x: S,
    p: Cov<S>,
}

impl<S: Space<Scalar = f64, Dim = Const<D>, With<f64> = S>, const D: usize> Belief<S> {
    /// A belief, after checking that `x` is finite and `P` a covariance.
    ///
    /// # Errors
    ///
    /// [`Error::NonFinite`] for a non-finite `x`, and those of
    /// [`check_covariance`] for `P` (it must be positive definite).
    pub fn new(x: S, p: SMatrix<f64, D, D>) -> Result<Self, Error> {
        if !x.is_finite() {
            return Err(Error::NonFinite { what: "state" });
        }
        check_covariance("covariance P", &p, false)?;
        Ok(Self { x, p })
    }

    /// The estimate.
    pub fn state(&self) -> &S {
        &self.x
    }

    /// The covariance on the tangent space.
    pub fn covariance(&self) -> &SMatrix<f64, D, D> {
        &self.p
    }

    /// The same belief with every variance kept within `[floor, ceiling]`
    /// (per tangent index): a variance below its floor is raised by adding
    /// the difference on the diagonal, one above its ceiling is brought
    /// down by scaling its row and column (`P ← S P S`, `S` diagonal), so
    /// correlations are kept and `P` stays positive definite either way.
    /// Long runs use it to keep unobservable states from collapsing to zero
    /// variance or growing without bound (PX4 EKF2's covariance limits).
    ///
    /// ```
    /// use estim_core::Belief;
    /// use nalgebra::{Matrix2, Vector2};
    /// let b = Belief::new(Vector2::new(0.0, 0.0), Matrix2::new(1e-12, 0.0, 0.0, 100.0)).unwrap();
    /// let c = b.bounded(&Vector2::new(1e-6, 1e-6), &Vector2::new(10.0, 10.0));
    /// assert_eq!(c.covariance().diagonal(), Vector2::new(1e-6, 10.0));
    /// ```
    pub fn bounded(&self, floor: &SVector<f64, D>, ceiling: &SVector<f64, D>) -> Self {
        let mut p = self.p;
        for i in 0..D {
            if p[(i, i)] < floor[i] {
                p[(i, i)] = floor[i];
            }
        }
        for i in 0..D {
            let v = p[(i, i)];
            if v > ceiling[i] && ceiling[i] > 0.0 {
                let s = (ceiling[i] / v).sqrt();
                for j in 0..D {
                    p[(i, j)] *= s;
                    p[(j, i)] *= s;
                }
                // the diagonal was scaled twice: s² v = ceiling
            }
        }
        Self { x: self.x.clone(), p }
    }

    /// A belief from the result of a filter step computed outside the core
    /// (a structured Kalman step specialised to a model, say), checked as
    /// the core checks the results of its own steps: a finite state, a
    /// finite covariance that is exactly symmetric (a step mirrors its upper
    /// triangle) with no negative variance. Positive definiteness is not
    /// factorised again: like the core's own predicted and updated
    /// covariances, `P` is one by the step's algebra (a congruence plus a
    /// noise, a Joseph update) from a belief that was one. That is the whole
    /// difference from [`Belief::new`], which takes arbitrary input and runs
    /// a Cholesky; this costs a pass over `P` and is how a step written
    /// elsewhere hands its result back to a filter through
    /// [`Estimator::restore`] (estim-tracking's box models do, at about two
    /// thirds of the per-track cost of the generic step).
    ///
    /// # Errors
    ///
    /// [`Error::NonFinite`] for a non-finite state or covariance,
    /// [`Error::NotSymmetric`] when `P` differs from its transpose,
    /// [`Error::NegativeVariance`] for a negative diagonal entry.
    ///
    /// ```
    /// use estim_core::{Belief, Error};
    /// use nalgebra::{Matrix2, Vector2};
    /// let b = Belief::from_step(Vector2::new(1.0, 2.0), Matrix2::new(2.0, 0.5, 0.5, 1.0)).unwrap();
    /// assert_eq!(b.covariance()[(0, 1)], 0.5);
    /// let e = Belief::from_step(Vector2::new(1.0, 2.0), Matrix2::new(2.0, 0.5, 0.0, 1.0));
    /// assert!(matches!(e, Err(Error::NotSymmetric { row: 1, col: 0, .. })));
    /// let e = Belief::from_step(Vector2::new(1.0, 2.0), Matrix2::new(-2.0, 0.0, 0.0, 1.0));
    /// assert!(matches!(e, Err(Error::NegativeVariance { index: 0, .. })));
    /// ```
    // always inlined: the belief is then built where the caller's filter
    // keeps it, instead of returned and copied (448 bytes for SORT's box);
    // measured on estim-tracking's `bench bank/sort-7/in-place/1000`: 221
    // against 296 us with a plain `#[inline]`
    #[inline(always)]
    pub fn from_step(x: S, p: SMatrix<f64, D, D>) -> Result<Self, Error> {
        if !x.is_finite() {
            return Err(Error::NonFinite { what: "state" });
        }
        // one branch-free pass on the hot path (finite, bit for bit
        // symmetric, no negative variance); the failing entry is looked for
        // only then, and decides (a -0 against a 0 is symmetric there)
        let mut bad = !all_finite(p.as_slice());
        for j in 0..D {
            bad |= p[(j, j)] < 0.0;
            for i in j + 1..D {
                bad |= p[(i, j)].to_bits() != p[(j, i)].to_bits();
            }
        }
        if bad {
            if !all_finite(p.as_slice()) {
                return Err(Error::NonFinite { what: "covariance P" });
            }
            for j in 0..D {
                for i in j + 1..D {
                    let difference = (p[(i, j)] - p[(j, i)]).abs();
                    if difference > 0.0 {
                        return Err(Error::NotSymmetric { what: "covariance P", row: i, col: j, difference });
                    }
                }
            }
            check_diagonal("covariance P", &p)?;
        }
        Ok(Self { x, p })
    }

    /// A belief from parts already checked (or produced by a step that checks
    /// its result).
    pub(crate) fn from_parts(x: S, p: SMatrix<f64, D, D>) -> Self {
        Self { x, p }
    }

    pub(crate) fn set_unchecked(&mut self, x: S, p: SMatrix<f64, D, D>) {
        self.x = x;
        self.p = p;
    }
}

/// What every back-end offers: its estimate and uncertainty.
///
/// # Example
///
/// ```
/// use estim_core::{Ekf, Estimator};
/// use nalgebra::{Matrix2, Vector2};
///
/// fn spread<F: Estimator>(f: &F) -> String {
///     format!("{:?}", f.std_dev())
/// }
/// let f = Ekf::new(Vector2::new(0.0, 1.0), Matrix2::identity() * 4.0).unwrap();
/// assert_eq!(f.std_dev(), Vector2::new(2.0, 2.0));
/// assert!(!spread(&f).is_empty());
/// ```
pub trait Estimator {
    /// The state space.
    type State: Space<Scalar = f64, With<f64> = Self::State>;

    /// The estimate and its covariance.
    fn belief(&self) -> &Belief<Self::State>;

    /// Replaces the estimate and covariance. On error nothing changes.
    ///
    /// # Errors
    ///
    /// As [`Belief::new`].
    fn reset(&mut self, x: Self::State, p: Cov<Self::State>) -> Result<(), Error>;

    /// Puts back a belief this or another filter had (a [`Belief`] is
    /// valid by construction, so nothing is checked): how a history rewinds.
    fn restore(&mut self, belief: Belief<Self::State>);

    /// The estimate.
    fn state(&self) -> &Self::State {
        &self.belief().x
    }

    /// The covariance on the tangent space.
    fn covariance(&self) -> &Cov<Self::State> {
        &self.belief().p
    }

    /// Standard deviations by field name: `f.std_dev().heading`.
    fn std_dev(&self) -> Named<Self::State> {
        let p = self.covariance();
        Self::State::name(&<<Self::State as Space>::Dim as Dimension>::sqrt_diagonal(p))
    }
}

/// Back-ends that can predict with process model `P`.
///
/// # Example
///
/// ```
/// use estim_core::{Ekf, Estimator, LinearModel, Predict, Ukf, sigma_points::SigmaPoints, NO_INPUT};
/// use nalgebra::{Matrix1, Vector1};
///
/// fn coast<F: Predict<LinearModel<1, 0>>>(f: &mut F) {
///     let still = LinearModel::without_control(Matrix1::new(1.0), Matrix1::new(0.5)).unwrap();
///     f.predict(&still, &NO_INPUT, 1.0).unwrap();
/// }
/// let mut ekf = Ekf::new(Vector1::new(2.0), Matrix1::new(1.0)).unwrap();
/// let mut ukf = Ukf::new(Vector1::new(2.0), Matrix1::new(1.0), SigmaPoints::merwe(1.0, 2.0, 0.0)).unwrap();
/// coast(&mut ekf);
/// coast(&mut ukf);
/// assert!((ekf.covariance()[0] - 1.5).abs() < 1e-12);
/// assert!((ukf.covariance()[0] - 1.5).abs() < 1e-12);
/// ```
pub trait Predict<P: Process>: Estimator<State = P::State> {
    /// Moves the belief forward by `dt` under `process` with input `u`.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidTimeStep`] for a negative or non-finite `dt`;
    /// [`Error::NonFinite`] when the model produces NaN or infinity. The
    /// filter is unchanged on error.
    fn predict(&mut self, process: &P, u: &P::Input, dt: f64) -> Result<(), Error>;
}

/// Back-ends that can fuse measurements of model `M`.
///
/// # Example
///
/// ```
/// use estim_core::{Ekf, Estimator, LinearSensor, Update};
/// use nalgebra::{Matrix1, Matrix1x2, Matrix2, Vector1, Vector2};
///
/// let sonar = LinearSensor::new(Matrix1x2::new(1.0, 0.0), Matrix1::new(1.0)).unwrap();
/// let mut f = Ekf::new(Vector2::new(0.0, 0.0), Matrix2::identity()).unwrap();
/// let report = f.update(&sonar, &Vector1::new(2.0)).unwrap();
/// assert!(report.accepted);
/// assert!((f.state()[0] - 1.0).abs() < 1e-12); // halfway: equal variances
/// assert!((report.nis - 2.0).abs() < 1e-12);   // 2² / (1 + 1)
/// ```
pub trait Update<M>: Estimator
where
    M: Measurement<Self::State>,
{
    /// Fuses measurement `z` of model `m`, unless the model's gate rejects it.
    ///
    /// # Errors
    ///
    /// [`Error::NonFinite`] for a non-finite `z` or result,
    /// [`Error::NotPositiveDefinite`] when the innovation covariance is not,
    /// [`Error::GateDimension`] for a gate built for another dimension. The
    /// filter is unchanged on error and on rejection.
    fn update(&mut self, m: &M, z: &M::Output) -> Result<Innovation<M::Output, Self::State>, Error>;
}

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
    if m.cholesky().is_some() {
        return Ok(());
    }
    if semi {
        // semi-definite: zero eigenvalues pass once a jitter far below the
        // matrix's scale lifts them; negative ones do not
        let jitter = SMatrix::<f64, N, N>::identity() * (1e-12 * scale);
        if (m + jitter).cholesky().is_some() {
            return Ok(());
        }
    }
    Err(Error::NotPositiveDefinite { what })
}

pub(crate) fn check_dt(dt: f64) -> Result<(), Error> {
    // NaN is in no range
    if (0.0..f64::INFINITY).contains(&dt) { Ok(()) } else { Err(Error::InvalidTimeStep { dt }) }
}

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
/// half would repeat. From 8 columns up, the zeros of `A` are skipped (see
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
    let mut out = SMatrix::<f64, R, R>::zeros();
    congruence_plus_into(a, p, q, None, &mut out);
    out
}

/// [`congruence_plus`] written into `out`: the step's hot path, where a
/// returned 23×23 matrix was copied once per layer it passed through.
/// `pattern`, when given, is a superset of `A`'s non-zeros by rows (bit
/// `k` of row `i`), read instead of `A` itself.
#[inline(always)]
pub(crate) fn congruence_plus_into<const R: usize, const C: usize>(
    a: &SMatrix<f64, R, C>,
    p: &SMatrix<f64, C, C>,
    q: Option<&SMatrix<f64, R, R>>,
    pattern: Option<&[u64; R]>,
    out: &mut SMatrix<f64, R, R>,
) {
    if C >= 8 {
        let pattern = match pattern {
            Some(rows) if C <= 64 => Pattern::from_rows(rows),
            _ => Pattern::new(a),
        };
        return sparse_congruence_plus(a, &pattern, p, q, out);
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

/// The non-zero columns of each row of a matrix `A` (NaN counts as
/// non-zero, so that it reaches any product and the step's finiteness
/// check): what the sparse products below skip by. Read off `A` on every
/// call (R·C comparisons, nothing to declare or cache), so it is right for
/// any model and any step; or, for a packed derived `F`, taken from the
/// pattern its jets were traced with ([`Pattern::from_rows`]).
struct Pattern<const R: usize, const C: usize> {
    /// `nz[i][..len[i]]`: the columns of row `i` that are not zero (`u16`
    /// keeps the table a quarter of `usize`'s; `C` is far below 2¹⁶ here).
    nz: [[u16; C]; R],
    len: [usize; R],
}

impl<const R: usize, const C: usize> Pattern<R, C> {
    #[inline(always)]
    fn new(a: &SMatrix<f64, R, C>) -> Self {
        let mut nz = [[0u16; C]; R];
        let mut len = [0usize; R];
        if R <= 64 {
            // column by column (contiguous): a bit mask of the rows whose
            // entry is not zero (compares the compiler packs), then one
            // write per non-zero; a Jacobian's few non-zeros make the
            // second loop short
            for (k, column) in a.as_slice().chunks_exact(R).enumerate() {
                let mut rows = 0u64;
                for (i, &v) in column.iter().enumerate() {
                    #[allow(clippy::float_cmp)] // an exact zero is what can be skipped
                    let keep = v != 0.0;
                    rows |= u64::from(keep) << i;
                }
                while rows != 0 {
                    let i = rows.trailing_zeros() as usize;
                    nz[i][len[i]] = k as u16;
                    len[i] += 1;
                    rows &= rows - 1;
                }
            }
            return Self { nz, len };
        }
        // taller: without branches, every index written and kept only when
        // its entry is not zero
        for (k, column) in a.as_slice().chunks_exact(R).enumerate() {
            for (i, &v) in column.iter().enumerate() {
                // len[i] ≤ k < C: in bounds
                nz[i][len[i].min(C - 1)] = k as u16;
                #[allow(clippy::float_cmp)] // an exact zero is what can be skipped
                let keep = v != 0.0;
                len[i] += usize::from(keep);
            }
        }
        Self { nz, len }
    }

    /// The pattern of a matrix whose non-zeros are known to lie in
    /// `rows` (bit `k` of row `i`; `C` ≤ 64): a packed derived Jacobian's,
    /// which the jets' tracer pass already found, so `A` is not scanned.
    /// Its entries outside the pattern are exact zeros, so skipping them
    /// changes no sum; the ones inside that happen to be zero add `0`.
    #[inline(always)]
    fn from_rows(rows: &[u64; R]) -> Self {
        let mut nz = [[0u16; C]; R];
        let mut len = [0usize; R];
        for (i, &row) in rows.iter().enumerate() {
            let mut m = row;
            while m != 0 {
                // a mask of C ≤ 64 columns: fewer than C bits
                nz[i][len[i].min(C - 1)] = m.trailing_zeros() as u16;
                len[i] += 1;
                m &= m - 1;
            }
        }
        Self { nz, len }
    }

    /// The non-zero columns of row `i`.
    #[inline(always)]
    fn row(&self, i: usize) -> &[u16] {
        &self.nz[i][..self.len[i]]
    }

    /// `Some(k)` when row `i` of `a` is the unit vector `e_k`.
    #[inline(always)]
    fn unit(&self, a: &SMatrix<f64, R, C>, i: usize) -> Option<usize> {
        let k = self.nz[i][0] as usize;
        #[allow(clippy::float_cmp)] // exactly one is what makes a copy exact
        (self.len[i] == 1 && a[(i, k)] == 1.0).then_some(k)
    }

    /// `P Aᵀ` for symmetric `P`: column `i` is `Σ_k a_ik P[:, k]`
    /// (contiguous columns), a copy for a unit row (multiplying by 1 is
    /// exact, so the numbers are those of the dense product).
    #[inline(always)]
    fn p_at(&self, a: &SMatrix<f64, R, C>, p: &SMatrix<f64, C, C>) -> SMatrix<f64, C, R> {
        // column by column as values: the matrix is built once, not zeroed
        // and then written
        SMatrix::from_data(ArrayStorage(std::array::from_fn(|i| self.p_at_column(a, p, i))))
    }

    /// Column `i` of `P Aᵀ`.
    #[inline(always)]
    fn p_at_column(&self, a: &SMatrix<f64, R, C>, p: &SMatrix<f64, C, C>, i: usize) -> [f64; C] {
        let p = p.as_slice();
        let mut out = [0.0; C];
        match self.unit(a, i) {
            Some(k) => out.copy_from_slice(&p[k * C..(k + 1) * C]),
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
                for start in (0..full).step_by(BLOCK) {
                    let mut sum = [0.0; BLOCK];
                    for &k in row {
                        let k = k as usize;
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
                let tail = &mut out[full..];
                for &k in row {
                    let k = k as usize;
                    let (aik, column) = (a[(i, k)], &p[k * C + full..(k + 1) * C]);
                    for (o, v) in tail.iter_mut().zip(column) {
                        *o += aik * v;
                    }
                }
            }
        }
        out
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
    // (A P Aᵀ)_ij = Σ_k a_jk (P Aᵀ)_ki on the upper triangle, mirrored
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
                for &k in pattern.row(j) {
                    let k = k as usize;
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

/// Whether every entry of the upper triangle of `p` is finite: all of a
/// matrix that was mirrored from it, in half the reads.
#[inline(always)]
fn upper_finite<const N: usize>(p: &SMatrix<f64, N, N>) -> bool {
    let mut bad = false;
    for (j, column) in p.as_slice().chunks_exact(N).enumerate() {
        bad |= !all_finite(&column[..=j]);
    }
    !bad
}

/// A covariance a step produced: finite with a non-negative diagonal.
#[inline]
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
fn all_finite(values: &[f64]) -> bool {
    // one pass, no early exit and no chain of float additions (a sum of
    // `v * 0` waits 4 cycles per value: 0.5 µs on a 23×23 covariance): the
    // or of independent comparisons vectorises
    !values.iter().fold(false, |bad, v| bad | !v.is_finite())
}

/// The factorisation `S = L D Lᵀ` (unit lower `L`, diagonal `D`) of a small
/// symmetric matrix, without square roots; `None` unless every pivot is
/// positive (the matrix is positive definite). Every update's gain and NIS
/// come from it; it is public so that a step written outside the core (the
/// tracking crate's structured box update) factorises its innovation
/// covariance with the same numbers.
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

/// The gain, statistics and verdict of a linearised update, before anything is
/// applied.
pub(crate) struct Gain<const D: usize, const M: usize> {
    pub k: SMatrix<f64, D, M>,
    pub s: SMatrix<f64, M, M>,
    pub nis: f64,
    pub test_ratio: f64,
}

impl<const D: usize, const M: usize> Gain<D, M> {
    pub(crate) fn accepted(&self) -> bool {
        self.test_ratio <= 1.0
    }

    pub(crate) fn report<O, S>(&self, y: SVector<f64, M>) -> Innovation<O, S>
    where
        O: Manifold<M>,
        S: Manifold<D>,
    {
        Innovation {
            residual: y,
            covariance: self.s,
            gain: self.k,
            nis: self.nis,
            test_ratio: self.test_ratio,
            accepted: self.accepted(),
        }
    }
}

/// `K = P_xz S⁻¹`, `NIS = yᵀ S⁻¹ y` and the gate's ratio, by an `L D Lᵀ`
/// factorisation of `S`.
#[inline]
pub(crate) fn gain<const D: usize, const M: usize>(
    pxz: &SMatrix<f64, D, M>,
    s: SMatrix<f64, M, M>,
    y: &SVector<f64, M>,
    gate: &Gate,
) -> Result<Gain<D, M>, Error> {
    let ldl = Ldl::new(&s).ok_or(Error::NotPositiveDefinite { what: "innovation covariance S" })?;
    let nis = ldl.quadratic(y);
    if !nis.is_finite() {
        return Err(Error::NonFinite { what: "innovation y" });
    }
    // K = Pxz S⁻¹: row r of K solves S kᵣ = (row r of Pxz)ᵀ (S symmetric)
    let mut k = SMatrix::<f64, D, M>::zeros();
    for r in 0..D {
        k.set_row(r, &ldl.solve(&pxz.row(r).transpose()).transpose());
    }
    let test_ratio = gate.test_ratio(y, &s, nis)?;
    Ok(Gain { k, s, nis, test_ratio })
}

/// The Joseph-form linearised update:
/// `P⁺ = (I - K H) P (I - K H)ᵀ + K R Kᵀ`, symmetric and positive
/// semi-definite for any gain. `p` is `None` when the gate rejected the
/// measurement (nothing to apply).
///
/// # References
///
/// Bucy and Joseph, *Filtering for Stochastic Processes with Applications to
/// Guidance* (1968); Bar-Shalom et al. (2001), eq. 5.2.3-18.
pub(crate) struct Linearized<const D: usize, const M: usize> {
    pub gain: Gain<D, M>,
    pub p: Option<SMatrix<f64, D, D>>,
}

#[inline]
pub(crate) fn joseph_update<const D: usize, const M: usize>(
    p: &SMatrix<f64, D, D>,
    h: &SMatrix<f64, M, D>,
    r: &SMatrix<f64, M, M>,
    y: &SVector<f64, M>,
    gate: &Gate,
    frozen: &[usize],
) -> Result<Linearized<D, M>, Error> {
    // U = P Hᵀ, skipping the zeros of H from 8 states up (a GPS fix's H
    // has 3 non-zeros of 69: the same numbers, a twentieth of the products)
    let u = if D >= 8 { Pattern::new(h).p_at(h, p) } else { p * h.transpose() };
    let s = h * u + r;
    let mut g = gain(&u, s, y, gate)?;
    // frozen states get no correction: their rows of K are zero, and the
    // Joseph form below is the exact covariance for that (suboptimal) gain,
    // as in the Schmidt-Kalman filter's "consider" states
    for &i in frozen {
        if i < D {
            g.k.row_mut(i).fill(0.0);
        }
    }
    if !g.accepted() {
        return Ok(Linearized { gain: g, p: None });
    }
    // The Joseph form expanded, with HP = Uᵀ and S = H P Hᵀ + R:
    // P - K Uᵀ - U Kᵀ + K S Kᵀ = P - K Uᵀ - W Kᵀ with W = U - K S. The same
    // polynomial in K, so it keeps the Joseph form's property (exact for
    // any gain, the frozen rows' included, and first-order insensitive to
    // errors in K), in O(D² M) instead of O(D³), and only the upper
    // triangle is computed, then mirrored: 2M products per entry, no D×D
    // temporaries (23 states, a 3-D fix: a third of the earlier expansion).
    let w = u - g.k * g.s;
    let mut p_new = SMatrix::<f64, D, D>::zeros();
    for j in 0..D {
        for i in 0..=j {
            let mut v = p[(i, j)];
            for m in 0..M {
                v -= g.k[(i, m)] * u[(j, m)] + w[(i, m)] * g.k[(j, m)];
            }
            p_new[(i, j)] = v;
            p_new[(j, i)] = v;
        }
    }
    Ok(Linearized { gain: g, p: Some(p_new) })
}

/// Names the bad input of an update that produced a non-finite or failed
/// result (the hot path checks only the result; this runs on failure).
fn diagnose_update<O: Space, const D: usize, const M: usize>(
    z: &O,
    hx: &O,
    h: &SMatrix<f64, M, D>,
    r: &SMatrix<f64, M, M>,
    otherwise: Error,
) -> Error {
    if !z.is_finite() {
        Error::NonFinite { what: "measurement z" }
    } else if !all_finite(r.as_slice()) {
        Error::NonFinite { what: "measurement noise R" }
    } else if !hx.is_finite() {
        Error::NonFinite { what: "predicted measurement h(x)" }
    } else if !all_finite(h.as_slice()) {
        Error::NonFinite { what: "measurement Jacobian H" }
    } else {
        otherwise
    }
}

/// Checks the noise covariance's diagonal before a step: a negative variance
/// can hide in a result that looks fine.
#[inline(always)]
fn check_diagonal<const N: usize>(what: &'static str, m: &SMatrix<f64, N, N>) -> Result<(), Error> {
    for i in 0..N {
        let v = m[(i, i)];
        if v < 0.0 {
            return Err(Error::NegativeVariance { what, index: i, value: v });
        }
    }
    Ok(())
}

/// Checks a measurement value and its noise (used where no result check
/// follows).
pub(crate) fn check_measurement<O: Space, const M: usize>(z: &O, r: &SMatrix<f64, M, M>) -> Result<(), Error> {
    if !z.is_finite() {
        return Err(Error::NonFinite { what: "measurement z" });
    }
    check_finite("measurement noise R", r.as_slice())?;
    check_diagonal("measurement noise R", r)
}

/// Checks the process noise a model returned for a step.
pub(crate) fn check_process_noise<const D: usize>(q: &SMatrix<f64, D, D>) -> Result<(), Error> {
    check_finite("process noise Q", q.as_slice())?;
    check_diagonal("process noise Q", q)
}

impl<S: Space<Scalar = f64, Dim = Const<D>, With<f64> = S>, const D: usize> Belief<S> {
    /// Moves the belief to `f(x)` with `P⁺ = F P Fᵀ + Q`; unchanged on error.
    #[inline]
    pub(crate) fn propagate(&mut self, fx: S, f: &SMatrix<f64, D, D>, q: &SMatrix<f64, D, D>) -> Result<(), Error> {
        self.propagate_patterned(fx, f, None, q)
    }

    /// [`Belief::propagate`] given, when known, a superset of `F`'s
    /// non-zeros (bit `k` of row `i`), which spares the product its scan
    /// of `F`.
    #[inline]
    pub(crate) fn propagate_patterned(
        &mut self,
        mut fx: S,
        f: &SMatrix<f64, D, D>,
        pattern: Option<&[u64; D]>,
        q: &SMatrix<f64, D, D>,
    ) -> Result<(), Error> {
        check_diagonal("process noise Q", q)?;
        fx.normalize();
        // Q's upper triangle, mirrored: a model's Q is not checked for
        // symmetry per step
        let mut p = SMatrix::<f64, D, D>::zeros();
        congruence_plus_into(f, &self.p, Some(q), pattern, &mut p);
        if !(fx.is_finite() && upper_finite(&p)) {
            // name the culprit; the hot path above checked only the result
            return Err(if !fx.is_finite() {
                Error::NonFinite { what: "predicted state" }
            } else if !all_finite(f.as_slice()) {
                Error::NonFinite { what: "process Jacobian F" }
            } else if !all_finite(q.as_slice()) {
                Error::NonFinite { what: "process noise Q" }
            } else {
                Error::NonFinite { what: "predicted covariance P" }
            });
        }
        // finite already: only the variances are left to check
        check_diagonal("predicted covariance P", &p)?;
        self.set_unchecked(fx, p);
        Ok(())
    }

    /// Fuses `z` against prediction `hx` with Jacobian `H` (Joseph form);
    /// unchanged on error and on rejection.
    #[inline]
    pub(crate) fn correct<O: Manifold<M>, const M: usize>(
        &mut self,
        z: &O,
        hx: &O,
        h: &SMatrix<f64, M, D>,
        r: &SMatrix<f64, M, M>,
        gate: &Gate,
    ) -> Result<Innovation<O, S>, Error> {
        self.correct_frozen(z, hx, h, r, gate, &[])
    }

    /// [`Belief::correct`] leaving the states `frozen` (tangent indices)
    /// uncorrected.
    #[inline]
    pub(crate) fn correct_frozen<O: Manifold<M>, const M: usize>(
        &mut self,
        z: &O,
        hx: &O,
        h: &SMatrix<f64, M, D>,
        r: &SMatrix<f64, M, M>,
        gate: &Gate,
        frozen: &[usize],
    ) -> Result<Innovation<O, S>, Error> {
        check_diagonal("measurement noise R", r)?;
        let y = z.ominus(hx);
        let lin = joseph_update(&self.p, h, r, &y, gate, frozen).map_err(|e| diagnose_update(z, hx, h, r, e))?;
        let report = lin.gain.report(y);
        if let Some(p) = lin.p {
            let x = self.x.oplus(&(lin.gain.k * y));
            if !(x.is_finite() && all_finite(p.as_slice())) {
                return Err(diagnose_update(z, hx, h, r, Error::NonFinite { what: "updated state" }));
            }
            check_diagonal("updated covariance P", &p)?;
            self.set_unchecked(x, p);
        }
        Ok(report)
    }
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

#[cfg(test)]
mod from_step_tests {
    use super::*;
    use crate::{Kf, LinearModel, LinearSensor, NO_INPUT, Update};
    use nalgebra::{Matrix1, Matrix1x2, Matrix2, Vector1, Vector2};

    /// What the core's own steps produce passes `from_step` unchanged (a
    /// constant-velocity predict and a position update on `Kf`), and what
    /// `Belief::new` refuses for being non-finite, asymmetric or of negative
    /// variance, `from_step` refuses with the same kind of error.
    #[test]
    fn a_kf_steps_results_pass_and_bad_parts_do_not() {
        let model =
            LinearModel::without_control(Matrix2::new(1.0, 1.0, 0.0, 1.0), Matrix2::new(0.25, 0.5, 0.5, 1.0)).unwrap();
        let sensor = LinearSensor::new(Matrix1x2::new(1.0, 0.0), Matrix1::new(0.5)).unwrap();
        let mut kf = Kf::new(Vector2::new(0.0, 1.0), Matrix2::new(2.0, 0.3, 0.3, 1.0)).unwrap();
        for z in [1.2, 1.9, 3.1] {
            Predict::predict(&mut kf, &model, &NO_INPUT, 1.0).unwrap();
            kf.update(&sensor, &Vector1::new(z)).unwrap();
            let b = kf.belief().clone();
            assert_eq!(Belief::from_step(*b.state(), *b.covariance()).unwrap(), b);
        }
        let (x, p) = (Vector2::new(0.0, 1.0), Matrix2::new(2.0, 0.3, 0.3, 1.0));
        assert!(matches!(Belief::from_step(Vector2::new(f64::NAN, 1.0), p), Err(Error::NonFinite { what: "state" })));
        let mut bad = p;
        bad[(1, 1)] = f64::INFINITY;
        assert!(matches!(Belief::from_step(x, bad), Err(Error::NonFinite { .. })));
        assert!(matches!(Belief::new(x, bad), Err(Error::NonFinite { .. })));
        let mut bad = p;
        bad[(0, 1)] = 0.3000001;
        assert!(matches!(Belief::from_step(x, bad), Err(Error::NotSymmetric { row: 1, col: 0, .. })));
        let mut bad = p;
        bad[(1, 1)] = -1e-9;
        assert!(matches!(Belief::from_step(x, bad), Err(Error::NegativeVariance { index: 1, .. })));
        assert!(matches!(Belief::new(x, bad), Err(Error::NegativeVariance { index: 1, .. })));
    }
}
