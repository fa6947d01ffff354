//! The error-state Kalman filter.

use crate::error::Error;
use crate::filter::linearized::{linearized_predict, linearized_predict_step, linearized_update};
use crate::filter::{Belief, Estimator, Predict, PredictStep, Step, Update};
use crate::innovation::Innovation;
use crate::jacobian::{flat_fields, reset_jacobian};
use crate::linalg::{block_congruence, congruence};
use crate::model::{Measurement, Process};
use crate::space::{Dimension, FieldKind, State, is_curved, right_jacobian};
use nalgebra::{Const, SMatrix};
use serde::{Deserialize, Serialize};

/// The error-state Kalman filter (ESKF).
///
/// The nominal state `x` is integrated by the process model; the filter's
/// covariance is that of the error state `δ` in `x_true = x ⊞ δ`, on the
/// tangent space, so a rotation's uncertainty is a 3×3 block, never four
/// numbers with a constraint. Each step:
///
/// - **predict**: `x⁺ = f(x, u)`, `P⁺ = F P Fᵀ + Q` with the error-state
///   transition `F = ∂[f(x ⊞ δ) ⊟ f(x)]/∂δ` (the model's own or derived);
/// - **update**: `δ̂ = K (z ⊟ h(x))` with the Joseph form, from
///   `H = ∂[h(x ⊞ δ) ⊟ h(x)]/∂δ`;
/// - **injection** `x⁺ = x ⊞ δ̂` and **reset** `P⁺ = G P Gᵀ`, where
///   `G = ∂[(x ⊞ δ) ⊟ (x ⊞ δ̂)]/∂δ` at `δ = δ̂` re-expresses the error at the
///   new nominal state. `G` is derived by autodiff from `⊞` and `⊟`, so it
///   is exact for every field of every state. On flat spaces and angles it
///   is the identity and is skipped; for a rotation with right perturbation
///   it is the right Jacobian `J_r(δθ̂) ≈ I - ½[δθ̂]×`, Solà's eq. 287 to
///   first order.
///
/// It takes the same [`Process`] and [`Measurement`] models as
/// [`Ekf`](crate::Ekf) and [`Ukf`](crate::Ukf). (With the reset, the
/// ESKF and the manifold EKF are one algorithm; Solà's derivation of the
/// error-state transition gives the same `F` the tangent-space Jacobian
/// does. They are separate types so that each says what it does.)
///
/// # References
///
/// Solà, "Quaternion kinematics for the error-state Kalman filter",
/// arXiv:1711.02508 (2017), sections 6 and 7.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Snapshot<S>")]
pub struct Eskf<S: State> {
    belief: Belief<S>,
    /// Tangent indices the updates leave alone (see [`Eskf::freeze`]).
    #[serde(default)]
    frozen: Vec<usize>,
}

/// An [`Eskf`] as serialised, before it is checked.
#[derive(Deserialize)]
struct Snapshot<S: State> {
    belief: Belief<S>,
    #[serde(default)]
    frozen: Vec<usize>,
}

/// A snapshot read back holds frozen indices as [`Eskf::freeze`] keeps
/// them: tangent indices of the state, in increasing order, each once.
impl<S: State> TryFrom<Snapshot<S>> for Eskf<S> {
    type Error = Error;
    fn try_from(s: Snapshot<S>) -> Result<Self, Error> {
        let dim = <S::Dim as Dimension>::DIM;
        for (k, &i) in s.frozen.iter().enumerate() {
            if i >= dim || (k > 0 && s.frozen[k - 1] >= i) {
                return Err(Error::InvalidParameter {
                    what: "frozen tangent index",
                    value: i as f64,
                    expected: "below the state's dimension, increasing, each once",
                });
            }
        }
        Ok(Self { belief: s.belief, frozen: s.frozen })
    }
}

impl<S: State<Dim = Const<D>>, const D: usize> Eskf<S> {
    /// A filter at nominal state `x0` with error covariance `p0`.
    ///
    /// # Errors
    ///
    /// As [`Belief::new`].
    pub fn new(x0: S, p0: SMatrix<f64, D, D>) -> Result<Self, Error> {
        Ok(Self { belief: Belief::new(x0, p0)?, frozen: Vec::new() })
    }

    /// Freezes the states at tangent indices `range` (a field's range from
    /// `#[derive(State)]`, say): updates stop correcting them, while their
    /// covariance and correlations stay exact for that choice (the Joseph
    /// form with their gain rows zero, as in a Schmidt-Kalman filter). For
    /// states that are not observable yet (PX4 inhibits magnetic and wind
    /// states on the ground, for example).
    pub fn freeze(&mut self, range: std::ops::Range<usize>) {
        // clamped to the state: `0..usize::MAX` walks D indices, not 2⁶⁴
        for i in range.start.min(D)..range.end.min(D) {
            if !self.frozen.contains(&i) {
                self.frozen.push(i);
            }
        }
        self.frozen.sort_unstable();
    }

    /// Lets updates correct the states at `range` again.
    pub fn thaw(&mut self, range: std::ops::Range<usize>) {
        self.frozen.retain(|i| !range.contains(i));
    }

    /// The frozen tangent indices, in order.
    pub fn frozen(&self) -> &[usize] {
        &self.frozen
    }
}

impl<S: State> Estimator for Eskf<S> {
    type State = S;
    fn belief(&self) -> &Belief<S> {
        &self.belief
    }
    fn belief_mut(&mut self) -> &mut Belief<S> {
        &mut self.belief
    }
}

impl<S, P, const D: usize> Predict<P> for Eskf<S>
where
    S: State<Dim = Const<D>>,
    P: Process<State = S>,
{
    fn predict(&mut self, process: &P, u: &P::Input, dt: f64) -> Result<(), Error> {
        linearized_predict(&mut self.belief, process, u, dt)
    }
}

impl<S, P, const D: usize> PredictStep<P> for Eskf<S>
where
    S: State<Dim = Const<D>>,
    P: Process<State = S>,
{
    fn predict_step(&mut self, process: &P, u: &P::Input, dt: f64) -> Result<Step<S>, Error> {
        linearized_predict_step(&mut self.belief, process, u, dt)
    }
}

impl<S, M, const D: usize, const MD: usize> Update<M> for Eskf<S>
where
    S: State<Dim = Const<D>>,
    M: Measurement<S>,
    M::Output: State<Dim = Const<MD>>,
{
    fn update(&mut self, m: &M, z: &M::Output) -> Result<Innovation<M::Output, S>, Error> {
        let before = self.belief.state().clone();
        let report = linearized_update(&mut self.belief, m, z, &self.frozen)?;
        if report.accepted && is_curved::<S>() {
            let delta = report.gain * report.residual;
            // G is near the identity and P finite: the product is finite too
            if flat_fields::<S>() {
                // G is the identity but for J_r(δθ̂) on each rotation's
                // block: P ← G P Gᵀ touches only those rows and columns
                for f in S::FIELDS.iter().filter(|f| matches!(f.kind, FieldKind::Rotation)) {
                    let phi = nalgebra::Vector3::new(delta[f.offset], delta[f.offset + 1], delta[f.offset + 2]);
                    block_congruence(self.belief.covariance_mut_unchecked(), f.offset, &right_jacobian(&phi));
                }
            } else {
                let g = reset_jacobian::<S, D>(&before, &delta);
                let p = congruence(&g, self.belief.covariance());
                let x = self.belief.state().clone();
                self.belief.set_unchecked(x, p);
            }
        }
        Ok(report)
    }
}
