//! The extended Kalman filter on manifolds.

use crate::error::Error;
use crate::filter::linearized::{linearized_predict, linearized_predict_step, linearized_update};
use crate::filter::{Belief, Estimator, Predict, PredictStep, Step, Update};
use crate::innovation::Innovation;
use crate::model::{Measurement, Process};
use crate::space::State;
use nalgebra::{Const, SMatrix};
use serde::{Deserialize, Serialize};

/// The extended Kalman filter, on manifold states.
///
/// Predicts with `x⁺ = f(x)`, `P⁺ = F P Fᵀ + Q` and updates with
/// `y = z ⊟ h(x)`, `x⁺ = x ⊞ K y` and the Joseph form, where
/// `F = ∂[f(x ⊞ δ) ⊟ f(x)]/∂δ` and `H = ∂[h(x ⊞ δ) ⊟ h(x)]/∂δ` come from the
/// model when it supplies them and are derived by autodiff otherwise.
///
/// The injection `x ⊞ K y` is not followed by a covariance reset: `P` stays
/// expressed at the prior's tangent, which is exact on flat spaces and
/// angles and first-order on rotations. [`Eskf`](crate::Eskf) is this filter
/// with the reset.
///
/// # References
///
/// - Jazwinski, *Stochastic Processes and Filtering Theory* (1970), ch. 8.
/// - Hertzberg et al., "Integrating generic sensor fusion algorithms with
///   sound state representations through encapsulation of manifolds",
///   Information Fusion 14 (2013): the ⊞ / ⊟ formulation used here.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Ekf<S: State> {
    belief: Belief<S>,
}

impl<S: State<Dim = Const<D>>, const D: usize> Ekf<S> {
    /// A filter at estimate `x0` with covariance `p0`.
    ///
    /// # Errors
    ///
    /// As [`Belief::new`].
    pub fn new(x0: S, p0: SMatrix<f64, D, D>) -> Result<Self, Error> {
        Ok(Self { belief: Belief::new(x0, p0)? })
    }
}

impl<S: State> Estimator for Ekf<S> {
    type State = S;
    fn belief(&self) -> &Belief<S> {
        &self.belief
    }
    fn belief_mut(&mut self) -> &mut Belief<S> {
        &mut self.belief
    }
}

impl<S, P, const D: usize> Predict<P> for Ekf<S>
where
    S: State<Dim = Const<D>>,
    P: Process<State = S>,
{
    fn predict(&mut self, process: &P, u: &P::Input, dt: f64) -> Result<(), Error> {
        linearized_predict(&mut self.belief, process, u, dt)
    }
}

impl<S, P, const D: usize> PredictStep<P> for Ekf<S>
where
    S: State<Dim = Const<D>>,
    P: Process<State = S>,
{
    fn predict_step(&mut self, process: &P, u: &P::Input, dt: f64) -> Result<Step<S>, Error> {
        linearized_predict_step(&mut self.belief, process, u, dt)
    }
}

impl<S, M, const D: usize, const MD: usize> Update<M> for Ekf<S>
where
    S: State<Dim = Const<D>>,
    M: Measurement<S>,
    M::Output: State<Dim = Const<MD>>,
{
    fn update(&mut self, m: &M, z: &M::Output) -> Result<Innovation<M::Output, S>, Error> {
        linearized_update(&mut self.belief, m, z, &[])
    }
}
