//! 3-D attitude models for estim: an attitude and gyro bias driven by the
//! gyro, the accelerometer and magnetometer as vector sensors, and a
//! simulator that produces their readings with the true state beside them.
//!
//! Conventions: the attitude `q` rotates body vectors into the navigation
//! frame (`v_nav = q v_body`), perturbed on the right (`q ⊞ δθ = q Exp(δθ)`,
//! `δθ` in the body frame, as estim-core defines for `UnitQuaternion`). The
//! navigation frame is ENU (x east, y north, z up), so an accelerometer at
//! rest reads `q⁻¹ (0, 0, +g)`.
//!
//! Every model gives an analytic Jacobian, so the tests can hold the derived
//! ones against it and against finite differences.
//!
//! ```
//! use estim_attitude::{Attitude, GyroDriven, VectorSensor};
//! use estim_core::{Eskf, Estimator, Predict, Update};
//! use nalgebra::{Matrix6, UnitQuaternion, Vector3};
//!
//! let gyro = GyroDriven::new(0.01, 1e-4);
//! let accel = VectorSensor::gravity(9.81, 0.05);
//! let x0 = Attitude { orientation: UnitQuaternion::identity(), gyro_bias: Vector3::zeros() };
//! let mut f = Eskf::new(x0, Matrix6::identity() * 0.01).unwrap();
//! f.predict(&gyro, &Vector3::new(0.0, 0.0, 0.1), 0.01).unwrap();
//! let report = f.update(&accel, &Vector3::new(0.0, 0.0, 9.81)).unwrap();
//! assert!(report.accepted);
//! assert!(f.std_dev().orientation.x < 0.1); // tilt observed, by name
//! ```
#![deny(missing_docs)]

pub mod model;
pub mod sim;

pub use model::{Attitude, AttitudeTangent, GyroDriven, VectorSensor, right_jacobian, skew};
pub use sim::{Readings, Simulator};
