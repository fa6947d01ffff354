//! The real PX4 flight (`../shared/data/px4`, PX4 pyulog's sample log):
//! the drone crate's error-state filter against PX4 EKF2's own
//! `vehicle_attitude`, beside the fixed-gain complementary filter; and a
//! malformed log giving a typed error with file and line.
//!
//! Where the expected numbers come from: issue 4 sets the targets (RMS
//! difference from EKF2 at most 0.2, 0.2 and 1.5 deg in roll, pitch and
//! yaw, and below the complementary filter on every axis) and quotes 0.22,
//! 0.29 and 2.57 deg for its complementary filter; ours reproduces that to
//! within 0.05 deg in roll and pitch and 0.6 deg in yaw (its gains are not
//! given), which the test holds loosely so it checks the reference is the
//! same kind of filter. Our run's figures (0.15 / 0.14 / 0.30 deg; 0.09 /
//! 0.13 / 0.29 with EKF2's 8 ms publication lag out) are not asserted
//! beyond the targets. The 8 ms lag is this log's, from matching EKF2's
//! published body rates to the gyro's; the test allows 4 to 12 ms.

use estim_lab::px4_flight;
use estim_lab::table::TableError;

use px4_flight::{DataError, Flight, evaluate};
use std::path::{Path, PathBuf};

#[test]
fn error_state_beats_the_complementary_filter_and_meets_the_targets() {
    let dir = Path::new(px4_flight::DEFAULT_DIR);
    if !dir.join("sample_sensor_combined_0.csv").is_file() {
        println!("skipped: no PX4 log at {}", dir.display());
        return;
    }
    let o = evaluate(dir, false).expect("the shared PX4 log reads and runs");
    let (ours, cf) = (o.ours_vs_px4.rms, o.cf_vs_px4.rms);
    println!("error-state {ours:?} deg, complementary {cf:?} deg");
    for (axis, name) in ["roll", "pitch", "yaw"].iter().enumerate() {
        assert!(ours[axis] < cf[axis], "{name}: error-state {} not below complementary {}", ours[axis], cf[axis]);
    }
    assert!(ours[0] <= 0.2 && ours[1] <= 0.2 && ours[2] <= 1.5, "targets 0.2 / 0.2 / 1.5 deg: {ours:?}");
    // the complementary filter is the kind: 0.22 / 0.29 / 2.57 deg
    assert!((cf[0] - 0.22).abs() < 0.1 && (cf[1] - 0.29).abs() < 0.1 && (cf[2] - 2.57).abs() < 1.0, "{cf:?}");
    // the log as described in ../shared/data/README.md: no baro, the mag repeats
    assert!(o.flight.baro.is_empty());
    assert!(o.flight.mag_repeats > 0 && o.flight.mag.len() < o.flight.imu.len());
    assert!(o.start.still, "the first second is still");
    assert_eq!(o.ours.mag_rejected, 0);
    // EKF2's stamps lag its IMU samples (found from its rates alone, 8 ms
    // here); with the lag out, the targets hold too
    let (lag, ours, cf) = o.lagged.as_ref().expect("vehicle_attitude has body rates");
    assert!((0.004..=0.012).contains(lag), "lag {lag} s");
    assert!((0..3).all(|i| ours.rms[i] < cf.rms[i]) && ours.rms[0] <= 0.2 && ours.rms[1] <= 0.2 && ours.rms[2] <= 1.5);
}

