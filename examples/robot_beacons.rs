//! A ground robot among four beacons: dead reckoning against the EKF and the
//! UKF, fusing range and bearing or range alone.
//!
//! ```text
//! cargo run --release --example robot_beacons
//! ```
//!
//! The robot is `estim::robot::Unicycle` (speed and turn rate, Euler step,
//! `Q = diag(0.002, 0.002, 0.0005)` per step of 0.1 s) driving a wobbly loop
//! among beacons at (5, 5), (-5, 8), (0, -6) and (10, -2). At each step one
//! beacon, in turn, is seen: by `Beacon` (range and bearing, `R = diag(0.1²,
//! 0.02²)`) or by `RangeBeacon` (range alone, σ = 0.1 m). The same models run
//! under dead reckoning (an EKF that only predicts), the EKF and the UKF
//! (Merwe points, α = 0.5, β = 2, κ = 0); the filter loop is written once,
//! generic over the back-end, and the back-end is chosen by one line.
//!
//! The story it tells: without beacons the pose drifts and its covariance
//! says so; with one beacon a step both filters hold the robot to
//! centimetres, and stay consistent — their average NEES sits near the state
//! dimension, 3. Range alone still works: the heading it never measures comes
//! out of how the ranges change as the robot drives. The truth and the
//! readings come from seeded RNGs (seed 7 for the first run, 7 + i for
//! Monte-Carlo run i), so the table is the same on every run.
//!
//! Plots: `target/plots/robot_beacons_range_bearing.svg` and
//! `robot_beacons_range_only.svg` (tracks over the truth with 2σ ellipses),
//! `robot_beacons_error.svg` (position error over time).

use estim_lab::robot_beacons;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    robot_beacons::run(false)?.print();
    Ok(())
}
