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
//! same kind of filter. Our run's figures (0.12 / 0.16 / 0.25 deg at PX4's
//! default 10 ms filter period, 0.15 / 0.14 / 0.30 at every IMU row) are
//! not asserted beyond the targets, which both runs must meet; the
//! down-sampling may move no axis by half the roll and pitch target
//! (0.1 deg). The 8 ms lag is this log's, from matching EKF2's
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
    // the filter at every IMU row: the same targets, and close
    let every = o.every_row.rms;
    println!("every IMU row {every:?} deg");
    assert!(every[0] <= 0.2 && every[1] <= 0.2 && every[2] <= 1.5, "{every:?}");
    assert!((0..3).all(|i| (every[i] - ours[i]).abs() < 0.1), "{every:?} against {ours:?}");
    assert!((o.flight.settings.filter_period - 0.01).abs() < 1e-12, "PX4's default period for a CSV folder");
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

/// The ULog file as PX4 wrote it and pyulog's CSV export of it are one
/// flight: every IMU row, magnetometer and baro sample and PX4 attitude the
/// same. The log holds `f32`s; the CSV their shortest decimals, which read
/// back to the same `f32` but not to the same `f64`, so values are compared
/// as the `f32` they are, times (integer microseconds) exactly, and PX4's
/// quaternions (normalised on reading) to 1e-6. (The ULog reader's own
/// columns are held against the CSVs cell by cell in estim-drone's suite.)
#[test]
fn the_ulog_file_and_its_csv_export_are_the_same_flight() {
    let dir = Path::new(px4_flight::DEFAULT_DIR);
    let ulog = dir.join("sample.ulg");
    if !ulog.is_file() {
        println!("skipped: {} not found", ulog.display());
        return;
    }
    let (a, b) = (Flight::load_ulog(&ulog).unwrap(), Flight::load(dir).unwrap());
    let f32s = |v: &nalgebra::Vector3<f64>| v.map(|x| x as f32);
    assert_eq!(a.imu.len(), b.imu.len());
    for (x, y) in a.imu.iter().zip(&b.imu) {
        assert!(x.t == y.t && f32s(&x.rate) == f32s(&y.rate) && f32s(&x.accel) == f32s(&y.accel), "IMU at {} s", x.t);
        assert!(x.gyro_dt as f32 == y.gyro_dt as f32 && x.accel_dt as f32 == y.accel_dt as f32, "dt at {} s", x.t);
    }
    assert_eq!(a.mag.len(), b.mag.len());
    for (x, y) in a.mag.iter().zip(&b.mag) {
        assert!(x.0 == y.0 && f32s(&x.1) == f32s(&y.1), "magnetometer at {} s", x.0);
    }
    assert_eq!(a.baro.len(), b.baro.len());
    assert_eq!(a.px4.len(), b.px4.len());
    for (x, y) in a.px4.iter().zip(&b.px4) {
        assert!(x.0 == y.0 && (x.1.coords - y.1.coords).norm() < 1e-6, "PX4 attitude at {} s", x.0);
    }
    assert_eq!(a.px4_rates.len(), b.px4_rates.len());
    assert_eq!((a.t0_us, a.mag_repeats), (b.t0_us, b.mag_repeats));
    // and a file that is not a ULog is a typed error naming it
    let not_ulog = dir.join("sample_vehicle_attitude_0.csv");
    match Flight::load_ulog(&not_ulog) {
        Err(DataError::Ulog(path, e)) => assert!(path == not_ulog && e.offset == 0, "{e}"),
        other => panic!("expected a ULog error, got {:?}", other.err()),
    }
}

