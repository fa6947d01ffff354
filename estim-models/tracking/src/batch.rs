//! The box models' structured Kalman step: in place on one track's [`Kf`]
//! ([`predict_filter`], [`update_filter`], which the box models'
//! [`BoxModel::advance`](crate::BoxModel::advance) and
//! [`BoxModel::update`](crate::BoxModel::update) are, so every tracker runs
//! it), or over a structure-of-arrays store of states and covariances,
//! [`TrackBank`], stepping all tracks of one box model in one loop.
//!
//! The generic [`Kf`] step stays the semantic model: the structured step runs the same
//! filter, step for step, and reproduces its results (the tests compare the
//! two to 1e-10 of each matrix's largest entry under proptest, the `Kf`
//! being the reference). What the bank
//! adds is the structure every box model shares, which the general `Kf`
//! cannot assume:
//!
//! - `F = I + dt Σ e_p e_vᵀ` over (position, velocity) pairs
//!   ([`BankModel::velocity_pairs`]), so `F P Fᵀ` is a few row and column
//!   additions instead of two dense `D x D` products;
//! - `H = [I₄ 0]` selects the first four states, so `S = P[0..4, 0..4] + R`
//!   and `P Hᵀ = P[:, 0..4]` are reads, not products, and the Joseph update
//!   is evaluated on the upper triangle only.
//!
//! The arithmetic is the core's polynomial (its `L D Lᵀ` gain, an expanded
//! Joseph form mirrored from the upper triangle), evaluated in the bank's
//! own order, so the two agree to rounding (the core has since reordered its
//! Joseph form as `P − K Uᵀ − W Kᵀ`, which changed the last bits); the
//! same results are refused (a non-finite step, a negative variance, an `S`
//! that is not positive definite), leaving the track unchanged.
//!
//! # Example
//!
//! ```
//! use estim_tracking::batch::TrackBank;
//! use estim_tracking::motion::SortState;
//! use estim_tracking::{BBox, BoxModel, SortBox};
//!
//! let model = SortBox::original();
//! let b = BBox::new(10.0, 20.0, 30.0, 60.0).unwrap();
//! let mut kf = model.initiate(&b).unwrap();
//! let mut bank = TrackBank::new();
//! bank.push(&kf);
//! bank.push(&kf);
//! // one frame: predict every track, fuse a detection into track 0
//! assert!(bank.predict_all(&model).is_empty());
//! bank.update(&model, 0, &BBox::new(11.0, 20.0, 30.0, 60.0).unwrap()).unwrap();
//! // the per-track filter, the reference, gives the same
//! model.advance(&mut kf).unwrap();
//! model.update(&mut kf, &BBox::new(11.0, 20.0, 30.0, 60.0).unwrap()).unwrap();
//! let same: estim_core::Kf<SortState<f64>> = bank.filter(0).unwrap().unwrap();
//! assert!((same.state().u - kf.state().u).abs() < 1e-12);
//! # use estim_core::Estimator;
//! ```

use crate::bbox::BBox;
use crate::error::TrackingError;
use crate::motion::{CvBox, CvBoxState, SortBox, SortState, XyahBox, XyahState};
use crate::motion::{Cxcywh, Xyah, Xysr};
use estim_core::{Belief, Estimator, Kf, Measurement, Process, Space, State};
use nalgebra::Const;
use nalgebra::{Matrix4, SMatrix, SVector, Vector4};

/// The number of measured states: every box model measures the first four
/// (`H = [I₄ 0]`).
pub const MEASURED: usize = 4;

