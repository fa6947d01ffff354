//! Jacobians in the tangent space, derived by forward-mode automatic
//! differentiation, and central finite differences to check them.
//!
//! `F = ∂[f(x ⊞ δ) ⊟ f(x)]/∂δ` at `δ = 0`, and the same for `h`: the state is
//! lifted to dual numbers carrying `D` derivatives, perturbed by a seeded
//! `δ`, pushed through the model and measured back with `⊟`. The result is
//! exact to rounding, for any model written over [`Real`].
//!
//! # How a derived Jacobian is computed
//!
//! One forward pass on [`Jet`], one derivative slot per tangent direction
//! (or fewer when the Jacobian packs, below), with the two manifold ends of
//! the pass written down instead of differentiated:
//!
//! - **Seeding** ([`Space::seed`]): `x ⊞ δ` at `δ = 0` is `x` with known
//!   derivatives (the unit vectors for flat fields, `½ q ⊗ (0, e_a)` for a
//!   rotation), so no jet arithmetic is spent on it.
//! - **Reading back** ([`Space::tangent_jets`]): `y ⊟ f(x)` where `f(x)` is
//!   the value of `y` needs only `Log`'s derivative at the identity for a
//!   rotation; flat outputs keep their derivatives as they are.
//! - **The value** `f(x)` is the real part of the jet pass, not a separate
//!   evaluation in `f64` (the tracer pass, when there is one, is the other
//!   evaluation: the model runs twice, so it must be a function of its
//!   arguments, see [`Process`]).
//! - **Packing** (from 9 tangent directions on): a first pass on
//!   [`Tracer`]s (an `f64` with a bit mask of the directions it depends
//!   on, taking the same branches as the jets) gives the Jacobian's
//!   pattern *at this point*; columns that share no row are coloured
//!   alike (Curtis, Powell and Reid 1974) and one jet slot carries each
//!   colour, so the pass runs on `Jet<4 | 8 | 12 | 16>` instead of
//!   `Jet<D>` (the 23-state INS's `F` packs into 11 colours, a GPS
//!   velocity fix's `H` into 1). Every entry is its slot's one structurally
//!   non-zero term, so the numbers are the full pass's bit for bit
//!   (tests). Because the pattern is traced on every call, a branch
//!   that changes it (a saturation, a switch) is followed; the
//!   colourings are kept per thread by pattern, so a step pays a hash
//!   and a comparison, not the colouring. A derivative that comes out
//!   non-finite sends the step to the full pass, so such models give
//!   what they gave before packing; so do dense Jacobians and states
//!   above 64 directions (the masks are `u64`).
//!
//! # Cost
//!
//! Every operation of the model costs its `f64` counterpart plus `O(W)`
//! multiply-adds on a jet of width `W`: `W = D` for the full pass, the
//! number of colours rounded up to 4, 8, 12 or 16 for a packed one, so a
//! sparse Jacobian costs about its colours' worth of derivatives, not its
//! columns'. Packing adds the tracer pass, about one `f64` evaluation of
//! the model. Timings against the analytic Jacobians, and the variants
//! that were measured and rejected, are in `docs/performance.md`.

use crate::model::{Measurement, Process};
use crate::scalar::{Derivatives, Jet, Real, Tracer};
use crate::space::{FieldKind, Slots, Space, State, Tangent, With, right_jacobian};
use nalgebra::{Const, SMatrix, SVector};
use std::cell::RefCell;
use std::rc::Rc;

mod check;
pub use check::{check_measurement_jacobian, check_process_jacobian};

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

impl<S: State, M: Measurement<S>> TangentMap<S, M::Output> for MeasurementMap<'_, M> {
    #[inline(always)]
    fn eval<T: Real>(&self, x: &With<S, T>) -> With<M::Output, T> {
        self.0.measure::<T>(x)
    }
}

