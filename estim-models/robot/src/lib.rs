//! Ground-robot models for estim: a unicycle (differential drive) driven by
//! speed and turn rate or by wheel odometry, pose increments compounded
//! ([`Compounding`]: a pose graph's odometry edges), a car-like kinematic
//! bicycle ([`Bicycle`]), beacons seen by range and
//! bearing or by range alone, and a ranger whose scale and offset the filter
//! calibrates; and [`fusion`], ROS's robot_localization without ROS (its
//! 15-variable model, configuration files, the navsat transform, odom and
//! map instances side by side).
//!
//! Every model gives an analytic Jacobian, so the tests can hold the derived
//! one against it and against finite differences.
#![deny(missing_docs)]

pub mod beacon;
pub mod bicycle;
pub mod compounding;
pub mod fusion;
pub mod odometry;
pub mod ranging;
pub mod unicycle;

pub use beacon::{Beacon, RangeBeacon, RangeBearing};
pub use bicycle::{Bicycle, Steer};
pub use compounding::{Compounding, Increment};
pub use odometry::{Odometry, OdometryMotion, OdometryNoise, odometry_step};
pub use ranging::{CalibratedRangeBeacon, RangingOdometry, RangingPose};
pub use unicycle::{Pose, Twist, Unicycle};
