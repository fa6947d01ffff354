//! The KITTI example on the real drive (when `../shared/data/kitti` is
//! there), and its reader on malformed files.
//!
//! Where the expected numbers come from:
//!
//! - linear interpolation between the kept fixes, scored over all 235
//!   held-out fixes (the last held at the last kept fix), gives 1.00 m
//!   horizontal RMSE and a median of 0.42 m: the reference figure quoted
//!   with the data (issue 4), which the scoring must reproduce;
//! - the fusion must beat interpolation's RMSE on the same fixes clearly:
//!   here "clearly" is by at least a factor of two (the run gives 0.31 m
//!   against 1.00 m).

use estim_lab::kitti_ins;
use estim_lab::table::TableError;

use approx::assert_abs_diff_eq;
use kitti_ins::{DataError, Kitti};
use std::path::{Path, PathBuf};

#[test]
fn fusion_beats_interpolation_on_the_real_drive() {
    let dir = Path::new(kitti_ins::DEFAULT_DIR);
    if !dir.is_dir() {
        println!("skipped: no KITTI data at {} (see ../shared/data/README.md)", dir.display());
        return;
    }
    let (report, outcome) = kitti_ins::run_on(dir).expect("the KITTI run");
    println!("{}", report.body);
    // the reference: 1.00 m horizontal RMSE, median 0.42 m
    assert_abs_diff_eq!(outcome.interpolation_all.horizontal_rmse, 1.00, epsilon = 0.005);
    assert_abs_diff_eq!(outcome.interpolation_all.horizontal_median, 0.42, epsilon = 0.005);
    assert_eq!(outcome.interpolation_all.count, 235);
    // every method scored on the same held-out fixes
    let n = outcome.interpolation.count;
    assert_eq!(n, 234);
    for s in [outcome.filtered, outcome.smoothed, outcome.nhc_filtered, outcome.nhc_smoothed, outcome.dead_reckoning] {
        assert_eq!(s.count, n);
    }
    // the causal filter beats interpolation clearly, the smoother more so,
    // and dead reckoning alone is hopeless
    let interpolation = outcome.interpolation.horizontal_rmse;
    assert!(outcome.filtered.horizontal_rmse < 0.5 * interpolation, "{:?}", outcome.filtered);
    assert!(outcome.nhc_filtered.horizontal_rmse < 0.5 * interpolation, "{:?}", outcome.nhc_filtered);
    assert!(outcome.smoothed.horizontal_rmse < outcome.filtered.horizontal_rmse);
    assert!(outcome.filtered.horizontal_median < outcome.interpolation.horizontal_median);
    assert!(outcome.dead_reckoning.horizontal_rmse > 10.0 * interpolation);
}

/// A fresh folder under the system's temporary directory.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("estim-kitti-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a scratch folder");
    dir
}

/// A still drive: `imu_rows` IMU samples at 100 Hz from t = 100 s, the
/// metadata as the real drive has it, and the GPS file `gps`.
fn write_drive(dir: &Path, imu_rows: usize, gps: &str) {
    let mut imu = String::from("Time dt accelX accelY accelZ omegaX omegaY omegaZ\n");
    for k in 0..imu_rows {
        imu.push_str(&format!("{} 0.01 0.0 0.0 9.80665 0.0 0.0 0.0\n", 100.0 + 0.01 * k as f64));
    }
    std::fs::write(dir.join(kitti_ins::IMU_FILE), imu).unwrap();
    std::fs::write(
        dir.join(kitti_ins::METADATA_FILE),
        "BodyPtx BodyPty BodyPtz BodyPrx BodyPry BodyPrz AccelerometerSigma GyroscopeSigma IntegrationSigma \
         AccelerometerBiasSigma GyroscopeBiasSigma AverageDeltaT\n0 0 0 0 0 0 0.01 0.000175 0 0.000167 2.91e-006 0.01\n",
    )
    .unwrap();
    std::fs::write(dir.join(kitti_ins::GPS_FILE), gps).unwrap();
}

const GOOD_GPS: &str = "Time,X,Y,Z\n100,0,0,0\n101,1,0,0\n102,2,0,0\n103,3,0,0\n104,4,0,0\n105,5,0,0\n106,6,0,0\n";