/// `g(x)` and `∂[g(x ⊞ δ) ⊟ g(x)]/∂δ`: packed into fewer derivatives
/// when the Jacobian is sparse enough to pay for it ([`packed_pass`]),
/// otherwise one pass carrying all `D` ([`full_pass`]). Both give the same
/// numbers: a packed entry is the one non-zero term of its slot's sum.
#[inline(always)]
fn single_pass<S, O, G, const D: usize, const MD: usize>(g: &G, x: &S) -> (O, SMatrix<f64, MD, D>)
where
    S: State<Dim = Const<D>>,
    O: State<Dim = Const<MD>>,
    G: TangentMap<S, O>,
{
    let (gx, jacobian, _) = patterned_pass::<S, O, G, D, MD>(g, x);
    (gx, jacobian)
}

/// [`single_pass`], with the pattern the Jacobian was packed by when it
/// was (a superset of its non-zeros, every entry outside it exactly zero):
/// the congruence `F P Fᵀ` skips by it instead of scanning `F` again.
#[inline(always)]
fn patterned_pass<S, O, G, const D: usize, const MD: usize>(g: &G, x: &S) -> (O, SMatrix<f64, MD, D>, Option<[u64; MD]>)
where
    S: State<Dim = Const<D>>,
    O: State<Dim = Const<MD>>,
    G: TangentMap<S, O>,
{
    if (PACK_FROM..=64).contains(&D) && MD <= 64 {
        let rows = trace::<S, O, G, D, MD>(g, x);
        let packing = Packing::of(&rows, D);
        // the Jacobian is written in place: returned through the passes it
        // was copied at each (a 23-state F is 4 kB)
        let mut jacobian = crate::linalg::zeroed::<MD, D>();
        let packed = match packing.width {
            4 => packed_pass::<S, O, G, D, MD, 4>(g, x, &packing, &mut jacobian),
            8 => packed_pass::<S, O, G, D, MD, 8>(g, x, &packing, &mut jacobian),
            12 => packed_pass::<S, O, G, D, MD, 12>(g, x, &packing, &mut jacobian),
            16 => packed_pass::<S, O, G, D, MD, 16>(g, x, &packing, &mut jacobian),
            _ => None,
        };
        if let Some(gx) = packed {
            return (gx, jacobian, Some(rows));
        }
    }
    let (gx, jacobian) = full_pass::<S, O, G, D, MD>(g, x);
    (gx, jacobian, None)
}

/// From this many tangent directions on, derived Jacobians trace their
/// pattern and pack it. Below, the tracer pass costs about what packing
/// saves.
const PACK_FROM: usize = 9;

/// The jet widths a packing may use (each is one more instance of the
/// model's code): the smallest that holds the colours, when it is below
/// `D`.
const WIDTHS: [usize; 4] = [4, 8, 12, 16];

