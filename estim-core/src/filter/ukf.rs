//! The unscented Kalman filter on manifolds.

use crate::error::Error;
use crate::filter::linearized::{check_measurement, gain};
use crate::filter::sigma_points::{SigmaPoints, SigmaSet, Weights};
use crate::filter::{Belief, Estimator, Predict, PredictStep, Step, Update};
use crate::innovation::Innovation;
use crate::linalg::{check_covariance, check_dt, check_process_noise, symmetrize};
use crate::model::{Measurement, Process};
use crate::space::{Dimension, Space, State};
use nalgebra::{Const, SMatrix};
use serde::{Deserialize, Serialize};

/// The unscented Kalman filter, on manifold states: it never differentiates
/// a model.
///
/// Sigma points are `x ⊞ (±columns of chol(c P))`, pushed through the model
/// in `f64`; means are taken on the manifold and every residual uses `⊟`.
/// Noise is additive (`+ Q` after the transform, `+ R` on the innovation
/// covariance); the update is `P⁺ = P - K S Kᵀ`. Each call draws its points
/// from the current belief, so predict and update may come in any order.
///
/// # References
///
/// - Julier and Uhlmann, "Unscented Filtering and Nonlinear Estimation",
///   Proc. IEEE 92 (2004).
/// - Wan and van der Merwe, "The Unscented Kalman Filter for Nonlinear
///   Estimation", IEEE AS-SPCC (2000), algorithm 3.1.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Snapshot<S>")]
pub struct Ukf<S: State> {
    belief: Belief<S>,
    points: SigmaPoints,
}

/// A [`Ukf`] as serialised, before it is checked.
#[derive(Deserialize)]
struct Snapshot<S: State> {
    belief: Belief<S>,
    points: SigmaPoints,
}

/// A snapshot read back is checked as [`Ukf::new`] checks its arguments:
/// sigma-point parameters that give weights for this state, and a
/// positive definite covariance (every draw factorises it).
impl<S: State> TryFrom<Snapshot<S>> for Ukf<S> {
    type Error = Error;
    fn try_from(s: Snapshot<S>) -> Result<Self, Error> {
        s.points.weights(<S::Dim as Dimension>::DIM)?;
        <S::Dim as Dimension>::check_covariance("covariance P", s.belief.covariance(), false)?;
        Ok(Self { belief: s.belief, points: s.points })
    }
}

impl<S: State<Dim = Const<D>>, const D: usize> Ukf<S> {
    /// A filter at estimate `x0` with covariance `p0`, drawing `points`.
    ///
    /// # Errors
    ///
    /// As [`Belief::new`], and [`Error::InvalidParameter`] when the sigma
    /// point parameters do not give positive weights' scale for this state.
    pub fn new(x0: S, p0: SMatrix<f64, D, D>, points: SigmaPoints) -> Result<Self, Error> {
        points.weights(D)?;
        Ok(Self { belief: Belief::new(x0, p0)?, points })
    }

    /// The sigma-point set the filter draws.
    pub fn sigma_points(&self) -> SigmaPoints {
        self.points
    }

    fn weights(&self) -> Weights {
        // `new` and the snapshot check validated the parameters, and nothing
        // changes them afterwards
        self.points.weights_unchecked(D)
    }
}

impl<S: State> Estimator for Ukf<S> {
    type State = S;
    fn belief(&self) -> &Belief<S> {
        &self.belief
    }
    fn belief_mut(&mut self) -> &mut Belief<S> {
        &mut self.belief
    }
}

impl<S, P, const D: usize> Predict<P> for Ukf<S>
where
    S: State<Dim = Const<D>>,
    P: Process<State = S>,
{
    fn predict(&mut self, process: &P, u: &P::Input, dt: f64) -> Result<(), Error> {
        self.predict_unscented(process, u, dt, false).map(|_| ())
    }
}

