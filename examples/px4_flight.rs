//! A real PX4 flight: attitude from the IMU and magnetometer (and the baro
//! when there is one) with the drone crate's error-state filter, and with a
//! fixed-gain complementary filter, each against PX4 EKF2's own
//! `vehicle_attitude` on the same flight.
//!
//! ```text
//! cargo run --release --example px4_flight -- FILE.ulg
//! cargo run --release --example px4_flight -- DIR
//! ```
//!
//! reads a PX4 ULog file as it is (`estim::drone::ulog`; `sensor_combined`
//! with the magnetometer and baro inside, PX4's older layout, or beside it
//! in `vehicle_magnetometer` and `vehicle_air_data`, the current one), or
//! `DIR/sample_sensor_combined_0.csv` and
//! `DIR/sample_vehicle_attitude_0.csv` (the same topics as pyulog exports
//! them); with no argument `../shared/data/px4` if that folder exists.
//! Columns are found by their header names; a missing file or column, a
//! cell that is not a finite number, a short line, time going back, an
//! integration interval that is not positive or a quaternion that is not
//! unit is reported with the file and line. The logic is in
//! `examples/lab/px4_flight.rs`.
//!
//! # What runs
//!
//! - **The start**, shared by both filters, from the first second of the
//!   log and not from PX4's answer: roll and pitch from the mean specific
//!   force, yaw the magnetic heading of the mean field (declination 0: no
//!   GPS, PX4's `EKF2_MAG_DECL` default). Both filters are scored from the
//!   end of that second. The biases start at zero with PX4's initial
//!   deviations (`EKF2_GBIAS_INIT` 0.1 rad/s, `EKF2_ABIAS_INIT` 0.2 m/s²).
//!   When PX4's at-rest test says that second was still, its sensor noise
//!   is estimated (`NoiseEstimate`) and printed beside PX4's figures.
//! - **The error-state filter** is `Eskf<NavState>` with the `Strapdown`
//!   process of `estim-drone`, predicting on every IMU row with its delta
//!   angle and delta velocity over the rows' integral intervals (a row after
//!   a logging gap also predicts over the gap, its rates held). Noise is
//!   PX4 EKF2's defaults as EKF2 applies them (per IMU step, not as
//!   densities: `Strapdown::px4_per_step`), not fitted to this flight.
//!   Each new magnetometer sample is fused as a magnetic heading (PX4's
//!   choice on the ground), levelled by the filter's roll and pitch, with
//!   `EKF2_HEAD_NOISE` and a 3σ gate; the earth field, magnetometer bias
//!   and wind states are frozen (`Eskf::freeze`), nothing here observes
//!   them. Without GPS the filter does what EKF2 does without aiding, every
//!   0.2 s: fake position at the last known position (0.01 m at rest, 10 m
//!   when moving), and at rest zero velocity (0.2 m/s) and zero rotation
//!   (the mean gyro reading is the bias). At rest is PX4's own test on the
//!   IMU (the delta angle's and delta velocity's sample-to-sample change
//!   and the rate below thresholds for a second), so the accelerometer's
//!   tilt reaches the attitude through the velocity states. A baro, when
//!   the log has one, is fused as height above its first sample.
//! - **The complementary filter** integrates the gyro and pulls the tilt
//!   towards the accelerometer's with gain 0.5/s and the yaw towards the
//!   magnetic heading with 0.1/s; it has no bias estimate.
//!
//! Time stamps: `sensor_combined` and `vehicle_attitude` share PX4's
//! microsecond clock; PX4's quaternion is slerped to each of our IMU-row
//! times, the stamps taken as they are (the headline table). EKF2's stamp
//! is not the time of the IMU sample its state belongs to, though: the body
//! rates `vehicle_attitude` carries match the gyro's best 8 ms later
//! (`publication_lag`, from the rates alone), and with that lag taken out a
//! second table shows most of the handling seconds' difference go (0.09,
//! 0.13, 0.29 deg for ours; 0.19 / 0.29 / 2.15 for the
//! complementary filter). Roll, pitch and yaw are ZYX Euler angles; each difference is
//! wrapped to (-180, 180] degrees, so a yaw near ±180 does not count 360.
//!
//! # What it found (`../shared/data/px4`)
//!
//! RMS difference from PX4 EKF2, roll / pitch / yaw: error-state 0.15 /
//! 0.14 / 0.30 deg, complementary 0.22 / 0.29 / 2.15 deg (issue 4 quotes
//! 0.22 / 0.29 / 2.57 for its complementary filter). The vehicle stands
//! still but for about 4 s of handling (tilts of 20 deg, rates to 2.6
//! rad/s) near the start; during those seconds both filters differ from
//! PX4 by about 0.4 deg in roll, and the complementary filter's missing
//! bias estimate costs it its yaw at rest (a 0.003 rad/s gyro bias over a
//! 10 s heading time constant is 1.7 deg). The heading innovation check
//! says R too large (average NIS 0.01): `EKF2_HEAD_NOISE` 0.3 rad is ten
//! times the 1.8 deg this magnetometer shows at rest, a deliberate
//! robustness margin of PX4's, kept. Fusing all three magnetometer axes
//! instead (`Magnetometer::px4`, the field frozen as measured at the start,
//! PX4's in-flight mode) is printed beside: 0.16 / 0.17 / 0.37 deg.
//!
//! One sensitivity worth knowing: starting the gyro bias at the still
//! second's mean reading with its standard error (7e-5 rad/s) as its
//! deviation, rather than at zero with PX4's 0.1 rad/s, gives 0.35 / 0.21 /
//! 0.76 deg. The handling then leaves a 0.36 deg roll offset that the still
//! remainder of the flight cannot remove (at rest, tilt and the horizontal
//! accelerometer bias are one unknown); PX4's loose start lets the zero
//! rotation updates and the tilt share the correction. Other choices move
//! the figures less and keep the targets: the same PX4 parameters read as
//! densities (`Strapdown::px4`, 16 times the noise) give 0.15 / 0.07 / 0.23
//! deg, a half-second start window 0.14 / 0.17 / 0.31.
//!
//! Plots: `target/plots/px4_flight_attitude.svg` (roll, pitch, yaw of PX4,
//! ours and the complementary filter) and `px4_flight_difference.svg`
//! (each minus PX4, with our filter's ±2σ).

use estim_lab::px4_flight;

use clap::Parser;
use std::path::PathBuf;
use std::process::ExitCode;

/// A real PX4 flight: the error-state INS against EKF2's attitude and a
/// complementary filter.
#[derive(Parser)]
struct Args {
    /// A PX4 ULog file, or the folder holding the flight's sample_*_0.csv
    /// files (default: the data beside the repository).
    dir: Option<PathBuf>,
}

fn main() -> ExitCode {
    let args = Args::parse();
    let result = match args.dir {
        Some(dir) => px4_flight::run_on(&dir),
        None if std::path::Path::new(px4_flight::DEFAULT_DIR).is_dir() => px4_flight::run(false),
        None => {
            eprintln!("give FILE.ulg or DIR (reads DIR/sample_*_0.csv): no data beside the repository");
            return ExitCode::from(2);
        }
    };
    match result {
        Ok(report) => {
            report.print();
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("px4_flight: {e}");
            ExitCode::FAILURE
        }
    }
}