/// PX4's current layout, in a ULog built here byte by byte (PX4's "ULog
/// File Format"): `sensor_combined` without the magnetometer and baro, its
/// integration intervals in microseconds (`uint32_t`), and the magnetometer
/// and baro in `vehicle_magnetometer` and `vehicle_air_data`. The flight
/// read from it holds the values written, intervals in seconds, and the
/// run's settings the parameters written (`EKF2_MAG_DECL` in degrees,
/// `EKF2_PREDICT_US` in µs); a declination out of range is a typed error
/// naming the parameter.
#[test]
fn the_current_ulog_layout_reads_with_its_own_magnetometer_and_baro_topics() {
    let (n, step) = (500u64, 4000u64);
    let path = std::env::temp_dir().join(format!("estim_current_layout_{}.ulg", std::process::id()));
    std::fs::write(&path, current_layout(n, step, 12.5, 20_000)).unwrap();
    let flight = Flight::load_ulog(&path).unwrap();
    let t0 = 5_000_000u64;
    assert_eq!(flight.imu.len(), n as usize);
    assert_eq!(flight.t0_us, t0 as f64);
    let first = &flight.imu[0];
    assert_eq!((first.gyro_dt, first.accel_dt), (step as f64 * 1e-6, step as f64 * 1e-6));
    assert_eq!(first.rate.map(|x| x as f32), nalgebra::Vector3::new(0.001f32, -0.002, 0.0005));
    // every magnetometer sample new (the field changes each time), at its own time
    assert_eq!(flight.mag.len(), (n / 5) as usize);
    assert_eq!(flight.mag[3].0, 3.0 * 5.0 * step as f64 * 1e-6);
    assert_eq!(flight.mag[3].1[2] as f32, 0.4 + 15.0 * 1e-4);
    assert_eq!(flight.baro.len(), (n / 10) as usize);
    assert_eq!(flight.baro[2], (2.0 * 10.0 * step as f64 * 1e-6, f64::from(100.0f32 + 20.0 * 0.01)));
    assert_eq!(flight.px4.len(), (n / 5) as usize);
    let s = &flight.settings;
    assert_eq!((s.declination, s.filter_period), (f64::from(12.5f32).to_radians(), 20_000.0 * 1e-6));
    assert_eq!(s.source, ["EKF2_MAG_DECL", "EKF2_PREDICT_US"]);
    std::fs::write(&path, current_layout(n, step, 250.0, 20_000)).unwrap();
    match Flight::load_ulog(&path) {
        Err(DataError::BadParameter { name, value, .. }) => assert_eq!(name, "EKF2_MAG_DECL", "{value}"),
        Err(e) => panic!("a declination of 250 deg: {e}"),
        Ok(_) => panic!("a declination of 250 deg read"),
    }
    std::fs::remove_file(&path).ok();
}

