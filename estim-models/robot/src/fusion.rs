//! Sensor fusion as ROS's robot_localization does it, without ROS: one
//! generic 15-variable filter, sensors declared in a configuration file by
//! robot_localization's parameter names, and two instances side by side —
//! the smooth `odom` estimate (wheels and IMU: it never jumps) and the
//! `map` estimate (plus GPS through a navsat transform: it jumps when a fix
//! corrects it), with the `map → odom` transform between them.
//!
//! - [`Body`]: the state (x, y, z, roll, pitch, yaw, their rates, linear
//!   accelerations), the orientation a unit quaternion;
//!   [`Omnidirectional`]: robot_localization's motion model on it.
//! - [`Reading`]: a message reduced to the variables a sensor's
//!   configuration vector selects, fused as one update of that size by any
//!   [`Backend`] (the core's `Ekf`, `Ukf`, `Eskf`).
//! - [`Localizer`]: one filter instance (robot_localization's node):
//!   [`SensorConfig`]s of odometry, pose, twist, IMU and range sensors,
//!   messages ([`Message`]) pushed by topic and fused in time order.
//! - [`FusionConfig`]: a TOML file of robot_localization's parameters
//!   (`configs/` holds its `ekf.yaml` and dual-EKF navsat example, ported),
//!   errors naming key and line; [`System`]: its instances and
//!   [`NavsatTransform`] wired, with `map → odom`.
//! - [`navsat`]: UTM (Karney's Krüger series through geo3d, the zone and
//!   hemisphere kept from the datum) and local ENU.
//!
//! # Where estim differs from robot_localization, and why
//!
//! - The orientation is a unit quaternion integrated as `q ⊗ Exp(ω dt)`,
//!   not three Euler angles through a matrix singular at ±90° pitch; the
//!   body velocity turns with the body (`v̇ = a - ω × v`), where
//!   robot_localization's `v' = v + a dt` makes an IMU's centripetal
//!   acceleration in a turn into sideways velocity ([`Omnidirectional`]).
//! - A differential pose's covariance is `(R₀ + R₁) / dt²`, not
//!   robot_localization's `(R₀ + R₁) · dt` (its issues #356 and #881).
//! - Specific force is modelled (`h = a + Rᵀ g`, the filter's orientation
//!   and its uncertainty in the update) instead of subtracting gravity
//!   with the IMU's own orientation, except for a relative IMU, whose
//!   orientation readings are not absolute.
//! - An ungated message's parts are one update, not one each; NaN in a
//!   part a sensor does not fuse is ignored, a NaN correlation taken as
//!   none; a quaternion off unit normalised.
//! - The navsat transform keeps the datum's UTM zone and hemisphere for
//!   every fix (no jump at a zone edge or the equator), takes the heading
//!   of the latest IMU sample at or before the fix, and adds the meridian
//!   convergence.
//! - Consider states (`consider_config` with the `"eskf"` back-end) make an
//!   odom instance's position integrate its velocity only: continuous by
//!   construction.
//! - Not implemented (refused in a file, not ignored): control input
//!   (`use_control`), `pose_use_child_frame`.
//!
//! # References
//!
//! T. Moore and D. Stouch, "A Generalized Extended Kalman Filter
//! Implementation for the Robot Operating System", *Intelligent Autonomous
//! Systems 13* (2016), and the robot_localization source and parameter
//! files (`params/ekf.yaml`, `params/dual_ekf_navsat_example.yaml`).

mod config;
mod drive;
mod localizer;
mod messages;
mod motion;
pub mod navsat;
mod reading;
mod state;
mod system;

use estim_core::history::{Fuse, Fused};
use estim_core::{Cov, Error, Gate, Measurement, Real};
use nalgebra::{Matrix1, Vector3};
use serde::{Deserialize, Serialize};

pub use config::{FilterSection, FilterType, FusionConfig};
pub use drive::Drive;
pub use localizer::{Estimate, Localizer, LocalizerConfig, SensorConfig, SensorKind, SensorStats, map_to_odom};
pub use messages::{FixMsg, ImuMsg, Message, OdometryMsg, PoseMsg, RangeMsg, TwistMsg};
pub use motion::{DEFAULT_INITIAL_COVARIANCE, DEFAULT_PROCESS_NOISE, Matrix15, Omnidirectional};
pub use navsat::{NavsatConfig, NavsatTransform};
pub use reading::{Backend, IGNORED_VARIANCE, MIN_VARIANCE, Reading, Selected};
pub use state::{Body, Var, euler, from_euler};
pub use system::System;

