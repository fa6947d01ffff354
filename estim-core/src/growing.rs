//! A state that grows: a fixed-size part (any [`State`]: a robot's pose, a
//! drone's navigation state) plus any number of fixed-size blocks
//! (landmarks) added and removed at run time, under one extended Kalman
//! filter ([`GrowingEkf`]): the state of EKF-SLAM.
//!
//! Models are the ones written for everything else: the motion model is a
//! [`Process`] on the fixed part, an observation a [`Measurement`] of the
//! fixed part and one block (a [`Joint`] space, its `H` derived on those few
//! directions), a new block's initialiser an [`InverseMeasurement`]. The
//! back-end does the `O(n)` and `O(n²)` work around them, exploiting that
//! the motion touches only the fixed part and an observation only one block:
//!
//! | step | cost for `n` states |
//! | --- | --- |
//! | [`predict`](GrowingEkf::predict) | `O(n)`: the fixed block and its cross terms, never a full `F P Fᵀ` |
//! | [`update`](GrowingEkf::update) | `O(n²)`: one pass over the stored triangle, `m` multiply-adds per entry |
//! | [`augment`](GrowingEkf::augment), [`push`](GrowingEkf::push), [`remove`](GrowingEkf::remove) | `O(n)` (amortised) |
//!
//! The covariance is one dense symmetric matrix on faer, of which the lower
//! triangle is stored column by column (so the update streams through it
//! once); the small innovation covariance is factorised by [`Ldl`]. This
//! module is compiled with estim-core's `growing` feature (which brings in
//! faer).
//!
//! # References
//!
//! Smith, Self and Cheeseman, *Estimating uncertain spatial relationships in
//! robotics* (1990); Dissanayake et al., *A solution to the simultaneous
//! localization and map building (SLAM) problem*, IEEE T-RA 17(3), 2001;
//! Bailey et al., *Consistency of the EKF-SLAM algorithm*, IROS 2006.

mod inverse;
mod lower;
mod snapshot;

pub use inverse::{InverseJacobian, InverseMeasurement};

use crate::error::Error;
use crate::filter::{Belief, check_measurement};
use crate::innovation::{Gate, Innovation};
use crate::jacobian::{measurement_jacobian, process_jacobian};
use crate::linalg::{Ldl, all_finite, check_dt, check_finite, check_process_noise, check_result};
use crate::model::{Measurement, Process};
use crate::space::{Cov, Joint, Space, State, Tangent};
use inverse::Inverted;
use lower::Lower;
use nalgebra::{Const, SMatrix, SVector};
use std::marker::PhantomData;

