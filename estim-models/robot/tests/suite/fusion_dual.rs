//! robot_localization's dual-EKF navsat example configuration, as bundled,
//! on simulated drives with noise-free sensors: wheels, an IMU with
//! orientation, GPS fixes on WGS84 made from the known ENU truth by geo3d.
//! The map estimate must land on the truth (errors only from the grid's
//! scale factor and the filter's start), the odom one must never jump, and
//! a drive across a UTM zone edge must not move by a zone's width.

use estim_robot::fusion::{Drive, FusionConfig, System, navsat};
use nalgebra::{UnitQuaternion, Vector3};
use std::path::PathBuf;

fn config(name: &str) -> FusionConfig {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("configs").join(name);
    FusionConfig::read(&path).unwrap()
}

struct Outcome {
    /// Largest horizontal map error after 20 s, m.
    map_error: f64,
    /// Largest step between consecutive odom outputs after its first second, m.
    odom_step: f64,
    /// Fixes the transform used.
    fixes_used: usize,
}

/// Drives for `seconds` ([`Drive`]: IMU at 50 Hz, wheels at 10 Hz, GPS at
/// 1 Hz), outputs at 25 Hz.
fn drive(datum: (f64, f64), speed: f64, turn_rate: f64, heading: f64, seconds: f64) -> Outcome {
    let cfg = config("robot_localization_dual_ekf_navsat.toml");
    let mut sys = System::new(&cfg).unwrap();
    let n = cfg.navsat.clone().unwrap();
    let drive = Drive {
        datum: (datum.0, datum.1, 80.0),
        speed,
        turn_rate,
        heading,
        declination_and_offset: n.magnetic_declination_radians + n.yaw_offset,
    };
    let messages = drive.messages(seconds, 50, 10, 1);
    let (mut map_error, mut odom_step, mut last_odom) = (0.0f64, 0.0f64, None::<Vector3<f64>>);
    let mut next = 0;
    let ticks = (seconds * 25.0).round() as usize;
    for k in 1..=ticks {
        let t = k as f64 / 25.0;
        while next < messages.len() && messages[next].0 <= t + 1e-12 {
            let (tm, topic, m) = &messages[next];
            sys.push(topic, *tm, m.clone()).unwrap();
            next += 1;
        }
        sys.advance(t).unwrap();
        let (Some(map), Some(odom)) = (sys.estimate("ekf_filter_node_map"), sys.estimate("ekf_filter_node_odom"))
        else {
            continue;
        };
        if let Some(prev) = last_odom {
            // from its first second on (the first readings start it)
            if t > 1.0 {
                odom_step = odom_step.max((odom.state.position - prev).norm());
            }
        }
        last_odom = Some(odom.state.position);
        if t > 20.0 {
            // the map frame is the robot's start: the truth seen from it
            let (p, _) = drive.truth(t);
            let seen = UnitQuaternion::from_euler_angles(0.0, 0.0, -heading) * p;
            map_error = map_error.max((map.state.position.xy() - seen.xy()).norm());
        }
    }
    let fixes = seconds.round() as usize;
    Outcome { map_error, odom_step, fixes_used: fixes - sys.fixes_unused }
}

#[test]
fn dual_ekf_navsat_example_follows_a_drive_at_its_datum() {
    // the example's own place (Edinburgh, declination 0.0429 rad), a circle
    // of 20 m radius at 2 m/s for two minutes
    let o = drive((55.944831, -3.186998), 2.0, 0.1, 0.7, 120.0);
    // noise-free data: what is left is the UTM scale factor (k - 1 = -4e-4
    // here: 1.6 cm at 40 m) and the filter's lag between fixes (the map
    // filter's Q makes it follow each fix); a heading off by the declination
    // (2.5°) would be 1.7 m at the circle's far side, the convergence (0.15°)
    // taken with the wrong sign 0.25 m (tried: 0.252 m)
    assert!(o.map_error < 0.1, "map error {} m", o.map_error);
    // odom never jumps: a step is at most the distance driven in one output
    // period (2 m/s over 0.04 s), with 10 % to spare
    assert!(o.odom_step <= 2.0 * 0.04 * 1.1, "odom step {} m", o.odom_step);
    // the transform waits for its delay (3 s) and uses every fix after it
    assert_eq!(o.fixes_used, 120 - 3);
}

#[test]
fn a_drive_across_a_utm_zone_edge_does_not_jump() {
    // 236 m west of the 6° E zone edge at 45° N, driving east at 5 m/s for
    // 2 minutes: 364 m into zone 32. The meridian convergence there is 2.1°
    // (γ ≈ Δλ sin φ): ignored, the track would bend by 22 m over 600 m; a
    // fix in its own zone would be 470 km away.
    let datum = (45.0, 5.997);
    assert_eq!(navsat::utm_zone(datum.0, datum.1).unwrap(), 31);
    assert_eq!(navsat::utm_zone(45.0, 6.004).unwrap(), 32);
    let o = drive(datum, 5.0, 0.0, 0.0, 120.0);
    // the scale factor at 3° from the central meridian is 1.0006: 0.36 m
    // over 600 m of drive
    assert!(o.map_error < 0.5, "map error {} m", o.map_error);
    assert_eq!(o.fixes_used, 120 - 3);
}
