//! The interface every back-end implements: its [`Belief`], [`Predict`]
//! for the process models it runs, [`Update`] for the measurement models it
//! fuses, and [`PredictStep`] to record a prediction for a smoother. Each
//! back-end states what it needs of a model as bounds: [`Kf`] takes linear
//! models only, [`Ekf`] and [`Eskf`] any model (deriving the Jacobians they
//! are not given), [`Ukf`] any model and never differentiates, [`UdEkf`] the
//! [`Ekf`]'s models with its covariance carried as U-D factors. Code written
//! against these traits runs under any back-end.

mod belief;
mod bounded;
mod ekf;
mod eskf;
mod kf;
mod linearized;
pub mod sigma_points;
mod ud;
mod ukf;

pub use belief::{Belief, Sampler};
pub use bounded::Bounded;
pub use ekf::Ekf;
pub use eskf::Eskf;
pub use kf::Kf;
#[cfg(feature = "growing")]
pub(crate) use linearized::{check_measurement, check_nis, gain, r_lost};
pub use ud::UdEkf;
pub use ukf::Ukf;

use crate::error::Error;
use crate::innovation::Innovation;
use crate::model::{Measurement, Process};
use crate::space::{Cov, Dimension, Named, Space, State};
use nalgebra::{Const, SMatrix};
use serde::{Deserialize, Serialize};

/// What every back-end offers: its estimate and uncertainty.
///
/// A back-end supplies its [`Belief`], to read and to write; everything
/// else has a default.
///
/// # Example
///
/// ```
/// use estim_core::{Ekf, Estimator};
/// use nalgebra::{Matrix2, Vector2};
///
/// fn spread<F: Estimator>(f: &F) -> String {
///     format!("{:?}", f.std_dev())
/// }
/// let f = Ekf::new(Vector2::new(0.0, 1.0), Matrix2::identity() * 4.0).unwrap();
/// assert_eq!(f.std_dev(), Vector2::new(2.0, 2.0));
/// assert!(!spread(&f).is_empty());
/// ```
pub trait Estimator {
    /// The state space.
    type State: State;

    /// The estimate and its covariance.
    fn belief(&self) -> &Belief<Self::State>;

    /// The belief to write: what the default [`Estimator::reset`] and
    /// [`Estimator::restore`] write through. Only another [`Belief`] can be
    /// written, and every way to make one is checked; write through
    /// `reset` or `restore`, which a back-end may adapt to what it keeps
    /// ([`Bounded`] applies its limits there).
    fn belief_mut(&mut self) -> &mut Belief<Self::State>;

    /// The estimate.
    fn state(&self) -> &Self::State {
        self.belief().state()
    }

    /// The covariance on the tangent space.
    fn covariance(&self) -> &Cov<Self::State> {
        self.belief().covariance()
    }

    /// Standard deviations by field name: `f.std_dev().heading`.
    fn std_dev(&self) -> Named<Self::State> {
        let p = self.covariance();
        Self::State::name(&<<Self::State as Space>::Dim as Dimension>::sqrt_diagonal(p))
    }

    /// Replaces the estimate and covariance, checked as [`Belief::new`]
    /// checks them. On error nothing changes.
    ///
    /// # Errors
    ///
    /// As [`Belief::new`].
    fn reset(&mut self, x: Self::State, p: Cov<Self::State>) -> Result<(), Error> {
        *self.belief_mut() = Belief::new(x, p)?;
        Ok(())
    }

    /// Puts back a belief this or another filter had (a [`Belief`] was
    /// checked when it was made, so nothing is checked again): how a
    /// history rewinds. A back-end that needs more than a belief's checks
    /// reports it at its next step ([`Ukf`] needs `P` positive definite,
    /// and refuses a semi-definite one then with
    /// [`Error::NotPositiveDefinite`]).
    fn restore(&mut self, belief: Belief<Self::State>) {
        *self.belief_mut() = belief;
    }
}