/// A range from the body's origin to a beacon at a known position:
/// `h(x) = scale · |p - b| + offset`, the sensor's calibration known
/// (`1, 0` unless [`calibrated`](RangeTo::calibrated)). Its `H` is derived.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RangeTo {
    beacon: Vector3<f64>,
    range: f64,
    variance: f64,
    threshold: f64,
    scale: f64,
    offset: f64,
}

impl RangeTo {
    /// A range `range` to `beacon` with variance `variance`, rejected past
    /// `threshold` sigmas (infinite: never).
    ///
    /// # Errors
    ///
    /// [`Error::NonFinite`] for a non-finite beacon or range;
    /// [`Error::InvalidParameter`] for a variance that is not positive and
    /// finite, or a threshold that is not positive.
    pub fn new(beacon: Vector3<f64>, range: f64, variance: f64, threshold: f64) -> Result<Self, Error> {
        if !(beacon.iter().all(|v| v.is_finite()) && range.is_finite()) {
            return Err(Error::NonFinite { what: "range or beacon position" });
        }
        if !(variance > 0.0 && variance.is_finite()) {
            return Err(Error::InvalidParameter {
                what: "range variance",
                value: variance,
                expected: "positive and finite",
            });
        }
        if threshold.is_nan() || threshold <= 0.0 {
            return Err(Error::InvalidParameter {
                what: "range rejection threshold",
                value: threshold,
                expected: "positive",
            });
        }
        Ok(Self { beacon, range, variance, threshold, scale: 1.0, offset: 0.0 })
    }

    /// The same range read by a sensor with calibration `scale · d + offset`.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidParameter`] for a scale that is not positive and
    /// finite or an offset that is not finite.
    pub fn calibrated(mut self, scale: f64, offset: f64) -> Result<Self, Error> {
        if !(scale > 0.0 && scale.is_finite() && offset.is_finite()) {
            return Err(Error::InvalidParameter {
                what: "range calibration",
                value: scale,
                expected: "a positive scale, a finite offset",
            });
        }
        self.scale = scale;
        self.offset = offset;
        Ok(self)
    }
}

impl Measurement<Body<f64>> for RangeTo {
    type Output = f64;

    fn measure<T: Real>(&self, x: &Body<T>) -> T {
        let d = x.position - self.beacon.map(T::from);
        d.norm() * self.scale + self.offset
    }

    fn noise(&self, _x: &Body<f64>) -> Cov<f64> {
        Matrix1::new(self.variance)
    }

    fn gate(&self) -> Gate {
        reading::mahalanobis_gate(self.threshold, 1)
    }
}

/// What a localizer's history fuses: a reading of some of the 15
/// variables, or a range.
// a history keeps these by value (no allocation per reading); a reading's
// 15×15 covariance makes it 2 kB, and ranges are the rarer kind
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Fusion {
    /// Some of the 15 variables.
    Variables(Reading),
    /// A range to a beacon.
    Range(RangeTo),
}

impl<F: Backend> Fuse<F> for Fusion {
    fn fuse(&self, filter: &mut F) -> Result<Fused, Error> {
        match self {
            Fusion::Variables(r) => r.fuse(filter),
            Fusion::Range(r) => Ok(filter.update(r, &r.range)?.fused()),
        }
    }
}

/// What went wrong in robot_localization-style fusion: a configuration, a
/// message, or the filter.
#[derive(Debug, thiserror::Error)]
pub enum FusionError {
    /// A configuration value is wrong: its key, the line it is on (when
    /// read from a file) and what is wrong.
    #[error("{}`{key}`: {message}", line.map(|l| format!("line {l}: ")).unwrap_or_default())]
    Config {
        /// The parameter (`odom0_config`, `ekf_se_map.frequency`).
        key: String,
        /// Its line in the file, from 1.
        line: Option<usize>,
        /// What is wrong.
        message: String,
    },
    /// A message on a topic no sensor reads.
    #[error("no sensor reads topic `{0}`")]
    UnknownTopic(String),
    /// A message of the wrong kind for its topic's sensor.
    #[error("topic `{topic}` is read by a {expected} sensor, but got a {got} message")]
    WrongMessage {
        /// The topic.
        topic: String,
        /// The sensor's kind.
        expected: &'static str,
        /// The message's kind.
        got: &'static str,
    },
    /// A message with a bad value.
    #[error("message on `{topic}`: {source}")]
    Message {
        /// The topic.
        topic: String,
        /// What is wrong.
        source: Error,
    },
    /// The filter refused a step.
    #[error("{what}: {source}")]
    Filter {
        /// Which step.
        what: String,
        /// The filter's error.
        source: Error,
    },
    /// Reading a file.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The error.
        source: std::io::Error,
    },
}
