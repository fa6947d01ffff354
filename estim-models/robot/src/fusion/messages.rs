//! The messages a localizer reads: ROS's `nav_msgs/Odometry`,
//! `geometry_msgs/PoseWithCovariance`, `TwistWithCovariance`,
//! `sensor_msgs/Imu` and `NavSatFix`, and a range to a beacon, as plain
//! Rust data (SI units, right-handed frames, ENU world as REP-103).

use nalgebra::{Matrix3, Matrix6, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// A pose with its covariance: `geometry_msgs/PoseWithCovariance`.
///
/// `covariance` is over (x, y, z, rotation about x, y, z): robot_localization
/// reads the rotational part as roll, pitch, yaw. Unknown entries may be NaN
/// or huge (at least [`IGNORED_VARIANCE`](super::IGNORED_VARIANCE)): those
/// variables are then not fused.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PoseMsg {
    /// Position, metres.
    pub position: Vector3<f64>,
    /// Orientation (body to the message's frame).
    pub orientation: UnitQuaternion<f64>,
    /// 6×6 covariance.
    pub covariance: Matrix6<f64>,
}

/// A velocity with its covariance: `geometry_msgs/TwistWithCovariance`, in
/// the body frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TwistMsg {
    /// Linear velocity, m/s.
    pub linear: Vector3<f64>,
    /// Angular velocity, rad/s.
    pub angular: Vector3<f64>,
    /// 6×6 covariance over (vx, vy, vz, vroll, vpitch, vyaw).
    pub covariance: Matrix6<f64>,
}

/// `nav_msgs/Odometry`: a pose in the world frame and a twist in the body
/// frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OdometryMsg {
    /// The pose.
    pub pose: PoseMsg,
    /// The twist.
    pub twist: TwistMsg,
}

/// `sensor_msgs/Imu`, in the IMU's own frame. A part whose covariance's
/// first entry is -1 is absent, as ROS specifies (most IMUs without a
/// filter of their own send no orientation).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImuMsg {
    /// Orientation of the IMU frame in the world (ENU).
    pub orientation: UnitQuaternion<f64>,
    /// Its covariance (about x, y, z), or `(0, 0) = -1` for none.
    pub orientation_covariance: Matrix3<f64>,
    /// Angular velocity, rad/s.
    pub angular_velocity: Vector3<f64>,
    /// Its covariance, or `(0, 0) = -1` for none.
    pub angular_velocity_covariance: Matrix3<f64>,
    /// Linear acceleration (specific force, gravity included, unless the
    /// driver removed it), m/s².
    pub linear_acceleration: Vector3<f64>,
    /// Its covariance, or `(0, 0) = -1` for none.
    pub linear_acceleration_covariance: Matrix3<f64>,
}

impl ImuMsg {
    /// The covariance that marks a part as absent.
    pub fn absent() -> Matrix3<f64> {
        let mut c = Matrix3::zeros();
        c[(0, 0)] = -1.0;
        c
    }

    /// A gyro and accelerometer sample without orientation.
    pub fn rates(
        angular_velocity: Vector3<f64>,
        gyro: Matrix3<f64>,
        linear_acceleration: Vector3<f64>,
        accel: Matrix3<f64>,
    ) -> Self {
        Self {
            orientation: UnitQuaternion::identity(),
            orientation_covariance: Self::absent(),
            angular_velocity,
            angular_velocity_covariance: gyro,
            linear_acceleration,
            linear_acceleration_covariance: accel,
        }
    }
}

/// Whether a ROS covariance marks its part as absent (`(0, 0) = -1`).
pub(crate) fn is_absent(c: &Matrix3<f64>) -> bool {
    (c[(0, 0)] + 1.0).abs() < 1e-9
}

/// `sensor_msgs/NavSatFix`: a GNSS fix on WGS84.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FixMsg {
    /// Latitude, degrees.
    pub latitude: f64,
    /// Longitude, degrees.
    pub longitude: f64,
    /// Ellipsoidal height, metres.
    pub altitude: f64,
    /// Covariance of (east, north, up), m².
    pub covariance: Matrix3<f64>,
}

impl FixMsg {
    /// Whether latitude, longitude and altitude are finite.
    pub fn is_finite(&self) -> bool {
        [self.latitude, self.longitude, self.altitude].iter().all(|v| v.is_finite())
    }
}

/// A range from the body's origin to a beacon whose position the sensor's
/// configuration gives.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RangeMsg {
    /// The beacon's id in the configuration.
    pub beacon: i64,
    /// The range, metres.
    pub range: f64,
    /// Its variance, m² (positive and finite).
    pub variance: f64,
}

/// One message for a localizer.
// an odometry message is 680 bytes and a range 24: they are queued briefly
// and by value, and boxing the large ones would allocate per message
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Message {
    /// Odometry (pose and twist).
    Odometry(OdometryMsg),
    /// A pose.
    Pose(PoseMsg),
    /// A twist.
    Twist(TwistMsg),
    /// An IMU sample.
    Imu(ImuMsg),
    /// A range to a beacon.
    Range(RangeMsg),
    /// A GPS fix, for a navsat transform (no localizer reads one).
    Fix(FixMsg),
}

impl Message {
    /// The kind's name, for errors.
    pub fn kind(&self) -> &'static str {
        match self {
            Message::Odometry(_) => "odometry",
            Message::Pose(_) => "pose",
            Message::Twist(_) => "twist",
            Message::Imu(_) => "imu",
            Message::Range(_) => "range",
            Message::Fix(_) => "fix",
        }
    }
}
