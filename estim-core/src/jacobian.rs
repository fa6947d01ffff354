//! Jacobians in the tangent space, derived by forward-mode automatic
//! differentiation, and central finite differences to check them.
//!
//! `F = ∂[f(x ⊞ δ) ⊟ f(x)]/∂δ` at `δ = 0`, and the same for `h`: the state is
//! lifted to dual numbers carrying `D` derivatives, perturbed by a seeded
//! `δ`, pushed through the model and measured back with `⊟`. The result is
//! exact to rounding, for any model written over [`Real`].
//!
//! # How it is made fast
//!
//! One forward pass carrying all `D` derivatives, on [`Jet`], with the two
//! manifold ends of the pass written down instead of differentiated:
//!
//! - **The dual number.** [`Jet`] is a plain `re + [f64; D]` with every
//!   operation inlined; num-dual's `DualSVec64` wraps its derivatives in an
//!   `Option` and pays a branch, a copy and often a call per operation.
//!   On the 15-DOF strapdown INS of `benches/ins.rs` that alone took the
//!   process Jacobian from about 27k to 10k instructions.
//! - **Seeding** ([`Space::seed`]): `x ⊞ δ` at `δ = 0` is `x` with known
//!   derivatives (the unit vectors for flat fields, `½ q ⊗ (0, e_a)` for a
//!   rotation), so no jet arithmetic is spent on it; a rotation's
//!   `q ⊗ Exp(δ)` in jets was a third of the GPS fix's Jacobian.
//! - **Reading back** ([`Space::tangent_jets`]): `y ⊟ f(x)` where `f(x)` is
//!   the value of `y` needs only `Log`'s derivative at the identity for a
//!   rotation. Together the two took `F` from 10k to 5.9k instructions
//!   and the INS step from 1.40x to about 1.18x the analytic one.
//! - **The value** `f(x)` is the real part of the same pass, not a second
//!   evaluation in `f64`.
//!
//! What was measured and not kept: chunked forward mode (several passes of
//! `K < D` derivatives) was slower for every `K` on both dual types, because
//! each pass repeats the whole model and, with dense derivatives, saves no
//! arithmetic; with num-dual's optional derivatives it saves some but the
//! per-operation overhead, paid once per pass, dominates. Compressing
//! columns by a sparsity pattern (Curtis-Powell-Reid) would need the
//! pattern to hold at every point; a pattern detected once misses
//! dependencies a branch turns on later (a saturation, a clamp), and the
//! INS's 15 columns only compress to 12 colours anyway, its biases'
//! identity rows conflicting with everything.

use crate::model::{Measurement, Process};
use crate::scalar::{Jet, Real};
use crate::space::{Manifold, Space, With};
use nalgebra::{SMatrix, SVector};

/// A map between spaces written once over any scalar: what the Jacobian
/// machinery differentiates (a process with its input and step fixed, or a
/// measurement).
trait TangentMap<S: Space, O: Space> {
    /// The map over scalar `T`.
    fn eval<T: Real>(&self, x: &S::With<T>) -> O::With<T>;
}

/// A process at a fixed input and step.
struct ProcessMap<'a, P: Process> {
    process: &'a P,
    u: &'a P::Input,
    dt: f64,
}

impl<P: Process> TangentMap<P::State, P::State> for ProcessMap<'_, P> {
    #[inline(always)]
    fn eval<T: Real>(&self, x: &With<P::State, T>) -> With<P::State, T> {
        self.process.predict::<T>(x, self.u, self.dt)
    }
}

/// A measurement model.
struct MeasurementMap<'a, M>(&'a M);

impl<S: Space<Scalar = f64, With<f64> = S>, M: Measurement<S>> TangentMap<S, M::Output> for MeasurementMap<'_, M> {
    #[inline(always)]
    fn eval<T: Real>(&self, x: &With<S, T>) -> With<M::Output, T> {
        self.0.measure::<T>(x)
    }
}

/// `g(x)` and `∂[g(x ⊞ δ) ⊟ g(x)]/∂δ` in one forward pass carrying all `D`
/// derivatives: seeded without jet arithmetic ([`Space::seed`]), read back
/// the same way ([`Space::tangent_jets`]), the value `g(x)` the real part of
/// the pass.
#[inline(always)]
fn single_pass<S, O, G, const D: usize, const MD: usize>(g: &G, x: &S) -> (O, SMatrix<f64, MD, D>)
where
    S: Manifold<D>,
    O: Manifold<MD>,
    G: TangentMap<S, O>,
{
    let yd = g.eval::<Jet<D>>(&x.seed::<D>(0));
    let gx: O = yd.lift::<f64>();
    let y = O::tangent_jets(&yd, &gx);
    (gx, SMatrix::<f64, MD, D>::from_fn(|i, k| y[i].eps[k]))
}

/// `f(x)` and its derived tangent-space Jacobian `F`.
pub fn derive_process<P, const D: usize>(
    process: &P,
    x: &P::State,
    u: &P::Input,
    dt: f64,
) -> (P::State, SMatrix<f64, D, D>)
where
    P: Process,
    P::State: Manifold<D>,
{
    single_pass::<_, _, _, D, D>(&ProcessMap { process, u, dt }, x)
}

/// `h(x)` and its derived tangent-space Jacobian `H`.
pub fn derive_measurement<S, M, const D: usize, const MD: usize>(sensor: &M, x: &S) -> (M::Output, SMatrix<f64, MD, D>)
where
    S: Manifold<D>,
    M: Measurement<S>,
    M::Output: Manifold<MD>,
{
    single_pass::<_, _, _, D, MD>(&MeasurementMap(sensor), x)
}