/// Back-ends that can predict with process model `P`.
///
/// # Example
///
/// ```
/// use estim_core::{Ekf, Estimator, LinearModel, Predict, Ukf, sigma_points::SigmaPoints, NO_INPUT};
/// use nalgebra::{Matrix1, Vector1};
///
/// fn coast<F: Predict<LinearModel<1, 0>>>(f: &mut F) {
///     let still = LinearModel::without_control(Matrix1::new(1.0), Matrix1::new(0.5)).unwrap();
///     f.predict(&still, &NO_INPUT, 1.0).unwrap();
/// }
/// let mut ekf = Ekf::new(Vector1::new(2.0), Matrix1::new(1.0)).unwrap();
/// let mut ukf = Ukf::new(Vector1::new(2.0), Matrix1::new(1.0), SigmaPoints::merwe(1.0, 2.0, 0.0)).unwrap();
/// coast(&mut ekf);
/// coast(&mut ukf);
/// assert!((ekf.covariance()[0] - 1.5).abs() < 1e-12);
/// assert!((ukf.covariance()[0] - 1.5).abs() < 1e-12);
/// ```
pub trait Predict<P: Process>: Estimator<State = P::State> {
    /// Moves the belief forward by `dt` under `process` with input `u`.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidTimeStep`] for a negative or non-finite `dt`;
    /// [`Error::NonFinite`] when the model produces NaN or infinity. The
    /// filter is unchanged on error.
    fn predict(&mut self, process: &P, u: &P::Input, dt: f64) -> Result<(), Error>;
}

/// Back-ends that can fuse measurements of model `M`.
///
/// # Example
///
/// ```
/// use estim_core::{Ekf, Estimator, LinearSensor, Update};
/// use nalgebra::{Matrix1, Matrix1x2, Matrix2, Vector1, Vector2};
///
/// let sonar = LinearSensor::new(Matrix1x2::new(1.0, 0.0), Matrix1::new(1.0)).unwrap();
/// let mut f = Ekf::new(Vector2::new(0.0, 0.0), Matrix2::identity()).unwrap();
/// let report = f.update(&sonar, &Vector1::new(2.0)).unwrap();
/// assert!(report.accepted);
/// assert!((f.state()[0] - 1.0).abs() < 1e-12); // halfway: equal variances
/// assert!((report.nis - 2.0).abs() < 1e-12);   // 2² / (1 + 1)
/// ```
pub trait Update<M>: Estimator
where
    M: Measurement<Self::State>,
{
    /// Fuses measurement `z` of model `m`, unless the model's gate rejects it.
    ///
    /// # Errors
    ///
    /// [`Error::NonFinite`] for a non-finite `z` or result,
    /// [`Error::NotPositiveDefinite`] when the innovation covariance is not,
    /// [`Error::GateDimension`] for a gate built for another dimension. The
    /// filter is unchanged on error and on rejection.
    fn update(&mut self, m: &M, z: &M::Output) -> Result<Innovation<M::Output, Self::State>, Error>;
}
/// One recorded prediction: from the filtered belief at `k` to the
/// predicted belief at `k + 1`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Step<S: State> {
    /// The belief the prediction started from (after that time's updates).
    pub from: Belief<S>,
    /// The predicted belief.
    pub to: Belief<S>,
    /// `C = Cov(δₖ, δₖ₊₁)`, on the tangent spaces at `from` and `to`.
    pub cross: Cov<S>,
}

impl<S: State<Dim = Const<D>>, const D: usize> Step<S> {
    /// The step of a linear or linearised prediction with transition `F`:
    /// `C = P Fᵀ`.
    pub fn linearized(from: Belief<S>, f: &SMatrix<f64, D, D>, to: Belief<S>) -> Self {
        let cross = from.covariance() * f.transpose();
        Self { from, to, cross }
    }
}

/// Back-ends that can record a prediction for the smoother.
///
/// # Example
///
/// ```
/// use estim_core::{Ekf, LinearModel, PredictStep, NO_INPUT};
/// use nalgebra::{Matrix1, Vector1};
///
/// let walk = LinearModel::without_control(Matrix1::new(1.0), Matrix1::new(0.5)).unwrap();
/// let mut f = Ekf::new(Vector1::new(2.0), Matrix1::new(1.0)).unwrap();
/// let step = f.predict_step(&walk, &NO_INPUT, 1.0).unwrap();
/// assert!((step.to.covariance()[0] - 1.5).abs() < 1e-12); // 1 + 0.5
/// assert!((step.cross[0] - 1.0).abs() < 1e-12);           // P Fᵀ with F = 1
/// ```
pub trait PredictStep<P: Process>: Predict<P> {
    /// Predicts as [`Predict::predict`] does and returns the step taken.
    ///
    /// # Errors
    ///
    /// As [`Predict::predict`]; the filter is unchanged on error.
    fn predict_step(&mut self, process: &P, u: &P::Input, dt: f64) -> Result<Step<Self::State>, Error>;
}
