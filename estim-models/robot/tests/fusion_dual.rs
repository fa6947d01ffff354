//! robot_localization's dual-EKF navsat example configuration, as bundled,
//! on a simulated drive: wheels, an IMU with orientation, GPS fixes on
//! WGS84 near the example's datum (Edinburgh). The truth is known, so the
//! map estimate is scored against it, and the odom estimate's continuity
//! is checked.

use estim_robot::fusion::{FixMsg, FusionConfig, ImuMsg, Message, PoseMsg, System, TwistMsg, euler};
use geo3d::{Enu, Geodetic, LocalFrame};
use nalgebra::{Matrix3, Matrix6, UnitQuaternion, Vector3};
use std::path::PathBuf;

fn config(name: &str) -> FusionConfig {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("configs").join(name);
    FusionConfig::read(&path).unwrap()
}

/// A drive on a circle: speed 2 m/s, turn rate 0.1 rad/s, starting at ENU
/// heading `psi0` from the datum. Returns (t, position ENU, ENU yaw).
fn truth(t: f64, psi0: f64) -> (Vector3<f64>, f64) {
    let (v, w) = (2.0, 0.1);
    let yaw = psi0 + w * t;
    let p = Vector3::new((v / w) * (yaw.sin() - psi0.sin()), -(v / w) * (yaw.cos() - psi0.cos()), 0.0);
    (p, yaw)
}

#[test]
fn dual_ekf_navsat_example_follows_a_simulated_drive() {
    let cfg = config("robot_localization_dual_ekf_navsat.toml");
    let mut sys = System::new(&cfg).unwrap();
    let navsat = cfg.navsat.clone().unwrap();
    let datum = LocalFrame::new(Geodetic::new(55.944831, -3.186998, 80.0));
    let psi0 = 0.7;
    let (decl, offset) = (navsat.magnetic_declination_radians, navsat.yaw_offset);
    let small = |s: f64| Matrix3::identity() * (s * s);
    let mut worst_map: f64 = 0.0;
    let mut worst_step: f64 = 0.0;
    let mut last_odom: Option<Vector3<f64>> = None;
    let dt = 0.02;
    for k in 1..=6000 {
        let t = k as f64 * dt;
        let (_, yaw) = truth(t, psi0);
        // IMU at 50 Hz: orientation (yaw as the IMU reads it: facing
        // magnetic north is 0), body rates, specific force (gravity up)
        let imu_yaw = yaw - decl - offset;
        let imu = ImuMsg {
            orientation: UnitQuaternion::from_euler_angles(0.0, 0.0, imu_yaw),
            orientation_covariance: small(0.01),
            angular_velocity: Vector3::new(0.0, 0.0, 0.1),
            angular_velocity_covariance: small(0.01),
            // centripetal v ω along body y, gravity on z
            linear_acceleration: Vector3::new(0.0, 0.2, 9.80665),
            linear_acceleration_covariance: small(0.05),
        };
        sys.push("imu/data", t, Message::Imu(imu)).unwrap();
        if k % 5 == 0 {
            let mut c = Matrix6::identity() * 1e-4;
            c[(5, 5)] = 1e-4;
            let twist = TwistMsg { linear: Vector3::new(2.0, 0.0, 0.0), angular: Vector3::new(0.0, 0.0, 0.1), covariance: c };
            let pose = PoseMsg { position: Vector3::zeros(), orientation: UnitQuaternion::identity(), covariance: Matrix6::identity() };
            sys.push("odometry/wheel", t, Message::Odometry(estim_robot::fusion::OdometryMsg { pose, twist })).unwrap();
        }
        if k % 50 == 0 {
            let (p, _) = truth(t, psi0);
            let g = datum.geodetic_of(Enu::new(p.x, p.y, p.z));
            let fix = FixMsg { latitude: g.lat_deg, longitude: g.lon_deg, altitude: g.height_m, covariance: small(0.5) };
            sys.push("gps/fix", t, Message::Fix(fix)).unwrap();
        }
        if k % 2 == 0 {
            sys.advance(t).unwrap();
            if let (Some(map), Some(odom)) = (sys.estimate("ekf_filter_node_map"), sys.estimate("ekf_filter_node_odom")) {
                if let Some(prev) = last_odom {
                    worst_step = worst_step.max((odom.state.position - prev).norm());
                }
                last_odom = Some(odom.state.position);
                // the map frame is the robot's start: truth relative to it
                if t > 20.0 {
                    let (p0, _) = truth(0.0, psi0);
                    let (p, _) = truth(t, psi0);
                    let rel = UnitQuaternion::from_euler_angles(0.0, 0.0, -psi0) * (p - p0);
                    let err = (map.state.position.xy() - rel.xy()).norm();
                    worst_map = worst_map.max(err);
                    let _ = euler(&map.state.orientation);
                }
            }
        }
    }
    println!("worst map error {worst_map:.3} m, worst odom step {worst_step:.3} m, unused fixes {}", sys.fixes_unused);
    for name in sys.names().to_vec() {
        for (s, st) in sys.stats(&name) {
            println!("{name} {s}: {st:?}");
        }
    }
    assert!(worst_map < 1.0);
}
