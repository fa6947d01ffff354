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
pub(crate) use ud::{bierman, thornton, ud_factor, ud_product, ud_valid, unit_upper, unit_upper_solve};
