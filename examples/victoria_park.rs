//! Victoria Park: a car among trees in a Sydney park, mapped by EKF-SLAM
//! with its 151 trees in the state, against odometry alone.
//!
//! ```text
//! cargo run --release --example victoria_park -- [FILE] [--association known|nn|jcbb] [--sensor range-bearing|point] [--sensor-noise FACTOR] [--compressed] [--out DIR]
//! ```
//!
//! reads a GTSAM planar SLAM file (`ODOMETRY` and `LANDMARK` lines; by
//! default `../shared/data/victoria_park/victoria_park.txt`), runs it
//! whole through [`estim::slam::run_slam`] (pose increments compounded,
//! the sightings of each pose as one scan, range and bearing with GTSAM's
//! noise), and with odometry alone. `--linearization fej` (the default)
//! takes every Jacobian at first estimates (Huang, Mourikis and
//! Roumeliotis 2010); `standard` at the latest estimate, as the textbook
//! EKF does. `--odometry-noise ml` (the default) scales the file's odometry
//! covariances by the factor of greatest innovation likelihood (on
//! Victoria Park about 30: the file's are too tight for an EKF); a number
//! gives the factor. `--association known` (the default)
//! uses the file's tree ids; `nn` and `jcbb` ignore them and associate by
//! nearest neighbour or by joint compatibility, the ids then only scoring
//! the result ("agreement": the share of sightings given to their own
//! tree's landmark). `--compressed` runs Guivant and Nebot's compressed
//! filter (local areas of 2.5 times the farthest sighting): the same
//! estimate, to rounding.
//!
//! `--sensor point` models a sighting as the file gives it, a
//! vehicle-frame point with the file's covariance, instead of GTSAM's range
//! and bearing; `--sensor-noise` scales the file's sighting covariances.
//!
//! Prints the time and counts of each run, writes `DIR/poses.csv`
//! (`id,x,y,theta` at every pose id of the file), `DIR/landmarks.csv`
//! (`id,x,y` by the file's tree ids) and `DIR/dead_reckoning_poses.csv`,
//! all in the frame of the first pose, and `DIR/associations.csv`
//! (`line,tree_id,landmark_id`: the map landmark each sighting went to,
//! empty when it was refused or ignored) (default `DIR`:
//! `target/victoria_park`). The plot of track and map with 95 % ellipses
//! goes to `target/plots/victoria_park_map.svg`.

use estim_lab::victoria_park;

use clap::Parser;
use estim::slam::{Association, NoiseScale, RunOptions, SensorModel};
use std::path::PathBuf;
use std::process::ExitCode;

/// EKF-SLAM over a GTSAM planar SLAM file (Victoria Park).
#[derive(Parser)]
struct Args {
    /// The dataset file.
    #[arg(default_value = victoria_park::DEFAULT_FILE)]
    file: PathBuf,
    /// How sightings are paired with trees: the file's ids, nearest
    /// neighbour, or JCBB.
    #[arg(long, default_value = "known", value_parser = ["known", "nn", "jcbb"])]
    association: String,
    /// Linearise at first estimates (FEJ, consistent) or at the latest
    /// estimate (the standard EKF).
    #[arg(long, default_value = "fej", value_parser = ["fej", "standard"])]
    linearization: String,
    /// The factor on the file's odometry covariances: a number, or `ml`
    /// for the factor of greatest innovation likelihood (known association
    /// only; the file's otherwise).
    #[arg(long, default_value = "ml")]
    odometry_noise: String,
    /// The sighting model: range and bearing with GTSAM's noise, or the
    /// file's vehicle-frame point with its covariance.
    #[arg(long, default_value = "range-bearing", value_parser = ["range-bearing", "point"])]
    sensor: String,
    /// The factor on the file's sighting covariances.
    #[arg(long, default_value_t = 1.0)]
    sensor_noise: f64,
    /// Run Guivant and Nebot's compressed filter (local areas; the same
    /// estimate as the full filter).
    #[arg(long)]
    compressed: bool,
    /// Where the CSVs go.
    #[arg(long, default_value = "target/victoria_park")]
    out: PathBuf,
}

fn main() -> ExitCode {
    let args = Args::parse();
    let association = match args.association.as_str() {
        "nn" => Some(Association::NearestNeighbour),
        "jcbb" => Some(Association::Jcbb),
        _ => None,
    };
    let odometry_scale = match args.odometry_noise.as_str() {
        "ml" => NoiseScale::MaxLikelihood,
        factor => match factor.parse::<f64>() {
            Ok(k) => NoiseScale::Given(k),
            Err(_) => {
                eprintln!("victoria_park: --odometry-noise takes `ml` or a number, not `{factor}`");
                return ExitCode::from(2);
            }
        },
    };
    let options = RunOptions {
        association,
        first_estimates: args.linearization == "fej",
        odometry_scale,
        compressed: args.compressed,
        sensor: if args.sensor == "point" { SensorModel::Point } else { SensorModel::Gtsam },
        sensor_scale: args.sensor_noise,
        ..RunOptions::default()
    };
    match victoria_park::run_on(&args.file, &[options], &args.out) {
        Ok(report) => {
            report.print();
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("victoria_park: {e}");
            ExitCode::FAILURE
        }
    }
}
