//! A PX4 EKF2-class error-state INS on estim.
//!
//! - [`NavState`]: attitude, velocity, position, gyro and accelerometer
//!   biases, earth field, magnetometer bias, wind: 23 DOF on a manifold
//!   (NED, FRD body; see its docs for the conventions).
//! - [`Strapdown`]: the prediction from IMU delta-angle / delta-velocity
//!   samples with noise from the sensors' densities.
//! - [`sensors`]: GPS position (with lever arm) and velocity, baro,
//!   magnetometer, magnetic heading, airspeed, zero velocity, zero rotation,
//!   fake position, the non-holonomic constraint of a car,
//!   each a `Measurement` with PX4's default noise and gate.
//! - [`DownSampler`]: IMU samples combined to a filter rate with coning
//!   and sculling corrections ([`Ins::set_filter_period`]: PX4's 100 Hz
//!   filter on a 400 Hz IMU).
//! - [`Interval`]: the IMU predictions between two updates composed into
//!   one RTS smoother step, so a smoothed run keeps one step per update
//!   ([`interval::smooth`] runs the smoother compiled here).
//! - [`Ins`]: the INS as a flight controller runs it, with late readings
//!   fused at their own time either by rewinding and replaying a history
//!   (`Ins::new`, filter at the present, any delay or order within the
//!   window) or at PX4's delayed horizon (`Ins::delayed`, [`DelayedIns`]:
//!   the filter a fixed lag behind, each IMU sample predicted once), an
//!   output predictor giving a continuous solution at the present, and
//!   per-sensor counts; [`Lanes`] for redundant IMUs.
//! - [`sim`]: a flight simulator (trajectories, MEMS IMU, delayed GPS,
//!   baro, magnetometer, airspeed) that records the truth.
//! - [`ulog`]: PX4's ULog flight logs read as they are (topics as columns,
//!   parameters), with typed errors that name the byte offset.
//!
//! The models run under `estim_core::Eskf` (or any back-end) like any
//! other; Jacobians the models do not give are derived.
#![deny(missing_docs)]

pub mod downsample;
pub mod imu;
pub mod ins;
pub mod interval;
pub mod lanes;
pub mod limits;
pub mod sensors;
pub mod sim;
pub mod state;
pub mod ulog;

pub use downsample::DownSampler;
pub use imu::{Imu, Learning, Strapdown, right_jacobian, skew};
pub use ins::{Counts, DelayedIns, Delays, Fix, Fusion, Ins, NavFilter, Output, Sensor};
pub use interval::Interval;
pub use lanes::{LaneConfig, Lanes, Switch};
pub use limits::Limits;
pub use sensors::{
    Airspeed, Baro, FakePosition, GpsPosition, GpsVelocity, MagHeading, Magnetometer, NonHolonomic, ZeroRotation,
    ZeroVelocity,
};
pub use state::{GRAVITY, NavState, NavStateTangent};
