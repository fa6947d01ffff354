//! Box motion models: how one object's box moves between frames and what a
//! detection sees of it, written as framework models ([`Process`],
//! [`Measurement`] and their linear forms) and run on estim's own
//! [`Kf`](estim_core::Kf), one filter per object.
//!
//! | model | state | measurement | noise |
//! | --- | --- | --- | --- |
//! | [`SortBox`] | `[u, v, s, r, du, dv, ds]` (centre, area, aspect) | `[u, v, s, r]` | SORT's fixed matrices |
//! | [`CvBox`] | `[cx, cy, w, h, vx, vy]` | `[cx, cy, w, h]` | white acceleration, random-walk size |
//! | [`XyahBox`] | `[x, y, a, h, vx, vy, va, vh]` | `[x, y, a, h]` | scaled by the box height (ByteTrack) |
//!
//! [`Process`]: estim_core::Process
//! [`Measurement`]: estim_core::Measurement

mod cv_box;
mod sort_box;
mod xyah_box;

pub use cv_box::{CvBox, CvBoxSensor, CvBoxState, Cxcywh};
pub use sort_box::{SortBox, SortSensor, SortState, Xysr};
pub use xyah_box::{Xyah, XyahBox, XyahSensor, XyahState};

use crate::bbox::BBox;
use crate::error::TrackingError;
use nalgebra::{Matrix2, SMatrix, SVector};

/// The 95 % chi-square quantile for 4 degrees of freedom, the gate on a box
/// measurement's squared Mahalanobis distance (DeepSORT's `chi2inv95[4]`).
pub const CHI2_95_4DOF: f64 = 9.487_729_036_781_154;

/// A motion model for one tracked box: it creates, predicts and corrects the
/// object's filter and reads a box back out of it. Trackers are generic over
/// it, so swapping SORT's model for ByteTrack's is one type parameter.
///
/// # Example
///
/// ```
/// use estim_tracking::{BBox, BoxModel, SortBox};
///
/// let model = SortBox::original();
/// let mut f = model.initiate(&BBox::new(10.0, 20.0, 30.0, 60.0).unwrap()).unwrap();
/// model.update(&mut f, &BBox::new(10.0, 20.0, 30.0, 60.0).unwrap()).unwrap();
/// model.advance(&mut f).unwrap();
/// let b = model.bbox(&f).unwrap();
/// assert!((b.w - 30.0).abs() < 1e-6 && (b.h - 60.0).abs() < 1e-6);
/// // the gate: squared Mahalanobis distance of a detection from the prediction
/// let d2 = model.mahalanobis(&f, &BBox::new(11.0, 20.0, 30.0, 60.0).unwrap()).unwrap();
/// assert!(d2 > 0.0 && d2 < estim_tracking::motion::CHI2_95_4DOF);
/// ```
pub trait BoxModel {
    /// The per-object filter (a [`Kf`](estim_core::Kf) over the model's state).
    type Filter: Clone + std::fmt::Debug;

    /// A new filter at a first detection, with the model's initial
    /// uncertainty.
    ///
    /// # Errors
    ///
    /// [`TrackingError::InvalidBox`] for a box that is not finite and
    /// positive.
    fn initiate(&self, b: &BBox) -> Result<Self::Filter, TrackingError>;

    /// One frame forward.
    ///
    /// # Errors
    ///
    /// [`TrackingError::Filter`] when the filter refuses the step (a state
    /// that went non-finite); the filter is unchanged then.
    fn advance(&self, f: &mut Self::Filter) -> Result<(), TrackingError>;

    /// Fuses a detection.
    ///
    /// # Errors
    ///
    /// [`TrackingError::InvalidBox`] or [`TrackingError::Filter`]; the filter
    /// is unchanged on error.
    fn update(&self, f: &mut Self::Filter, b: &BBox) -> Result<(), TrackingError>;

    /// The box the filter estimates, or `None` when its state is no box (a
    /// negative area predicted far ahead).
    fn bbox(&self, f: &Self::Filter) -> Option<BBox>;

    /// The squared Mahalanobis distance `yᵀ S⁻¹ y` of detection `b` from the
    /// predicted measurement, with `S = H P Hᵀ + R` the filter's own
    /// innovation covariance.
    ///
    /// # Errors
    ///
    /// [`TrackingError::InvalidBox`] for a bad box,
    /// [`TrackingError::Filter`] when `S` is not positive definite.
    fn mahalanobis(&self, f: &Self::Filter, b: &BBox) -> Result<f64, TrackingError>;

    /// The innovation covariance of the box centre, in pixels² (the 2 x 2
    /// block of `S`): the gate's ellipse, which grows while a track coasts.
    fn centre_covariance(&self, f: &Self::Filter) -> Matrix2<f64>;

    /// Stops the size from changing while a track is not observed (ByteTrack
    /// zeroes the height rate of lost tracks). A no-op by default.
    fn hold_size(&self, _f: &mut Self::Filter) {}
}

/// `S = H P Hᵀ + R` and `yᵀ S⁻¹ y`, by Cholesky.
pub(crate) fn mahalanobis_sq<const D: usize, const M: usize>(
    p: &SMatrix<f64, D, D>,
    h: &SMatrix<f64, M, D>,
    r: &SMatrix<f64, M, M>,
    y: &SVector<f64, M>,
) -> Result<f64, TrackingError> {
    let s = h * p * h.transpose() + r;
    let chol = s.cholesky().ok_or(estim_core::Error::NotPositiveDefinite { what: "innovation covariance S" })?;
    let w = chol
        .l()
        .solve_lower_triangular(y)
        .ok_or(estim_core::Error::NotPositiveDefinite { what: "innovation covariance S" })?;
    let d2 = w.norm_squared();
    if d2.is_finite() { Ok(d2) } else { Err(estim_core::Error::NonFinite { what: "Mahalanobis distance" }.into()) }
}

/// The 2 x 2 top-left block of `H P Hᵀ + R` (the centre's innovation
/// covariance).
pub(crate) fn centre_block<const D: usize, const M: usize>(
    p: &SMatrix<f64, D, D>,
    h: &SMatrix<f64, M, D>,
    r: &SMatrix<f64, M, M>,
) -> Matrix2<f64> {
    let s = h * p * h.transpose() + r;
    Matrix2::new(s[(0, 0)], s[(0, 1)], s[(1, 0)], s[(1, 1)])
}
