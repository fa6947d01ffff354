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

#[path = "lab/report.rs"]
mod report;
#[path = "lab/robot_fusion.rs"]
mod robot_fusion;
#[path = "plot/svg.rs"]
mod svg;

use clap::Parser;
use estim::robot::fusion::FusionConfig;
use report::{Table, rms};
use robot_fusion::{errors, load, run, yaw};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use svg::{BLACK, BLUE, GRAY, GREEN, ORANGE, Plot, RED};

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
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("estim-models/robot/configs");
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir).ok()?.filter_map(|e| e.ok().map(|e| e.path())).collect();
    files.retain(|p| p.extension().is_some_and(|e| e == "toml"));
    files.sort();
    files.into_iter().next()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() { f64::NAN } else { v[v.len() / 2] }
}

fn main() -> ExitCode {
    let args = Args::parse();
    let Some(config_path) = args.config.or_else(first_config) else {
        eprintln!("no configuration given and none in estim-models/robot/configs/");
        return ExitCode::from(2);
    };
    let dir = args.data.unwrap_or_else(|| PathBuf::from("../shared/data/kitti"));
    let result = FusionConfig::read(&config_path)
        .map_err(robot_fusion::RunError::from)
        .and_then(|config| load(&dir, &config).map(|data| (config, data)))
        .and_then(|(config, data)| run(&config, &data).map(|r| (data, r)));
    let (data, run) = match result {
        Ok(r) => r,
        Err(e) => {
            eprintln!("{}: {e}", config_path.display());
            return ExitCode::FAILURE;
        }
    };
    println!("{} on {} ({}): {} messages", config_path.display(), dir.display(), data.layout, data.messages.len());
    let what = if data.layout == "KITTI" { "held-out fixes" } else { "ground truth" };
    let mut table = Table::new(&[
        "instance",
        "outputs",
        "largest step m",
        "largest jump m",
        &format!("RMS at {what} m"),
        "median m",
    ]);
    for name in &run.names {
        let t = &run.tracks[name];
        let e = errors(&t.at_reference, &data.reference);
        table.row([
            name.clone(),
            t.outputs.len().to_string(),
            format!("{:.3}", t.largest_step),
            format!("{:.3} at {:.1} s", t.largest_jump, t.largest_jump_at - data.messages[0].0),
            format!("{:.3}", rms(e.iter().copied())),
            format!("{:.3}", median(e)),
        ]);
    }
    if let Some(b) = &data.baseline {
        let e = errors(b, &data.reference);
        table.row([
            "linear interpolation".into(),
            "-".into(),
            "-".into(),
            "-".into(),
            format!("{:.3}", rms(e.iter().copied())),
            format!("{:.3}", median(e)),
        ]);
    }
    print!("{table}");
    let mut counts = Table::new(&["instance", "sensor", "fused", "rejected", "dropped", "failed"]);
    for (n, s, c) in &run.stats {
        counts.row([n.clone(), s.clone(), c[0].to_string(), c[1].to_string(), c[2].to_string(), c[3].to_string()]);
    }
    print!("{counts}");
    if let Some((t, m)) = run.map_to_odom.last() {
        println!(
            "map -> odom at {t:.1} s: ({:.2}, {:.2}) m, yaw {:.2} deg",
            m.translation.x,
            m.translation.y,
            yaw(m).to_degrees()
        );
    }

    let colors = [BLUE, ORANGE, GREEN, RED];
    let mut tracks = Plot::new(&format!("{}: tracks", data.layout)).x_label("x (m)").y_label("y (m)").equal_axes();
    tracks = tracks.points(what, GRAY, data.reference.iter().map(|(_, p)| (p.x, p.y)));
    for (i, name) in run.names.iter().enumerate() {
        let xy: Vec<(f64, f64)> =
            run.tracks[name].outputs.iter().map(|e| (e.state.position.x, e.state.position.y)).collect();
        tracks = tracks.line(name, colors[i % colors.len()], xy);
    }
    let t0 = data.messages.first().map_or(0.0, |m| m.0);
    let transform = Plot::new("map -> odom")
        .x_label("time (s)")
        .y_label("m, deg")
        .line("x (m)", BLUE, run.map_to_odom.iter().map(|(t, m)| (t - t0, m.translation.x)))
        .line("y (m)", ORANGE, run.map_to_odom.iter().map(|(t, m)| (t - t0, m.translation.y)))
        .line("yaw (deg)", BLACK, run.map_to_odom.iter().map(|(t, m)| (t - t0, yaw(m).to_degrees())));
    match svg::save_panels(&format!("robot_fusion_{}", data.layout.to_lowercase()), vec![tracks, transform]) {
        Ok(p) => println!("plot: {}", p.display()),
        Err(e) => eprintln!("plot not written: {e}"),
    }
    ExitCode::SUCCESS
}