/// `g(x)` and the tangent-space derivatives of `g(x ⊞ δ) ⊟ g(x)` over dual
/// number `J`, `x` seeded by `slots`: the one pass every Jacobian here runs
/// (on jets, packed or not, and on tracers).
#[inline(always)]
fn pass<S, O, G, J: Derivatives, const D: usize, const MD: usize>(g: &G, x: &S, slots: Slots<'_>) -> (O, SVector<J, MD>)
where
    S: State<Dim = Const<D>>,
    O: State<Dim = Const<MD>>,
    G: TangentMap<S, O>,
{
    let y = g.eval::<J>(&x.seed::<J>(slots, 0));
    let gx: O = y.lift::<f64>();
    let tangent = O::tangent_jets::<J>(&y, &gx);
    (gx, tangent)
}

/// One forward pass carrying all `D` derivatives: seeded without jet
/// arithmetic ([`Space::seed`]), read back the same way
/// ([`Space::tangent_jets`]), the value `g(x)` the real part of the pass.
#[inline(always)]
fn full_pass<S, O, G, const D: usize, const MD: usize>(g: &G, x: &S) -> (O, SMatrix<f64, MD, D>)
where
    S: State<Dim = Const<D>>,
    O: State<Dim = Const<MD>>,
    G: TangentMap<S, O>,
{
    let (gx, y) = pass::<S, O, G, Jet<D>, D, MD>(g, x, Slots::Identity);
    (gx, SMatrix::<f64, MD, D>::from_fn(|i, k| y[i].eps[k]))
}

/// The sparsity pattern of `g`'s Jacobian at `x`, bit `k` of row `i` set
/// when output direction `i` may depend on input direction `k`: one pass on
/// [`Tracer`]s, which take the same branches as the jets (same real parts).
#[inline(always)]
fn trace<S, O, G, const D: usize, const MD: usize>(g: &G, x: &S) -> [u64; MD]
where
    S: State<Dim = Const<D>>,
    O: State<Dim = Const<MD>>,
    G: TangentMap<S, O>,
{
    let (_, rows) = pass::<S, O, G, Tracer, D, MD>(g, x, Slots::Identity);
    // directions 0..D only (a space's own `seed` could set more): the
    // packing and the covariance product index columns by these bits
    let directions = u64::MAX >> (64 - D);
    std::array::from_fn(|i| rows[i].dependencies() & directions)
}

/// A colouring of a Jacobian's columns (Curtis, Powell and Reid, "On the
/// estimation of sparse Jacobian matrices", 1974): columns that share no
/// row get one colour, so one derivative slot carries them all, and each
/// entry is read back from its column's slot, where it is the only
/// non-zero term. Greedy, in column order; a column with no rows gets no
/// slot (it is zero).
///
/// A packing is a function of the pattern alone, and a model's pattern
/// seldom changes from one step to the next, so the packings are kept per
/// thread, by pattern ([`Packing::of`]): finding one costs a hash and a
/// comparison of the pattern instead of the colouring's `O(R C)` bit
/// loops.
struct Packing {
    /// the pattern it was made for, and its number of columns
    rows: Vec<u64>,
    columns: usize,
    /// the slot of each column, [`Slots::NONE`] for a zero column
    slot: Vec<u8>,
    /// the jet width to run, 0 for none (the full pass)
    width: usize,
    /// the entries to read back: (index in the column-major Jacobian,
    /// row, slot)
    reads: Vec<(u16, u8, u8)>,
}

/// Packings kept per thread, direct-mapped by a hash of the pattern.
const CACHED: usize = 32;

thread_local! {
    static PACKINGS: RefCell<[Option<Rc<Packing>>; CACHED]> = const { RefCell::new([const { None }; CACHED]) };
}

impl Packing {
    /// The packing of pattern `rows` of a Jacobian with `columns` columns,
    /// from this thread's cache or made and kept there.
    fn of(rows: &[u64], columns: usize) -> Rc<Self> {
        let mut h = (columns as u64) << 32 | rows.len() as u64;
        for &r in rows {
            h = (h ^ r).wrapping_mul(0x9e37_79b9_7f4a_7c15).rotate_left(29);
        }
        let index = (h.wrapping_mul(0x9e37_79b9_7f4a_7c15) >> 59) as usize % CACHED;
        let hit = PACKINGS
            .with_borrow(|cache| cache[index].as_ref().filter(|p| p.columns == columns && p.rows == rows).cloned());
        hit.unwrap_or_else(|| {
            let packing = Rc::new(Self::new(rows, columns));
            PACKINGS.with_borrow_mut(|cache| cache[index] = Some(packing.clone()));
            packing
        })
    }

    fn new(rows: &[u64], columns: usize) -> Self {
        // transpose: the rows of each column
        let mut by_column = vec![0u64; columns];
        for (i, &row) in rows.iter().enumerate() {
            for (k, column) in by_column.iter_mut().enumerate() {
                *column |= (row >> k & 1) << i;
            }
        }
        let mut slot = vec![Slots::NONE; columns];
        // the rows each colour already covers
        let mut covered: Vec<u64> = Vec::new();
        for (k, &column) in by_column.iter().enumerate() {
            if column == 0 {
                continue;
            }
            let c = match covered.iter().position(|rows| rows & column == 0) {
                Some(c) => c,
                None => {
                    covered.push(0);
                    covered.len() - 1
                }
            };
            covered[c] |= column;
            slot[k] = c as u8;
        }
        let width = WIDTHS.into_iter().find(|w| covered.len() <= *w && *w < columns).unwrap_or(0);
        let mut reads = Vec::new();
        for (k, &column) in by_column.iter().enumerate() {
            for i in 0..rows.len() {
                if column >> i & 1 == 1 {
                    reads.push(((k * rows.len() + i) as u16, i as u8, slot[k]));
                }
            }
        }
        Self { rows: rows.to_vec(), columns, slot, width, reads }
    }
}

/// The Jacobian from one pass of `J`-slot jets seeded by `packing`, read
/// back at the pattern's entries into `jacobian` (zeros on entry). `None` when a derivative is not finite,
/// so that the full pass decides what such a model gives (a non-finite
/// term can reach a slot's other columns, which the full pass keeps apart).
#[inline(never)]
fn packed_pass<S, O, G, const D: usize, const MD: usize, const J: usize>(
    g: &G,
    x: &S,
    packing: &Packing,
    jacobian: &mut SMatrix<f64, MD, D>,
) -> Option<O>
where
    S: State<Dim = Const<D>>,
    O: State<Dim = Const<MD>>,
    G: TangentMap<S, O>,
{
    let (gx, y) = pass::<S, O, G, Jet<J>, D, MD>(g, x, Slots::Map(&packing.slot));
    if !(0..MD).all(|i| y[i].eps.iter().all(|e| e.is_finite())) {
        return None;
    }
    let entries = jacobian.as_mut_slice();
    for &(entry, i, slot) in &packing.reads {
        entries[usize::from(entry)] = y[usize::from(i)].eps[usize::from(slot)];
    }
    Some(gx)
}

/// The map `δ ↦ (at ⊞ δ) ⊟ to` of a space's own `⊞` and `⊟`, from the
/// tangent at `at` to the tangent at `to`: its Jacobian re-expresses an
/// error about one point as an error about another (the reset and
/// transport Jacobians below), through the same pass as a model's.
struct Chart<'a, S> {
    at: &'a S,
    to: &'a S,
}