impl<S, P, const D: usize> PredictStep<P> for Ukf<S>
where
    S: State<Dim = Const<D>>,
    P: Process<State = S>,
{
    fn predict_step(&mut self, process: &P, u: &P::Input, dt: f64) -> Result<Step<S>, Error> {
        let from = self.belief.clone();
        let cross = self.predict_unscented(process, u, dt, true)?;
        Ok(Step { from, to: self.belief.clone(), cross })
    }
}

impl<S: State<Dim = Const<D>>, const D: usize> Ukf<S> {
    /// The unscented prediction; with `cross`, also the cross-covariance of
    /// the points before and after (zeros otherwise).
    fn predict_unscented<P: Process<State = S>>(
        &mut self,
        process: &P,
        u: &P::Input,
        dt: f64,
        cross: bool,
    ) -> Result<SMatrix<f64, D, D>, Error> {
        check_dt(dt)?;
        let w = self.weights();
        let x = self.belief.state();
        let points = SigmaSet::draw(x, self.belief.covariance(), &w)?;
        let moved = points.map(|s| {
            let mut y = process.predict::<f64>(s, u, dt);
            y.normalize();
            y
        });
        if !moved.all_finite() {
            return Err(Error::NonFinite { what: "predicted sigma points" });
        }
        let mean = moved.mean::<D>(&w);
        let q = process.noise(x, u, dt);
        check_process_noise(&q)?;
        let spread = moved.deviations::<D>(&mean);
        let c = if cross { points.deviations::<D>(x).covariance(&spread, &w) } else { SMatrix::zeros() };
        let p = symmetrize(&(spread.covariance(&spread, &w) + q));
        // a weighted sum of outer products with a negative centre weight
        // (Julier's κ < 0, Merwe's small α) need not be semi-definite:
        // factorised, not only its diagonal looked at (O(D³), as the draw)
        checked(
            &w,
            ("predicted covariance P", "predicted covariance P (sigma points with a negative centre weight)"),
            &p,
        )?;
        self.belief.set_unchecked(mean, p);
        Ok(c)
    }
}

impl<S, M, const D: usize, const MD: usize> Update<M> for Ukf<S>
where
    S: State<Dim = Const<D>>,
    M: Measurement<S>,
    M::Output: State<Dim = Const<MD>>,
{
    fn update(&mut self, m: &M, z: &M::Output) -> Result<Innovation<M::Output, S>, Error> {
        let x = self.belief.state();
        let p = self.belief.covariance();
        let r = m.noise(x);
        check_measurement(z, &r)?;
        let w = self.weights();
        let points = SigmaSet::draw(x, p, &w)?;
        let seen = points.map(|s| m.measure::<f64>(s));
        if !seen.all_finite() {
            return Err(Error::NonFinite { what: "predicted measurement h(x)" });
        }
        let z_mean = seen.mean::<MD>(&w);
        let dz = seen.deviations::<MD>(&z_mean);
        let s = dz.covariance(&dz, &w) + r;
        let pxz = points.deviations::<D>(x).covariance(&dz, &w);
        let y = z.ominus(&z_mean);
        let g = gain(&pxz, s, &y, &m.gate())?;
        let report = g.report(y);
        if report.accepted {
            let x_new = x.oplus(&(g.k * y));
            let p_new = symmetrize(&(p - g.k * g.s * g.k.transpose()));
            if !x_new.is_finite() {
                return Err(Error::NonFinite { what: "updated state" });
            }
            checked(
                &w,
                ("updated covariance P", "updated covariance P (sigma points with a negative centre weight)"),
                &p_new,
            )?;
            self.belief.set_unchecked(x_new, p_new);
        }
        Ok(report)
    }
}

/// Checks a result as [`check_covariance`] (semi-definite allowed), named
/// `what`, or `because` when it is not a covariance and the sigma points'
/// centre covariance weight is negative (what made it so).
fn checked<const D: usize>(
    w: &Weights,
    (what, because): (&'static str, &'static str),
    p: &SMatrix<f64, D, D>,
) -> Result<(), Error> {
    check_covariance(what, p, true).map_err(|e| match e {
        Error::NotPositiveDefinite { .. } if w.cov0 < 0.0 => Error::NotPositiveDefinite { what: because },
        e => e,
    })
}
