//! State and measurement spaces: the manifold contract every filter works on.
//!
//! A space has a tangent dimension `D` and two operations,
//! `x ⊞ δ` ([`Space::oplus`]) and `y ⊟ x` ([`Space::ominus`]), with
//! `x ⊞ (y ⊟ x) = y`. Plain vectors add and subtract; wrapped angles (SO(2))
//! wrap the result; unit quaternions (SO(3)) compose with the exponential of
//! a rotation vector, so a rotation carries 3 degrees of freedom and its
//! covariance is 3 x 3, never 4 x 4. Products of these are what
//! `#[derive(State)]` builds from a struct.
//!
//! The dimension lives in the type [`Space::Dim`] (`nalgebra::Const<D>`),
//! so models never write it: [`Tangent`], [`Cov`] and [`Jacobian`] resolve to
//! the right `SVector` / `SMatrix` for any concrete space.

mod angle;
mod joint;
mod rotation;
mod vector;

pub use angle::{Angle, wrap_angle};
pub use joint::Joint;
#[cfg(feature = "growing")]
pub(crate) use joint::Sum;
pub use rotation::{exp_rotation, log_rotation, right_jacobian};

use crate::error::Error;
use crate::linalg::{check_covariance, ud_product, ud_valid};
use crate::scalar::{Derivatives, Real};
use nalgebra::{Const, SMatrix, SVector};
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::fmt::Debug;