/// A scratch folder with the two files the example reads.
fn scratch(name: &str, combined: &str, attitude: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("estim-px4-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("sample_sensor_combined_0.csv"), combined).unwrap();
    std::fs::write(dir.join("sample_vehicle_attitude_0.csv"), attitude).unwrap();
    dir
}

const HEADER: &str = "timestamp,gyro_rad[0],gyro_rad[1],gyro_rad[2],gyro_integral_dt,accelerometer_timestamp_relative,accelerometer_m_s2[0],accelerometer_m_s2[1],accelerometer_m_s2[2],accelerometer_integral_dt,magnetometer_timestamp_relative,magnetometer_ga[0],magnetometer_ga[1],magnetometer_ga[2],baro_timestamp_relative,baro_alt_meter,baro_temp_celcius";
const ATTITUDE: &str = "timestamp,rollspeed,pitchspeed,yawspeed,q[0],q[1],q[2],q[3]\n0,0,0,0,1,0,0,0\n";

fn row(t: u64, gyro_x: &str, dt: &str) -> String {
    format!("{t},{gyro_x},0,0,{dt},0,0,0,-9.8,0.004,0,0.2,0,0.4,2147483647,0,0\n")
}

#[test]
fn malformed_logs_give_typed_errors_with_file_and_line() {
    // a cell that is not a number, on data line 2 (file line 3)
    let bad = format!("{HEADER}\n{}{}", row(0, "0", "0.004"), row(4000, "abc", "0.004"));
    let dir = scratch("parse", &bad, ATTITUDE);
    match Flight::load(&dir) {
        Err(DataError::Table(TableError::Line { path, line, message })) => {
            assert!(path.ends_with("sample_sensor_combined_0.csv"));
            assert_eq!(line, 3);
            assert!(message.contains("`gyro_rad[0]`"), "{message}");
        }
        other => panic!("expected a parse error, got {:?}", other.err()),
    }
    // time going back
    let back = format!("{HEADER}\n{}{}", row(8000, "0", "0.004"), row(4000, "0", "0.004"));
    let dir = scratch("back", &back, ATTITUDE);
    assert!(matches!(Flight::load(&dir), Err(DataError::TimeBackwards { line: 3, .. })));
    // an integration interval that is not positive
    let zero = format!("{HEADER}\n{}", row(0, "0", "0"));
    let dir = scratch("dt", &zero, ATTITUDE);
    assert!(matches!(Flight::load(&dir), Err(DataError::Invalid { line: 2, .. })));
    // a missing column, a short line, a quaternion that is not unit, no file
    let dir = scratch("column", "timestamp,gyro_rad[0]\n0,0\n", ATTITUDE);
    assert!(matches!(Flight::load(&dir), Err(DataError::Table(TableError::MissingColumn { .. }))));
    let dir = scratch("short", &format!("{HEADER}\n0,0,0\n"), ATTITUDE);
    assert!(matches!(Flight::load(&dir), Err(DataError::Table(TableError::Line { line: 2, .. }))));
    let q = "timestamp,q[0],q[1],q[2],q[3]\n0,2,0,0,0\n";
    let dir = scratch("quaternion", &format!("{HEADER}\n{}", row(0, "0", "0.004")), q);
    let e = Flight::load(&dir).err().expect("a non-unit quaternion is refused");
    assert!(matches!(e, DataError::Invalid { line: 2, .. }));
    assert!(e.to_string().contains("sample_vehicle_attitude_0.csv:2"), "{e}");
    let missing = std::env::temp_dir().join("estim-px4-no-such-folder");
    assert!(matches!(Flight::load(&missing), Err(DataError::Table(TableError::Io { .. }))));
    // a log too short to start from is an error, not a panic
    let dir = scratch("short-log", &format!("{HEADER}\n{}", row(0, "0", "0.004")), ATTITUDE);
    assert!(evaluate(&dir, false).is_err());
}

/// A still vehicle, level and facing north, with a baro: a synthetic log in
/// the same format. The baro is fused, the magnetometer's repeated rows are
/// not, and both filters stay on PX4's (here: the identity) attitude.
#[test]
fn a_still_synthetic_log_with_a_baro_runs_level() {
    let mut combined = format!("{HEADER}\n");
    for k in 0..750u64 {
        let t = k * 4000;
        // a new magnetometer sample every 3rd row, a new baro every 5th
        let (mag_rel, mag_k) = (-((k % 3) as i64) * 4000, k / 3);
        let (baro_rel, baro_k) = (-((k % 5) as i64) * 4000, k / 5);
        let mx = 0.2 + 1e-4 * (mag_k % 7) as f64;
        let alt = 100.0 + 0.01 * (baro_k % 3) as f64;
        combined.push_str(&format!("{t},0,0,0,0.004,0,0,0,-9.80665,0.004,{mag_rel},{mx},0,0.4,{baro_rel},{alt},20\n"));
    }
    let attitude = "timestamp,q[0],q[1],q[2],q[3]\n0,1,0,0,0\n3000000,1,0,0,0\n";
    let dir = scratch("synthetic", &combined, attitude);
    let o = evaluate(&dir, false).expect("a well-formed log runs");
    assert_eq!(o.flight.mag.len(), 250, "one sample per three rows");
    assert_eq!(o.flight.baro.len(), 150, "one sample per five rows");
    assert!(o.start.still);
    // every baro sample after the start is fused, none rejected
    let after_start = o.flight.baro.iter().filter(|b| b.0 > o.start.t).count();
    assert_eq!(o.ours.baro, (after_start, 0));
    for rms in [o.ours_vs_px4.rms, o.cf_vs_px4.rms] {
        assert!(rms.iter().all(|r| *r < 0.05), "{rms:?} deg");
    }
}
