//! 3-D attitude and gyro bias: the error-state Kalman filter against the
//! UKF and the plain EKF, on a simulated consumer IMU.
//!
//! ```text
//! cargo run --release --example attitude_eskf
//! ```
//!
//! The state is `estim::attitude::Attitude` (a unit quaternion, 3 DOF, and a
//! gyro bias: 6 DOF), predicted by `GyroDriven` from 100 Hz gyro readings
//! and corrected at 10 Hz by an accelerometer (gravity in the body frame)
//! and a magnetometer (the earth's field), both `VectorSensor`s. The same
//! three models run under the ESKF (with their analytic Jacobians, and with
//! them hidden so the filter derives them), the EKF (the same filter
//! without the covariance reset after each injection) and the UKF (sigma
//! points by `⊞`, means on the manifold). A fifth line fuses nothing: the
//! gyro alone, drifting with its bias.
//!
//! Two starts: a coarse alignment (2.3° per axis), where every filter is
//! consistent and they agree to a small fraction of their σ, and a cold
//! start (17°), where the linearisation of the first updates is poor and the
//! filters part ways. The truth is a draw from the filters' own prior and
//! noise (seed 2017 + run), so a consistent filter's NEES averages 6.
//!
//! Plot: `target/plots/attitude_eskf.svg` (attitude error per body axis with
//! the ESKF's ±3σ, UKF beside it, and the gyro bias estimate over the truth,
//! for the first run).

use estim_lab::attitude_eskf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    attitude_eskf::run(false)?.print();
    Ok(())
}
