//! The compressed extended Kalman filter of Guivant and Nebot: updates in a
//! local area at the area's cost, carried to the whole map in one step when
//! the robot leaves it.

use super::GrowingEkf;
use super::inverse::InverseMeasurement;
use crate::error::Error;
use crate::innovation::Innovation;
use crate::linalg::{Ldl, check_finite};
use crate::model::{Measurement, Process};
use crate::space::{Joint, Space, State, Tangent};
use faer::linalg::matmul::matmul;
use faer::linalg::matmul::triangular::{BlockStructure, matmul as triangular_matmul};
use faer::{Accum, Mat, MatRef, Par};
use nalgebra::{Const, SMatrix, SVector};

/// A [`GrowingEkf`] whose updates stay inside a local area (the fixed part
/// and the blocks near it) and reach the rest of the map only when the area
/// is left: the compressed filter of Guivant and Nebot (2001).
///
/// Write `A` for the area as it was entered and `B` for every other block.
/// A reading of the fixed part and one area block has `H` zero on `B`, so
/// inside the area the filter runs on `A` alone, and what the full filter
/// would do to `B` is a product of three auxiliary quantities kept beside
/// it: with `P_AB⁰`, `P_BB⁰` and `x_B⁰` as they were on entering,
///
/// - `P_AB = Φ P_AB⁰`, with `Φ ← F Φ` on a prediction (the fixed part's
///   rows), `Φ ← (I - K H) Φ` on an update, and the rows `G_f Φ_f` for a
///   block made inside the area;
/// - `P_BB = P_BB⁰ - P_BA⁰ Ψ P_AB⁰`, with `Ψ += (H Φ)ᵀ S⁻¹ (H Φ)`;
/// - `x_B = x_B⁰ ⊞ P_BA⁰ θ`, with `θ += (H Φ)ᵀ S⁻¹ y` (`Φ` before the update).
///
/// [`leave`](Self::leave) applies them: one full-cost step, after which the
/// whole filter is what the full filter would be, to rounding, when the
/// blocks are vectors (a block on a manifold takes the sum of its
/// corrections in one `⊞` instead of one at a time: the same to first
/// order). Blocks made inside the area join the whole filter after its
/// blocks, in the order they were made.
///
/// | step | cost (`n` the whole state, `n_a` the area's, `n₀` the area's on entering) |
/// | --- | --- |
/// | [`predict`](Self::predict) | `O(n_a + dim F² n₀)` |
/// | [`update`](Self::update) | `O(n_a² + n_a n₀ m)` |
/// | [`augment`](Self::augment) | `O(n_a + dim F · dim B · n₀)` |
/// | [`enter`](Self::enter) | `O(n₀²)` and the [`leave`](Self::leave) of the area before |
/// | [`leave`](Self::leave) | `O(n² n₀)`, faer's triangular product |
///
/// So the area pays when the robot makes more than about `n₀ / m` updates
/// in it (`m` the reading's dimension): an area of 20 landmarks in the
/// plane (`n₀ = 43`) pays after about 22 range-bearing readings.
///
/// # Example
///
/// A robot on a line with two landmarks; an area holding the first, two
/// readings of it, then the whole map brought up to date:
///
/// ```
/// use estim_core::growing::{CompressedEkf, GrowingEkf, InverseMeasurement};
/// use estim_core::{Cov, Measurement, Real, space::Joint};
/// use nalgebra::Matrix1;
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
/// let mut ekf = GrowingEkf::<f64, f64>::new(0.0, Matrix1::new(0.25)).unwrap();
/// ekf.augment(&Offset, &4.0).unwrap();
/// ekf.augment(&Offset, &9.0).unwrap();
/// let mut full = ekf.clone();
/// let mut compressed = CompressedEkf::new(ekf);
/// compressed.enter(&[0]).unwrap();
/// for z in [3.9, 4.05] {
///     compressed.update(0, &Offset, &z).unwrap();
///     full.update(0, &Offset, &z).unwrap();
/// }
/// let whole = compressed.into_whole().unwrap();
/// // the landmark outside the area moved as the full filter moved it
/// assert!((whole.block(1) - full.block(1)).abs() < 1e-12);
/// assert!((whole.covariance(2, 2) - full.covariance(2, 2)).abs() < 1e-12);
/// ```
///
/// # References
///
/// Guivant and Nebot, *Optimization of the simultaneous localization and
/// map-building algorithm for real-time implementation*, IEEE T-RA 17(3),
/// 2001.
#[derive(Clone, Debug)]
pub struct CompressedEkf<F: State, B: State> {
    whole: GrowingEkf<F, B>,
    area: Option<Area<F, B>>,
}