impl<S: State<Dim = Const<D>>, const D: usize> TangentMap<SVector<f64, D>, SVector<f64, D>> for Chart<'_, S> {
    #[inline(always)]
    fn eval<T: Real>(&self, d: &SVector<T, D>) -> SVector<T, D> {
        self.at.lift::<T>().oplus(d).ominus(&self.to.lift::<T>())
    }
}

/// `∂[(at ⊞ δ) ⊟ to]/∂δ` at `δ = from`, by one full forward pass.
fn chart_jacobian<S: State<Dim = Const<D>>, const D: usize>(
    at: &S,
    from: &SVector<f64, D>,
    to: &S,
) -> SMatrix<f64, D, D> {
    full_pass::<SVector<f64, D>, SVector<f64, D>, _, D, D>(&Chart { at, to }, from).1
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
/// use estim_core::jacobian::reset_jacobian;
/// use nalgebra::{UnitQuaternion, Vector3, Matrix3};
///
/// let q = UnitQuaternion::from_euler_angles(0.3, -0.1, 0.7);
/// let g = reset_jacobian(&q, &Vector3::new(0.0, 0.0, 0.2));
/// // a rotation about z leaves the z error alone and turns x, y by half of it
/// // (to first order, Solà 2017 eq. 287: G = I - [½ δθ]×)
/// let first_order = Matrix3::new(1.0, 0.1, 0.0, -0.1, 1.0, 0.0, 0.0, 0.0, 1.0);
/// assert!((g - first_order).amax() < 0.01);
/// ```
pub fn reset_jacobian<S: State<Dim = Const<D>>, const D: usize>(x: &S, delta: &Tangent<S>) -> SMatrix<f64, D, D> {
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
pub(crate) fn flat_fields<S: Space>() -> bool {
    S::FIELDS.iter().all(|f| !matches!(f.kind, FieldKind::Nested))
}

/// [`reset_jacobian`] by a dual pass through `⊞` and `⊟`: for any state,
/// nested ones included.
pub fn derived_reset_jacobian<S: State<Dim = Const<D>>, const D: usize>(
    x: &S,
    delta: &Tangent<S>,
) -> SMatrix<f64, D, D> {
    chart_jacobian(x, delta, &x.oplus(delta))
}

/// `J = ∂[(a ⊞ e) ⊟ b]/∂e` at `e = 0`: carries an error about `a` into the
/// tangent space at `b`, to first order (`P_b = J P_a Jᵀ`). The identity on
/// flat spaces; derived by autodiff through `⊞` and `⊟`.
///
/// ```
/// use estim_core::jacobian::transport_jacobian;
/// use nalgebra::{Matrix2, Vector2};
/// assert_eq!(transport_jacobian(&Vector2::new(1.0, 2.0), &Vector2::new(0.0, 5.0)), Matrix2::identity());
/// ```
pub fn transport_jacobian<S: State<Dim = Const<D>>, const D: usize>(a: &S, b: &S) -> SMatrix<f64, D, D> {
    chart_jacobian(a, &SVector::zeros(), b)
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
    P::State: State<Dim = Const<D>>,
{
    single_pass::<_, _, _, D, D>(&ProcessMap { process, u, dt }, x)
}

/// `h(x)` and its derived tangent-space Jacobian `H`.
pub fn derive_measurement<S, M, const D: usize, const MD: usize>(sensor: &M, x: &S) -> (M::Output, SMatrix<f64, MD, D>)
where
    S: State<Dim = Const<D>>,
    M: Measurement<S>,
    M::Output: State<Dim = Const<MD>>,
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
    P::State: State<Dim = Const<D>>,
{
    match process.jacobian(x, u, dt) {
        Some(f) => (process.predict::<f64>(x, u, dt), f),
        None => {
            let (fx, f, _) = derived_process_jacobian::<P, D>(process, x, u, dt);
            (fx, f)
        }
    }
}

/// `f(x)`, its derived `F` and the pattern of a packed derived `F` (bit `k`
/// of row `i`: `F[i, k]` may be non-zero; every other entry is exactly
/// zero; `None` for an unpacked one), the model's own Jacobian not asked
/// for.
#[inline]
pub(crate) fn derived_process_jacobian<P, const D: usize>(
    process: &P,
    x: &P::State,
    u: &P::Input,
    dt: f64,
) -> (P::State, SMatrix<f64, D, D>, Option<[u64; D]>)
where
    P: Process,
    P::State: State<Dim = Const<D>>,
{
    patterned_pass::<_, _, _, D, D>(&ProcessMap { process, u, dt }, x)
}

/// `h(x)` and `H`: analytic when supplied, derived otherwise.
#[inline]
pub fn measurement_jacobian<S, M, const D: usize, const MD: usize>(
    sensor: &M,
    x: &S,
) -> (M::Output, SMatrix<f64, MD, D>)
where
    S: State<Dim = Const<D>>,
    M: Measurement<S>,
    M::Output: State<Dim = Const<MD>>,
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
    S: State<Dim = Const<D>>,
    O: State<Dim = Const<MD>>,
    G: Fn(&S) -> O,
{
    let gx = g(x);
    let mut j = crate::linalg::zeroed::<MD, D>();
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
    S: State,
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
    P::State: State<Dim = Const<D>>,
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
    S: State<Dim = Const<D>>,
    M: Measurement<S>,
    M::Output: State<Dim = Const<MD>>,
{
    ThreeWay {
        derived: derive_measurement(sensor, x).1,
        analytic: sensor.jacobian(x),
        numeric: central_difference(x, step, |s| sensor.measure::<f64>(s)),
    }
}
