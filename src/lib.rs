#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

pub use estim_core::*;

/// Ground-robot models: unicycle motion, beacons (crate `estim-robot`).
#[cfg(feature = "robot")]
pub use estim_robot as robot;

/// Multi-object tracking: box models on [`Kf`], assignment, SORT / ByteTrack /
/// OC-SORT, MOTChallenge I/O and metrics (crate `estim-tracking`).
#[cfg(feature = "tracking")]
pub use estim_tracking as tracking;

/// Everything a model or a filter loop needs: `use estim::prelude::*;`.
pub mod prelude {
    pub use estim_core::sigma_points::SigmaPoints;
    pub use estim_core::{
        Angle, Cov, Ekf, Error, Estimator, Gate, Innovation, Jacobian, Kf, LinearModel, LinearSensor, Manifold,
        Measurement, NO_INPUT, Named, Predict, Process, Real, Space, State, Tangent, Ukf, Update, With, cov_from_std,
        cov_from_variance, wrap_angle,
    };
    pub use nalgebra::{
        Matrix1, Matrix2, Matrix3, Matrix4, Matrix6, SMatrix, SVector, UnitQuaternion, Vector1, Vector2, Vector3,
        Vector4, Vector6,
    };
}