#[derive(Clone, Debug)]
struct Area<F: State, B: State> {
    /// The fixed part and the area's blocks, then the blocks made in it.
    local: GrowingEkf<F, B>,
    /// The whole filter's place of each block the area was entered with.
    places: Vec<usize>,
    /// The whole filter's tangent indices of the area as entered.
    entered: Vec<usize>,
    /// `local.dim() × entered.len()`.
    phi: Mat<f64>,
    /// `entered.len()` square.
    psi: Mat<f64>,
    theta: Vec<f64>,
}

impl<F, B, const DF: usize, const DB: usize> CompressedEkf<F, B>
where
    F: State<Dim = Const<DF>>,
    B: State<Dim = Const<DB>>,
{
    /// The compressed filter over `whole`, not in an area yet (every step
    /// goes to the whole filter until [`enter`](Self::enter)).
    pub fn new(whole: GrowingEkf<F, B>) -> Self {
        Self { whole, area: None }
    }

    /// Leaves the area if in one ([`leave`](Self::leave)), then enters the
    /// area of the fixed part and `blocks` (places in the whole filter):
    /// block `i` of [`local`](Self::local) is then `blocks[i]`. Cost
    /// `O(n₀²)` after the leaving.
    ///
    /// # Errors
    ///
    /// [`Error::NoSuchBlock`] for a place past the end of the whole filter,
    /// [`Error::InvalidParameter`] for a place given twice (checked before
    /// anything changes), and those of [`leave`](Self::leave).
    pub fn enter(&mut self, blocks: &[usize]) -> Result<(), Error> {
        let len = self.whole_len();
        let mut seen = vec![false; len];
        for &b in blocks {
            if b >= len {
                return Err(Error::NoSuchBlock { index: b, len });
            }
            if std::mem::replace(&mut seen[b], true) {
                return Err(Error::InvalidParameter {
                    what: "block of the area",
                    value: b as f64,
                    expected: "each block once",
                });
            }
        }
        self.leave()?;
        let whole = &self.whole;
        let mut entered: Vec<usize> = (0..DF).collect();
        for &b in blocks {
            entered.extend(whole.offset(b)..whole.offset(b) + DB);
        }
        let n0 = entered.len();
        let mut local = GrowingEkf {
            fixed: whole.fixed.clone(),
            blocks: blocks.iter().map(|&b| whole.blocks[b].clone()).collect(),
            p: super::lower::Lower::zeros(n0),
            work: Vec::new(),
        };
        for j in 0..n0 {
            for i in j..n0 {
                local.p.set(i, j, whole.p.get(entered[i], entered[j]));
            }
        }
        self.area = Some(Area {
            local,
            places: blocks.to_vec(),
            entered,
            phi: Mat::identity(n0, n0),
            psi: Mat::zeros(n0, n0),
            theta: vec![0.0; n0],
        });
        Ok(())
    }

    /// Carries the area's updates to the whole map and leaves the area: the
    /// blocks outside it move by `P_BA⁰ θ`, their covariance loses
    /// `P_BA⁰ Ψ P_AB⁰`, their cross terms with the area become
    /// `Φ P_AB⁰`, and the blocks made in the area are appended. Cost
    /// `O(n² n₀)`; nothing to do outside an area.
    ///
    /// # Errors
    ///
    /// [`Error::NonFinite`] or [`Error::NegativeVariance`] when the result
    /// would not be finite or a variance would round below zero; the filter
    /// is unchanged (still in the area) on error.
    pub fn leave(&mut self) -> Result<(), Error> {
        let Some(area) = &self.area else {
            return Ok(());
        };
        let n = self.whole.dim();
        let n0 = area.entered.len();
        let mut inside = vec![false; n];
        for &i in &area.entered {
            inside[i] = true;
        }
        // C = P_·A⁰ with the area's own rows zero: the rows of B only
        let c = Mat::from_fn(n, n0, |i, k| if inside[i] { 0.0 } else { self.whole.p.get(i, area.entered[k]) });
        let mut t = Mat::<f64>::zeros(n, n0);
        matmul(t.as_mut(), Accum::Replace, c.as_ref(), area.psi.as_ref(), 1.0, Par::Seq);
        let theta = MatRef::from_column_major_slice(&area.theta, n0, 1);
        let mut delta = Mat::<f64>::zeros(n, 1);
        matmul(delta.as_mut(), Accum::Replace, c.as_ref(), theta, 1.0, Par::Seq);
        let delta = delta.col_as_slice(0);
        check_finite("deferred correction P_BA θ", delta)?;
        let moved: Vec<B> = self
            .whole
            .blocks
            .iter()
            .enumerate()
            .map(|(b, x)| {
                let o = self.whole.offset(b);
                if inside[o] { x.clone() } else { x.oplus(&Tangent::<B>::from_fn(|a, _| delta[o + a])) }
            })
            .collect();
        if !moved.iter().all(Space::is_finite) {
            return Err(Error::NonFinite { what: "updated state" });
        }
        for i in (0..n).filter(|&i| !inside[i]) {
            let v = self.whole.p.get(i, i) - (0..n0).map(|k| t[(i, k)] * c[(i, k)]).sum::<f64>();
            if !v.is_finite() {
                return Err(Error::NonFinite { what: "updated covariance P" });
            }
            if v < 0.0 {
                return Err(Error::NegativeVariance { what: "updated covariance P", index: i, value: v });
            }
        }
        // the area's new cross terms with B: Φ Cᵀ, local rows × whole columns
        let mut cross = Mat::<f64>::zeros(area.local.dim(), n);
        matmul(cross.as_mut(), Accum::Replace, area.phi.as_ref(), c.transpose(), 1.0, Par::Seq);
        for j in 0..n {
            check_finite("updated cross covariance", cross.col_as_slice(j))?;
        }
        // nothing fails past here
        let Some(area) = self.area.take() else {
            return Ok(()); // the area was there at the top
        };
        let whole = &mut self.whole;
        triangular_matmul(
            whole.p.matrix_mut(),
            BlockStructure::TriangularLower,
            Accum::Add,
            t.as_ref(),
            BlockStructure::Rectangular,
            c.transpose(),
            BlockStructure::Rectangular,
            -1.0,
            Par::Seq,
        );
        whole.blocks = moved;
        let made = area.local.len() - area.places.len();
        whole.p.grow(made * DB);
        // a local direction's place in the whole state: the area's as
        // entered, then those of the blocks made in it, appended
        let n0 = area.entered.len();
        let to_whole = |r: usize| area.entered.get(r).copied().unwrap_or(n + r - n0);
        let na = area.local.dim();
        for r in 0..na {
            let wr = to_whole(r);
            for (i, _) in inside.iter().enumerate().filter(|(_, inside)| !**inside) {
                whole.p.set(wr, i, cross[(r, i)]);
            }
            for s in 0..=r {
                whole.p.set(wr, to_whole(s), area.local.p.get(r, s));
            }
        }
        let mut local = area.local;
        whole.fixed = local.fixed;
        for (&place, b) in area.places.iter().zip(local.blocks.drain(..area.places.len())) {
            whole.blocks[place] = b;
        }
        whole.blocks.extend(local.blocks);
        Ok(())
    }

    /// Whether the filter is in an area.
    pub fn in_area(&self) -> bool {
        self.area.is_some()
    }

    /// The filter the steps go to: in an area, the fixed part and the
    /// area's blocks (in the order given to [`enter`](Self::enter), then
    /// those made in the area), current; outside one, the whole filter.
    /// Block indices of every step are this filter's.
    pub fn local(&self) -> &GrowingEkf<F, B> {
        self.area.as_ref().map_or(&self.whole, |a| &a.local)
    }

    /// The whole filter, outside an area (`None` in one: its blocks outside
    /// the area are as they were on entering).
    pub fn whole(&self) -> Option<&GrowingEkf<F, B>> {
        self.area.is_none().then_some(&self.whole)
    }

    /// Leaves the area and returns the whole filter.
    ///
    /// # Errors
    ///
    /// Those of [`leave`](Self::leave).
    pub fn into_whole(mut self) -> Result<GrowingEkf<F, B>, Error> {
        self.leave()?;
        Ok(self.whole)
    }

    /// The place in the whole filter that block `index` of
    /// [`local`](Self::local) has (or will have after leaving, for a block
    /// made in the area), or `None` past the end.
    pub fn whole_place(&self, index: usize) -> Option<usize> {
        match &self.area {
            None => (index < self.whole.len()).then_some(index),
            Some(a) if index < a.places.len() => Some(a.places[index]),
            Some(a) => (index < a.local.len()).then(|| self.whole.len() + index - a.places.len()),
        }
    }

    /// The number of blocks of the whole map, those made in the area
    /// included.
    pub fn whole_len(&self) -> usize {
        match &self.area {
            None => self.whole.len(),
            Some(a) => self.whole.len() + a.local.len() - a.places.len(),
        }
    }

    /// [`GrowingEkf::remove`], outside an area (leave it first).
    ///
    /// # Errors
    ///
    /// [`Error::InvalidParameter`] in an area, [`Error::NoSuchBlock`] past
    /// the end; nothing changes on error.
    pub fn remove(&mut self, index: usize) -> Result<B, Error> {
        if self.area.is_some() {
            return Err(Error::InvalidParameter {
                what: "block removed in a local area",
                value: index as f64,
                expected: "a removal outside an area (leave it first)",
            });
        }
        self.whole.remove(index)
    }

    /// [`GrowingEkf::predict`] in the area.
    ///
    /// # Errors
    ///
    /// Those of [`GrowingEkf::predict`]; nothing changes on error.
    pub fn predict<P: Process<State = F>>(&mut self, model: &P, u: &P::Input, dt: f64) -> Result<(), Error> {
        let Some(area) = &mut self.area else {
            return self.whole.predict(model, u, dt);
        };
        let (fx, f, q) = area.local.motion(model, u, dt)?;
        area.local.propagate(fx, &f, &q)?;
        area.transition(&f);
        Ok(())
    }

    /// [`GrowingEkf::predict_linearized`] in the area.
    ///
    /// # Errors
    ///
    /// Those of [`GrowingEkf::predict_linearized`]; nothing changes on error.
    pub fn predict_linearized<P: Process<State = F>>(
        &mut self,
        model: &P,
        u: &P::Input,
        dt: f64,
        f: &SMatrix<f64, DF, DF>,
    ) -> Result<(), Error> {
        let Some(area) = &mut self.area else {
            return self.whole.predict_linearized(model, u, dt, f);
        };
        let (fx, q) = area.local.motion_linearized(model, u, dt)?;
        area.local.propagate(fx, f, &q)?;
        area.transition(f);
        Ok(())
    }

    /// [`GrowingEkf::update`] of block `index` of [`local`](Self::local).
    ///
    /// # Errors
    ///
    /// Those of [`GrowingEkf::update`]; nothing changes on error.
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
        let Some(area) = &mut self.area else {
            return self.whole.update(index, sensor, z);
        };
        let (y, h, r) = area.local.linearization::<M, D, MD>(index, sensor, z)?;
        area.correct(index, y, &h, &r, sensor)
    }

    /// [`GrowingEkf::update_iterated`] of block `index` of
    /// [`local`](Self::local).
    ///
    /// # Errors
    ///
    /// Those of [`GrowingEkf::update_iterated`]; nothing changes on error.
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
        let Some(area) = &mut self.area else {
            return self.whole.update_iterated(index, sensor, z, iterations);
        };
        let (y, h, r) = area.local.iterated_linearization::<M, D, MD>(index, sensor, z, iterations)?;
        area.correct(index, y, &h, &r, sensor)
    }

    /// [`GrowingEkf::update_linearized`] of block `index` of
    /// [`local`](Self::local).
    ///
    /// # Errors
    ///
    /// Those of [`GrowingEkf::update_linearized`]; nothing changes on error.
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
        let Some(area) = &mut self.area else {
            return self.whole.update_linearized(index, sensor, z, at);
        };
        let (y, h, r) = area.local.linearization_at::<M, D, MD>(index, sensor, z, at)?;
        area.correct(index, y, &h, &r, sensor)
    }

    /// [`GrowingEkf::augment`] in the area; returns the new block's index
    /// in [`local`](Self::local) ([`whole_place`](Self::whole_place) gives
    /// its place in the whole map).
    ///
    /// # Errors
    ///
    /// Those of [`GrowingEkf::augment`]; nothing changes on error.
    pub fn augment<M, Z, const D: usize>(&mut self, sensor: &M, z: &Z) -> Result<usize, Error>
    where
        M: Measurement<Joint<F, B, D>, Output = Z> + InverseMeasurement<F, B, Reading = Z>,
        Z: State<Dim = Const<DB>>,
    {
        let Some(area) = &mut self.area else {
            return self.whole.augment(sensor, z);
        };
        let (b, pbb, gf) = area.local.new_block::<M, Z, D>(sensor, z)?;
        let index = area.local.attach(b, &pbb, &gf)?;
        // the new rows of Φ: G_f Φ_f
        let (rows, n0) = (area.phi.nrows(), area.phi.ncols());
        let fixed = Mat::from_fn(DF, n0, |k, c| area.phi[(k, c)]);
        area.phi.resize_with(rows + DB, n0, |_, _| 0.0);
        for a in 0..DB {
            for c in 0..n0 {
                area.phi[(rows + a, c)] = (0..DF).map(|k| gf[(a, k)] * fixed[(k, c)]).sum();
            }
        }
        Ok(index)
    }
}

