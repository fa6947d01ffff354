#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

pub use estim_core::*;

/// Ground-robot models: unicycle motion, beacons (crate `estim-robot`).
#[cfg(feature = "robot")]
pub use estim_robot as robot;

/// 3-D attitude: gyro-driven attitude and gyro bias, accelerometer and
/// magnetometer, a simulator (crate `estim-attitude`).
#[cfg(feature = "attitude")]
pub use estim_attitude as attitude;

/// The drone INS: 23-DOF navigation state, strapdown prediction, aiding
/// sensors, flight simulator (crate `estim-drone`).
#[cfg(feature = "drone")]
pub use estim_drone as drone;

/// Multi-object tracking: box models on [`Kf`], assignment, SORT / ByteTrack /
/// OC-SORT, MOTChallenge I/O and metrics (crate `estim-tracking`).
#[cfg(feature = "tracking")]
pub use estim_tracking as tracking;

/// EKF-SLAM: landmarks in a growing state on faer, range-bearing sensing,
/// nearest-neighbour and JCBB association, the Victoria Park reader
/// (crate `estim-slam`).
#[cfg(feature = "slam")]
pub use estim_slam as slam;

/// Everything a model or a filter loop needs: `use estim::prelude::*;`.
pub mod prelude {
    pub use estim_core::evaluate::{MonteCarlo, Scorecard};
    pub use estim_core::jacobian::{check_measurement_jacobian, check_process_jacobian};
    pub use estim_core::random::SplitMix64;
    pub use estim_core::sigma_points::SigmaPoints;
    pub use estim_core::space::exp_rotation;
    pub use estim_core::{
        Angle, Belief, Cov, Ekf, Error, Eskf, Estimator, Gate, Innovation, Jacobian, Kf, LinearModel, LinearSensor,
        Measurement, NO_INPUT, Named, Predict, PredictStep, Process, Real, Rts, Smoothed, Space, State, Tangent, UdEkf,
        Ukf, Update, With, cov_from_std, cov_from_variance, wrap_angle,
    };
    pub use nalgebra::{
        Const, Matrix1, Matrix2, Matrix3, Matrix4, Matrix5, Matrix6, SMatrix, SVector, UnitQuaternion, Vector1,
        Vector2, Vector3, Vector4, Vector5, Vector6,
    };
}
