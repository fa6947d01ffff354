//! The updates of a [`GrowingEkf`]: a reading of the fixed part and one
//! block, with `H` at the estimate, at given first estimates, or iterated;
//! one pass over the stored covariance triangle.

use super::GrowingEkf;
use crate::error::Error;
use crate::filter::{check_measurement, check_nis, gain, r_lost};
use crate::innovation::{Gate, Innovation};
use crate::jacobian::measurement_jacobian;
use crate::linalg::{Ldl, all_finite, check_finite, congruence_plus};
use crate::model::Measurement;
use crate::space::{Joint, Space, State, Tangent};
use nalgebra::{Const, SMatrix, SVector};

impl<F, B, const DF: usize, const DB: usize> GrowingEkf<F, B>
where
    F: State<Dim = Const<DF>>,
    B: State<Dim = Const<DB>>,
{
    /// Fuses reading `z` of block `index` by `sensor`, a measurement of the
    /// joint space (fixed part, block): `H` (the model's, or derived on the
    /// `D` joint directions) has no other columns, so `S = H P_jj Hᵀ + R`
    /// costs `O(D²)`, the gain `O(n D m)`, and the covariance
    /// `P ← P - K S Kᵀ` one pass over the stored triangle. Every block moves
    /// by its share of the gain.
    ///
    /// The report's `gain` holds the rows of `K` for the joint space (the
    /// fixed part, then block `index`); the gain of the other blocks is not
    /// kept. A reading the sensor's gate rejects changes nothing.
    ///
    /// # Errors
    ///
    /// [`Error::NoSuchBlock`] for a block past the end, a non-finite `z`,
    /// `R`, `h(x)`, `H` or `S`, an `R` with a negative variance, an `S` that
    /// is not positive definite, a gate built for another dimension, and a
    /// result that is not finite or has a negative variance (a reading with
    /// `R = 0` of a block known exactly can round below zero). The filter
    /// is unchanged on error.
    pub fn update<M, const D: usize, const MD: usize>(
        &mut self,
        index: usize,
        sensor: &M,
        z: &M::Output,
    ) -> Result<Innovation<M::Output, Joint<F, B, D>>, Error>
    where
        M: Measurement<Joint<F, B, D>>,
        M::Output: State<Dim = Const<MD>>,
    {
        let (y, h, r) = self.linearization::<M, D, MD>(index, sensor, z)?;
        self.correct(index, y, &h, &r, &sensor.gate())
    }

    /// The innovation, `H` and `R` of [`update`](Self::update).
    #[allow(clippy::type_complexity)]
    pub(super) fn linearization<M, const D: usize, const MD: usize>(
        &self,
        index: usize,
        sensor: &M,
        z: &M::Output,
    ) -> Result<(SVector<f64, MD>, SMatrix<f64, MD, D>, SMatrix<f64, MD, MD>), Error>
    where
        M: Measurement<Joint<F, B, D>>,
        M::Output: State<Dim = Const<MD>>,
    {
        let (x, r) = self.reading::<M, D, MD>(index, sensor, z)?;
        let (hx, h) = measurement_jacobian::<Joint<F, B, D>, M, D, MD>(sensor, &x);
        Ok((z.ominus(predicted(&hx)?), h, r))
    }

    /// The joint estimate a reading of block `index` sees and the
    /// sensor's `R` there, both checked.
    fn reading<M, const D: usize, const MD: usize>(
        &self,
        index: usize,
        sensor: &M,
        z: &M::Output,
    ) -> Result<(Joint<F, B, D>, SMatrix<f64, MD, MD>), Error>
    where
        M: Measurement<Joint<F, B, D>>,
        M::Output: State<Dim = Const<MD>>,
    {
        let x = self.joint::<D>(index)?;
        let r = sensor.noise(&x);
        check_measurement(z, &r)?;
        Ok((x, r))
    }

    /// [`update`](Self::update) with `H` taken at `at` instead of at the
    /// estimate (the residual is still `z ⊟ h(x)` at the estimate): for
    /// first-estimates Jacobians, `at` holds the fixed part's and the
    /// block's first estimates.
    ///
    /// # Errors
    ///
    /// As [`update`](Self::update), and a non-finite `at`; nothing changes
    /// on error.
    pub fn update_linearized<M, const D: usize, const MD: usize>(
        &mut self,
        index: usize,
        sensor: &M,
        z: &M::Output,
        at: &Joint<F, B, D>,
    ) -> Result<Innovation<M::Output, Joint<F, B, D>>, Error>
    where
        M: Measurement<Joint<F, B, D>>,
        M::Output: State<Dim = Const<MD>>,
    {
        let (y, h, r) = self.linearization_at::<M, D, MD>(index, sensor, z, at)?;
        self.correct(index, y, &h, &r, &sensor.gate())
    }

    /// The innovation, `H` and `R` of [`update_linearized`](Self::update_linearized).
    #[allow(clippy::type_complexity)]
    pub(super) fn linearization_at<M, const D: usize, const MD: usize>(
        &self,
        index: usize,
        sensor: &M,
        z: &M::Output,
        at: &Joint<F, B, D>,
    ) -> Result<(SVector<f64, MD>, SMatrix<f64, MD, D>, SMatrix<f64, MD, MD>), Error>
    where
        M: Measurement<Joint<F, B, D>>,
        M::Output: State<Dim = Const<MD>>,
    {
        if !at.is_finite() {
            return Err(Error::NonFinite { what: "linearisation point" });
        }
        let (x, r) = self.reading::<M, D, MD>(index, sensor, z)?;
        let hx = sensor.measure::<f64>(&x);
        let (_, h) = measurement_jacobian::<Joint<F, B, D>, M, D, MD>(sensor, at);
        Ok((z.ominus(predicted(&hx)?), h, r))
    }

    /// [`update`](Self::update) as an iterated EKF: the joint estimate is
    /// moved to the Gauss-Newton optimum of the measurement and its prior,
    /// `x_{k+1} = x₀ ⊞ K_k (z ⊟ h(x_k) + H_k (x_k ⊟ x₀))` with `H_k` and
    /// `K_k` at `x_k`, until the step is below `1e-9` of the joint state's
    /// scale or after `iterations` steps; then the whole state is corrected
    /// and the covariance updated once, with the last linearisation. Each
    /// iteration costs a Jacobian and `O(D²)`; the update itself costs as
    /// [`update`](Self::update). With `iterations = 1` it is `update`.
    /// The report's residual is the last iteration's `z ⊟ h(x_k) + H_k (x_k ⊟ x₀)`.
    ///
    /// Worth it where `h` bends within the prior's spread: a bearing
    /// measured from a robot whose heading is uncertain, a landmark seen
    /// far away.
    ///
    /// # References
    ///
    /// Bell and Cathey, *The iterated Kalman filter update as a Gauss-Newton
    /// method*, IEEE TAC 38(2), 1993.
    ///
    /// # Errors
    ///
    /// As [`update`](Self::update); nothing changes on error.
    pub fn update_iterated<M, const D: usize, const MD: usize>(
        &mut self,
        index: usize,
        sensor: &M,
        z: &M::Output,
        iterations: usize,
    ) -> Result<Innovation<M::Output, Joint<F, B, D>>, Error>
    where
        M: Measurement<Joint<F, B, D>>,
        M::Output: State<Dim = Const<MD>>,
    {
        let (y, h, r) = self.iterated_linearization::<M, D, MD>(index, sensor, z, iterations)?;
        self.correct(index, y, &h, &r, &sensor.gate())
    }

    /// The last linearisation of [`update_iterated`](Self::update_iterated):
    /// its innovation, `H` and `R`.
    #[allow(clippy::type_complexity)]
    pub(super) fn iterated_linearization<M, const D: usize, const MD: usize>(
        &self,
        index: usize,
        sensor: &M,
        z: &M::Output,
        iterations: usize,
    ) -> Result<(SVector<f64, MD>, SMatrix<f64, MD, D>, SMatrix<f64, MD, MD>), Error>
    where
        M: Measurement<Joint<F, B, D>>,
        M::Output: State<Dim = Const<MD>>,
    {
        let (x0, r) = self.reading::<M, D, MD>(index, sensor, z)?;
        let p = self.joint_covariance::<D>(index)?;
        let mut x = x0.clone();
        let mut iteration = 1;
        // the last linearisation, and the innovation there
        let (y, h) = loop {
            let (hx, h) = measurement_jacobian::<Joint<F, B, D>, M, D, MD>(sensor, &x);
            check_finite("measurement Jacobian H", h.as_slice())?;
            let y = z.ominus(predicted(&hx)?) + h * x.ominus(&x0);
            let k = gain(&(p * h.transpose()), congruence_plus(&h, &p, Some(&r)), &y, &Gate::Off)?.k;
            let next = x0.oplus(&(k * y));
            let converged = next.ominus(&x).amax() <= 1e-9 * x.ominus(&x0).amax().max(1.0);
            if iteration >= iterations || converged || !next.is_finite() {
                break (y, h);
            }
            x = next;
            iteration += 1;
        };
        Ok((y, h, r))
    }

    /// The update with the innovation `y` and `H` given (the sensor
    /// supplies `R` and its gate): the numerics behind
    /// [`update`](Self::update) and [`update_iterated`](Self::update_iterated).
    pub(super) fn correct<O, const D: usize, const MD: usize>(
        &mut self,
        index: usize,
        y: SVector<f64, MD>,
        h: &SMatrix<f64, MD, D>,
        r: &SMatrix<f64, MD, MD>,
        gate: &Gate,
    ) -> Result<Innovation<O, Joint<F, B, D>>, Error>
    where
        O: State<Dim = Const<MD>>,
    {
        check_finite("measurement Jacobian H", h.as_slice())?;
        if !all_finite(y.as_slice()) {
            return Err(Error::NonFinite { what: "innovation y" });
        }
        let n = self.dim();
        let cols = self.joint_columns::<D>(index);
        // the D columns of P that H reads, then U = P Hᵀ, then K = U S⁻¹,
        // each n × (D | MD | MD) column-major in the scratch space
        self.work.clear();
        self.work.resize((D + 2 * MD) * n, 0.0);
        let (columns, rest) = self.work.split_at_mut(D * n);
        let (u, k) = rest.split_at_mut(MD * n);
        for (c, out) in cols.iter().zip(columns.chunks_exact_mut(n)) {
            self.p.column_into(*c, out);
        }
        let pjj = SMatrix::<f64, D, D>::from_fn(|a, b| columns[b * n + cols[a]]);
        let s = congruence_plus(h, &pjj, Some(r));
        check_finite("innovation covariance S", s.as_slice())?;
        for (m, um) in u.chunks_exact_mut(n).enumerate() {
            for (kk, column) in columns.chunks_exact(n).enumerate() {
                let hmk = h[(m, kk)];
                for (o, p) in um.iter_mut().zip(column) {
                    *o += hmk * p;
                }
            }
        }
        let ldl = Ldl::new(&s).ok_or(Error::NotPositiveDefinite { what: "innovation covariance S" })?;
        let nis = ldl.quadratic(&y);
        check_nis(nis, gate)?;
        let test_ratio = gate.test_ratio(&y, &s, nis)?;
        for i in 0..n {
            let ki = ldl.solve(&SVector::<f64, MD>::from_fn(|m, _| u[m * n + i]));
            for m in 0..MD {
                k[m * n + i] = ki[m];
            }
        }
        if !all_finite(k) {
            return Err(Error::NonFinite { what: "gain K" });
        }
        let report = Innovation {
            residual: y,
            covariance: s,
            gain: SMatrix::<f64, D, MD>::from_fn(|a, m| k[m * n + cols[a]]),
            nis,
            test_ratio,
            accepted: test_ratio <= 1.0,
            log_det: ldl.log_det(),
        };
        if !report.accepted {
            return Ok(report);
        }
        // R lost in S (a huge prior against a precise reading): the D
        // columns H reads from the Joseph form, while the scratch still
        // holds P's columns
        let exact = r_lost(&s, r).then(|| joseph_columns(columns, k, h, &pjj, r, &cols, n));
        // the correction δ = K y, checked whole before anything moves, in
        // the scratch the gathered columns held (no longer needed)
        let (columns, rest) = self.work.split_at_mut(D * n);
        let (u, k) = rest.split_at(MD * n);
        let delta = &mut columns[..n];
        for (i, d) in delta.iter_mut().enumerate() {
            *d = (0..MD).map(|m| k[m * n + i] * y[m]).sum();
        }
        check_finite("state correction K y", delta)?;
        // the results, checked before anything moves (as the fixed-size
        // back-ends check theirs): every corrected estimate finite, and the
        // updated covariance's diagonal `P_ii - Σ K_im U_im` finite and not
        // negative; its other entries are finite when those are and the
        // products cannot overflow
        let fixed = self.fixed.oplus(&Tangent::<F>::from_fn(|a, _| delta[a]));
        let moved = |(b, d): (&B, &[f64])| b.oplus(&Tangent::<B>::from_fn(|a, _| d[a])).is_finite();
        if !fixed.is_finite() || !self.blocks.iter().zip(delta[DF..].chunks_exact(DB)).all(moved) {
            return Err(Error::NonFinite { what: "updated state" });
        }
        // (kept for the minors below when the columns were recomputed)
        let mut variances = Vec::with_capacity(if exact.is_some() { n } else { 0 });
        for i in 0..n {
            let v = match (&exact, cols.iter().position(|&c| c == i)) {
                (Some(exact), Some(b)) => exact[b * n + i],
                _ => self.p.get(i, i) - (0..MD).map(|m| k[m * n + i] * u[m * n + i]).sum::<f64>(),
            };
            if !v.is_finite() {
                return Err(Error::NonFinite { what: "updated covariance P" });
            }
            if v < 0.0 {
                return Err(Error::NegativeVariance { what: "updated covariance P", index: i, value: v });
            }
            if exact.is_some() {
                variances.push(v);
            }
        }
        // the exact columns beside entries of `P - K Uᵀ`: a state outside
        // them whose variance rounded away while its cross term with a
        // measured one came back exact would make P indefinite (a 2×2
        // minor below zero); such an update is refused
        if let Some(exact) = &exact {
            for (b, &c) in cols.iter().enumerate() {
                let vc = exact[b * n + c];
                for i in (0..n).filter(|i| !cols.contains(i)) {
                    let (vi, pic) = (variances[i], exact[b * n + i]);
                    if pic * pic > vi * vc * (1.0 + 1e-9) + f64::MIN_POSITIVE {
                        return Err(Error::NotPositiveDefinite { what: "updated covariance P" });
                    }
                }
            }
        }
        let largest = |v: &[f64]| v.iter().fold(0.0_f64, |a, x| a.max(x.abs()));
        if !(largest(k) * largest(u) * MD as f64 * 2.0).is_finite() {
            return Err(Error::NonFinite { what: "updated covariance P" });
        }
        self.fixed = fixed;
        self.fixed.normalize();
        for (b, d) in self.blocks.iter_mut().zip(delta[DF..].chunks_exact(DB)) {
            *b = b.oplus(&Tangent::<B>::from_fn(|a, _| d[a]));
            b.normalize();
        }
        self.p.subtract_product(k, u, MD);
        if let Some(exact) = exact {
            for (b, &c) in cols.iter().enumerate() {
                for (i, &v) in exact[b * n..(b + 1) * n].iter().enumerate() {
                    self.p.set(i, c, v);
                }
            }
        }
        Ok(report)
    }

    /// The whole gain `K` of the last accepted [`correct`](Self::correct),
    /// `n × MD` column-major: it stays in the scratch space until the next
    /// step.
    pub(super) fn last_gain<const D: usize, const MD: usize>(&self) -> &[f64] {
        let n = self.dim();
        &self.work[(D + MD) * n..(D + 2 * MD) * n]
    }
}

