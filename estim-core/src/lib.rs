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
///
/// A derived struct with a rotation and `PartialEq` (the scalar bounded on
/// the struct, as the derive's docs explain):
///
/// ```
/// use estim_core::Real;
/// use estim_core::State;
/// use nalgebra::{UnitQuaternion, Vector3};
///
/// #[derive(State, Clone, Copy, Debug, PartialEq)]
/// struct Attitude<T: Real> {
///     q: UnitQuaternion<T>,
///     gyro_bias: Vector3<T>,
/// }
///
/// let a = Attitude::<f64> { q: UnitQuaternion::identity(), gyro_bias: Vector3::zeros() };
/// assert_eq!(a, a.clone());
/// ```
///
/// A state with a scalar, an angle, a rotation and a vector:
///
/// ```
/// use estim_core::Space;
/// use estim_core::State;
/// use nalgebra::{UnitQuaternion, Vector3};
///
/// #[derive(State, Clone, Debug)]
/// struct Pose<T> {
///     x: T,
///     y: T,
///     #[angle]
///     heading: T,
/// }
///
/// #[derive(State, Clone, Debug)]
/// struct Attitude<T> {
///     q: UnitQuaternion<T>,
///     gyro_bias: Vector3<T>,
/// }
///
/// assert_eq!(Pose::<f64>::DIM, 3);
/// assert_eq!(Pose::<f64>::HEADING, 2..3);
/// assert_eq!(Attitude::<f64>::GYRO_BIAS, 3..6);
///
/// // heading wraps through pi
/// let p = Pose { x: 1.0, y: 2.0, heading: 3.0 };
/// let moved = p.oplus(&nalgebra::Vector3::new(0.0, 0.0, 0.5));
/// assert!((moved.heading - (3.5 - std::f64::consts::TAU)).abs() < 1e-12);
///
/// // standard deviations by field name
/// let sigma = AttitudeTangent {
///     q: Vector3::new(0.01, 0.01, 0.02),
///     gyro_bias: Vector3::repeat(1e-3),
/// };
/// let v = Attitude::<f64>::unname(&sigma);
/// assert!((v[2] - 0.02).abs() < 1e-15);
/// ```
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
