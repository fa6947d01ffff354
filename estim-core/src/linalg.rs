//! The small dense linear algebra every back-end shares, on nalgebra's
//! fixed-size matrices: the checks a covariance must pass ([`check_covariance`]),
//! the congruence `A P Aᵀ (+ Q)` kernels that keep a covariance exactly
//! symmetric (dense, or skipping the zeros of a sparse `A`), and the
//! `L D Lᵀ` factorisation ([`Ldl`]) every update's gain and NIS come from,
//! and the U-D factors the square-root back-end carries.
//!
//! This layer knows matrices only: no spaces, models or filters (it sits
//! right above [`crate::error`]).

mod checks;
mod congruence;
mod ldl;
mod ud;

pub use checks::check_covariance;
#[cfg(feature = "growing")]
pub(crate) use checks::check_result;
pub(crate) use checks::{
    all_finite, all_within, check_diagonal, check_dt, check_finite, check_noise, check_process_noise, upper_finite,
};
#[cfg(feature = "growing")]
pub(crate) use congruence::congruence_plus;
pub(crate) use congruence::{
    Pattern, SPARSE_FROM, Structure, block_congruence, congruence, congruence_plus_into, near_identity_holds,
    selection, symmetrize,
};
pub use ldl::Ldl;

use nalgebra::{ArrayStorage, SMatrix, SVector};

/// The zero matrix, written as one fill of its array (nalgebra's
/// `zeros()` writes it element by element through an iterator, which the
/// compiler did not turn into a fill: for a 23×23 matrix that was about 5 %
/// of an INS prediction, docs/performance.md). The same matrix as
/// `SMatrix::zeros()`.
///
/// ```
/// use estim_core::linalg::zeroed;
/// use nalgebra::SMatrix;
///
/// assert_eq!(zeroed::<3, 4>(), SMatrix::<f64, 3, 4>::zeros());
/// ```
#[inline(always)]
pub fn zeroed<const R: usize, const C: usize>() -> SMatrix<f64, R, C> {
    SMatrix::from_array_storage(ArrayStorage([[0.0; R]; C]))
}

/// The square matrix with `d` on its diagonal and zeros elsewhere, as
/// `SMatrix::from_diagonal`, through [`zeroed`].
///
/// ```
/// use estim_core::linalg::diagonal;
/// use nalgebra::{SMatrix, Vector3};
///
/// let d = Vector3::new(1.0, 2.0, 3.0);
/// assert_eq!(diagonal(&d), SMatrix::from_diagonal(&d));
/// ```
#[inline(always)]
pub fn diagonal<const D: usize>(d: &SVector<f64, D>) -> SMatrix<f64, D, D> {
    let mut m = zeroed::<D, D>();
    for i in 0..D {
        m[(i, i)] = d[i];
    }
    m
}

pub(crate) use ud::{bierman, thornton, ud_factor, ud_product, ud_valid, unit_upper, unit_upper_solve};