/// A tangent dimension, as a type. Implemented for `nalgebra::Const<N>`.
///
/// Its associated types map the dimension to the matrices of that size, which
/// is what lets [`Cov`] and [`Jacobian`] name `SMatrix<f64, M, N>` without
/// the user ever writing `M` or `N`.
pub trait Dimension: 'static {
    /// The number of degrees of freedom.
    const DIM: usize;
    /// A tangent vector over scalar `U`.
    type Vector<U: Real>: Clone + Copy + Debug + PartialEq;
    /// A matrix with `R` rows and this many columns.
    type Rows<const R: usize>: Clone + Copy + Debug + PartialEq + Serialize + DeserializeOwned;
    /// A matrix from dimension `C` into this one (this many rows, `C::DIM` columns).
    type Over<C: Dimension>: Clone + Copy + Debug + PartialEq + Serialize + DeserializeOwned;
    /// A square matrix of this size (a covariance, a Jacobian onto itself).
    type Square: Clone + Copy + Debug + PartialEq + Serialize + DeserializeOwned;

    /// `diag(v)`.
    fn diagonal(v: &Self::Vector<f64>) -> Self::Square;
    /// The element-wise square of `v`.
    fn square_elements(v: &Self::Vector<f64>) -> Self::Vector<f64>;
    /// The square root of the diagonal of `m` (negative entries read as 0).
    fn sqrt_diagonal(m: &Self::Square) -> Self::Vector<f64>;
    /// The tangent vector `δ = 0` over dual numbers with component `i`
    /// seeded as direction `first + i` ([`Slots`]).
    fn seeded<J: Derivatives>(slots: Slots<'_>, first: usize) -> Self::Vector<J>;
    /// [`check_covariance`] at this size: that `m` is a covariance (positive
    /// definite, or semi-definite with `semi`).
    ///
    /// # Errors
    ///
    /// As [`check_covariance`], naming `what`.
    fn check_covariance(what: &'static str, m: &Self::Square, semi: bool) -> Result<(), Error>;
    /// Whether `ud`, U-D factors as [`UdEkf`](crate::UdEkf) keeps them
    /// (`U` above the diagonal, `D ≥ 0` on it, zeros below, a zero column
    /// above a zero `D`, all finite), multiplies to `p` (each entry of
    /// `U D Uᵀ` within `1e-12 √(p_ii p_jj)` of `p`'s).
    ///
    /// # Errors
    ///
    /// [`Error::InvalidParameter`] naming `what` when `ud` is not such
    /// factors.
    fn ud_factors_of(what: &'static str, ud: &Self::Square, p: &Self::Square) -> Result<bool, Error>;
}

impl<const N: usize> Dimension for Const<N> {
    const DIM: usize = N;
    type Vector<U: Real> = SVector<U, N>;
    type Rows<const R: usize> = SMatrix<f64, R, N>;
    type Over<C: Dimension> = C::Rows<N>;
    type Square = SMatrix<f64, N, N>;

    fn diagonal(v: &SVector<f64, N>) -> SMatrix<f64, N, N> {
        SMatrix::<f64, N, N>::from_diagonal(v)
    }
    fn square_elements(v: &SVector<f64, N>) -> SVector<f64, N> {
        v.component_mul(v)
    }
    fn sqrt_diagonal(m: &SMatrix<f64, N, N>) -> SVector<f64, N> {
        m.diagonal().map(|v| v.max(0.0).sqrt())
    }
    #[inline(always)]
    fn seeded<J: Derivatives>(slots: Slots<'_>, first: usize) -> SVector<J, N> {
        SVector::<J, N>::from_fn(|i, _| J::seeded_at(0.0, slots.of(first + i)))
    }
    fn check_covariance(what: &'static str, m: &SMatrix<f64, N, N>, semi: bool) -> Result<(), Error> {
        check_covariance(what, m, semi)
    }
    fn ud_factors_of(what: &'static str, ud: &SMatrix<f64, N, N>, p: &SMatrix<f64, N, N>) -> Result<bool, Error> {
        if !ud_valid(ud) {
            return Err(Error::InvalidParameter {
                what,
                value: f64::NAN,
                expected: "finite, D ≥ 0 on the diagonal, zeros below it and above a zero D",
            });
        }
        // entry by entry, against the scale of its own variances (a small
        // variance edited a millionfold is not lost in a large one's 1e-12)
        let product = ud_product(ud);
        Ok((0..N)
            .all(|j| (0..N).all(|i| (product[(i, j)] - p[(i, j)]).abs() <= 1e-12 * (p[(i, i)] * p[(j, j)]).sqrt())))
    }
}

/// Where the tangent directions of a seeded state go among a dual number's
/// derivative slots ([`Space::seed`]).
///
/// ```
/// use estim_core::space::Slots;
/// assert_eq!(Slots::Identity.of(4), Some(4));
/// let packed = [0, 1, 0, Slots::NONE];
/// assert_eq!((Slots::Map(&packed).of(2), Slots::Map(&packed).of(3)), (Some(0), None));
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Slots<'a> {
    /// Direction `k` in slot `k`.
    Identity,
    /// Direction `k` in slot `map[k]`; [`Slots::NONE`], or a direction past
    /// the map's end, in none.
    Map(&'a [u8]),
}

impl Slots<'_> {
    /// The entry of a [`Slots::Map`] that leaves a direction out.
    pub const NONE: u8 = u8::MAX;

    /// The slot of tangent direction `direction`, if it has one.
    #[inline(always)]
    pub fn of(&self, direction: usize) -> Option<usize> {
        match self {
            Slots::Identity => Some(direction),
            Slots::Map(map) => map.get(direction).filter(|s| **s != Self::NONE).map(|s| usize::from(*s)),
        }
    }
}

/// The tangent vector of space `S` (over `S`'s scalar): `SVector<T, D>`.
pub type Tangent<S> = <<S as Space>::Dim as Dimension>::Vector<<S as Space>::Scalar>;
/// A covariance on the tangent space of `S`: `SMatrix<f64, D, D>`.
pub type Cov<S> = <<S as Space>::Dim as Dimension>::Square;
/// The Jacobian of a map from space `I` to space `O`: `SMatrix<f64, dim O, dim I>`.
pub type Jacobian<O, I> = <<O as Space>::Dim as Dimension>::Over<<I as Space>::Dim>;
/// The same layout as `S` over another scalar `T`.
pub type With<S, T> = <S as Space>::With<T>;
/// A tangent vector of `S` with its fields named (standard deviations, noise
/// levels, errors): see [`Space::Named`].
pub type Named<S> = <S as Space>::Named;

/// What kind of manifold a field of a state is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum FieldKind {
    /// A plain real number.
    Scalar,
    /// An angle wrapped to [-pi, pi) (SO(2), 1 DOF).
    Angle,
    /// A fixed-size real vector.
    Vector,
    /// A unit quaternion (SO(3), 3 DOF, rotation vector in the tangent).
    Rotation,
    /// A nested state with its own fields.
    Nested,
}

/// A named block of the tangent space: where a field's degrees of freedom sit
/// in state vectors and covariance matrices.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Field {
    /// The field's name, as written in the struct.
    pub name: &'static str,
    /// The first tangent index of the field.
    pub offset: usize,
    /// How many tangent degrees of freedom it has.
    pub dim: usize,
    /// Its kind of manifold.
    pub kind: FieldKind,
}

impl Field {
    /// The tangent index range `offset..offset + dim`, for covariance blocks.
    pub const fn range(&self) -> std::ops::Range<usize> {
        self.offset..self.offset + self.dim
    }
}