/// What a [`TrackBank`] needs of a box model: its state space, the pattern
/// of its transition, its noise and its measurement of a box. Implemented
/// for [`SortBox`], [`CvBox`] and [`XyahBox`] from their own
/// [`Process`] and [`Measurement`] impls, so the bank cannot drift from the
/// models.
///
/// # Example
///
/// ```
/// use estim_tracking::batch::BankModel;
/// use estim_tracking::SortBox;
/// // SortBox: u += du, v += dv, s += ds per frame
/// assert_eq!(SortBox::original().velocity_pairs(), &[(0, 4), (1, 5), (2, 6)]);
/// ```
pub trait BankModel<const D: usize> {
    /// The state of the model's per-track [`Kf`].
    type State: State<Dim = Const<D>>;

    /// The `(position, velocity)` index pairs of the transition
    /// `F = I + dt Σ e_p e_vᵀ`; each velocity index is itself unmoved.
    fn velocity_pairs(&self) -> &'static [(usize, usize)];

    /// The process noise `Q` of one frame at state `x`.
    fn process_noise(&self, x: &SVector<f64, D>) -> SMatrix<f64, D, D>;

    /// The detection noise `R` at state `x`.
    fn detection_noise(&self, x: &SVector<f64, D>) -> Matrix4<f64>;

    /// A box as the model measures it (the first four states).
    fn measure(&self, b: &BBox) -> Vector4<f64>;

    /// The model's own change to the state before a predict (SORT stops an
    /// area about to turn negative from shrinking). None by default.
    fn before_predict(&self, _x: &mut SVector<f64, D>) {}
}

impl BankModel<7> for SortBox {
    type State = SortState<f64>;
    fn velocity_pairs(&self) -> &'static [(usize, usize)] {
        &[(0, 4), (1, 5), (2, 6)]
    }
    fn process_noise(&self, x: &SVector<f64, 7>) -> SMatrix<f64, 7, 7> {
        Process::noise(self, &SortState::from_tangent(x), &(), 1.0)
    }
    fn detection_noise(&self, x: &SVector<f64, 7>) -> Matrix4<f64> {
        Measurement::noise(self.sensor(), &SortState::from_tangent(x))
    }
    fn measure(&self, b: &BBox) -> Vector4<f64> {
        Xysr::from_bbox(b).to_tangent()
    }
    fn before_predict(&self, x: &mut SVector<f64, 7>) {
        // as SortBox::advance (sort.py): an area about to turn negative
        // stops shrinking
        if x[2] + x[6] <= 0.0 {
            x[6] = 0.0;
        }
    }
}

impl BankModel<6> for CvBox {
    type State = CvBoxState<f64>;
    fn velocity_pairs(&self) -> &'static [(usize, usize)] {
        &[(0, 4), (1, 5)]
    }
    fn process_noise(&self, x: &SVector<f64, 6>) -> SMatrix<f64, 6, 6> {
        Process::noise(self, &CvBoxState::from_tangent(x), &(), 1.0)
    }
    fn detection_noise(&self, x: &SVector<f64, 6>) -> Matrix4<f64> {
        Measurement::noise(self.sensor(), &CvBoxState::from_tangent(x))
    }
    fn measure(&self, b: &BBox) -> Vector4<f64> {
        Cxcywh::from_bbox(b).to_tangent()
    }
}

impl BankModel<8> for XyahBox {
    type State = XyahState<f64>;
    fn velocity_pairs(&self) -> &'static [(usize, usize)] {
        &[(0, 4), (1, 5), (2, 6), (3, 7)]
    }
    fn process_noise(&self, x: &SVector<f64, 8>) -> SMatrix<f64, 8, 8> {
        Process::noise(self, &XyahState::from_tangent(x), &(), 1.0)
    }
    fn detection_noise(&self, x: &SVector<f64, 8>) -> Matrix4<f64> {
        Measurement::noise(self.sensor(), &XyahState::from_tangent(x))
    }
    fn measure(&self, b: &BBox) -> Vector4<f64> {
        Xyah::from_bbox(b).to_tangent()
    }
}

