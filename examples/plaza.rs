//! Plaza: a real robot localised by wheel odometry and radio ranges to four
//! beacons, against its ground truth — and what the innovation check said
//! the textbook range filter was missing.
//!
//! ```text
//! cargo run --release --example plaza -- DIR Plaza1
//! ```
//!
//! reads `DIR/Plaza1_{DR,TD,TL,GT}.csv`: any Plaza run (Djugash et al., CMU;
//! the files as GTSAM ships them). With no arguments it reads
//! `../shared/data/plaza` and `Plaza1` if that folder exists. Columns are
//! found by their header names; a missing file or column, a cell that is not
//! a finite number, a short line, odometry or ground truth going back in
//! time, or a range to a beacon the beacon file lacks is reported with the
//! file and line. The logic is in `examples/lab/plaza.rs`.
//!
//! # What runs
//!
//! Odometry (`distance`, `dheading` per 0.2 s step) drives
//! `estim::robot::OdometryMotion` (mid-step heading; error variances grow
//! per metre and per radian), and each range is fused at its own time, the
//! odometry step it falls in split in proportion. The ground truth is used
//! only for the RMSE column (and printed, marked, beside the initial fit).
//!
//! - **R** comes from the log itself: wherever the robot stood still for
//!   5 s or more, the ranges to each beacon are a sample of constant
//!   distance; `NoiseEstimate::pool` pools those groups (outliers beyond
//!   4 robust σ left out), with a chi-square interval. Plaza1: σ = 0.53 m,
//!   95 % interval 0.49 to 0.58 m.
//! - **The start** comes from the ranges, not the ground truth: a
//!   Levenberg-Marquardt fit of the first pose, range scale and offset to
//!   the ranges of the first 25 m, the path in that window taken from
//!   odometry. The filters start where the window closes, with the fit's
//!   covariance mapped along the path plus the odometry noise it ignored;
//!   until then every method reports the fitted path.
//! - **Q** is the odometry model's, from figures usual for wheeled robots
//!   (5 cm per √m in distance, 0.01 rad per √m and 0.05 rad per √rad in
//!   heading), not fitted to the run: the check below is what says they fit.
//!
//! # What the innovation check showed
//!
//! - The textbook EKF and UKF (pose only, ranges as read; 3.4 m RMSE,
//!   worse than dead reckoning's 1.8 m) have an average NIS of 16 against a
//!   band of 0.95..1.05 and a lag-1 autocorrelation of +0.36, and the
//!   verdict on those two is "Q too small (the filter lags) or the motion
//!   model misses something". The mean test says which: the normalised
//!   innovations average +2.9σ, 24 times their band — the ranges read long.
//! - A gate alone (the usual cure for bad ranges) makes it worse: it
//!   rejects 41 % of the ranges, the good ones the biased model cannot
//!   explain, and the RMSE goes to 7.7 m. The trouble is not outliers.
//! - A bias that grows with distance is a scale: a time-of-flight ranger's
//!   propagation-speed error, plus perhaps a fixed delay. With the range
//!   scale and offset in the state (`RangingPose`, `RangingOdometry`,
//!   `CalibratedRangeBeacon`) the check is consistent — NIS 1.02, ρ(1)
//!   −0.01, mean +0.02σ — and the RMSE is 0.36 m (EKF) and 0.38 m (UKF).
//!   The scale settles at 1.066 ± 0.002, the offset at +0.14 ± 0.05 m.
//!   Scored against the ground truth, their average position NEES is 2.4
//!   (2 for a consistent filter; the truth's own error is in it too), where
//!   the textbook filters' is over 300.
//! - What the check did not ask for: nothing says the odometry needs a scale
//!   (the NIS is in band and the innovations white), and fusing each range
//!   at its own time rather than at the odometry sample before it is worth
//!   only 2 cm here (0.386 against 0.364 m), far below what the check can
//!   see. Per beacon, only beacon 1 shows a bias, +0.10σ (5 cm): a
//!   per-beacon offset would be the next refinement, and not worth a state.
//! - The gate is kept: Plaza1 has almost no outliers (0.1 % rejected), but
//!   radio ranges suffer multipath. On a copy of Plaza1 with 5 % of its
//!   ranges made 5-30 m long, the gated filter holds 0.37 m while the
//!   ungated one drifts to 2.2 m; on copies that start late (no long
//!   standing still), read with another scale and offset, or lose a beacon,
//!   it stays at 0.36-0.46 m with no parameter changed.
//!
//! The ground truth's heading is the odometry's own integrated heading (the
//! two agree to 1e-12 rad), so heading errors are not scored.
//!
//! Plots: `target/plots/plaza_tracks.svg` (tracks over the ground truth,
//! then the last minute with the calibrated EKF's 2σ ellipses), `plaza_innovations.svg` (normalised innovations
//! of the textbook, gated and calibrated EKFs with the ±1.96 band),
//! `plaza_error.svg` (position error over time).

use estim_lab::plaza;

use clap::Parser;
use std::path::PathBuf;
use std::process::ExitCode;

/// Plaza: odometry and radio ranges to four beacons, against ground truth.
#[derive(Parser)]
struct Args {
    /// The folder holding NAME_DR.csv, NAME_TD.csv, NAME_TL.csv and NAME_GT.csv
    /// (default: the data beside the repository).
    dir: Option<PathBuf>,
    /// The run's name (Plaza1, Plaza2).
    name: Option<String>,
}

fn main() -> ExitCode {
    let args = Args::parse();
    let result = match (args.dir, args.name) {
        (Some(dir), Some(name)) => plaza::run_on(&dir, &name),
        (None, None) if std::path::Path::new(plaza::DEFAULT_DIR).is_dir() => plaza::run(false),
        _ => {
            eprintln!(
                "give DIR and NAME (reads DIR/NAME_{{DR,TD,TL,GT}}.csv), or neither with the data beside the repository"
            );
            return ExitCode::from(2);
        }
    };
    match result {
        Ok(report) => {
            report.print();
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("plaza: {e}");
            ExitCode::FAILURE
        }
    }
}
