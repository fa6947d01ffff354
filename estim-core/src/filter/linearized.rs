//! The numerics of the linear and linearised back-ends: the gain and
//! gate of an update, the Joseph-form covariance update, and the
//! prediction and update of a [`Belief`] through a transition `F` or an
//! observation `H` (the model's, or derived by [`crate::jacobian`]).
//! [`Kf`](crate::Kf), [`Ekf`](crate::Ekf) and [`Eskf`](crate::Eskf) are
//! this, around their own choice of `F` and `H`.

use crate::error::Error;
use crate::filter::{Belief, Step};
use crate::innovation::{Gate, Innovation};
use crate::jacobian::{derived_process_jacobian, measurement_jacobian};
use crate::linalg::{
    Ldl, Pattern, SPARSE_FROM, Structure, all_finite, all_within, check_diagonal, check_dt, check_noise,
    check_process_noise, congruence_plus_into, selection, upper_finite,
};
use crate::model::{Measurement, Process};
use crate::space::{Space, State};
use nalgebra::{Const, SMatrix, SVector};

/// The gain, statistics and verdict of a linearised update, before anything is
/// applied.
pub(crate) struct Gain<const D: usize, const M: usize> {
    pub k: SMatrix<f64, D, M>,
    pub s: SMatrix<f64, M, M>,
    pub nis: f64,
    pub test_ratio: f64,
    /// `ln det S`, from the gain's factorisation.
    pub log_det: f64,
}

impl<const D: usize, const M: usize> Gain<D, M> {
    pub(crate) fn accepted(&self) -> bool {
        self.test_ratio <= 1.0
    }