/// `f(x)` and `F`: the model's analytic Jacobian when it supplies one, the
/// derived one otherwise.
#[inline]
pub fn process_jacobian<P, const D: usize>(
    process: &P,
    x: &P::State,
    u: &P::Input,
    dt: f64,
) -> (P::State, SMatrix<f64, D, D>)
where
    P: Process,
    P::State: Manifold<D>,
{
    match process.jacobian(x, u, dt) {
        Some(f) => (process.predict::<f64>(x, u, dt), f),
        None => derive_process(process, x, u, dt),
    }
}

/// `h(x)` and `H`: analytic when supplied, derived otherwise.
#[inline]
pub fn measurement_jacobian<S, M, const D: usize, const MD: usize>(
    sensor: &M,
    x: &S,
) -> (M::Output, SMatrix<f64, MD, D>)
where
    S: Manifold<D>,
    M: Measurement<S>,
    M::Output: Manifold<MD>,
{
    match sensor.jacobian(x) {
        Some(h) => (sensor.measure::<f64>(x), h),
        None => derive_measurement(sensor, x),
    }
}

/// Central finite differences of `g(x ⊞ δ) ⊟ g(x)` with step `step`: the
/// independent check the tests hold derived and analytic Jacobians to.
pub fn central_difference<S, O, G, const D: usize, const MD: usize>(x: &S, step: f64, g: G) -> SMatrix<f64, MD, D>
where
    S: Manifold<D>,
    O: Manifold<MD>,
    G: Fn(&S) -> O,
{
    let gx = g(x);
    let mut j = SMatrix::<f64, MD, D>::zeros();
    for k in 0..D {
        let mut d = SVector::<f64, D>::zeros();
        d[k] = step;
        let plus = g(&x.oplus(&d)).ominus(&gx);
        let minus = g(&x.oplus(&(-d))).ominus(&gx);
        j.set_column(k, &((plus - minus) / (2.0 * step)));
    }
    j
}

/// A process model with its analytic Jacobian hidden, so that filters derive
/// it: to compare derived against analytic on the same model.
#[derive(Clone, Debug)]
pub struct Derived<M>(pub M);

impl<P: Process> Process for Derived<P> {
    type State = P::State;
    type Input = P::Input;
    #[inline(always)]
    fn predict<T: Real>(
        &self,
        x: &<P::State as Space>::With<T>,
        u: &P::Input,
        dt: f64,
    ) -> <P::State as Space>::With<T> {
        self.0.predict::<T>(x, u, dt)
    }
    fn noise(&self, x: &P::State, u: &P::Input, dt: f64) -> crate::Cov<P::State> {
        self.0.noise(x, u, dt)
    }
    fn check_input(&self, u: &P::Input, dt: f64) -> Result<(), crate::Error> {
        self.0.check_input(u, dt)
    }
}

impl<S, M> Measurement<S> for Derived<M>
where
    S: Space<Scalar = f64, With<f64> = S>,
    M: Measurement<S>,
{
    type Output = M::Output;
    #[inline(always)]
    fn measure<T: Real>(&self, x: &<S as Space>::With<T>) -> <M::Output as Space>::With<T> {
        self.0.measure::<T>(x)
    }
    fn noise(&self, x: &S) -> crate::Cov<M::Output> {
        self.0.noise(x)
    }
    fn gate(&self) -> crate::Gate {
        self.0.gate()
    }
}

/// A model's Jacobian at one point three ways: derived by autodiff, the
/// model's analytic one (when it supplies one), and central differences. For
/// a model's own tests: the derived and analytic ones agree to rounding, both
/// agree with the numeric one to its truncation error.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ThreeWay<const R: usize, const C: usize> {
    /// By forward-mode autodiff.
    pub derived: SMatrix<f64, R, C>,
    /// From the model's `jacobian()`, if it has one.
    pub analytic: Option<SMatrix<f64, R, C>>,
    /// By central differences.
    pub numeric: SMatrix<f64, R, C>,
}

/// [`ThreeWay`] of process `P` at `x`, finite differences with step `step`.
///
/// ```
/// use estim_core::jacobian::three_way_process;
/// use estim_core::{LinearModel, NO_INPUT};
/// use nalgebra::{Matrix2, Vector2};
///
/// let f = Matrix2::new(1.0, 0.1, 0.0, 1.0);
/// let m = LinearModel::without_control(f, Matrix2::identity()).unwrap();
/// let j = three_way_process(&m, &Vector2::new(1.0, 2.0), &NO_INPUT, 0.1, 1e-6);
/// assert!((j.derived - f).norm() < 1e-12 && (j.numeric - f).norm() < 1e-6);
/// assert_eq!(j.analytic, Some(f));
/// ```
pub fn three_way_process<P, const D: usize>(
    process: &P,
    x: &P::State,
    u: &P::Input,
    dt: f64,
    step: f64,
) -> ThreeWay<D, D>
where
    P: Process,
    P::State: Manifold<D>,
{
    ThreeWay {
        derived: derive_process(process, x, u, dt).1,
        analytic: process.jacobian(x, u, dt),
        numeric: central_difference(x, step, |s| process.predict::<f64>(s, u, dt)),
    }
}

/// [`ThreeWay`] of measurement `M` at `x`, finite differences with step `step`.
pub fn three_way_measurement<S, M, const D: usize, const MD: usize>(sensor: &M, x: &S, step: f64) -> ThreeWay<MD, D>
where
    S: Manifold<D>,
    M: Measurement<S>,
    M::Output: Manifold<MD>,
{
    ThreeWay {
        derived: derive_measurement(sensor, x).1,
        analytic: sensor.jacobian(x),
        numeric: central_difference(x, step, |s| sensor.measure::<f64>(s)),
    }
}