/// The current-layout log of the test above: `n` IMU rows `step` µs apart,
/// with parameters `EKF2_MAG_DECL` (deg) and `EKF2_PREDICT_US` (µs).
fn current_layout(n: u64, step: u64, declination: f32, predict_us: i32) -> Vec<u8> {
    fn msg(kind: u8, body: &[u8]) -> Vec<u8> {
        let mut m = (body.len() as u16).to_le_bytes().to_vec();
        m.push(kind);
        m.extend_from_slice(body);
        m
    }
    let mut f = b"ULog\x01\x12\x35\x01".to_vec();
    f.extend_from_slice(&0u64.to_le_bytes());
    f.extend(msg(b'F', b"sensor_combined:uint64_t timestamp;float[3] gyro_rad;uint32_t gyro_integral_dt;int32_t accelerometer_timestamp_relative;float[3] accelerometer_m_s2;uint32_t accelerometer_integral_dt;uint8_t accelerometer_clipping;uint8_t[3] _padding0;"));
    f.extend(msg(b'F', b"vehicle_magnetometer:uint64_t timestamp;uint64_t timestamp_sample;uint32_t device_id;float[3] magnetometer_ga;uint8_t calibration_count;uint8_t[3] _padding0;"));
    f.extend(msg(b'F', b"vehicle_air_data:uint64_t timestamp;uint64_t timestamp_sample;uint32_t baro_device_id;float baro_alt_meter;float baro_temp_celcius;float baro_pressure_pa;float rho;"));
    f.extend(msg(b'F', b"vehicle_attitude:uint64_t timestamp;uint64_t timestamp_sample;float[4] q;float[4] delta_q_reset;uint8_t quat_reset_counter;uint8_t[7] _padding0;"));
    for (key, value) in
        [("float EKF2_MAG_DECL", declination.to_le_bytes()), ("int32_t EKF2_PREDICT_US", predict_us.to_le_bytes())]
    {
        let mut p = vec![key.len() as u8];
        p.extend_from_slice(key.as_bytes());
        p.extend_from_slice(&value);
        f.extend(msg(b'P', &p));
    }
    for (id, name) in
        [(0u16, "sensor_combined"), (1, "vehicle_magnetometer"), (2, "vehicle_air_data"), (3, "vehicle_attitude")]
    {
        let mut a = vec![0u8];
        a.extend_from_slice(&id.to_le_bytes());
        a.extend_from_slice(name.as_bytes());
        f.extend(msg(b'A', &a));
    }
    let le32 = |x: f32| x.to_le_bytes();
    let t0 = 5_000_000u64;
    for k in 0..n {
        let us = t0 + k * step;
        let mut d = 0u16.to_le_bytes().to_vec();
        d.extend_from_slice(&us.to_le_bytes());
        for g in [0.001f32, -0.002, 0.0005] {
            d.extend_from_slice(&le32(g));
        }
        d.extend_from_slice(&(step as u32).to_le_bytes());
        d.extend_from_slice(&0i32.to_le_bytes());
        for a in [0.0f32, 0.0, -9.80665] {
            d.extend_from_slice(&le32(a));
        }
        d.extend_from_slice(&(step as u32).to_le_bytes());
        d.push(0);
        f.extend(msg(b'D', &d));
        if k % 5 == 0 {
            let mut m = 1u16.to_le_bytes().to_vec();
            m.extend_from_slice(&us.to_le_bytes());
            m.extend_from_slice(&us.to_le_bytes());
            m.extend_from_slice(&7u32.to_le_bytes());
            for b in [0.2f32, 0.0, 0.4 + k as f32 * 1e-4] {
                m.extend_from_slice(&le32(b));
            }
            m.extend_from_slice(&[0, 0, 0, 0]);
            f.extend(msg(b'D', &m));
            let mut q = 3u16.to_le_bytes().to_vec();
            q.extend_from_slice(&us.to_le_bytes());
            q.extend_from_slice(&us.to_le_bytes());
            for c in [1.0f32, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0] {
                q.extend_from_slice(&le32(c));
            }
            q.extend_from_slice(&[0; 8]);
            f.extend(msg(b'D', &q));
        }
        if k % 10 == 0 {
            let mut b = 2u16.to_le_bytes().to_vec();
            b.extend_from_slice(&us.to_le_bytes());
            b.extend_from_slice(&us.to_le_bytes());
            b.extend_from_slice(&3u32.to_le_bytes());
            for x in [100.0f32 + k as f32 * 0.01, 20.0, 101_325.0, 1.2] {
                b.extend_from_slice(&le32(x));
            }
            f.extend(msg(b'D', &b));
        }
    }
    f
}

/// Started in motion: the sample flight from 2.8 s on, inside the 3.5 s
/// in which the board is turned by hand (up to 2.8 rad/s), so the start
/// window is not still. The start levels and heads the window's end, each
/// sample turned into the end's frame by the gyro: against EKF2's own
/// attitude then (the reference, from the whole log), the start must lie
/// within three of its own stated deviations (levelling the window's
/// average instead, as before, put it 20 deg off against a 5.7 deg
/// deviation). The complementary filter started there stays within 0.5,
/// 0.5 and 3 deg RMS of EKF2 over the rest of the flight (it was 2.4, 0.4
/// and 4.3 from the average's start).
#[test]
fn a_start_in_motion_levels_the_end_of_its_window() {
    let dir = Path::new(px4_flight::DEFAULT_DIR);
    if !dir.join("sample_sensor_combined_0.csv").is_file() {
        println!("skipped: no PX4 log at {}", dir.display());
        return;
    }
    let mut flight = Flight::load(dir).unwrap();
    let from = 2.8;
    flight.imu.retain(|r| r.t >= from);
    flight.mag.retain(|m| m.0 >= from);
    flight.baro.retain(|b| b.0 >= from);
    let o = px4_flight::evaluate_flight(flight, false).unwrap();
    assert!(!o.start.still, "the start window is in motion");
    let px4 = px4_flight::px4_at(&o.flight.px4, o.start.t).unwrap();
    let off = o.start.attitude.angle_to(&px4);
    let cf = o.cf_vs_px4.rms;
    println!(
        "start in motion at {from} s: {:.2} deg from EKF2 (deviation {:.2} deg); complementary {cf:?} deg; error-state {:?} deg",
        off.to_degrees(),
        o.start.attitude_std.to_degrees(),
        o.ours_vs_px4.rms
    );
    assert!(off < 3.0 * o.start.attitude_std, "{} deg off", off.to_degrees());
    assert!(cf[0] < 0.5 && cf[1] < 0.5 && cf[2] < 3.0, "{cf:?}");
}