/// A state or measurement space: a manifold with a tangent dimension and
/// `oplus` / `ominus`, generic over its scalar.
///
/// Implemented for every [`Real`] scalar (1 DOF), `SVector<T, N>` (N DOF),
/// [`Angle`] (1 DOF, wrapped), `UnitQuaternion<T>` (3 DOF) and, through
/// `#[derive(State)]`, any struct of those.
///
/// `With<U>` is the same layout over another scalar: a model written once for
/// `Pose<T>` runs on `Pose<f64>` and on `Pose<Dual<3>>` alike.
///
/// # Example
///
/// ```
/// use estim_core::{Space, Tangent};
/// use nalgebra::{UnitQuaternion, Vector3};
///
/// let q = UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3);
/// let d = Vector3::new(0.01, 0.02, -0.03);
/// let back: Tangent<UnitQuaternion<f64>> = q.oplus(&d).ominus(&q);
/// assert!((back - d).norm() < 1e-12);
/// ```
pub trait Space: Clone + Debug + Sized {
    /// The scalar the space is written over.
    type Scalar: Real;
    /// The tangent dimension as a type (`nalgebra::Const<D>`).
    type Dim: Dimension;
    /// The same layout over scalar `U`.
    type With<U: Real>: Space<Scalar = U, Dim = Self::Dim, With<f64> = Self::With<f64>>;
    /// The tangent vector with its fields named, in `f64`. For spaces whose
    /// fields are all scalars, angles and vectors this is the `f64` member of
    /// the space itself; a space with rotations gets a companion struct with
    /// a 3-vector per rotation.
    type Named: Clone + Debug;

    /// The named blocks of the tangent space, in order.
    const FIELDS: &'static [Field];

    /// The same value over scalar `U`, keeping the real parts.
    fn lift<U: Real>(&self) -> Self::With<U>;

    /// `x ⊞ δ`: move along tangent vector `d`.
    fn oplus(&self, d: &Tangent<Self>) -> Self;

    /// `self ⊟ other`: the tangent vector that takes `other` to `self`.
    fn ominus(&self, other: &Self) -> Tangent<Self>;

    /// `self ⊞ δ` over dual numbers at `δ = 0`, tangent direction `i` of
    /// this space seeded as direction `first + i`, in the derivative slot
    /// `slots` gives it (directions without one stay constant): the point
    /// derived Jacobians push through a model. [`Slots::Identity`] puts
    /// direction `k` in slot `k` of a [`Jet`](crate::Jet) (or bit `k` of a
    /// [`Tracer`](crate::Tracer)); [`Slots::Map`] packs several directions
    /// into one slot, as the compressed Jacobians of [`crate::jacobian`] do.
    ///
    /// The default lifts `self` and adds the seeded `δ` with `oplus`, in
    /// dual arithmetic. The spaces of estim-core and `#[derive(State)]`
    /// override it with the same value and derivatives written down
    /// directly: a rotation's `q ⊗ Exp(δ)` costs 16 jet products otherwise.
    #[inline(always)]
    fn seed<J: Derivatives>(&self, slots: Slots<'_>, first: usize) -> Self::With<J> {
        self.lift::<J>().oplus(&<Self::Dim as Dimension>::seeded::<J>(slots, first))
    }

    /// `y ⊟ at` over dual numbers, where `at` is the value of `y` (its real
    /// parts): the tangent-space derivatives of a model's output, the other
    /// end of [`Space::seed`].
    ///
    /// The default lifts `at` and takes `ominus` in dual arithmetic; a
    /// rotation overrides it with `Log`'s derivative at the identity,
    /// `2 vec(at⁻¹ ⊗ ∂y)`, instead of a jet product and a jet `Log`, and
    /// flat spaces keep `y`'s derivatives as they are
    /// ([`Derivatives::minus_constant`]).
    #[inline(always)]
    fn tangent_jets<J: Derivatives>(y: &Self::With<J>, at: &Self) -> Tangent<Self::With<J>> {
        y.ominus(&at.lift::<J>())
    }

    /// The origin of the chart used by [`Space::to_tangent`]: zero for
    /// vectors and angles, the identity rotation.
    fn origin() -> Self;

    /// Brings the value back to its canonical form: angles wrapped to
    /// [-pi, pi), quaternions renormalised. Filters call it after every
    /// prediction.
    fn normalize(&mut self) {}

    /// Whether every number in the value is finite.
    fn is_finite(&self) -> bool;

    /// Names the components of an `f64` tangent vector.
    fn name(v: &<Self::Dim as Dimension>::Vector<f64>) -> Self::Named;

    /// The `f64` tangent vector behind named components.
    fn unname(n: &Self::Named) -> <Self::Dim as Dimension>::Vector<f64>;

    /// Coordinates of the value: `self ⊟ origin`.
    fn to_tangent(&self) -> Tangent<Self> {
        self.ominus(&Self::origin())
    }

    /// The value at coordinates `v`: `origin ⊞ v`.
    fn from_tangent(v: &Tangent<Self>) -> Self {
        Self::origin().oplus(v)
    }