#[test]
fn a_well_formed_drive_loads() {
    let dir = scratch("good");
    write_drive(&dir, 700, GOOD_GPS);
    let data = Kitti::load(&dir).expect("a valid drive");
    assert_eq!(data.imu.len(), 700);
    assert_eq!(data.gps.len(), 7);
    // FLU to FRD: +9.8 up on z reads as -9.8 on FRD z; ENU x (east) is NED y
    assert_abs_diff_eq!(data.imu[0].accel.z, -9.80665, epsilon = 1e-12);
    assert_abs_diff_eq!(data.gps[1].1.y, 1.0, epsilon = 1e-12);
    // "2.91e-006" parses
    assert_abs_diff_eq!(data.noise.gyro_bias_sigma, 2.91e-6, epsilon = 1e-18);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn malformed_input_gives_a_typed_error_with_file_and_line() {
    let dir = scratch("bad");
    // a cell that is not a number on the GPS file's line 4
    write_drive(&dir, 700, "Time,X,Y,Z\n100,0,0,0\n101,1,0,0\n102,two,0,0\n103,3,0,0\n");
    match Kitti::load(&dir) {
        Err(DataError::Table(TableError::Line { path, line: 4, message })) => {
            assert!(path.ends_with(kitti_ins::GPS_FILE));
            assert!(message.contains("column `x`"), "{message}");
        }
        other => panic!("expected a parse error on line 4, got {:?}", other.err()),
    }
    let message = Kitti::load(&dir).err().map(|e| e.to_string()).unwrap_or_default();
    assert!(message.contains("KittiGps_converted.txt:4"), "{message}");

    // time going back
    write_drive(&dir, 700, "Time,X,Y,Z\n100,0,0,0\n101,1,0,0\n100.5,2,0,0\n103,3,0,0\n");
    assert!(matches!(Kitti::load(&dir), Err(DataError::TimeNotIncreasing { line: 4, .. })));
    // a short line
    write_drive(&dir, 700, "Time,X,Y,Z\n100,0,0,0\n101,1,0\n");
    assert!(matches!(Kitti::load(&dir), Err(DataError::Table(TableError::Line { line: 3, .. }))));
    // a missing column
    write_drive(&dir, 700, "Time,X,Y\n100,0,0\n");
    assert!(
        matches!(Kitti::load(&dir), Err(DataError::Table(TableError::MissingColumn { ref column, .. })) if column == "z")
    );
    // too few fixes
    write_drive(&dir, 700, "Time,X,Y,Z\n100,0,0,0\n101,1,0,0\n");
    assert!(matches!(Kitti::load(&dir), Err(DataError::TooFew { found: 2, needed: 6, .. })));
    // a NaN in the IMU file
    write_drive(&dir, 700, GOOD_GPS);
    let imu = std::fs::read_to_string(dir.join(kitti_ins::IMU_FILE)).unwrap().replacen("9.80665", "NaN", 3);
    std::fs::write(dir.join(kitti_ins::IMU_FILE), imu).unwrap();
    // (the table's column names are matched in lower case)
    assert!(matches!(
        Kitti::load(&dir),
        Err(DataError::Table(TableError::Line { line: 2, ref message, .. })) if message.contains("`accelz`")
    ));
    // a noise figure that is not positive
    write_drive(&dir, 700, GOOD_GPS);
    let meta = std::fs::read_to_string(dir.join(kitti_ins::METADATA_FILE))
        .unwrap()
        .replace(" 0.01 0.000175", " -0.01 0.000175");
    std::fs::write(dir.join(kitti_ins::METADATA_FILE), meta).unwrap();
    assert!(matches!(Kitti::load(&dir), Err(DataError::OutOfRange { line: 2, column: "AccelerometerSigma", .. })));
    // a missing file
    write_drive(&dir, 700, GOOD_GPS);
    std::fs::remove_file(dir.join(kitti_ins::GPS_FILE)).unwrap();
    assert!(matches!(Kitti::load(&dir), Err(DataError::Table(TableError::Io { .. }))));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_drive_too_short_to_run_is_an_error_not_a_panic() {
    // IMU samples only over the first 0.05 s: the start is found, but no fix
    // after it is reached, so there is nothing to estimate the GPS noise from
    let dir = scratch("short");
    write_drive(&dir, 5, GOOD_GPS);
    assert!(kitti_ins::run_on(&dir).is_err());
    // no IMU sample between the first two kept fixes: no tilt to start from
    let late: String = std::iter::once("Time dt accelX accelY accelZ omegaX omegaY omegaZ".to_string())
        .chain((0..50).map(|k| format!("{} 0.01 0 0 9.8 0 0 0", 103.0 + 0.01 * k as f64)))
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(dir.join(kitti_ins::IMU_FILE), late).unwrap();
    let data = Kitti::load(&dir).expect("it reads");
    assert!(kitti_ins::fuse(&data, (0.1, 0.1), None).is_err());
    assert!(kitti_ins::run_on(&dir).is_err());
    std::fs::remove_dir_all(&dir).ok();
}
