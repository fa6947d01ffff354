//! Rauch-Tung-Striebel smoothing over a recorded run, for every back-end.
//!
//! A filter's estimate at time `k` uses the measurements up to `k`; the
//! smoother's uses the whole run. While the filter runs forward, each
//! prediction is recorded as a [`Step`]: the belief it started from, the
//! belief it produced, and their cross-covariance. The backward pass then
//! works for any back-end alike, since all it needs of a prediction is
//! that cross-covariance: `P Fᵀ` for the linear and linearised filters, the
//! sigma points' cross-covariance for the UKF.
//!
//! On manifolds the smoother works in tangent coordinates: the correction
//! is `x ⊞ G (xₛ ⊟ x̂)`, and on curved spaces (rotations) each covariance is
//! carried to the tangent space of the estimate it describes (see
//! [`transport_jacobian`] and [`reset_jacobian`]).
//!
//! # References
//!
//! - Rauch, Tung and Striebel, "Maximum likelihood estimates of linear
//!   dynamic systems", AIAA J. 3 (1965).
//! - Särkkä, *Bayesian Filtering and Smoothing* (2013), theorems 8.2 (RTS)
//!   and 9.3 (the unscented RTS smoother, written with the cross-covariance
//!   used here).

use crate::error::Error;
use crate::filter::Belief;
pub use crate::filter::{PredictStep, Step};
use crate::jacobian::{reset_jacobian, transport_jacobian};
use crate::linalg::{congruence, symmetrize};
use crate::model::Process;
use crate::space::{Space, State, is_curved};
use nalgebra::Const;
use serde::{Deserialize, Serialize};

/// A Rauch-Tung-Striebel smoother: record a run's predictions with
/// [`Rts::predict`], then [`Rts::smooth`] once at the end.
///
/// # Example
///
/// ```
/// use estim_core::{Estimator, Kf, LinearModel, LinearSensor, Rts, Update, NO_INPUT};
/// use nalgebra::{Matrix1, Vector1};
///
/// let walk = LinearModel::without_control(Matrix1::new(1.0), Matrix1::new(1.0)).unwrap();
/// let sensor = LinearSensor::new(Matrix1::new(1.0), Matrix1::new(1.0)).unwrap();
/// let mut f = Kf::new(Vector1::new(0.0), Matrix1::new(1.0)).unwrap();
/// let mut rts = Rts::new();
/// for z in [1.0, 2.0, 1.5] {
///     rts.predict(&mut f, &walk, &NO_INPUT, 1.0).unwrap();
///     f.update(&sensor, &Vector1::new(z)).unwrap();
/// }
/// let smoothed = rts.smooth(f.belief()).unwrap();
/// assert_eq!(smoothed.len(), 4); // the start and after each of 3 steps
/// // the last smoothed belief is the filter's, earlier ones are tighter
/// assert_eq!(smoothed[3], *f.belief());
/// assert!(smoothed[1].covariance()[0] < 2.0 / 3.0);
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Rts<S: State> {
    steps: Vec<Step<S>>,
}

impl<S: State> Default for Rts<S> {
    fn default() -> Self {
        Self { steps: Vec::new() }
    }
}

impl<S: State<Dim = Const<D>>, const D: usize> Rts<S> {
    /// An empty recording.
    pub fn new() -> Self {
        Self::default()
    }

    /// Predicts `filter` and records the step. On error nothing is recorded
    /// and the filter is unchanged.
    ///
    /// # Errors
    ///
    /// As [`Predict::predict`](crate::Predict::predict).
    pub fn predict<F, P>(&mut self, filter: &mut F, process: &P, u: &P::Input, dt: f64) -> Result<(), Error>
    where
        F: PredictStep<P, State = S>,
        P: Process<State = S>,
    {
        let step = filter.predict_step(process, u, dt)?;
        self.steps.push(step);
        Ok(())
    }

    /// Records a step taken elsewhere.
    pub fn push(&mut self, step: Step<S>) {
        self.steps.push(step);
    }

    /// The recorded steps.
    pub fn steps(&self) -> &[Step<S>] {
        &self.steps
    }

    /// How many predictions are recorded.
    pub fn len(&self) -> usize {
        self.steps.len()
    }

    /// Whether nothing is recorded.
    pub fn is_empty(&self) -> bool {
        self.steps.is_empty()
    }

    /// The smoothed beliefs at the start of every recorded step, then
    /// `last` (the filter's belief at the end of the run, which smoothing
    /// leaves as it is): `len() + 1` beliefs.
    ///
    /// Backwards from `last`, with `G = C P̂⁻¹`:
    /// `xₛ,ₖ = xₖ ⊞ G (xₛ,ₖ₊₁ ⊟ x̂ₖ₊₁)` and
    /// `Pₛ,ₖ = Pₖ + G (Pₛ,ₖ₊₁ - P̂ₖ₊₁) Gᵀ`.
    ///
    /// # Errors
    ///
    /// [`Error::NotPositiveDefinite`] when a predicted covariance cannot be
    /// inverted, [`Error::NonFinite`] when the pass produces NaN or
    /// infinity (a recording edited by hand, say).
    pub fn smooth(&self, last: &Belief<S>) -> Result<Vec<Belief<S>>, Error> {
        let curved = is_curved::<S>();
        let mut out = Vec::with_capacity(self.steps.len() + 1);
        out.push(last.clone());
        let mut next = last.clone();
        for step in self.steps.iter().rev() {
            let predicted = step.to.covariance();
            let chol = predicted
                .cholesky()
                .ok_or(Error::NotPositiveDefinite { what: "predicted covariance in the smoother" })?;
            // G = C P̂⁻¹, so Gᵀ = P̂⁻¹ Cᵀ (P̂ symmetric)
            let g = chol.solve(&step.cross.transpose()).transpose();
            // the next smoothed covariance, carried to the predicted
            // estimate's tangent space where P̂ lives
            let later = if curved {
                congruence(&transport_jacobian(next.state(), step.to.state()), next.covariance())
            } else {
                *next.covariance()
            };
            let delta = g * next.state().ominus(step.to.state());
            let mut p = symmetrize(&(step.from.covariance() + congruence(&g, &(later - predicted))));
            let mut x = step.from.state().oplus(&delta);
            x.normalize();
            if curved {
                p = congruence(&reset_jacobian(step.from.state(), &delta), &p);
            }
            if !x.is_finite() || p.iter().any(|v| !v.is_finite()) {
                return Err(Error::NonFinite { what: "smoothed estimate" });
            }
            next = Belief::new_unchecked(x, p);
            out.push(next.clone());
        }
        out.reverse();
        Ok(out)
    }
}
