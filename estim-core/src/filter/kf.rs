//! The linear Kalman filter.

use crate::error::Error;
use crate::filter::{Belief, Estimator, Predict, Update, check_dt};
use crate::innovation::Innovation;
use crate::model::{LinearMeasurement, LinearProcess};
use crate::smoother::{PredictStep, Step};
use crate::space::{Cov, Space};
use nalgebra::{Const, SMatrix};
use serde::{Deserialize, Serialize};

/// The Kalman filter for linear models: `x⁺ = F x + B u`,
/// `P⁺ = F P Fᵀ + Q`, and the Joseph-form update with `z = H x`.
///
/// It takes only models implementing [`LinearProcess`] and
/// [`LinearMeasurement`] (such as [`LinearModel`](crate::LinearModel) and
/// [`LinearSensor`](crate::LinearSensor)), so nothing is linearised; the same
/// models also run under [`Ekf`](crate::Ekf) and [`Ukf`](crate::Ukf).
///
/// # References
///
/// Kalman, "A New Approach to Linear Filtering and Prediction Problems",
/// J. Basic Engineering 82 (1960).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(bound(
    serialize = "S: Serialize, Cov<S>: Serialize",
    deserialize = "S: Deserialize<'de>, Cov<S>: Deserialize<'de>"
))]
pub struct Kf<S: Space> {
    belief: Belief<S>,
}

impl<S: Space<Scalar = f64, Dim = Const<D>, With<f64> = S>, const D: usize> Kf<S> {
    /// A filter at estimate `x0` with covariance `p0`.
    ///
    /// # Errors
    ///
    /// As [`Belief::new`].
    pub fn new(x0: S, p0: SMatrix<f64, D, D>) -> Result<Self, Error> {
        Ok(Self { belief: Belief::new(x0, p0)? })
    }
}

estimator_over_belief!(Kf);

impl<S, P, const D: usize> Predict<P> for Kf<S>
where
    S: Space<Scalar = f64, Dim = Const<D>, With<f64> = S>,
    P: LinearProcess<State = S>,
{
    fn predict(&mut self, process: &P, u: &P::Input, dt: f64) -> Result<(), Error> {
        self.predict_linear(process, u, dt).map(|_| ())
    }
}

impl<S, P, const D: usize> PredictStep<P> for Kf<S>
where
    S: Space<Scalar = f64, Dim = Const<D>, With<f64> = S>,
    P: LinearProcess<State = S>,
{
    fn predict_step(&mut self, process: &P, u: &P::Input, dt: f64) -> Result<Step<S>, Error> {
        let from = self.belief.clone();
        let f = self.predict_linear(process, u, dt)?;
        Ok(Step::linearized(from, &f, self.belief.clone()))
    }
}

impl<S: Space<Scalar = f64, Dim = Const<D>, With<f64> = S>, const D: usize> Kf<S> {
    /// `x⁺ = F x + B u`, `P⁺ = F P Fᵀ + Q`, returning `F`.
    #[inline]
    fn predict_linear<P: LinearProcess<State = S>>(
        &mut self,
        process: &P,
        u: &P::Input,
        dt: f64,
    ) -> Result<SMatrix<f64, D, D>, Error> {
        check_dt(dt)?;
        let x = self.belief.state();
        let f = process.transition(u, dt);
        let fx = S::from_tangent(&(f * x.to_tangent() + process.control(u, dt)));
        let q = process.noise(x, u, dt);
        self.belief.propagate(fx, &f, &q)?;
        Ok(f)
    }
}

impl<S, M, const D: usize, const MD: usize> Update<M> for Kf<S>
where
    S: Space<Scalar = f64, Dim = Const<D>, With<f64> = S>,
    M: LinearMeasurement<S>,
    M::Output: Space<Dim = Const<MD>>,
{
    fn update(&mut self, m: &M, z: &M::Output) -> Result<Innovation<M::Output, S>, Error> {
        let x = self.belief.state();
        let h = m.observation();
        let hx = M::Output::from_tangent(&(h * x.to_tangent()));
        let r = m.noise(x);
        self.belief.correct(z, &hx, &h, &r, &m.gate())
    }
}
