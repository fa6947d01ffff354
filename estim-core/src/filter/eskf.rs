//! The error-state Kalman filter.

use crate::error::Error;
use crate::filter::ekf::{linearized_predict, linearized_predict_step, linearized_update};
use crate::filter::{Belief, Estimator, Predict, Update, congruence};
use crate::innovation::Innovation;
use crate::model::{Measurement, Process};
use crate::scalar::Jet;
use crate::smoother::{PredictStep, Step};
use crate::space::{Cov, FieldKind, Manifold, Space, Tangent, is_curved, right_jacobian};
use nalgebra::{Const, SMatrix, SVector};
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
#[serde(bound(
    serialize = "S: Serialize, Cov<S>: Serialize",
    deserialize = "S: Deserialize<'de>, Cov<S>: Deserialize<'de>"
))]
pub struct Eskf<S: Space> {
    belief: Belief<S>,
    /// Tangent indices the updates leave alone (see [`Eskf::freeze`]).
    #[serde(default)]
    frozen: Vec<usize>,
}

impl<S: Space<Scalar = f64, Dim = Const<D>, With<f64> = S>, const D: usize> Eskf<S> {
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
        for i in range.filter(|i| *i < D) {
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

estimator_over_belief!(Eskf);

impl<S, P, const D: usize> Predict<P> for Eskf<S>
where
    S: Space<Scalar = f64, Dim = Const<D>, With<f64> = S>,
    P: Process<State = S>,
{
    fn predict(&mut self, process: &P, u: &P::Input, dt: f64) -> Result<(), Error> {
        linearized_predict(&mut self.belief, process, u, dt)
    }
}

impl<S, P, const D: usize> PredictStep<P> for Eskf<S>
where
    S: Space<Scalar = f64, Dim = Const<D>, With<f64> = S>,
    P: Process<State = S>,
{
    fn predict_step(&mut self, process: &P, u: &P::Input, dt: f64) -> Result<Step<S>, Error> {
        linearized_predict_step(&mut self.belief, process, u, dt)
    }
}

impl<S, M, const D: usize, const MD: usize> Update<M> for Eskf<S>
where
    S: Space<Scalar = f64, Dim = Const<D>, With<f64> = S>,
    M: Measurement<S>,
    M::Output: Space<Dim = Const<MD>>,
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
                    block_congruence(&mut self.belief.p, f.offset, &right_jacobian(&phi));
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

/// The ESKF reset Jacobian `G = ∂[(x ⊞ δ) ⊟ (x ⊞ δ̂)]/∂δ` at `δ = δ̂`: the
/// map from the error about `x` to the error about the new nominal state
/// `x ⊞ δ̂`, derived by forward-mode autodiff through `⊞` and `⊟`.
///
/// After an injection, `P ← G P Gᵀ` keeps the covariance describing the
/// error at the state it is attached to. Smoothers apply it too when they
/// move an estimate.
///
/// ```
/// use estim_core::filter::reset_jacobian;
/// use nalgebra::{UnitQuaternion, Vector3, Matrix3};
///
/// let q = UnitQuaternion::from_euler_angles(0.3, -0.1, 0.7);
/// let g = reset_jacobian(&q, &Vector3::new(0.0, 0.0, 0.2));
/// // a rotation about z leaves the z error alone and turns x, y by half of it
/// // (to first order, Solà 2017 eq. 287: G = I - [½ δθ]×)
/// let first_order = Matrix3::new(1.0, 0.1, 0.0, -0.1, 1.0, 0.0, 0.0, 0.0, 1.0);
/// assert!((g - first_order).amax() < 0.01);
/// ```
pub fn reset_jacobian<S: Manifold<D>, const D: usize>(x: &S, delta: &Tangent<S>) -> SMatrix<f64, D, D> {
    // field by field when every field is one of the core's spaces: the
    // identity on flat fields and angles, the right Jacobian `J_r(δθ̂)` on
    // rotations (right perturbation). The same matrix the derivation below
    // gives (tests/jacobians in estim-attitude hold the two together), in a
    // few dozen operations instead of a dual pass over the whole state.
    if flat_fields::<S>() {
        let mut g = SMatrix::<f64, D, D>::identity();
        for f in S::FIELDS.iter().filter(|f| matches!(f.kind, FieldKind::Rotation)) {
            let phi = nalgebra::Vector3::new(delta[f.offset], delta[f.offset + 1], delta[f.offset + 2]);
            g.fixed_view_mut::<3, 3>(f.offset, f.offset).copy_from(&right_jacobian(&phi));
        }
        return g;
    }
    derived_reset_jacobian(x, delta)
}

/// Whether every field of `S` is one of the core's spaces (none nested), so
/// that the reset Jacobian is known field by field.
fn flat_fields<S: Space>() -> bool {
    S::FIELDS.iter().all(|f| !matches!(f.kind, FieldKind::Nested))
}

/// `P ← G P Gᵀ` in place, for `G` the identity but for the block `b` at
/// rows and columns `at..at + B`: only those rows and columns change
/// (`B` rows of `D` products of `B` terms, instead of a `D×D` congruence),
/// and the result is exactly symmetric (the block by [`congruence`], the
/// rest mirrored).
fn block_congruence<const D: usize, const B: usize>(p: &mut SMatrix<f64, D, D>, at: usize, b: &SMatrix<f64, B, B>) {
    if at + B > D {
        return;
    }
    let corner = congruence(b, &p.fixed_view::<B, B>(at, at).into_owned());
    // the block's rows outside the block: b times P's rows at..at + B
    for j in (0..D).filter(|j| !(at..at + B).contains(j)) {
        let old = p.fixed_view::<B, 1>(at, j).into_owned();
        let new = b * old;
        for a in 0..B {
            p[(at + a, j)] = new[a];
            p[(j, at + a)] = new[a];
        }
    }
    p.fixed_view_mut::<B, B>(at, at).copy_from(&corner);
}

/// [`reset_jacobian`] by a dual pass through `⊞` and `⊟`: for any state,
/// nested ones included.
pub fn derived_reset_jacobian<S: Manifold<D>, const D: usize>(x: &S, delta: &Tangent<S>) -> SMatrix<f64, D, D> {
    let moved = x.oplus(delta);
    let seeded = SVector::<Jet<D>, D>::from_fn(|i, _| Jet::variable(delta[i], i));
    dual_rows(&x.lift::<Jet<D>>().oplus(&seeded).ominus(&moved.lift::<Jet<D>>()))
}

/// The derivative parts of a dual tangent vector, as the rows of a matrix.
pub(crate) fn dual_rows<const R: usize, const D: usize>(v: &SVector<Jet<D>, R>) -> SMatrix<f64, R, D> {
    SMatrix::<f64, R, D>::from_fn(|i, k| v[i].eps[k])
}