/// An extended Kalman filter on a state that grows: a fixed part `F` and
/// blocks `B` (all of one type), with one covariance over all of them.
///
/// Blocks are numbered `0..len()` in the order they were added;
/// [`remove`](Self::remove) moves the last block into the freed place (as
/// `Vec::swap_remove`), so a caller that names blocks by an id keeps its own
/// map from ids to places.
///
/// Every step is checked as in the fixed-size back-ends: a bad input is a
/// typed [`Error`] and a failed call leaves the filter exactly as it was.
/// A snapshot (serde) round-trips bit for bit and is checked when read back.
///
/// # Example
///
/// A robot on a line, one landmark made from a sighting, then seen again:
///
/// ```
/// use estim_core::growing::{GrowingEkf, InverseMeasurement};
/// use estim_core::{Cov, Measurement, Process, Real, space::Joint};
/// use nalgebra::Matrix1;
///
/// /// The robot moves by its input, with variance 0.04 per step.
/// struct Walk;
/// impl Process for Walk {
///     type State = f64;
///     type Input = f64;
///     fn predict<T: Real>(&self, x: &T, u: &f64, _dt: f64) -> T {
///         *x + *u
///     }
///     fn noise(&self, _x: &f64, _u: &f64, _dt: f64) -> Cov<f64> {
///         Matrix1::new(0.04)
///     }
/// }
///
/// struct Offset;
/// impl Measurement<Joint<f64, f64, 2>> for Offset {
///     type Output = f64;
///     fn measure<T: Real>(&self, x: &Joint<T, T, 2>) -> T {
///         x.block - x.fixed
///     }
///     fn noise(&self, _x: &Joint<f64, f64, 2>) -> Cov<f64> {
///         Matrix1::new(0.01)
///     }
/// }
/// impl InverseMeasurement<f64, f64> for Offset {
///     type Reading = f64;
///     fn invert<T: Real>(&self, robot: &T, z: &T) -> T {
///         *robot + *z
///     }
/// }
///
/// let mut ekf = GrowingEkf::<f64, f64>::new(0.0, Matrix1::new(0.0)).unwrap();
/// let landmark = ekf.augment(&Offset, &4.0).unwrap();
/// ekf.predict(&Walk, &1.0, 1.0).unwrap();
/// let report = ekf.update(landmark, &Offset, &3.1).unwrap();
/// assert!(report.accepted);
/// // y = 0.1, S = 0.04 + 0.01 + 0.01: the robot takes -0.04 / 0.06 of it,
/// // the landmark 0.01 / 0.06 (their prior cross term is 0)
/// assert!((ekf.fixed() - (1.0 - 0.1 * 0.04 / 0.06)).abs() < 1e-12);
/// assert!((ekf.block(landmark) - (4.0 + 0.1 * 0.01 / 0.06)).abs() < 1e-12);
/// ```
#[derive(Clone, Debug)]
pub struct GrowingEkf<F: State, B: State> {
    fixed: F,
    blocks: Vec<B>,
    p: Lower,
    /// Scratch space reused by every step: no allocation once it has grown.
    work: Vec<f64>,
}

