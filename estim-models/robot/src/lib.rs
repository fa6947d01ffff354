//! Ground-robot models for estim: a unicycle (differential drive) driven by
//! speed and turn rate, and beacons seen by range and bearing or by range
//! alone.
//!
//! Every model gives an analytic Jacobian, so the tests can hold the derived
//! one against it and against finite differences.
#![deny(missing_docs)]

pub mod beacon;
pub mod unicycle;

pub use beacon::{Beacon, RangeBeacon, RangeBearing};
pub use unicycle::{Pose, Twist, Unicycle};
