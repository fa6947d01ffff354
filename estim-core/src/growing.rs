//! A state that grows: a fixed-size part (any [`State`]: a robot's pose, a
//! drone's navigation state) plus any number of fixed-size blocks
//! (landmarks) added and removed at run time, under one extended Kalman
//! filter ([`GrowingEkf`]): the state of EKF-SLAM.
//!
//! Models are the ones written for everything else: the motion model is a
//! [`Process`] on the fixed part, an observation a [`Measurement`](crate::Measurement) of the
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
//! [`CompressedEkf`] runs the same filter in local areas (Guivant and Nebot's
//! compressed filter): a reading costs the area's size, and the whole map
//! catches up in one `O(n² n₀)` step when the area is left, ending where the
//! full filter would.
//!
//! The covariance is one dense symmetric matrix on faer, of which the lower
//! triangle is stored column by column (so the update streams through it
//! once); the small innovation covariance is factorised by [`Ldl`](crate::Ldl). This
//! module is compiled with estim-core's `growing` feature (which brings in
//! faer).
//!
//! # References
//!
//! Smith, Self and Cheeseman, *Estimating uncertain spatial relationships in
//! robotics* (1990); Dissanayake et al., *A solution to the simultaneous
//! localization and map building (SLAM) problem*, IEEE T-RA 17(3), 2001;
//! Bailey et al., *Consistency of the EKF-SLAM algorithm*, IROS 2006.

mod blocks;
mod compressed;
mod inverse;
mod lower;
mod snapshot;
mod update;

pub use compressed::CompressedEkf;
pub use inverse::{InverseJacobian, InverseMeasurement};

use crate::error::Error;
use crate::filter::Belief;
use crate::jacobian::process_jacobian;
use crate::linalg::{check_dt, check_finite, check_process_noise, check_result, congruence_plus};
use crate::model::Process;
use crate::space::{Cov, Joint, State, Sum};
use lower::Lower;
use nalgebra::{Const, SMatrix};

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
    /// [`Error::NonFinite`] for a non-finite `fixed`, and those of
    /// [`check_covariance`](crate::check_covariance) for `p`, which may be
    /// semi-definite (a robot placed exactly at the origin of its map).
    pub fn new(fixed: F, p: Cov<F>) -> Result<Self, Error> {
        crate::linalg::check_covariance("initial covariance P", &p, true)?;
        if !fixed.is_finite() {
            return Err(Error::NonFinite { what: "initial state x" });
        }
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
    /// what a [`Measurement`](crate::Measurement) of a block sees.
    ///
    /// # Errors
    ///
    /// [`Error::NoSuchBlock`] past the end.
    pub fn joint<const D: usize>(&self, index: usize) -> Result<Joint<F, B, D>, Error> {
        let () = Sum::<DF, DB, D>::HOLDS;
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
        self.joint_cross_covariance(index, index)
    }

    /// The covariance between the joint state of block `a` (fixed part,
    /// then block `a`: rows) and that of block `b` (columns), `D × D`:
    /// what stacks the innovation covariance of several readings of one
    /// scan (JCBB's joint test). `joint_covariance(a)` is
    /// `joint_cross_covariance(a, a)`.
    ///
    /// # Errors
    ///
    /// [`Error::NoSuchBlock`] when either is past the end.
    pub fn joint_cross_covariance<const D: usize>(&self, a: usize, b: usize) -> Result<SMatrix<f64, D, D>, Error> {
        self.check_index(a)?;
        self.check_index(b)?;
        let (ra, cb) = (self.joint_columns::<D>(a), self.joint_columns::<D>(b));
        Ok(SMatrix::<f64, D, D>::from_fn(|i, j| self.p.get(ra[i], cb[j])))
    }

    fn joint_columns<const D: usize>(&self, index: usize) -> [usize; D] {
        let () = Sum::<DF, DB, D>::HOLDS;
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
        let (fx, f, q) = self.motion(model, u, dt)?;
        self.propagate(fx, &f, &q)
    }

    /// The checked motion of the fixed part: where `model` takes it, `F`
    /// there (analytic or derived) and `Q`.
    #[allow(clippy::type_complexity)]
    fn motion<P: Process<State = F>>(
        &self,
        model: &P,
        u: &P::Input,
        dt: f64,
    ) -> Result<(F, SMatrix<f64, DF, DF>, SMatrix<f64, DF, DF>), Error> {
        check_dt(dt)?;
        model.check_input(u, dt)?;
        let q = model.noise(&self.fixed, u, dt);
        check_process_noise(&q)?;
        let (fx, f) = process_jacobian::<P, DF>(model, &self.fixed, u, dt);
        Ok((fx, f, q))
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
        let (fx, q) = self.motion_linearized(model, u, dt)?;
        self.propagate(fx, f, &q)
    }

    /// The checked motion of the fixed part without its Jacobian.
    fn motion_linearized<P: Process<State = F>>(
        &self,
        model: &P,
        u: &P::Input,
        dt: f64,
    ) -> Result<(F, SMatrix<f64, DF, DF>), Error> {
        check_dt(dt)?;
        model.check_input(u, dt)?;
        let q = model.noise(&self.fixed, u, dt);
        check_process_noise(&q)?;
        Ok((model.predict::<f64>(&self.fixed, u, dt), q))
    }

    /// Moves the fixed part to `fx` and the covariance by `f` and `q`.
    fn propagate(&mut self, mut fx: F, f: &SMatrix<f64, DF, DF>, q: &SMatrix<f64, DF, DF>) -> Result<(), Error> {
        check_finite("process Jacobian F", f.as_slice())?;
        fx.normalize();
        if !fx.is_finite() {
            return Err(Error::NonFinite { what: "predicted state" });
        }
        let pff = congruence_plus(f, &self.fixed_covariance(), Some(q));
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