/// The states and covariances of many tracks of one box model, stored
/// apart from everything else a track holds (structure of arrays: one
/// contiguous array of states, one of covariances), stepped together.
///
/// Track `i` is the filter pushed `i`-th ([`TrackBank::push`]); read it back
/// as a [`Kf`] with [`TrackBank::filter`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TrackBank<const D: usize> {
    x: Vec<SVector<f64, D>>,
    p: Vec<SMatrix<f64, D, D>>,
}

impl<const D: usize> TrackBank<D> {
    /// An empty bank.
    pub fn new() -> Self {
        TrackBank { x: Vec::new(), p: Vec::new() }
    }

    /// The number of tracks.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// Whether the bank holds no track.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Adds a track with the state and covariance of `kf`; returns its
    /// index.
    pub fn push<S: State<Dim = Const<D>>>(&mut self, kf: &Kf<S>) -> usize {
        self.x.push(kf.state().to_tangent());
        self.p.push(*kf.covariance());
        self.x.len() - 1
    }

    /// Overwrites track `i` with the state and covariance of `kf` (no-op
    /// past the end).
    pub fn load<S: State<Dim = Const<D>>>(&mut self, i: usize, kf: &Kf<S>) {
        if let (Some(x), Some(p)) = (self.x.get_mut(i), self.p.get_mut(i)) {
            *x = kf.state().to_tangent();
            *p = *kf.covariance();
        }
    }

    /// Writes track `i` back into a per-track filter, through the core's
    /// checked [`Belief::from_step`] and [`Estimator::restore`] (a pass over
    /// `P`, no factorisation).
    ///
    /// # Errors
    ///
    /// [`TrackingError::InvalidParameter`] past the end; the check's error
    /// as [`TrackingError::Filter`] (none in practice: the bank holds only
    /// beliefs a `Kf` had or a checked step produced).
    pub fn store<S: State<Dim = Const<D>>>(&self, i: usize, kf: &mut Kf<S>) -> Result<(), TrackingError> {
        let (Some(x), Some(p)) = (self.x.get(i), self.p.get(i)) else {
            return Err(TrackingError::InvalidParameter {
                what: "track index",
                value: i as f64,
                expected: "below the bank's length",
            });
        };
        kf.restore(Belief::from_step(S::from_tangent(x), *p)?);
        Ok(())
    }

    /// Keeps only the tracks for which `keep(index)` is true, in order.
    pub fn retain(&mut self, mut keep: impl FnMut(usize) -> bool) {
        let mut k = 0;
        let flags: Vec<bool> = (0..self.x.len()).map(&mut keep).collect();
        self.x.retain(|_| {
            k += 1;
            flags[k - 1]
        });
        let mut k = 0;
        self.p.retain(|_| {
            k += 1;
            flags[k - 1]
        });
    }

    /// Track `i`'s state on the tangent coordinates.
    pub fn state(&self, i: usize) -> Option<&SVector<f64, D>> {
        self.x.get(i)
    }

    /// Track `i`'s covariance.
    pub fn covariance(&self, i: usize) -> Option<&SMatrix<f64, D, D>> {
        self.p.get(i)
    }

    /// Track `i` as the per-track filter, or `None` past the end.
    ///
    /// # Errors
    ///
    /// None in practice: the bank only holds beliefs a [`Kf`] accepted or
    /// produced; a [`Kf::new`] failure is passed on as
    /// [`TrackingError::Filter`].
    pub fn filter<S: State<Dim = Const<D>>>(&self, i: usize) -> Option<Result<Kf<S>, TrackingError>> {
        let (x, p) = (self.x.get(i)?, self.p.get(i)?);
        Some(Kf::new(S::from_tangent(x), *p).map_err(TrackingError::from))
    }

