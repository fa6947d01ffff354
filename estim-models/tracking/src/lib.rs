//! Multi-object tracking for estim.
//!
//! Tracking by detection keeps one Kalman filter per object; here that
//! filter is the framework's own [`Kf`](estim_core::Kf) running a box model
//! written as a framework model ([`motion`]), its products skipping the
//! zeros of the box models' `F = I + dt` pairs and `H = [I₄ 0]`. Around it:
//!
//! - [`assignment`]: exact rectangular linear assignment (Jonker-Volgenant
//!   shortest augmenting paths), dense or on sparse gated costs;
//! - [`cost`]: IoU, GIoU, centre distance, Mahalanobis with a chi-square gate
//!   from the filter's own `S`, cosine distance between appearance embeddings;
//! - [`track`]: the track lifecycle (tentative, confirmed, lost, deleted);
//! - [`tracker`]: SORT, ByteTrack and OC-SORT built from those parts;
//! - [`mot`]: MOTChallenge files in and out, with typed errors by line;
//! - [`metrics`]: MOTA, MOTP, IDF1 and HOTA (with DetA, AssA);
//! - [`synthetic`]: seeded scenes with known truth (an occluded crossing, crowds).
#![deny(missing_docs)]
#![deny(clippy::float_cmp)]

pub mod assignment;
pub mod bbox;
pub mod cost;
pub mod error;
pub mod interpolation;
pub mod metrics;
pub mod mot;
pub mod motion;
pub mod synthetic;
pub mod track;
pub mod tracker;

pub use bbox::BBox;

/// The README's example, compiled and run as a doctest.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
pub use error::TrackingError;
pub use motion::{BoxModel, CvBox, SortBox, XyahBox};