impl<F, B, const DF: usize, const DB: usize> Area<F, B>
where
    F: State<Dim = Const<DF>>,
    B: State<Dim = Const<DB>>,
{
    /// `Φ_f ← F Φ_f`: a prediction moves the fixed part's rows only.
    fn transition(&mut self, f: &SMatrix<f64, DF, DF>) {
        for c in 0..self.phi.ncols() {
            let old = SVector::<f64, DF>::from_fn(|k, _| self.phi[(k, c)]);
            let new = f * old;
            for k in 0..DF {
                self.phi[(k, c)] = new[k];
            }
        }
    }

    /// The local update, then `Φ`, `Ψ` and `θ` from the same `H`, `S`, `y`
    /// and gain.
    fn correct<M, const D: usize, const MD: usize>(
        &mut self,
        index: usize,
        y: SVector<f64, MD>,
        h: &SMatrix<f64, MD, D>,
        r: &SMatrix<f64, MD, MD>,
        sensor: &M,
    ) -> Result<Innovation<M::Output, Joint<F, B, D>>, Error>
    where
        M: Measurement<Joint<F, B, D>>,
        M::Output: State<Dim = Const<MD>>,
    {
        let cols = self.local.joint_columns::<D>(index);
        let n0 = self.phi.ncols();
        // H Φ before the update: H reads the joint rows of Φ only
        let hphi = Mat::from_fn(MD, n0, |m, c| (0..D).map(|k| h[(m, k)] * self.phi[(cols[k], c)]).sum::<f64>());
        let report = self.local.correct::<M::Output, D, MD>(index, y, h, r, &sensor.gate())?;
        if !report.accepted {
            return Ok(report);
        }
        let ldl = Ldl::new(&report.covariance).ok_or(Error::NotPositiveDefinite { what: "innovation covariance S" })?;
        let n = self.local.dim();
        let k = MatRef::from_column_major_slice(self.local.last_gain::<D, MD>(), n, MD);
        matmul(self.phi.as_mut(), Accum::Add, k, hphi.as_ref(), -1.0, Par::Seq);
        // S⁻¹ H Φ, column by column, and S⁻¹ y
        let mut solved = Mat::<f64>::zeros(MD, n0);
        for c in 0..n0 {
            let v = ldl.solve(&SVector::<f64, MD>::from_fn(|m, _| hphi[(m, c)]));
            for m in 0..MD {
                solved[(m, c)] = v[m];
            }
        }
        matmul(self.psi.as_mut(), Accum::Add, hphi.transpose(), solved.as_ref(), 1.0, Par::Seq);
        let w = ldl.solve(&report.residual);
        for (c, t) in self.theta.iter_mut().enumerate() {
            *t += (0..MD).map(|m| hphi[(m, c)] * w[m]).sum::<f64>();
        }
        Ok(report)
    }
}