    /// One frame forward for every track: `x ← F x`, `P ← F P Fᵀ + Q`, as
    /// the model's [`BoxModel::advance`](crate::BoxModel::advance) does on a
    /// [`Kf`]. Returns the indices of the tracks whose step was refused (a
    /// non-finite result or a negative variance); those are unchanged.
    pub fn predict_all<M: BankModel<D>>(&mut self, model: &M) -> Vec<usize> {
        let pairs = model.velocity_pairs();
        let mut refused = Vec::new();
        for (i, (x, p)) in self.x.iter_mut().zip(self.p.iter_mut()).enumerate() {
            match predict_one(model, pairs, x, p) {
                Ok((fx, fp)) => {
                    *x = fx;
                    *p = fp;
                }
                Err(_) => refused.push(i),
            }
        }
        refused
    }

    /// Fuses detection `b` into track `i`, as the model's
    /// [`BoxModel::update`](crate::BoxModel::update) does on a [`Kf`] (the
    /// Joseph form, gate off).
    ///
    /// # Errors
    ///
    /// [`TrackingError::InvalidBox`] for a bad box,
    /// [`TrackingError::InvalidParameter`] for an index past the end,
    /// [`TrackingError::Filter`] when `S` is not positive definite or the
    /// result is not finite; the track is unchanged on error.
    pub fn update<M: BankModel<D>>(&mut self, model: &M, i: usize, b: &BBox) -> Result<(), TrackingError> {
        b.validate()?;
        let (Some(x), Some(p)) = (self.x.get_mut(i), self.p.get_mut(i)) else {
            return Err(TrackingError::InvalidParameter {
                what: "track index",
                value: i as f64,
                expected: "below the bank's length",
            });
        };
        let z = model.measure(b);
        let r = model.detection_noise(x);
        (*x, *p) = update_one(x, p, &z, &r)?;
        Ok(())
    }

    /// [`TrackBank::update`] for each `(track, detection)` pair in turn;
    /// returns the indices into `pairs` that failed.
    pub fn update_pairs<M: BankModel<D>>(&mut self, model: &M, pairs: &[(usize, BBox)]) -> Vec<usize> {
        pairs.iter().enumerate().filter(|(_, (i, b))| self.update(model, *i, b).is_err()).map(|(k, _)| k).collect()
    }
}

/// Whether every value is finite (one pass, no early exit; an or of
/// independent comparisons, which vectorises, not a chain of additions).
fn finite(values: &[f64]) -> bool {
    !values.iter().fold(false, |bad, v| bad | !v.is_finite())
}

/// One frame forward for one per-track filter, in place: the bank's
/// structured predict ([`TrackBank::predict_all`]'s arithmetic) on `kf`'s
/// own belief, handed back through the core's checked
/// [`Belief::from_step`] and [`Estimator::restore`]. The box models'
/// [`BoxModel::advance`](crate::BoxModel::advance) is this; the generic
/// [`Kf`] predict with the model as its [`Process`] is the reference it is
/// tested against (`batch/tests.rs`, to rounding).
///
/// Why in place rather than the trackers keeping their beliefs in a
/// [`TrackBank`]: the bank's gain over the generic step is its structure
/// (`F = I + dt` pairs, `H = [I₄ 0]`), not its layout. Run in place the
/// step costs what the bank's does (`bench bank/`: `in-place` against
/// `bank`), while the beliefs stay in the tracks that costs, views, OC-SORT's
/// frozen filters and the public `tracks()` read; a bank the trackers only
/// borrow for the step (`bank-synced`: loaded, stepped, written back) pays
/// two copies of every belief on top.
///
/// # Errors
///
/// [`TrackingError::Filter`] when the step is refused (a non-finite result,
/// a negative variance); `kf` is unchanged then.
///
/// # Example
///
/// ```
/// use estim_core::{Estimator, Predict};
/// use estim_tracking::batch::predict_filter;
/// use estim_tracking::{BBox, BoxModel, SortBox};
/// let model = SortBox::original();
/// let mut kf = model.initiate(&BBox::new(10.0, 20.0, 30.0, 60.0).unwrap()).unwrap();
/// let mut reference = kf.clone();
/// predict_filter(&model, &mut kf).unwrap();
/// Predict::predict(&mut reference, &model, &(), 1.0).unwrap();
/// assert!((kf.covariance() - reference.covariance()).amax() < 1e-9);
/// ```
#[inline]
pub fn predict_filter<M: BankModel<D>, const D: usize>(model: &M, kf: &mut Kf<M::State>) -> Result<(), TrackingError> {
    let (x, p) = predict_one(model, model.velocity_pairs(), &kf.state().to_tangent(), kf.covariance())?;
    kf.restore(Belief::from_step(M::State::from_tangent(&x), p)?);
    Ok(())
}

