//! [`Belief`]: the estimate and its covariance a back-end holds, checked on
//! every way in.

use crate::error::Error;
use crate::space::{Cov, Dimension, State};
use nalgebra::{Const, SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// A Gaussian belief on a manifold: the estimate `x` and the covariance `P`
/// of the error `δ` in `x_true = x ⊞ δ`.
///
/// Every way to make one is checked: [`Belief::new`] for a starting belief,
/// the back-ends' own steps for the results they produce (finite, no
/// negative variance; positive semi-definite by their algebra), and
/// deserialisation for a snapshot read back, which refuses what could not
/// have come from a filter (see [`Belief::from_snapshot`]), so that
/// [`Estimator::restore`](crate::Estimator::restore) can trust it.
///
/// ```
/// use estim_core::{Belief, Error};
/// use nalgebra::{Matrix2, Vector2};
/// let b = Belief::new(Vector2::new(1.0, 2.0), Matrix2::new(2.0, 0.5, 0.5, 1.0)).unwrap();
/// let json = serde_json::to_string(&b).unwrap();
/// assert_eq!(serde_json::from_str::<Belief<Vector2<f64>>>(&json).unwrap(), b);
/// // a snapshot edited into a matrix that is no covariance is refused
/// let tampered = r#"{"x":[1.0,2.0],"p":[-1.0,5.0,0.0,1.0]}"#;
/// assert!(serde_json::from_str::<Belief<Vector2<f64>>>(tampered).is_err());
/// let e = Belief::from_snapshot(Vector2::new(1.0, 2.0), Matrix2::new(-1.0, 0.0, 5.0, 1.0));
/// assert!(matches!(e, Err(Error::NegativeVariance { index: 0, .. })));
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Snapshot<S>")]
pub struct Belief<S: State> {
    x: S,
    p: Cov<S>,
}

/// A [`Belief`] as serialised, before it is checked.
#[derive(Deserialize)]
struct Snapshot<S: State> {
    x: S,
    p: Cov<S>,
}

impl<S: State> TryFrom<Snapshot<S>> for Belief<S> {
    type Error = Error;
    fn try_from(s: Snapshot<S>) -> Result<Self, Error> {
        Self::from_snapshot(s.x, s.p)
    }
}

impl<S: State> Belief<S> {
    /// A belief, after checking that `x` is finite and `P` a covariance.
    ///
    /// # Errors
    ///
    /// [`Error::NonFinite`] for a non-finite `x`, and those of
    /// [`check_covariance`](crate::check_covariance) for `P` (it must be
    /// positive definite).
    pub fn new(x: S, p: Cov<S>) -> Result<Self, Error> {
        if !x.is_finite() {
            return Err(Error::NonFinite { what: "state" });
        }
        <S::Dim as Dimension>::check_covariance("covariance P", &p, false)?;
        Ok(Self { x, p })
    }

    /// A belief read back from a snapshot: what deserialising a `Belief`
    /// runs. The checks of [`Belief::new`], except that `P` need only be
    /// positive semi-definite, as a filter's own covariance may become (a
    /// state measured without noise, say), so that every belief a filter
    /// held round-trips. A back-end that needs more (the [`Ukf`](crate::Ukf)
    /// draws a Cholesky factor) checks more when its snapshot is read.
    ///
    /// # Errors
    ///
    /// [`Error::NonFinite`] for a non-finite `x`, and those of
    /// [`check_covariance`](crate::check_covariance) for `P`.
    pub fn from_snapshot(x: S, p: Cov<S>) -> Result<Self, Error> {
        if !x.is_finite() {
            return Err(Error::NonFinite { what: "state" });
        }
        <S::Dim as Dimension>::check_covariance("covariance P", &p, true)?;
        Ok(Self { x, p })
    }

    /// The same covariance about another estimate `x`: for a model that
    /// edits its state between steps (SORT stops an area about to turn
    /// negative from shrinking; ByteTrack holds a lost track's size). `P` was
    /// valid and stays as it is; only `x` is checked.
    ///
    /// # Errors
    ///
    /// [`Error::NonFinite`] for a non-finite `x`.
    ///
    /// ```
    /// use estim_core::{Belief, Error};
    /// use nalgebra::{Matrix2, Vector2};
    /// let b = Belief::new(Vector2::new(1.0, -3.0), Matrix2::identity()).unwrap();
    /// let held = b.with_state(Vector2::new(1.0, 0.0)).unwrap();
    /// assert_eq!((held.state()[1], held.covariance()), (0.0, b.covariance()));
    /// assert!(matches!(b.with_state(Vector2::new(f64::NAN, 0.0)), Err(Error::NonFinite { .. })));
    /// ```
    pub fn with_state(&self, x: S) -> Result<Self, Error> {
        if !x.is_finite() {
            return Err(Error::NonFinite { what: "state" });
        }
        Ok(Self { x, p: self.p })
    }

    /// The estimate.
    pub fn state(&self) -> &S {
        &self.x
    }

    /// The covariance on the tangent space.
    pub fn covariance(&self) -> &Cov<S> {
        &self.p
    }
}

/// Draws from a [`Belief`] on its manifold: `x ⊞ L n` with `P = L Lᵀ`
/// (Cholesky) and `n` standard normal, so that the draws' errors
/// `draw ⊟ x` have covariance `P` (to first order on curved spaces, where
/// the tangent is that of `x`). Factored once by [`Belief::sampler`]; each
/// draw is `D` normals, a triangular product (`D²/2` multiply-adds) and a
/// `⊞`. Deterministic for a seeded generator: the same draws on every run
/// and machine.
///
/// ```
/// use estim_core::random::SplitMix64;
/// use estim_core::Belief;
/// use nalgebra::{Matrix2, Vector2};
/// let b = Belief::new(Vector2::new(1.0, -1.0), Matrix2::new(4.0, 1.0, 1.0, 1.0)).unwrap();
/// let sampler = b.sampler().unwrap();
/// let mut rng = SplitMix64::new(3);
/// let n = 20_000;
/// let mean: Vector2<f64> = (0..n).map(|_| sampler.draw(&mut rng)).sum::<Vector2<f64>>() / n as f64;
/// assert!((mean - Vector2::new(1.0, -1.0)).norm() < 0.05); // 3.5σ of the sample mean's spread
/// ```
#[derive(Clone, Debug)]
pub struct Sampler<S: State> {
    mean: S,
    l: Cov<S>,
}

impl<S: State<Dim = Const<D>>, const D: usize> Sampler<S> {
    /// One draw.
    pub fn draw(&self, rng: &mut crate::random::SplitMix64) -> S {
        let n = SVector::<f64, D>::from_fn(|_, _| rng.normal());
        self.mean.oplus(&(self.l * n))
    }

    /// The lower Cholesky factor `L` of `P` it draws with.
    pub fn factor(&self) -> &Cov<S> {
        &self.l
    }
}

impl<S: State<Dim = Const<D>>, const D: usize> Belief<S> {
    /// A [`Sampler`] of this belief: `P`'s Cholesky factor, or that of
    /// `P + 1e-12 max|P| I` when `P` is only semi-definite (a variance at
    /// zero, as a state held exactly); `O(D³)` once.
    ///
    /// # Errors
    ///
    /// [`Error::NotPositiveDefinite`] when neither factors.
    pub fn sampler(&self) -> Result<Sampler<S>, Error> {
        let p = self.p;
        let l = p
            .cholesky()
            .or_else(|| (p + SMatrix::<f64, D, D>::identity() * (1e-12 * p.amax())).cholesky())
            .ok_or(Error::NotPositiveDefinite { what: "covariance P" })?
            .l();
        Ok(Sampler { mean: self.x.clone(), l })
    }

    /// One draw from the belief (factoring `P` each call: take a
    /// [`Belief::sampler`] for many).
    ///
    /// # Errors
    ///
    /// As [`Belief::sampler`].
    pub fn sample(&self, rng: &mut crate::random::SplitMix64) -> Result<S, Error> {
        Ok(self.sampler()?.draw(rng))
    }
}

impl<S: State<Dim = Const<D>>, const D: usize> Belief<S> {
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
            // a floor that is no number (infinite, NaN) is no floor: the
            // belief stays one
            if floor[i].is_finite() && p[(i, i)] < floor[i] {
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

    /// A belief from parts the caller has checked, or that a step
    /// produced from a valid belief by an algebra that keeps it one.
    pub(crate) fn new_unchecked(x: S, p: SMatrix<f64, D, D>) -> Self {
        Self { x, p }
    }

    /// Overwrites the belief with parts a step checked.
    #[inline(always)]
    pub(crate) fn set_unchecked(&mut self, x: S, p: SMatrix<f64, D, D>) {
        self.x = x;
        self.p = p;
    }

    /// Overwrites the state with one a step checked (its covariance
    /// written in place).
    #[inline(always)]
    pub(crate) fn set_state_unchecked(&mut self, x: S) {
        self.x = x;
    }

    /// The covariance to write in place, for a step that keeps it valid.
    #[inline(always)]
    pub(crate) fn covariance_mut_unchecked(&mut self) -> &mut SMatrix<f64, D, D> {
        &mut self.p
    }
}

#[cfg(test)]
mod snapshot_tests {
    use super::*;
    use crate::{Estimator, Kf, LinearModel, LinearSensor, NO_INPUT, Predict, Update};
    use nalgebra::{Matrix1, Matrix1x2, Matrix2, Vector1, Vector2};

    /// What the core's own steps produce passes the snapshot check
    /// unchanged (a constant-velocity predict and a position update on
    /// `Kf`), and what `Belief::new` refuses for being non-finite,
    /// asymmetric or of negative variance, the snapshot check refuses with
    /// the same kind of error.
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
            assert_eq!(Belief::from_snapshot(*b.state(), *b.covariance()).unwrap(), b);
        }
        let (x, p) = (Vector2::new(0.0, 1.0), Matrix2::new(2.0, 0.3, 0.3, 1.0));
        assert!(matches!(
            Belief::from_snapshot(Vector2::new(f64::NAN, 1.0), p),
            Err(Error::NonFinite { what: "state" })
        ));
        let mut bad = p;
        bad[(1, 1)] = f64::INFINITY;
        assert!(matches!(Belief::from_snapshot(x, bad), Err(Error::NonFinite { .. })));
        assert!(matches!(Belief::new(x, bad), Err(Error::NonFinite { .. })));
        let mut bad = p;
        bad[(0, 1)] = 0.31;
        assert!(matches!(Belief::from_snapshot(x, bad), Err(Error::NotSymmetric { row: 1, col: 0, .. })));
        let mut bad = p;
        bad[(1, 1)] = -1e-9;
        assert!(matches!(Belief::from_snapshot(x, bad), Err(Error::NegativeVariance { index: 1, .. })));
        assert!(matches!(Belief::new(x, bad), Err(Error::NegativeVariance { index: 1, .. })));
    }
}
