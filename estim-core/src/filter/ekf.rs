//! The extended Kalman filter on manifolds.

use crate::error::Error;
use crate::filter::{Belief, Estimator, Predict, Update, check_dt};
use crate::innovation::Innovation;
use crate::jacobian::{measurement_jacobian, process_jacobian_patterned};
use crate::model::{Measurement, Process};
use crate::smoother::{PredictStep, Step};
use crate::space::{Cov, Space};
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
#[serde(bound(
    serialize = "S: Serialize, Cov<S>: Serialize",
    deserialize = "S: Deserialize<'de>, Cov<S>: Deserialize<'de>"
))]
pub struct Ekf<S: Space> {
    belief: Belief<S>,
}

impl<S: Space<Scalar = f64, Dim = Const<D>, With<f64> = S>, const D: usize> Ekf<S> {
    /// A filter at estimate `x0` with covariance `p0`.
    ///
    /// # Errors
    ///
    /// As [`Belief::new`].
    pub fn new(x0: S, p0: SMatrix<f64, D, D>) -> Result<Self, Error> {
        Ok(Self { belief: Belief::new(x0, p0)? })
    }
}

estimator_over_belief!(Ekf);

impl<S, P, const D: usize> Predict<P> for Ekf<S>
where
    S: Space<Scalar = f64, Dim = Const<D>, With<f64> = S>,
    P: Process<State = S>,
{
    fn predict(&mut self, process: &P, u: &P::Input, dt: f64) -> Result<(), Error> {
        linearized_predict(&mut self.belief, process, u, dt)
    }
}

impl<S, P, const D: usize> PredictStep<P> for Ekf<S>
where
    S: Space<Scalar = f64, Dim = Const<D>, With<f64> = S>,
    P: Process<State = S>,
{
    fn predict_step(&mut self, process: &P, u: &P::Input, dt: f64) -> Result<Step<S>, Error> {
        linearized_predict_step(&mut self.belief, process, u, dt)
    }
}

impl<S, M, const D: usize, const MD: usize> Update<M> for Ekf<S>
where
    S: Space<Scalar = f64, Dim = Const<D>, With<f64> = S>,
    M: Measurement<S>,
    M::Output: Space<Dim = Const<MD>>,
{
    fn update(&mut self, m: &M, z: &M::Output) -> Result<Innovation<M::Output, S>, Error> {
        linearized_update(&mut self.belief, m, z, &[])
    }
}

/// The EKF prediction on `belief` (the error-state filter shares it).
#[inline]
pub(crate) fn linearized_predict<S, P, const D: usize>(
    belief: &mut Belief<S>,
    process: &P,
    u: &P::Input,
    dt: f64,
) -> Result<(), Error>
where
    S: Space<Scalar = f64, Dim = Const<D>, With<f64> = S>,
    P: Process<State = S>,
{
    linearized_predict_then(belief, process, u, dt, |_| ())
}

/// The EKF prediction on `belief`, then `then` on the `F` it used. `F` is
/// lent, not returned: a 23-state `F` is 4 kB, and returning it through
/// the layers of a step copied it at each.
#[inline(always)]
fn linearized_predict_then<S, P, R, const D: usize>(
    belief: &mut Belief<S>,
    process: &P,
    u: &P::Input,
    dt: f64,
    then: impl FnOnce(&SMatrix<f64, D, D>) -> R,
) -> Result<R, Error>
where
    S: Space<Scalar = f64, Dim = Const<D>, With<f64> = S>,
    P: Process<State = S>,
{
    check_dt(dt)?;
    let x = belief.state();
    let (fx, f, pattern) = process_jacobian_patterned::<P, D>(process, x, u, dt);
    let q = process.noise(x, u, dt);
    belief.propagate_patterned(fx, &f, pattern.as_ref(), &q)?;
    Ok(then(&f))
}

/// [`linearized_predict`], recorded as a smoother [`Step`] (the EKF and
/// the ESKF share it).
#[inline]
pub(crate) fn linearized_predict_step<S, P, const D: usize>(
    belief: &mut Belief<S>,
    process: &P,
    u: &P::Input,
    dt: f64,
) -> Result<Step<S>, Error>
where
    S: Space<Scalar = f64, Dim = Const<D>, With<f64> = S>,
    P: Process<State = S>,
{
    let from = belief.clone();
    // a smoother step keeps F's cross covariance: the copy is its own cost
    let f = linearized_predict_then(belief, process, u, dt, |f| *f)?;
    Ok(Step::linearized(from, &f, belief.clone()))
}

/// The EKF update on `belief`.
#[inline]
pub(crate) fn linearized_update<S, M, const D: usize, const MD: usize>(
    belief: &mut Belief<S>,
    m: &M,
    z: &M::Output,
    frozen: &[usize],
) -> Result<Innovation<M::Output, S>, Error>
where
    S: Space<Scalar = f64, Dim = Const<D>, With<f64> = S>,
    M: Measurement<S>,
    M::Output: Space<Dim = Const<MD>>,
{
    let x = belief.state();
    let r = m.noise(x);
    let (hx, h) = measurement_jacobian::<S, M, D, MD>(m, x);
    belief.correct_frozen(z, &hx, &h, &r, &m.gate(), frozen)
}
