//! The linear Kalman filter.

use crate::error::Error;
use crate::filter::{Belief, Estimator, Predict, PredictStep, Step, Update};
use crate::innovation::Innovation;
use crate::linalg::{Structure, check_dt, near_identity_holds};
use crate::model::{LinearMeasurement, LinearProcess};
use crate::space::{Space, State};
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
pub struct Kf<S: State> {
    belief: Belief<S>,
}

impl<S: State<Dim = Const<D>>, const D: usize> Kf<S> {
    /// A filter at estimate `x0` with covariance `p0`.
    ///
    /// # Errors
    ///
    /// As [`Belief::new`].
    pub fn new(x0: S, p0: SMatrix<f64, D, D>) -> Result<Self, Error> {
        Ok(Self { belief: Belief::new(x0, p0)? })
    }
}

impl<S: State> Estimator for Kf<S> {
    type State = S;
    fn belief(&self) -> &Belief<S> {
        &self.belief
    }
    fn belief_mut(&mut self) -> &mut Belief<S> {
        &mut self.belief
    }
}

impl<S, P, const D: usize> Predict<P> for Kf<S>
where
    S: State<Dim = Const<D>>,
    P: LinearProcess<State = S>,
{
    fn predict(&mut self, process: &P, u: &P::Input, dt: f64) -> Result<(), Error> {
        self.predict_linear(process, u, dt, |_| ())
    }
}

impl<S, P, const D: usize> PredictStep<P> for Kf<S>
where
    S: State<Dim = Const<D>>,
    P: LinearProcess<State = S>,
{
    fn predict_step(&mut self, process: &P, u: &P::Input, dt: f64) -> Result<Step<S>, Error> {
        let from = self.belief.clone();
        let f = self.predict_linear(process, u, dt, |f| *f)?;
        Ok(Step::linearized(from, &f, self.belief.clone()))
    }
}

impl<S: State<Dim = Const<D>>, const D: usize> Kf<S> {
    /// `x⁺ = F x + B u`, `P⁺ = F P Fᵀ + Q`, then `then` on the `F` it used
    /// (lent: a returned `F` is copied out, which a small filter's step
    /// notices).
    #[inline(always)]
    fn predict_linear<P: LinearProcess<State = S>, R>(
        &mut self,
        process: &P,
        u: &P::Input,
        dt: f64,
        then: impl FnOnce(&SMatrix<f64, D, D>) -> R,
    ) -> Result<R, Error> {
        check_dt(dt)?;
        let x = self.belief.state();
        let f = process.transition(u, dt);
        let q = process.noise(x, u, dt);
        let t = x.to_tangent();
        match process.transition_pattern() {
            // F = I + E: F x = x + E x, and F P Fᵀ by row and column additions
            Some(positions) if near_identity_holds(&f, positions) => {
                let mut ft = t;
                for &(i, c) in positions {
                    ft[i] += f[(i, c)] * t[c];
                }
                let fx = S::from_tangent(&(ft + process.control(u, dt)));
                self.belief.propagate_structured(fx, &f, Structure::NearIdentity(positions), &q)?;
            }
            _ => {
                let fx = S::from_tangent(&(f * t + process.control(u, dt)));
                self.belief.propagate(fx, &f, &q)?;
            }
        }
        Ok(then(&f))
    }
}

impl<S, M, const D: usize, const MD: usize> Update<M> for Kf<S>
where
    S: State<Dim = Const<D>>,
    M: LinearMeasurement<S>,
    M::Output: State<Dim = Const<MD>>,
{
    fn update(&mut self, m: &M, z: &M::Output) -> Result<Innovation<M::Output, S>, Error> {
        let x = self.belief.state();
        let h = m.observation();
        let hx = M::Output::from_tangent(&(h * x.to_tangent()));
        let r = m.noise(x);
        self.belief.correct(z, &hx, &h, &r, &m.gate())
    }
}
