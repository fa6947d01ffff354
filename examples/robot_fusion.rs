//! robot_localization without ROS: a configuration file's filter instances
//! run on a data folder, side by side, with `map → odom` between them.
//!
//! ```text
//! cargo run --release --example robot_fusion -- [CONFIG] [DATA_DIR]
//! ```
//!
//! `CONFIG` is a TOML file of robot_localization's parameters (see
//! `estim-models/robot/configs/`; default the first there in name order,
//! `kitti.toml`), `DATA_DIR` a folder in the KITTI or the Plaza layout of
//! `../shared/data/` (default `../shared/data/kitti`).
//!
//! - **KITTI**: the IMU (rates and specific force, no orientation) on topic
//!   `imu`, a non-holonomic prior (`vy = vz = 0`, a car neither slides nor
//!   jumps) on `nonholonomic` at the IMU's rate, and every other GPS fix as
//!   a position on `gps`; the other fixes are held out and scored, against
//!   linear interpolation of the kept ones at the same times.
//! - **Plaza**: wheel odometry as a twist on `wheels`, ranges on `beacons`
//!   (beacon positions from `Plaza1_TL.csv` when the configuration lists
//!   none), scored against the ground truth; every instance starts at the
//!   ground truth's first pose, so the frames coincide there.
//!
//! The data carries no covariances: each sensor's `<name>_covariance` in the
//! configuration gives them. Prints, per instance, the largest step between
//! consecutive outputs and the largest part of a step its own velocity does
//! not explain (a correction's jump: the odom estimate must have none), the
//! errors at the reference, and every sensor's counts; the tracks and `map →
//! odom` over time go to `target/plots/robot_fusion_<layout>.svg`.

use estim_lab::robot_fusion;

use clap::Parser;
use std::path::PathBuf;
use std::process::ExitCode;

/// Runs a robot_localization-style configuration on a data folder.
#[derive(Parser)]
struct Args {
    /// The configuration (TOML).
    config: Option<PathBuf>,
    /// The data folder (KITTI or Plaza layout).
    data: Option<PathBuf>,
}

/// The first configuration in `estim-models/robot/configs/`, in name order.
fn first_config() -> Option<PathBuf> {
    let dir = robot_fusion::configs_dir();
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir).ok()?.filter_map(|e| e.ok().map(|e| e.path())).collect();
    files.retain(|p| p.extension().is_some_and(|e| e == "toml"));
    files.sort();
    files.into_iter().next()
}

fn main() -> ExitCode {
    let args = Args::parse();
    let Some(config_path) = args.config.or_else(first_config) else {
        eprintln!("no configuration given and none in estim-models/robot/configs/");
        return ExitCode::from(2);
    };
    let dir = args.data.unwrap_or_else(|| PathBuf::from(robot_fusion::KITTI_DIR));
    match robot_fusion::report(&config_path, &dir) {
        Ok((report, _)) => {
            report.print();
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("{}: {e}", config_path.display());
            ExitCode::FAILURE
        }
    }
}
