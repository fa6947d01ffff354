//! Every back-end on one problem, in one table: the evaluation helper
//! (`estim::evaluate::Scorecard`) on the robot beacon problem.
//!
//! ```text
//! cargo run --release --example compare
//! ```
//!
//! The problem is `robot_beacons`' (a unicycle among four beacons, one
//! range+bearing reading a step, 700 steps), simulated 100 times by
//! `estim::evaluate::MonteCarlo` (seed 31; each run its own generator, the
//! runs across the cores, the table the same on any number of them). The same models run under dead reckoning, the EKF with the models'
//! analytic Jacobians and with derived ones, the error-state filter, the UKF
//! with Merwe and with Julier sigma points, and the RTS smoother after each
//! filter. The table gives, per method, the RMSE of each named field of the
//! pose, the average NEES and NIS against their 95 % chi-square bands, and
//! the time per step.
//!
//! Plot: `target/plots/compare_nees.svg` (each filter's NEES averaged over
//! the runs, over time, inside its band, with the EKF's smoother beside).

use estim_lab::compare;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    compare::run(false)?.print();
    Ok(())
}
