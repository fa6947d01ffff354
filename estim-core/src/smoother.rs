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
/// assert_eq!(smoothed.after_steps().len(), 3); // one after each step
/// // the last smoothed belief is the filter's, earlier ones are tighter
/// assert_eq!(smoothed.last(), f.belief());
/// assert!(smoothed.after_steps()[0].covariance()[0] < 2.0 / 3.0);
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

    /// The run smoothed: the belief at its start and after each recorded
    /// step, the last being `last` (the filter's belief at the end of the
    /// run, which smoothing leaves as it is); see [`Smoothed`].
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
    pub fn smooth(&self, last: &Belief<S>) -> Result<Smoothed<S>, Error> {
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
        Ok(Smoothed { beliefs: out })
    }
}

/// The smoothed beliefs of a run: one at its start, before the first
/// recorded step, and one after each step, the last of them the filter's
/// own. Read [`Smoothed::after_steps`] beside the run's steps (and the
/// readings fused after each), [`Smoothed::start`] for the smoothed
/// initial condition, [`Smoothed::all`] for both in time order.
///
/// ```
/// use estim_core::{Estimator, Kf, LinearModel, LinearSensor, Rts, Update, NO_INPUT};
/// use nalgebra::{Matrix1, Vector1};
///
/// let walk = LinearModel::without_control(Matrix1::new(1.0), Matrix1::new(1.0)).unwrap();
/// let sensor = LinearSensor::new(Matrix1::new(1.0), Matrix1::new(1.0)).unwrap();
/// let mut f = Kf::new(Vector1::new(0.0), Matrix1::new(1.0)).unwrap();
/// let mut rts = Rts::new();
/// let readings = [1.0, 2.0, 1.5];
/// for z in readings {
///     rts.predict(&mut f, &walk, &NO_INPUT, 1.0).unwrap();
///     f.update(&sensor, &Vector1::new(z)).unwrap();
/// }
/// let smoothed = rts.smooth(f.belief()).unwrap();
/// // one belief per reading, in the readings' order
/// for (b, z) in smoothed.after_steps().iter().zip(readings) {
///     assert!((b.state()[0] - z).abs() < 1.0);
/// }
/// assert_eq!(smoothed.after_steps().len(), readings.len());
/// assert_eq!(smoothed.last(), f.belief());
/// assert_eq!(smoothed.all().len(), readings.len() + 1);
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Smoothed<S: State> {
    /// `steps + 1` beliefs, the start first.
    beliefs: Vec<Belief<S>>,
}

impl<S: State> Smoothed<S> {
    /// The smoothed belief at the start of the run, before the first
    /// recorded step (the filter's initial belief, revised by the whole
    /// run).
    pub fn start(&self) -> &Belief<S> {
        &self.beliefs[0]
    }

    /// The smoothed belief after each recorded step, in order: as many as
    /// the steps, entry `k` after step `k` (and after the readings fused
    /// before step `k + 1`).
    pub fn after_steps(&self) -> &[Belief<S>] {
        &self.beliefs[1..]
    }

    /// The last belief: the filter's own at the end of the run, which
    /// smoothing leaves as it is.
    pub fn last(&self) -> &Belief<S> {
        &self.beliefs[self.beliefs.len() - 1]
    }

    /// [`Smoothed::start`] then [`Smoothed::after_steps`]: every belief
    /// in time order, one more than the steps.
    pub fn all(&self) -> &[Belief<S>] {
        &self.beliefs
    }

    /// The beliefs of [`Smoothed::all`], owned.
    pub fn into_vec(self) -> Vec<Belief<S>> {
        self.beliefs
    }
}
