//! estim-core: the framework behind estim.
//!
//! A model is written once, over a generic scalar ([`Real`]), on named state
//! spaces ([`Space`], usually from `#[derive(State)]`). Back-ends ([`Kf`],
//! [`Ekf`], [`Eskf`], [`Ukf`], the U-D factored [`UdEkf`]) run it through one interface ([`Estimator`],
//! [`Predict`], [`Update`]); the EKF derives every Jacobian it is not given
//! ([`jacobian`]). Every update reports its innovation and gate verdict
//! ([`Innovation`], [`Gate`]); every failure is a typed [`Error`] that leaves
//! the filter as it was. The running average, the moving average and the
//! first-order low-pass are streaming filters in [`classic`].
#![deny(missing_docs)]
#![deny(clippy::float_cmp)]

pub mod chi_square;
pub mod classic;
pub mod diagnostics;
pub mod error;
pub mod evaluate;
pub mod filter;
#[cfg(feature = "growing")]
pub mod growing;
pub mod history;
pub mod innovation;
pub mod jacobian;
pub mod linalg;
pub mod model;
pub mod random;
pub mod scalar;
pub mod smoother;
pub mod snapshot;
pub mod space;

pub use classic::{LowPass, MovingAverage, RunningAverage, Sample, StreamFilter};
pub use diagnostics::{InnovationCheck, InnovationSummary, NoiseEstimate, Verdict};
pub use error::Error;
/// `#[derive(State)]`: a named state or measurement layout from a struct.
pub use estim_derive::State;
pub use filter::{
    Belief, Bounded, Ekf, Eskf, Estimator, Kf, Predict, PredictStep, Sampler, Step, UdEkf, Ukf, Update, sigma_points,
};
pub use innovation::{Fused, Gate, Innovation};
pub use jacobian::{reset_jacobian, transport_jacobian};
pub use linalg::{Ldl, check_covariance};
pub use model::{LinearMeasurement, LinearModel, LinearProcess, LinearSensor, Measurement, NO_INPUT, Process};
/// The linear algebra crate estim is built on, re-exported so generated code
/// and users share one version.
pub use nalgebra;
pub use scalar::{Derivatives, Dual, Jet, Real, Tracer};
pub use smoother::{Rts, Smoothed};
pub use space::{
    Angle, Cov, Dimension, Field, FieldKind, Jacobian, Named, Slots, Space, State, Tangent, With, cov_from_std,
    cov_from_variance, is_curved, matrix_from_rows, state_from_slice, vector_from_slice, wrap_angle,
};