/// Fuses detection `b` into one per-track filter, in place: the bank's
/// structured Joseph update ([`TrackBank::update`]'s arithmetic) on `kf`'s
/// own belief, handed back as in [`predict_filter`]. The box models'
/// [`BoxModel::update`](crate::BoxModel::update) is this; the generic
/// [`Kf`] update with the model's sensor is its reference.
///
/// # Errors
///
/// [`TrackingError::InvalidBox`] for a bad box, [`TrackingError::Filter`]
/// when `S` is not positive definite or the result is refused; `kf` is
/// unchanged on error.
#[inline]
pub fn update_filter<M: BankModel<D>, const D: usize>(
    model: &M,
    kf: &mut Kf<M::State>,
    b: &BBox,
) -> Result<(), TrackingError> {
    b.validate()?;
    let x = kf.state().to_tangent();
    let z = model.measure(b);
    let r = model.detection_noise(&x);
    let (x, p) = update_one(&x, kf.covariance(), &z, &r)?;
    kf.restore(Belief::from_step(M::State::from_tangent(&x), p)?);
    Ok(())
}

const STEP_REFUSED: estim_core::Error = estim_core::Error::NonFinite { what: "predicted covariance P" };

/// One structured predict: the predicted state and covariance, when valid.
fn predict_one<M: BankModel<D>, const D: usize>(
    model: &M,
    pairs: &[(usize, usize)],
    x: &SVector<f64, D>,
    p: &SMatrix<f64, D, D>,
) -> Result<(SVector<f64, D>, SMatrix<f64, D, D>), estim_core::Error> {
    let mut x0 = *x;
    model.before_predict(&mut x0);
    let q = model.process_noise(&x0);
    for i in 0..D {
        if q[(i, i)] < 0.0 {
            return Err(estim_core::Error::NegativeVariance { what: "process noise Q", index: i, value: q[(i, i)] });
        }
    }
    let dt = 1.0;
    let mut fx = x0;
    for &(a, v) in pairs {
        fx[a] = x0[a] + x0[v] * dt;
    }
    // A = F P: row a gains dt times row v
    let mut ap = *p;
    for &(a, v) in pairs {
        for k in 0..D {
            ap[(a, k)] = p[(a, k)] + p[(v, k)] * dt;
        }
    }
    // F P Fᵀ = A Fᵀ: column a gains dt times column v; upper triangle, + Q,
    // mirrored (the core's congruence then symmetrize)
    let mut col_vel = [usize::MAX; D];
    for &(a, v) in pairs {
        col_vel[a] = v;
    }
    let mut out = SMatrix::<f64, D, D>::zeros();
    for j in 0..D {
        let v = col_vel[j];
        for i in 0..=j {
            let fpf = if v == usize::MAX { ap[(i, j)] } else { ap[(i, j)] + ap[(i, v)] * dt };
            out[(i, j)] = fpf + q[(i, j)];
        }
    }
    for j in 0..D {
        for i in j + 1..D {
            out[(i, j)] = out[(j, i)];
        }
    }
    if !(finite(fx.as_slice()) && finite(out.as_slice())) {
        return Err(STEP_REFUSED);
    }
    if let Some(i) = (0..D).find(|&i| out[(i, i)] < 0.0) {
        return Err(estim_core::Error::NegativeVariance {
            what: "predicted covariance P",
            index: i,
            value: out[(i, i)],
        });
    }
    Ok((fx, out))
}

