//! One tilt axis from a gyro and an accelerometer: the complementary blend
//! swept from gyro only to accelerometer only, against the Kalman filter that
//! estimates the gyro's bias.
//!
//! ```text
//! cargo run --release --example gyro_accel_fusion
//! ```
//!
//! A 100 Hz IMU tilts back and forth for 60 s. The gyro reads the rate with a
//! constant bias of 0.02 rad/s (1.15 °/s) and white noise; the accelerometer's
//! tilt `atan2(a_y, a_z)` reads the angle with 2.9° of noise (vibration, and
//! accelerations it cannot tell from gravity). The noise comes from a seeded
//! RNG (seed 11), so every run prints the same table.
//!
//! The complementary filter `θ = (1 - w)(θ + ω dt) + w a` blends the two with
//! a weight `w` for the accelerometer: `w = 0` integrates the gyro and drifts
//! with its bias, `w = 1` is the shaky accelerometer, and in between the bias
//! leaves a steady offset `(1 - w) b dt / w`. The table sweeps `w` and holds
//! each result against that closed form. The Kalman filter on
//! `[angle, bias]` (gyro rate as the input, accelerometer angle as the
//! measurement) learns the bias and removes the offset; its steady angle gain
//! is the blend weight it chose. The plot (`target/plots/gyro_accel_fusion.svg`)
//! shows the angle tracks, the errors, and the bias estimates.

use estim_lab::gyro_accel_fusion;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    gyro_accel_fusion::run(false)?.print();
    Ok(())
}