    pub(crate) fn report<O, S>(&self, y: SVector<f64, M>) -> Innovation<O, S>
    where
        O: State<Dim = Const<M>>,
        S: State<Dim = Const<D>>,
    {
        Innovation {
            residual: y,
            covariance: self.s,
            gain: self.k,
            nis: self.nis,
            test_ratio: self.test_ratio,
            accepted: self.accepted(),
            log_det: self.log_det,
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
    check_nis(nis, gate)?;
    // K = Pxz S⁻¹: row r of K solves S kᵣ = (row r of Pxz)ᵀ (S symmetric),
    // all rows at once down contiguous columns from SPARSE_FROM states up,
    // row by row below (the same numbers either way)
    let k = if D >= SPARSE_FROM {
        ldl.solve_rows(pxz)
    } else {
        let mut k = crate::linalg::zeroed::<D, M>();
        for r in 0..D {
            k.set_row(r, &ldl.solve(&pxz.row(r).transpose()).transpose());
        }
        k
    };
    let test_ratio = gate.test_ratio(y, &s, nis)?;
    Ok(Gain { k, s, nis, test_ratio, log_det: ldl.log_det() })
}

/// Refuses a NIS that is not a number (a non-finite innovation), and an
/// infinite one (a finite outlier whose NIS overflows) unless a gate will
/// reject it: without a gate it would be fused with a meaningless gain.
#[inline]
pub(crate) fn check_nis(nis: f64, gate: &Gate) -> Result<(), Error> {
    if nis.is_nan() {
        Err(Error::NonFinite { what: "innovation y" })
    } else if nis.is_infinite() && matches!(gate, Gate::Off) {
        Err(Error::Overflow { what: "NIS of innovation y" })
    } else {
        Ok(())
    }
}

/// `U = P Hᵀ` and `S = H U + R`: read off `P` when `H` selects states (a
/// position fix, a box tracker's `H = [I 0]`), skipping the zeros of `H`
/// from [`SPARSE_FROM`] states up (a GPS fix's `H` has 3 non-zeros of 69),
/// densely otherwise; the numbers of the dense product either way.
#[inline(always)]
pub(crate) fn innovation_products<const D: usize, const M: usize>(
    p: &SMatrix<f64, D, D>,
    h: &SMatrix<f64, M, D>,
    r: &SMatrix<f64, M, M>,
) -> (SMatrix<f64, D, M>, SMatrix<f64, M, M>) {
    let read_off = |k: [usize; M]| {
        let u = SMatrix::<f64, D, M>::from_fn(|i, m| p[(i, k[m])]);
        let s = SMatrix::<f64, M, M>::from_fn(|m, n| u[(k[m], n)]) + r;
        (u, s)
    };
    if D >= SPARSE_FROM {
        if let Some(pattern) = Pattern::new(h) {
            if let Some(k) = pattern.selection(h) {
                return read_off(k);
            }
            let u = pattern.p_at(h, p);
            let s = pattern.times(h, &u) + r;
            return (u, s);
        }
    } else if let Some(k) = selection(h) {
        return read_off(k);
    }
    let u = p * h.transpose();
    (u, h * u + r)
}

/// The Joseph-form linearised update on `P` in place:
/// `P⁺ = (I - K H) P (I - K H)ᵀ + K R Kᵀ`, symmetric and positive
/// semi-definite for any gain, `K`'s frozen rows zero. `P` is written only
/// once the result is known to be finite with non-negative variances;
/// otherwise it is left as it was and the error says which.
///
/// # References
///
/// Bucy and Joseph, *Filtering for Stochastic Processes with Applications to
/// Guidance* (1968); Bar-Shalom et al. (2001), eq. 5.2.3-18.
#[inline(always)]
fn joseph_in_place<const D: usize, const M: usize>(
    p: &mut SMatrix<f64, D, D>,
    h: &SMatrix<f64, M, D>,
    r: &SMatrix<f64, M, M>,
    u: &SMatrix<f64, D, M>,
    g: &Gain<D, M>,
) -> Result<(), Error> {
    if r_lost(&g.s, r) {
        let p_new = factored_joseph(p, h, r, &g.k);
        return commit(p, p_new);
    }
    // The Joseph form expanded, with HP = Uᵀ and S = H P Hᵀ + R:
    // P - K Uᵀ - U Kᵀ + K S Kᵀ = P - K Uᵀ - W Kᵀ with W = U - K S. The same
    // polynomial in K, so it keeps the Joseph form's property (exact for
    // any gain, the frozen rows' included, and first-order insensitive to
    // errors in K), in O(D² M) instead of O(D³), on the upper triangle
    // only, then mirrored: 2M products per entry, no D×D temporaries.
    let w = u - g.k * g.s;
    // a small state's covariance is cheaper to copy than to prove good
    // before writing (the checks below cost more than its copy)
    if D < SPARSE_FROM {
        let mut p_new = *p;
        expanded_joseph(&mut p_new, u, &g.k, &w);
        if !all_finite(p_new.as_slice()) {
            return Err(Error::NonFinite { what: "updated covariance P" });
        }
        check_diagonal("updated covariance P", &p_new)?;
        *p = p_new;
        return Ok(());
    }
    // The new variances first, down the contiguous columns of K, U and W
    // (the same operations in the same order as the loop below, so the
    // same numbers): a negative or non-finite one refuses the update
    // before anything is written.
    let mut variances: [f64; D] = std::array::from_fn(|j| p[(j, j)]);
    for m in 0..M {
        let (k, u, w) = (g.k.column(m), u.column(m), w.column(m));
        for (j, v) in variances.iter_mut().enumerate() {
            *v -= k[j] * u[j] + w[j] * k[j];
        }
    }
    if !all_finite(&variances) {
        return Err(Error::NonFinite { what: "updated covariance P" });
    }
    if let Some(j) = variances.iter().position(|&v| v < 0.0) {
        return Err(Error::NegativeVariance { what: "updated covariance P", index: j, value: variances[j] });
    }
    // Every entry is then finite when no term can overflow: K, U and W at
    // most 1e150 bound each of the 2M products by 1e300, and P's entries
    // are bounded by its variances (at most 1e300): a belief's covariance
    // is positive semi-definite to within the checks' 1e-12, so
    // |p_ij| ≤ √(p_ii p_jj) to within as much. Far below f64::MAX either
    // way; past it (a belief near overflow), the update is computed aside
    // and checked entry by entry.
    let within = all_within(&std::array::from_fn::<f64, D, _>(|j| p[(j, j)]), 1e300)
        && all_within(g.k.as_slice(), 1e150)
        && all_within(u.as_slice(), 1e150)
        && all_within(w.as_slice(), 1e150);
    if !within {
        let mut p_new = *p;
        expanded_joseph(&mut p_new, u, &g.k, &w);
        return commit(p, p_new);
    }
    expanded_joseph(p, u, &g.k, &w);
    Ok(())
}

/// `P ← P⁺` when `P⁺` is finite with non-negative variances.
#[inline(never)]
fn commit<const D: usize>(p: &mut SMatrix<f64, D, D>, p_new: SMatrix<f64, D, D>) -> Result<(), Error> {
    if !all_finite(p_new.as_slice()) {
        return Err(Error::NonFinite { what: "updated covariance P" });
    }
    check_diagonal("updated covariance P", &p_new)?;
    *p = p_new;
    Ok(())
}

/// `P ← P - K Uᵀ - W Kᵀ` on the upper triangle, mirrored. Each column's
/// entries are taken four at a time and held in registers over the `M`
/// terms (a column kept in memory paid a load and a store per term), the
/// terms of each entry in the order of `m`. Rows below the diagonal that
/// a block reaches are computed and then overwritten by the mirror.
#[inline(always)]
fn expanded_joseph<const D: usize, const M: usize>(
    p: &mut SMatrix<f64, D, D>,
    u: &SMatrix<f64, D, M>,
    k: &SMatrix<f64, D, M>,
    w: &SMatrix<f64, D, M>,
) {
    let (ks, ws) = (k.as_slice(), w.as_slice());
    if D < SPARSE_FROM {
        // a small state's columns are too short to block: axpys down
        // each column's upper part, the terms of each entry in the order
        // of m as in the blocks (the same numbers)
        for j in 0..D {
            let (column, _) = p.as_mut_slice()[j * D..].split_at_mut(j + 1);
            for m in 0..M {
                let (a, b) = (u[(j, m)], k[(j, m)]);
                let (k, w) = (&ks[m * D..m * D + j + 1], &ws[m * D..m * D + j + 1]);
                for ((v, &k), &w) in column.iter_mut().zip(k).zip(w) {
                    *v -= k * a + w * b;
                }
            }
        }
        mirror_upper(p);
        return;
    }
    const BLOCK: usize = 4;
    for j in 0..D {
        let a: [f64; M] = std::array::from_fn(|m| u[(j, m)]);
        let b: [f64; M] = std::array::from_fn(|m| k[(j, m)]);
        let column = &mut p.as_mut_slice()[j * D..(j + 1) * D];
        let mut start = 0;
        while start <= j {
            if start + BLOCK <= D {
                let Some(v) = column[start..].first_chunk_mut::<BLOCK>() else { break };
                let mut acc = *v;
                for m in 0..M {
                    let (Some(kc), Some(wc)) =
                        (ks[m * D + start..].first_chunk::<BLOCK>(), ws[m * D + start..].first_chunk::<BLOCK>())
                    else {
                        break;
                    };
                    for t in 0..BLOCK {
                        acc[t] -= kc[t] * a[m] + wc[t] * b[m];
                    }
                }
                *v = acc;
            } else {
                for i in start..=j {
                    let mut acc = column[i];
                    for m in 0..M {
                        acc -= ks[m * D + i] * a[m] + ws[m * D + i] * b[m];
                    }
                    column[i] = acc;
                }
            }
            start += BLOCK;
        }
    }
    mirror_upper(p);
}

/// Copies the upper triangle of `m` onto the lower.
#[inline]
fn mirror_upper<const D: usize>(m: &mut SMatrix<f64, D, D>) {
    for j in 0..D {
        for i in 0..j {
            m[(j, i)] = m[(i, j)];
        }
    }
}

/// Whether `R` is (being) lost in `S = H P Hᵀ + R`: some `R_mm` below
/// `1e-3` of `S_mm`. The expanded update's error in the posterior along
/// that measurement is about `ε S_mm`, against a true variance about
/// `R_mm`: a relative error of `ε S_mm / R_mm`, all of it once
/// `R_mm < ε S_mm` (a first GPS fix on a filter started with a huge prior:
/// the variance collapses to 0 instead of about `R`). At the threshold it
/// is 2e-13, inside the `1e-12` a covariance may miss semi-definiteness by
/// ([`check_covariance`](crate::check_covariance)); at `1e-6` the fuzzing
/// harness (`tests/suite/fuzz.rs` of the facade) found posteriors indefinite by 2e-11.
#[inline]
pub(crate) fn r_lost<const M: usize>(s: &SMatrix<f64, M, M>, r: &SMatrix<f64, M, M>) -> bool {
    (0..M).any(|m| r[(m, m)] < 1e-3 * s[(m, m)])
}

/// The Joseph form factored, `P⁺ = A P Aᵀ + K R Kᵀ` with `A = I - K H`
/// formed explicitly, and each term as a Gram matrix of Cholesky factors,
/// `(A L)(A L)ᵀ + (K L_R)(K L_R)ᵀ` with `P = L Lᵀ`, `R = L_R L_Rᵀ`:
/// positive semi-definite by construction, and every product carries `A`,
/// so the rounding of `P`'s large entries reaches `P⁺` scaled by `A`, which
/// is as small as `R / S` along the measurement (`ε²|P|` against `R`:
/// exact to rounding while `|P| / R < 1/ε²`, about 1e31), and `R` enters
/// through `K R Kᵀ`, not through `S`, where it rounded away. A
/// semi-definite `P` or `R` is factored with the jitter
/// [`check_covariance`](crate::check_covariance) allows ([`factor`]). `O(D³)`: taken only when [`r_lost`], where the expanded
/// form (`P - K Uᵀ - W Kᵀ`, `O(D² M)`) would subtract numbers of `P`'s size
/// to leave one of `R`'s.
///
/// # References
///
/// Bucy and Joseph (1968); Bierman, *Factorization Methods for Discrete
/// Sequential Estimation* (1977), ch. V (the Joseph form's numerics).
fn factored_joseph<const D: usize, const M: usize>(
    p: &SMatrix<f64, D, D>,
    h: &SMatrix<f64, M, D>,
    r: &SMatrix<f64, M, M>,
    k: &SMatrix<f64, D, M>,
) -> SMatrix<f64, D, D> {
    let a = SMatrix::<f64, D, D>::identity() - k * h;
    match (factor(p), factor(r)) {
        // (A L)(A L)ᵀ + (K L_R)(K L_R)ᵀ
        (Some(lp), Some(lr)) => {
            let (m, n) = (a * lp, k * lr);
            sum_of_products(&m, &m, &n, &n)
        }
        // not factorable (a covariance only within the checks' tolerance):
        // the same product without the factors, (A P) Aᵀ + (K R) Kᵀ
        _ => sum_of_products(&(a * p), &a, &(k * r), k),
    }
}

/// The lower Cholesky factor of `m`, or of `m` plus `1e-12` of its largest
/// entry on the diagonal when it is only semi-definite: the jitter of
/// [`check_covariance`](crate::check_covariance), except that a zero
/// matrix is not lifted (its factor does not exist and the product form
/// is taken), so that `R = 0` adds exactly nothing.
fn factor<const N: usize>(m: &SMatrix<f64, N, N>) -> Option<SMatrix<f64, N, N>> {
    m.cholesky().or_else(|| (m + SMatrix::<f64, N, N>::identity() * (1e-12 * m.amax())).cholesky()).map(|c| c.l())
}

/// `A Bᵀ + C Dᵀ`, known to be symmetric: the upper triangle, mirrored.
fn sum_of_products<const D: usize, const M: usize>(
    a: &SMatrix<f64, D, D>,
    b: &SMatrix<f64, D, D>,
    c: &SMatrix<f64, D, M>,
    d: &SMatrix<f64, D, M>,
) -> SMatrix<f64, D, D> {
    let mut out = crate::linalg::zeroed::<D, D>();
    for j in 0..D {
        for i in 0..=j {
            let v =
                (0..D).map(|l| a[(i, l)] * b[(j, l)]).sum::<f64>() + (0..M).map(|l| c[(i, l)] * d[(j, l)]).sum::<f64>();
            out[(i, j)] = v;
            out[(j, i)] = v;
        }
    }
    out
}

/// Names the bad input of an update that produced a non-finite or failed
/// result (the hot path checks only the result; this runs on failure).
pub(crate) fn diagnose_update<O: Space, const D: usize, const M: usize>(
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

/// Checks a measurement value and its noise (used where no result check
/// follows).
pub(crate) fn check_measurement<O: Space, const M: usize>(z: &O, r: &SMatrix<f64, M, M>) -> Result<(), Error> {
    if !z.is_finite() {
        return Err(Error::NonFinite { what: "measurement z" });
    }
    check_noise("measurement noise R", r)
}

impl<S: State<Dim = Const<D>>, const D: usize> Belief<S> {
    /// Moves the belief to `f(x)` with `P⁺ = F P Fᵀ + Q`; unchanged on error.
    #[inline]
    pub(crate) fn propagate(&mut self, fx: S, f: &SMatrix<f64, D, D>, q: &SMatrix<f64, D, D>) -> Result<(), Error> {
        self.propagate_structured(fx, f, Structure::Unknown, q)
    }

    /// [`Belief::propagate`] given what is known of `F`'s non-zeros
    /// ([`Structure`]), which spares the product its scan of `F`. Always
    /// inlined, so that a model's fixed [`Structure::NearIdentity`]
    /// positions are constants in the products.
    #[inline(always)]
    pub(crate) fn propagate_structured(
        &mut self,
        mut fx: S,
        f: &SMatrix<f64, D, D>,
        structure: Structure<'_, D>,
        q: &SMatrix<f64, D, D>,
    ) -> Result<(), Error> {
        check_process_noise(q)?;
        fx.normalize();
        // Q's upper triangle, mirrored (checked symmetric above)
        let mut p = crate::linalg::zeroed::<D, D>();
        congruence_plus_into(f, self.covariance(), Some(q), structure, &mut p);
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
    pub(crate) fn correct<O: State<Dim = Const<M>>, const M: usize>(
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
    pub(crate) fn correct_frozen<O: State<Dim = Const<M>>, const M: usize>(
        &mut self,
        z: &O,
        hx: &O,
        h: &SMatrix<f64, M, D>,
        r: &SMatrix<f64, M, M>,
        gate: &Gate,
        frozen: &[usize],
    ) -> Result<Innovation<O, S>, Error> {
        check_noise("measurement noise R", r)?;
        let y = z.ominus(hx);
        let (u, s) = innovation_products(self.covariance(), h, r);
        let mut g = gain(&u, s, &y, gate).map_err(|e| diagnose_update(z, hx, h, r, e))?;
        // frozen states get no correction: their rows of K are zero, and the
        // Joseph form is the exact covariance for that (suboptimal) gain,
        // as in the Schmidt-Kalman filter's "consider" states
        for &i in frozen {
            if i < D {
                g.k.row_mut(i).fill(0.0);
            }
        }
        let report = g.report(y);
        if !g.accepted() {
            return Ok(report);
        }
        let x = self.state().oplus(&(g.k * y));
        if !x.is_finite() {
            return Err(diagnose_update(z, hx, h, r, Error::NonFinite { what: "updated state" }));
        }
        joseph_in_place(self.covariance_mut_unchecked(), h, r, &u, &g).map_err(|e| match e {
            Error::NonFinite { .. } => diagnose_update(z, hx, h, r, Error::NonFinite { what: "updated state" }),
            e => e,
        })?;
        self.set_state_unchecked(x);
        Ok(report)
    }
}
/// The EKF prediction on `belief` (the error-state filter shares it).
#[inline]
pub(crate) fn linearized_predict<S, P, const D: usize>(
    belief: &mut Belief<S>,
    process: &P,
    u: &P::Input,
    dt: f64,
) -> Result<(), Error>
where
    S: State<Dim = Const<D>>,
    P: Process<State = S>,
{
    linearized_predict_then(belief, process, u, dt, |_| ())
}

/// The EKF prediction on `belief`, then `then` on the `F` it used. `F` is
/// lent, not returned: a 23-state `F` is 4 kB, and returning it through
/// the layers of a step copied it at each.
#[inline(always)]
fn linearized_predict_then<S, P, R, const D: usize>(
    belief: &mut Belief<S>,
    process: &P,
    u: &P::Input,
    dt: f64,
    then: impl FnOnce(&SMatrix<f64, D, D>) -> R,
) -> Result<R, Error>
where
    S: State<Dim = Const<D>>,
    P: Process<State = S>,
{
    check_dt(dt)?;
    with_linearized_process(belief, process, u, dt, |belief, fx, f, structure, q| {
        belief.propagate_structured(fx, f, structure, q)?;
        Ok(then(f))
    })
}

/// `f(x)`, the transition `F` (the model's, or derived with its
/// [`Structure`]) and `Q` at `belief`'s estimate, lent to `then` with the
/// belief: what every linearised prediction starts from. An analytic `F`
/// is borrowed from the model's `Option` (moving it out was a copy of D²
/// numbers per step).
#[inline(always)]
pub(crate) fn with_linearized_process<S, P, R, const D: usize>(
    belief: &mut Belief<S>,
    process: &P,
    u: &P::Input,
    dt: f64,
    then: impl FnOnce(&mut Belief<S>, S, &SMatrix<f64, D, D>, Structure<'_, D>, &SMatrix<f64, D, D>) -> R,
) -> R
where
    S: State<Dim = Const<D>>,
    P: Process<State = S>,
{
    let x = belief.state();
    let analytic = process.jacobian(x, u, dt);
    let derived;
    let (fx, f, pattern) = match &analytic {
        Some(f) => (process.predict::<f64>(x, u, dt), f, None),
        None => {
            derived = derived_process_jacobian::<P, D>(process, x, u, dt);
            (derived.0.clone(), &derived.1, derived.2)
        }
    };
    let q = process.noise(x, u, dt);
    let structure = pattern.as_ref().map_or(Structure::Unknown, Structure::Rows);
    then(belief, fx, f, structure, &q)
}

/// [`linearized_predict`], recorded as a smoother [`Step`] (the EKF and
/// the ESKF share it).
#[inline]
pub(crate) fn linearized_predict_step<S, P, const D: usize>(
    belief: &mut Belief<S>,
    process: &P,
    u: &P::Input,
    dt: f64,
) -> Result<Step<S>, Error>
where
    S: State<Dim = Const<D>>,
    P: Process<State = S>,
{
    let from = belief.clone();
    // a smoother step keeps F's cross covariance: the copy is its own cost
    let f = linearized_predict_then(belief, process, u, dt, |f| *f)?;
    Ok(Step::linearized(from, &f, belief.clone()))
}

/// The EKF update on `belief`.
#[inline]
pub(crate) fn linearized_update<S, M, const D: usize, const MD: usize>(
    belief: &mut Belief<S>,
    m: &M,
    z: &M::Output,
    frozen: &[usize],
) -> Result<Innovation<M::Output, S>, Error>
where
    S: State<Dim = Const<D>>,
    M: Measurement<S>,
    M::Output: State<Dim = Const<MD>>,
{
    let x = belief.state();
    let r = m.noise(x);
    let (hx, h) = measurement_jacobian::<S, M, D, MD>(m, x);
    belief.correct_frozen(z, &hx, &h, &r, &m.gate(), frozen)
}
