//! `#[derive(State)]` for estim: turns a struct of scalars, angles, vectors,
//! rotations and nested states into an `estim_core::Space`, with named index
//! ranges for covariance blocks and a named tangent type.
//!
//! The generated code names `estim_core` (or the `estim` facade, whichever
//! the calling crate depends on) and reaches nalgebra through its re-export,
//! so a user needs no other dependency.
#![deny(missing_docs)]

mod ast;
mod attr;
mod expand;
mod path;
mod valid;

use proc_macro::TokenStream;
use syn::{DeriveInput, parse_macro_input};

/// Derives `estim_core::Space` for a struct generic over its scalar.
///
/// The struct has named fields and exactly one type parameter, the scalar
/// (conventionally `T`). Each field is one of
///
/// | field            | DOF | tangent                                   |
/// |------------------|-----|-------------------------------------------|
/// | `T`              | 1   | plain difference                          |
/// | `#[angle] T`     | 1   | difference wrapped to [-pi, pi)           |
/// | `SVector<T, N>`, `Vector1<T>` .. `Vector6<T>` | N | plain difference |
/// | `UnitQuaternion<T>` | 3 | rotation vector (`Space` of the quaternion) |
/// | any other type over `T` with a `Space` impl, e.g. another `#[derive(State)]` struct | its own | its own |
///
/// and the tangent is the fields' tangents one after another, in
/// declaration order.
///
/// Generated, for `struct Pose<T>`:
///
/// - `impl<T: Real> Space for Pose<T>`: `Dim` is the sum of the fields'
///   DOF, `With<U> = Pose<U>`, `FIELDS` lists each field's offset, DOF and
///   kind; `oplus`, `ominus`, `normalize` (angles wrapped, quaternions
///   renormalised), `lift`, `origin`, `is_finite` act field by field, and
///   so do `seed` and `tangent_jets`, the derived Jacobians' entry and exit
///   (each field seeds and reads back its own tangent directions, without
///   dual-number arithmetic on the others).
/// - `Pose::<T>::DIM: usize`, the tangent dimension, and one
///   `Range<usize>` constant per field, named after it in UPPER_SNAKE_CASE
///   (`Pose::<f64>::HEADING`), for covariance blocks.
/// - The named tangent `Space::Named`: when every field is a scalar, an
///   angle or a vector, `Pose<f64>` itself. Otherwise a companion struct
///   `PoseTangent` (same visibility, same field names and visibilities):
///   `f64` for scalars and angles, `estim_core::Named<F>` for a field of type
///   `F` (a `Vector3<f64>` for a `UnitQuaternion`). It derives `Clone` and
///   `Debug`, and `PartialEq` unless a field is a nested state.
///
/// Errors (a tuple struct, an enum, a missing or extra generic parameter, a
/// field not over the scalar, `#[angle]` on a non-scalar field, a field
/// named `dim`) are reported on the offending tokens, all in one pass.
///
/// # What the struct derives beside `State`
///
/// - **`Clone` and `Debug` are required**: a `Space` is both, over every
///   scalar. Without one the compiler's error names `Space::With<U>` or
///   `Space::Named` and ends with "consider annotating `Pose<U>` with
///   `#[derive(Clone)]`": add the derive it names.
/// - `Copy`, `PartialEq`, `serde::Serialize` / `Deserialize` are optional
///   (snapshots of a filter need the serde pair).
/// - **With a rotation field, bound the scalar on the struct**:
///   `struct Attitude<T: Real>`. The standard derives bound only what they
///   derive (`T: PartialEq`), and nalgebra's `UnitQuaternion<T>` is
///   `PartialEq` (or `Copy`, or serialisable) only for a real scalar, so
///   `#[derive(PartialEq)]` on `struct Attitude<T>` fails with "binary
///   operation `==` cannot be applied to type `Unit<Quaternion<T>>`". The
///   bound on the struct is carried into every derived impl, and costs
///   nothing: `State` needs `T: Real` anyway.
///
/// # Examples
///
/// On the re-export `estim_core::State` (and `estim::State`), where they are
/// compiled and run as doc tests: here they would need estim-core as a
/// dev-dependency of this proc-macro crate, which Cargo builds a second time
/// for the host, nalgebra and all.
#[proc_macro_derive(State, attributes(angle))]
pub fn derive_state(input: TokenStream) -> TokenStream {
    let input = parse_macro_input!(input as DeriveInput);
    expand::derive(&input).into()
}