/// One structured Joseph update with `H = [I₄ 0]`: the updated state and
/// covariance, when valid.
fn update_one<const D: usize>(
    x: &SVector<f64, D>,
    p: &SMatrix<f64, D, D>,
    z: &Vector4<f64>,
    r: &Matrix4<f64>,
) -> Result<(SVector<f64, D>, SMatrix<f64, D, D>), estim_core::Error> {
    const M: usize = MEASURED;
    for i in 0..M {
        if r[(i, i)] < 0.0 {
            return Err(estim_core::Error::NegativeVariance {
                what: "measurement noise R",
                index: i,
                value: r[(i, i)],
            });
        }
    }
    let not_pd = estim_core::Error::NotPositiveDefinite { what: "innovation covariance S" };
    // P Hᵀ = P[:, 0..4]; S = P[0..4, 0..4] + R
    let s = Matrix4::<f64>::from_fn(|i, j| p[(i, j)] + r[(i, j)]);
    let y = Vector4::<f64>::from_fn(|i, _| z[i] - x[i]);
    // S = L D Lᵀ by the core's own factorisation, so the gain and the NIS
    // are the core's numbers
    let ldl = estim_core::Ldl::new(&s).ok_or(not_pd)?;
    // NIS, for the core's finiteness check on the innovation
    if !ldl.quadratic(&y).is_finite() {
        return Err(estim_core::Error::NonFinite { what: "innovation y" });
    }
    // K = P Hᵀ S⁻¹, row by row
    let mut k = SMatrix::<f64, D, M>::zeros();
    for row in 0..D {
        let g = ldl.solve(&Vector4::new(p[(row, 0)], p[(row, 1)], p[(row, 2)], p[(row, 3)]));
        for i in 0..M {
            k[(row, i)] = g[i];
        }
    }
    // Joseph form expanded as the core does: A = P - K (P Hᵀ)ᵀ,
    // P⁺ = A - (A Hᵀ) Kᵀ + K R Kᵀ, taken from the upper triangle. A Hᵀ is
    // A's first four columns.
    let kpht = |i: usize, j: usize| {
        let mut v = k[(i, 0)] * p[(j, 0)];
        for m in 1..M {
            v += k[(i, m)] * p[(j, m)];
        }
        v
    };
    let mut a4 = SMatrix::<f64, D, M>::zeros();
    for i in 0..D {
        for m in 0..M {
            a4[(i, m)] = p[(i, m)] - kpht(i, m);
        }
    }
    let kr = k * r;
    let mut out = SMatrix::<f64, D, D>::zeros();
    for j in 0..D {
        for i in 0..=j {
            let a_ij = if j < M { a4[(i, j)] } else { p[(i, j)] - kpht(i, j) };
            let mut akt = a4[(i, 0)] * k[(j, 0)];
            let mut krk = kr[(i, 0)] * k[(j, 0)];
            for m in 1..M {
                akt += a4[(i, m)] * k[(j, m)];
                krk += kr[(i, m)] * k[(j, m)];
            }
            out[(i, j)] = a_ij - akt + krk;
        }
    }
    for j in 0..D {
        for i in j + 1..D {
            out[(i, j)] = out[(j, i)];
        }
    }
    let mut xn = *x;
    for i in 0..D {
        let mut dx = k[(i, 0)] * y[0];
        for m in 1..M {
            dx += k[(i, m)] * y[m];
        }
        xn[i] += dx;
    }
    if !(finite(xn.as_slice()) && finite(out.as_slice())) {
        return Err(estim_core::Error::NonFinite { what: "updated state" });
    }
    if let Some(i) = (0..D).find(|&i| out[(i, i)] < 0.0) {
        return Err(estim_core::Error::NegativeVariance { what: "updated covariance P", index: i, value: out[(i, i)] });
    }
    Ok((xn, out))
}

#[cfg(test)]
mod tests;
