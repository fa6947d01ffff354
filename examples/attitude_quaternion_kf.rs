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

#[path = "lab/attitude_quaternion_kf.rs"]
#[allow(dead_code)] // `run` is the tour's entry
mod attitude_quaternion_kf;
#[path = "lab/px4_flight.rs"]
mod px4_flight;
#[path = "lab/report.rs"]
mod report;
#[path = "plot/svg.rs"]
mod svg;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::args().nth(1).unwrap_or_else(|| px4_flight::DEFAULT_DIR.to_string());
    attitude_quaternion_kf::run_on(std::path::Path::new(&dir))?.print();
    Ok(())
}
