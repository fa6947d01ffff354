//! The seed story's quaternion Kalman filter on a real PX4 flight.
//!
//! ```text
//! cargo run --release --example attitude_quaternion_kf -- [DIR]
//! ```
//!
//! A linear KF on the four numbers of the attitude quaternion: the gyro in
//! the transition (`F = I + dt/2 Ω(ω)`, a time-varying linear model), the
//! attitude the accelerometer (roll, pitch) and the magnetometer (yaw) imply
//! as the measurement (`H = I`), normalised after each step: the seed's last
//! attitude filter. It runs on the flight `px4_flight` reads (DIR, default
//! `../shared/data/px4`) from the same start, and is compared with PX4 EKF2's
//! attitude beside the error-state INS and the complementary filter.
//!
//! Plot: `target/plots/attitude_quaternion_kf.svg` (roll, pitch and yaw of
//! each filter minus PX4's).

use estim_lab::{attitude_quaternion_kf, px4_flight};

use clap::Parser;

/// Attitude from a real PX4 flight's IMU: a linear quaternion KF against the
/// error-state filter and PX4's own estimate.
#[derive(Parser)]
struct Args {
    /// The folder holding the flight's sample_*_0.csv files (default: the
    /// data beside the repository).
    dir: Option<std::path::PathBuf>,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let dir = args.dir.unwrap_or_else(|| px4_flight::DEFAULT_DIR.into());
    attitude_quaternion_kf::run_on(&dir)?.print();
    Ok(())
}
