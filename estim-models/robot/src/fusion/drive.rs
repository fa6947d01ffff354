//! A simulated drive for the dual-EKF navsat setup: the messages of
//! robot_localization's example topics, from a known truth.

use super::messages::{FixMsg, ImuMsg, Message, OdometryMsg, PoseMsg, TwistMsg};
use geo3d::{Enu, Geodetic, LocalFrame};
use nalgebra::{Matrix3, Matrix6, UnitQuaternion, Vector3};

/// A vehicle driving at constant speed and turn rate from a datum, and the
/// messages robot_localization's dual-EKF example reads of it (topics
/// `imu/data`, `odometry/wheel`, `gps/fix`), noise-free: each carries the
/// covariance a real sensor of its kind would, so that a filter weighs them
/// as it would real ones, and its errors come from the fusion alone.
///
/// - IMU: orientation as an IMU reads it (yaw 0 facing magnetic north,
///   i.e. ENU yaw minus the declination and the yaw offset, the navsat
///   transform's convention), body rates, specific force (centripetal `v ω`
///   sideways, gravity up).
/// - Wheels: odometry with the body twist (its pose unused).
/// - GPS: the position on WGS84, through geo3d's local frame at the datum.
#[derive(Clone, Debug, PartialEq)]
pub struct Drive {
    /// Latitude, longitude (degrees) and height (m) of the start.
    pub datum: (f64, f64, f64),
    /// Speed, m/s.
    pub speed: f64,
    /// Turn rate, rad/s (0: a straight line).
    pub turn_rate: f64,
    /// ENU heading at the start, rad.
    pub heading: f64,
    /// The magnetic declination and yaw offset the IMU's yaw leaves out.
    pub declination_and_offset: f64,
}

impl Drive {
    /// Position (ENU from the datum) and ENU yaw at time `t`.
    pub fn truth(&self, t: f64) -> (Vector3<f64>, f64) {
        let (v, w, psi0) = (self.speed, self.turn_rate, self.heading);
        let yaw = psi0 + w * t;
        if w == 0.0 {
            return (Vector3::new(v * t * psi0.cos(), v * t * psi0.sin(), 0.0), yaw);
        }
        (Vector3::new((v / w) * (yaw.sin() - psi0.sin()), -(v / w) * (yaw.cos() - psi0.cos()), 0.0), yaw)
    }

    /// The messages over `seconds` at `imu_hz`, `wheel_hz` and `gps_hz`
    /// (whole divisors of `imu_hz`), in time order, from the first IMU
    /// period on.
    pub fn messages(&self, seconds: f64, imu_hz: u32, wheel_hz: u32, gps_hz: u32) -> Vec<(f64, &'static str, Message)> {
        let frame = LocalFrame::new(Geodetic::new(self.datum.0, self.datum.1, self.datum.2));
        let var = |s: f64| Matrix3::identity() * (s * s);
        let (v, w) = (self.speed, self.turn_rate);
        let steps = (seconds * imu_hz as f64).round() as u32;
        let mut out = Vec::new();
        for k in 1..=steps {
            let t = k as f64 / imu_hz as f64;
            let (p, yaw) = self.truth(t);
            out.push((
                t,
                "imu/data",
                Message::Imu(ImuMsg {
                    orientation: UnitQuaternion::from_euler_angles(0.0, 0.0, yaw - self.declination_and_offset),
                    orientation_covariance: var(0.01),
                    angular_velocity: Vector3::new(0.0, 0.0, w),
                    angular_velocity_covariance: var(0.01),
                    linear_acceleration: Vector3::new(0.0, v * w, 9.80665),
                    linear_acceleration_covariance: var(0.05),
                }),
            ));
            if k % (imu_hz / wheel_hz.max(1)) == 0 {
                let twist = TwistMsg {
                    linear: Vector3::new(v, 0.0, 0.0),
                    angular: Vector3::new(0.0, 0.0, w),
                    covariance: Matrix6::identity() * 1e-4,
                };
                let pose = PoseMsg {
                    position: Vector3::zeros(),
                    orientation: UnitQuaternion::identity(),
                    covariance: Matrix6::identity(),
                };
                out.push((t, "odometry/wheel", Message::Odometry(OdometryMsg { pose, twist })));
            }
            if k % (imu_hz / gps_hz.max(1)) == 0 {
                let g = frame.geodetic_of(Enu::new(p.x, p.y, p.z));
                out.push((
                    t,
                    "gps/fix",
                    Message::Fix(FixMsg {
                        latitude: g.lat_deg,
                        longitude: g.lon_deg,
                        altitude: g.height_m,
                        covariance: var(0.5),
                    }),
                ));
            }
        }
        out
    }
}