    /// The field called `name`, if the space has one.
    fn field(name: &str) -> Option<Field> {
        Self::FIELDS.iter().find(|f| f.name == name).copied()
    }
}

/// Whether `S` is curved: some field is a rotation, or a nested state that
/// may hold one. On flat spaces and angles `(x ⊞ a) ⊟ (x ⊞ b) = a - b`, so
/// means need no iteration and covariances no reset after an injection.
pub fn is_curved<S: Space>() -> bool {
    S::FIELDS.iter().any(|f| matches!(f.kind, FieldKind::Rotation | FieldKind::Nested))
}

/// A state a filter can hold: a [`Space`] over `f64` that is the `f64`
/// member of its own scalar family (`S::With<f64> = S`), so that a model
/// written for `Pose<T>` runs on it in `f64` and in dual numbers. The one
/// bound generic filter code puts on a state (implemented for every such
/// space); where the code needs the dimension as a constant, it names it as
/// `S: State<Dim = Const<D>>`.
///
/// `#[derive(State)]` makes a struct one; a measurement's value is one too.
///
/// ```
/// use estim_core::{State, Tangent};
/// use nalgebra::{Const, SMatrix, Vector2};
///
/// /// The identity covariance of any state, with its dimension as a constant.
/// fn unit_covariance<S: State<Dim = Const<D>>, const D: usize>() -> SMatrix<f64, D, D> {
///     SMatrix::identity()
/// }
/// assert_eq!(unit_covariance::<Vector2<f64>, 2>().trace(), 2.0);
/// ```
pub trait State: Space<Scalar = f64, With<f64> = Self> {}

impl<S: Space<Scalar = f64, With<f64> = S>> State for S {}

/// A value of `S` from its tangent coordinates given as a slice, checking the
/// length: for states read from files or command lines.
///
/// # Errors
///
/// [`Error::Dimension`] when `values.len()` is not the tangent dimension,
/// [`Error::NonFinite`] when a value is NaN or infinite.
pub fn state_from_slice<S: State<Dim = Const<D>>, const D: usize>(
    what: &'static str,
    values: &[f64],
) -> Result<S, Error> {
    Ok(S::from_tangent(&vector_from_slice::<D>(what, values)?))
}

/// A vector from a slice, checking length and finiteness.
///
/// # Errors
///
/// [`Error::Dimension`] or [`Error::NonFinite`].
pub fn vector_from_slice<const D: usize>(what: &'static str, values: &[f64]) -> Result<SVector<f64, D>, Error> {
    if values.len() != D {
        return Err(Error::Dimension { what, expected: D, found: values.len() });
    }
    if values.iter().any(|v| !v.is_finite()) {
        return Err(Error::NonFinite { what });
    }
    Ok(SVector::<f64, D>::from_column_slice(values))
}

/// A matrix from rows, checking the shape and finiteness.
///
/// # Errors
///
/// [`Error::Dimension`] when there are not `R` rows of `C` numbers,
/// [`Error::NonFinite`] when a value is NaN or infinite.
pub fn matrix_from_rows<const R: usize, const C: usize>(
    what: &'static str,
    rows: &[Vec<f64>],
) -> Result<SMatrix<f64, R, C>, Error> {
    if rows.len() != R {
        return Err(Error::Dimension { what, expected: R, found: rows.len() });
    }
    let mut m = SMatrix::<f64, R, C>::zeros();
    for (i, row) in rows.iter().enumerate() {
        if row.len() != C {
            return Err(Error::Dimension { what, expected: C, found: row.len() });
        }
        for (j, v) in row.iter().enumerate() {
            if !v.is_finite() {
                return Err(Error::NonFinite { what });
            }
            m[(i, j)] = *v;
        }
    }
    Ok(m)
}

/// A diagonal covariance from standard deviations given by field name.
///
/// ```
/// use estim_core::{cov_from_std, Cov};
/// use nalgebra::Vector2;
/// let r: Cov<Vector2<f64>> = cov_from_std::<Vector2<f64>>(&Vector2::new(0.1, 0.02));
/// assert!((r[(1, 1)] - 0.0004).abs() < 1e-15);
/// ```
pub fn cov_from_std<S: Space>(sigma: &S::Named) -> Cov<S> {
    let s = S::unname(sigma);
    <S::Dim as Dimension>::diagonal(&<S::Dim as Dimension>::square_elements(&s))
}

/// A diagonal covariance from variances given by field name.
pub fn cov_from_variance<S: Space>(variance: &S::Named) -> Cov<S> {
    <S::Dim as Dimension>::diagonal(&S::unname(variance))
}