/// The columns `cols` of the Joseph-form posterior, `n × D` column-major:
/// `P⁺[:, c] = (P[:, c] - K H P_cc) A_ccᵀ + K R K_cᵀ` with
/// `A_cc = I - K_c H`, the rows `c` of `K` (the Joseph form
/// `A P Aᵀ + K R Kᵀ` with `A = I - K H̃`, whose only columns other than the
/// identity's are `c`, read on those columns). Every term that carries
/// `P`'s size is multiplied by `A_cc`, as small as `R / S` along the
/// measurement, and `R` enters through `K R Kᵀ` rather than through `S`,
/// where it rounded away: the measured variances come out about `R`, where
/// `P - K Uᵀ` leaves the rounding of `P` (a first fix on a huge prior:
/// 0, or a negative variance). `O(n D²)`; the other entries keep
/// `P - K Uᵀ`, whose error is relative to their own correlation with the
/// measured states.
fn joseph_columns<const D: usize, const MD: usize>(
    columns: &[f64],
    k: &[f64],
    h: &SMatrix<f64, MD, D>,
    pjj: &SMatrix<f64, D, D>,
    r: &SMatrix<f64, MD, MD>,
    cols: &[usize; D],
    n: usize,
) -> Vec<f64> {
    let kc = SMatrix::<f64, D, MD>::from_fn(|a, m| k[m * n + cols[a]]);
    let a_cc = SMatrix::<f64, D, D>::identity() - kc * h;
    let hp = h * pjj;
    let rk = r * kc.transpose();
    let mut out = vec![0.0; n * D];
    for i in 0..n {
        let ki = SVector::<f64, MD>::from_fn(|m, _| k[m * n + i]);
        // row i of P[:, c] - K H P_cc
        let x = SVector::<f64, D>::from_fn(|a, _| columns[a * n + i]) - hp.transpose() * ki;
        let row = a_cc * x + rk.transpose() * ki;
        for b in 0..D {
            out[b * n + i] = row[b];
        }
    }
    out
}

/// `h(x)`, if it is finite.
fn predicted<O: Space>(hx: &O) -> Result<&O, Error> {
    if hx.is_finite() { Ok(hx) } else { Err(Error::NonFinite { what: "predicted measurement h(x)" }) }
}