impl<F, B, const DF: usize, const DB: usize> GrowingEkf<F, B>
where
    F: State<Dim = Const<DF>>,
    B: State<Dim = Const<DB>>,
{
    /// A filter with the fixed part only, at `fixed` with covariance `p`.
    ///
    /// # Errors
    ///
    /// Those of [`Belief::new`]: a non-finite `fixed`, or a `p` that is not
    /// a covariance.
    pub fn new(fixed: F, p: Cov<F>) -> Result<Self, Error> {
        check_finite("initial covariance P", p.as_slice())?;
        if !fixed.is_finite() {
            return Err(Error::NonFinite { what: "initial state x" });
        }
        crate::linalg::check_covariance("initial covariance P", &p, true)?;
        Ok(Self::with_fixed(fixed, &p))
    }

    /// A filter with the fixed part only, from a fixed-size belief.
    pub fn from_belief(belief: &Belief<F>) -> Self {
        Self::with_fixed(belief.state().clone(), belief.covariance())
    }

    fn with_fixed(fixed: F, p: &SMatrix<f64, DF, DF>) -> Self {
        let mut lower = Lower::zeros(DF);
        for j in 0..DF {
            for i in j..DF {
                lower.set(i, j, p[(i, j)]);
            }
        }
        Self { fixed, blocks: Vec::new(), p: lower, work: Vec::new() }
    }

    /// The number of blocks.
    pub fn len(&self) -> usize {
        self.blocks.len()
    }

    /// Whether there are no blocks.
    pub fn is_empty(&self) -> bool {
        self.blocks.is_empty()
    }

    /// The tangent dimension of the whole state, `dim F + len() · dim B`.
    pub fn dim(&self) -> usize {
        self.p.n()
    }

    /// The first tangent index of block `index` (`dim F + index · dim B`).
    pub fn offset(&self, index: usize) -> usize {
        DF + DB * index
    }

    /// The fixed part's estimate.
    pub fn fixed(&self) -> &F {
        &self.fixed
    }

    /// Block `index`'s estimate. Panics past the end, like slice indexing;
    /// [`blocks`](Self::blocks) with `get` does not.
    pub fn block(&self, index: usize) -> &B {
        &self.blocks[index]
    }

    /// Every block's estimate, in order.
    pub fn blocks(&self) -> &[B] {
        &self.blocks
    }

    /// Entry `(i, j)` of the covariance over the whole tangent state.
    /// Panics outside `0..dim()`.
    pub fn covariance(&self, i: usize, j: usize) -> f64 {
        assert!(i < self.dim() && j < self.dim(), "covariance entry ({i}, {j}) outside {}", self.dim());
        self.p.get(i, j)
    }

    /// The `R × C` block of the covariance with its corner at `(row, col)`.
    /// Panics outside the matrix.
    pub fn covariance_block<const R: usize, const C: usize>(&self, row: usize, col: usize) -> SMatrix<f64, R, C> {
        SMatrix::<f64, R, C>::from_fn(|i, j| self.covariance(row + i, col + j))
    }

    /// The fixed part's covariance.
    pub fn fixed_covariance(&self) -> SMatrix<f64, DF, DF> {
        self.covariance_block(0, 0)
    }

    /// Block `index`'s covariance.
    ///
    /// # Errors
    ///
    /// [`Error::NoSuchBlock`] past the end.
    pub fn block_covariance(&self, index: usize) -> Result<SMatrix<f64, DB, DB>, Error> {
        self.check_index(index)?;
        let o = self.offset(index);
        Ok(self.covariance_block(o, o))
    }

    /// The cross covariance of the fixed part (rows) and block `index`.
    ///
    /// # Errors
    ///
    /// [`Error::NoSuchBlock`] past the end.
    pub fn cross_covariance(&self, index: usize) -> Result<SMatrix<f64, DF, DB>, Error> {
        self.check_index(index)?;
        Ok(self.covariance_block(0, self.offset(index)))
    }

    /// The whole covariance as a dense symmetric faer matrix: an `n × n`
    /// copy, for analysis and tests (the filter itself keeps one triangle).
    pub fn covariance_matrix(&self) -> faer::Mat<f64> {
        self.p.full()
    }

    /// The fixed part and block `index` as one value of their joint space,
    /// what a [`Measurement`] of a block sees.
    ///
    /// # Errors
    ///
    /// [`Error::NoSuchBlock`] past the end.
    pub fn joint<const D: usize>(&self, index: usize) -> Result<Joint<F, B, D>, Error> {
        self.check_index(index)?;
        Ok(Joint::new(self.fixed.clone(), self.blocks[index].clone()))
    }

    /// The covariance of [`joint`](Self::joint) (`D × D`: the fixed part,
    /// then block `index`).
    ///
    /// # Errors
    ///
    /// [`Error::NoSuchBlock`] past the end.
    pub fn joint_covariance<const D: usize>(&self, index: usize) -> Result<SMatrix<f64, D, D>, Error> {
        self.check_index(index)?;
        let cols = self.joint_columns::<D>(index);
        Ok(SMatrix::<f64, D, D>::from_fn(|a, b| self.p.get(cols[a], cols[b])))
    }

    fn joint_columns<const D: usize>(&self, index: usize) -> [usize; D] {
        let o = self.offset(index);
        std::array::from_fn(|k| if k < DF { k } else { o + k - DF })
    }

    fn check_index(&self, index: usize) -> Result<(), Error> {
        if index < self.blocks.len() { Ok(()) } else { Err(Error::NoSuchBlock { index, len: self.blocks.len() }) }
    }

    /// Moves the fixed part by `model` over `dt` with input `u`:
    /// `P_ff ← F P_ff Fᵀ + Q`, the cross terms `P_fb ← F P_fb`, the blocks
    /// and their covariance untouched. `F` is the model's analytic Jacobian
    /// or derived. Cost `O(dim F² · n)`.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidTimeStep`], the model's input check, a non-finite or
    /// negative-variance `Q`, a non-finite `F` or result. The filter is
    /// unchanged on error.
    pub fn predict<P: Process<State = F>>(&mut self, model: &P, u: &P::Input, dt: f64) -> Result<(), Error> {
        check_dt(dt)?;
        model.check_input(u, dt)?;
        let q = model.noise(&self.fixed, u, dt);
        check_process_noise(&q)?;
        let (fx, f) = process_jacobian::<P, DF>(model, &self.fixed, u, dt);
        self.propagate(fx, &f, &q)
    }

    /// [`predict`](Self::predict) with the covariance carried by a given
    /// `F` instead of the model's Jacobian at the estimate (the mean still
    /// moves by the model): for first-estimates Jacobians (Huang, Mourikis
    /// and Roumeliotis, IJRR 29(5), 2010), which evaluate `F` where the
    /// filter first estimated each state so that the linearised system
    /// keeps the nonlinear one's unobservable directions.
    ///
    /// # Errors
    ///
    /// As [`predict`](Self::predict), and [`Error::NonFinite`] for a
    /// non-finite `f`; nothing changes on error.
    pub fn predict_linearized<P: Process<State = F>>(
        &mut self,
        model: &P,
        u: &P::Input,
        dt: f64,
        f: &SMatrix<f64, DF, DF>,
    ) -> Result<(), Error> {
        check_dt(dt)?;
        model.check_input(u, dt)?;
        let q = model.noise(&self.fixed, u, dt);
        check_process_noise(&q)?;
        let fx = model.predict::<f64>(&self.fixed, u, dt);
        self.propagate(fx, f, &q)
    }

    /// Moves the fixed part to `fx` and the covariance by `f` and `q`.
    fn propagate(&mut self, mut fx: F, f: &SMatrix<f64, DF, DF>, q: &SMatrix<f64, DF, DF>) -> Result<(), Error> {
        check_finite("process Jacobian F", f.as_slice())?;
        fx.normalize();
        if !fx.is_finite() {
            return Err(Error::NonFinite { what: "predicted state" });
        }
        let pff = f * self.fixed_covariance() * f.transpose() + q;
        let pff = (pff + pff.transpose()) * 0.5;
        check_result("predicted covariance", &pff)?;
        // P_bf ← P_bf Fᵀ, into scratch first so that a failure changes nothing:
        // new column r of the stored rows DF..n is Σ_k F[r, k] · column k
        let n = self.dim();
        let rows = n - DF;
        self.work.clear();
        self.work.resize(rows * DF, 0.0);
        for r in 0..DF {
            let out = &mut self.work[r * rows..(r + 1) * rows];
            for k in 0..DF {
                let frk = f[(r, k)];
                for (o, p) in out.iter_mut().zip(self.p.column_from(k, DF)) {
                    *o += frk * p;
                }
            }
        }
        check_finite("predicted cross covariance", &self.work)?;
        for r in 0..DF {
            self.p.column_from_mut(r, DF).copy_from_slice(&self.work[r * rows..(r + 1) * rows]);
            for i in r..DF {
                self.p.set(i, r, pff[(i, r)]);
            }
        }
        self.fixed = fx;
        Ok(())
    }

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
    /// `R`, `h(x)` or `H`, an `R` with a negative variance, an `S` that is
    /// not positive definite, a gate built for another dimension. The filter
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
        let x = self.joint::<D>(index)?;
        let r = sensor.noise(&x);
        check_measurement(z, &r)?;
        let (hx, h) = measurement_jacobian::<Joint<F, B, D>, M, D, MD>(sensor, &x);
        if !hx.is_finite() {
            return Err(Error::NonFinite { what: "predicted measurement h(x)" });
        }
        self.correct(index, z.ominus(&hx), &h, &r, &sensor.gate())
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
        let x = self.joint::<D>(index)?;
        if !at.is_finite() {
            return Err(Error::NonFinite { what: "linearisation point" });
        }
        let r = sensor.noise(&x);
        check_measurement(z, &r)?;
        let hx = sensor.measure::<f64>(&x);
        if !hx.is_finite() {
            return Err(Error::NonFinite { what: "predicted measurement h(x)" });
        }
        let (_, h) = measurement_jacobian::<Joint<F, B, D>, M, D, MD>(sensor, at);
        self.correct(index, z.ominus(&hx), &h, &r, &sensor.gate())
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
        let x0 = self.joint::<D>(index)?;
        let r = sensor.noise(&x0);
        check_measurement(z, &r)?;
        let p = self.joint_covariance::<D>(index)?;
        let mut x = x0.clone();
        let mut last = None;
        for _ in 0..iterations.max(1) {
            let (hx, h) = measurement_jacobian::<Joint<F, B, D>, M, D, MD>(sensor, &x);
            if !hx.is_finite() {
                return Err(Error::NonFinite { what: "predicted measurement h(x)" });
            }
            check_finite("measurement Jacobian H", h.as_slice())?;
            let y = z.ominus(&hx) + h * x.ominus(&x0);
            let s = h * p * h.transpose() + r;
            let ldl = Ldl::new(&s).ok_or(Error::NotPositiveDefinite { what: "innovation covariance S" })?;
            let pht = p * h.transpose();
            let mut k = SMatrix::<f64, D, MD>::zeros();
            for row in 0..D {
                k.set_row(row, &ldl.solve(&pht.row(row).transpose()).transpose());
            }
            let next = x0.oplus(&(k * y));
            let step = next.ominus(&x).amax();
            let scale = x.ominus(&x0).amax().max(1.0);
            last = Some((y, h));
            if !next.is_finite() {
                break;
            }
            x = next;
            if step <= 1e-9 * scale {
                break;
            }
        }
        let (y, h) = last.expect("at least one iteration");
        self.correct(index, y, &h, &r, &sensor.gate())
    }

    /// The update with the innovation `y` and `H` given (the sensor
    /// supplies `R` and its gate): the numerics behind
    /// [`update`](Self::update) and [`update_iterated`](Self::update_iterated).
    fn correct<O, const D: usize, const MD: usize>(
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
        let s = h * pjj * h.transpose() + r;
        let s = (s + s.transpose()) * 0.5;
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
        if !nis.is_finite() {
            return Err(Error::NonFinite { what: "innovation y" });
        }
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
        };
        if !report.accepted {
            return Ok(report);
        }
        // the correction δ = K y, checked whole before anything moves, in
        // the scratch the gathered columns held (no longer needed)
        let (columns, rest) = self.work.split_at_mut(D * n);
        let (u, k) = rest.split_at(MD * n);
        let delta = &mut columns[..n];
        for (i, d) in delta.iter_mut().enumerate() {
            *d = (0..MD).map(|m| k[m * n + i] * y[m]).sum();
        }
        check_finite("state correction K y", delta)?;
        self.fixed = self.fixed.oplus(&Tangent::<F>::from_fn(|a, _| delta[a]));
        self.fixed.normalize();
        for (b, d) in self.blocks.iter_mut().zip(delta[DF..].chunks_exact(DB)) {
            *b = b.oplus(&Tangent::<B>::from_fn(|a, _| d[a]));
            b.normalize();
        }
        self.p.subtract_product(k, u, MD);
        Ok(report)
    }

    /// Adds a block from a reading `z` of it: `b = g(f, z)` by `sensor`'s
    /// inverse model, with `G_f = ∂g/∂f` and `G_z = ∂g/∂z` (analytic or
    /// derived), `P_bb = G_f P_ff G_fᵀ + G_z R G_zᵀ` and the cross terms
    /// `P_b· = G_f P_f·` (`R` the sensor's noise at `(f, b)`). Returns the
    /// new block's index. Cost `O(dim F · dim B · n)`.
    ///
    /// # Errors
    ///
    /// A non-finite `z`, `R`, block or Jacobian; an `R` with a negative
    /// variance. The filter is unchanged on error.
    pub fn augment<M, Z, const D: usize>(&mut self, sensor: &M, z: &Z) -> Result<usize, Error>
    where
        M: Measurement<Joint<F, B, D>, Output = Z> + InverseMeasurement<F, B, Reading = Z>,
        Z: State<Dim = Const<DB>>,
    {
        if !z.is_finite() {
            return Err(Error::NonFinite { what: "measurement z" });
        }
        let at = Joint::<F, Z, D>::new(self.fixed.clone(), z.clone());
        let (mut b, g) =
            measurement_jacobian::<Joint<F, Z, D>, Inverted<M, B>, D, DB>(&Inverted(sensor, PhantomData), &at);
        b.normalize();
        if !b.is_finite() {
            return Err(Error::NonFinite { what: "new block g(x, z)" });
        }
        check_finite("inverse measurement Jacobian G", g.as_slice())?;
        let r = sensor.noise(&Joint::new(self.fixed.clone(), b.clone()));
        check_measurement(z, &r)?;
        let gf = g.fixed_columns::<DF>(0).into_owned();
        let gz = g.fixed_columns::<DB>(DF).into_owned();
        let pbb = gf * self.fixed_covariance() * gf.transpose() + gz * r * gz.transpose();
        let pbb = (pbb + pbb.transpose()) * 0.5;
        check_result("new block covariance", &pbb)?;
        // row a of the new block against every old direction j: Σ_k G_f[a, k] P[k, j]
        let n = self.dim();
        self.work.clear();
        self.work.resize((DB + 1) * n, 0.0);
        let (cross, column) = self.work.split_at_mut(DB * n);
        for kk in 0..DF {
            self.p.column_into(kk, column);
            for a in 0..DB {
                let gak = gf[(a, kk)];
                for (o, p) in cross[a * n..(a + 1) * n].iter_mut().zip(column.iter()) {
                    *o += gak * p;
                }
            }
        }
        check_finite("new block cross covariance", cross)?;
        self.append(b, &pbb);
        for a in 0..DB {
            for j in 0..n {
                self.p.set(n + a, j, self.work[a * n + j]);
            }
        }
        Ok(self.blocks.len() - 1)
    }

    /// Adds block `b` with covariance `p`, uncorrelated with everything
    /// else (a landmark whose position is known independently). Returns its
    /// index. Cost `O(n)` amortised.
    ///
    /// # Errors
    ///
    /// [`Error::NonFinite`] for a non-finite `b`; those of
    /// [`check_covariance`](crate::check_covariance) (semi-definite allowed)
    /// for `p`. The filter is unchanged on error.
    pub fn push(&mut self, b: B, p: Cov<B>) -> Result<usize, Error> {
        if !b.is_finite() {
            return Err(Error::NonFinite { what: "new block" });
        }
        crate::linalg::check_covariance("new block covariance", &p, true)?;
        self.append(b, &p);
        Ok(self.blocks.len() - 1)
    }

    /// Appends `b` with covariance `p`, its cross terms zero.
    fn append(&mut self, b: B, p: &SMatrix<f64, DB, DB>) {
        let n = self.dim();
        self.p.grow(DB);
        for j in 0..DB {
            for i in j..DB {
                self.p.set(n + i, n + j, p[(i, j)]);
            }
        }
        self.blocks.push(b);
    }

    /// Removes block `index` and its rows and columns of the covariance;
    /// the last block takes its place (its index becomes `index`), as
    /// `Vec::swap_remove`. Returns the removed block. Cost `O(n)`.
    ///
    /// # Errors
    ///
    /// [`Error::NoSuchBlock`] past the end (the filter is unchanged).
    pub fn remove(&mut self, index: usize) -> Result<B, Error> {
        self.check_index(index)?;
        let last = self.blocks.len() - 1;
        if index != last {
            let (o, ol) = (self.offset(index), self.offset(last));
            for a in 0..DB {
                for j in (0..ol).filter(|j| !(o..o + DB).contains(j)) {
                    let v = self.p.get(ol + a, j);
                    self.p.set(o + a, j, v);
                }
                for b in 0..=a {
                    let v = self.p.get(ol + a, ol + b);
                    self.p.set(o + a, o + b, v);
                }
            }
            self.blocks.swap(index, last);
        }
        self.p.shrink(DB);
        Ok(self.blocks.pop().expect("checked: at least one block"))
    }
}

impl<F: State + PartialEq, B: State + PartialEq> PartialEq for GrowingEkf<F, B> {
    /// The same estimates and the same covariance entries (the stored
    /// triangle), bit for bit.
    fn eq(&self, other: &Self) -> bool {
        self.fixed == other.fixed
            && self.blocks == other.blocks
            && self.p.n() == other.p.n()
            && (0..self.p.n()).all(|j| self.p.lower_column(j) == other.p.lower_column(j))
    }
}
