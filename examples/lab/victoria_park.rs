//! The logic of `examples/victoria_park.rs`: the whole Victoria Park file
//! through EKF-SLAM (and odometry alone), the table, the plot and the CSVs.

use crate::report::{Report, Table};
use crate::svg::{BLACK, BLUE, GRAY, GREEN, ORANGE, Plot};
use estim::slam::{Association, NoiseScale, Run, RunOptions, SensorModel, dead_reckoning, read_dataset, run_slam};
use std::error::Error;
use std::fs;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Where the tour looks for the file.
pub const DEFAULT_FILE: &str = "../shared/data/victoria_park/victoria_park.txt";

/// The tour's run: known association with first-estimates Jacobians (the
/// CSVs, under `target/victoria_park/`), with the standard EKF's, and
/// JCBB, on the bundled file.
#[allow(dead_code)] // the tour's entry
pub fn run(_quick: bool) -> Result<Report, Box<dyn Error>> {
    let tuned = RunOptions::default();
    let fej = RunOptions { odometry_scale: NoiseScale::Given(1.0), ..tuned };
    let standard = RunOptions { first_estimates: false, ..fej };
    let jcbb = RunOptions { association: Some(Association::Jcbb), ..fej };
    run_on(Path::new(DEFAULT_FILE), &[tuned, fej, standard, jcbb], Path::new("target/victoria_park"))
}

/// The label of a run.
pub fn name(options: &RunOptions) -> String {
    let association = match options.association {
        None => "known",
        Some(Association::NearestNeighbour) => "nn",
        Some(Association::Jcbb) => "jcbb",
    };
    let linearization = if options.first_estimates { "FEJ" } else { "standard" };
    let compressed = if options.compressed { ", compressed" } else { "" };
    let sensor = match options.sensor {
        SensorModel::Gtsam => "",
        SensorModel::Point => ", point sensor",
    };
    let noise =
        if options.sensor_scale == 1.0 { String::new() } else { format!(", sensor noise x{}", options.sensor_scale) };
    format!("{association} association, {linearization} Jacobians{compressed}{sensor}{noise}")
}

/// Runs `file` under each association, writes the first one's
/// `poses.csv` and `landmarks.csv` (and dead reckoning's) under `out`, and
/// plots track and map.
pub fn run_on(file: &Path, runs_wanted: &[RunOptions], out: &Path) -> Result<Report, Box<dyn Error>> {
    let started = Instant::now();
    let data = read_dataset(file)?;
    let read_s = started.elapsed().as_secs_f64();
    let mut report = Report::new("victoria_park");
    report.line(format!(
        "{}: {} odometry steps, {} sightings (read in {read_s:.2} s)",
        file.display(),
        data.odometry_count(),
        data.sighting_count()
    ));
    report.line("");
    let t = Instant::now();
    let dr = dead_reckoning(&data)?;
    let dr_s = t.elapsed().as_secs_f64();
    let mut table = Table::new(&[
        "run",
        "odometry noise",
        "time s",
        "landmarks",
        "made",
        "fused",
        "rejected",
        "agreement %",
        "end σ_xy m",
    ]);
    let dash = || "-".to_string();
    table.row(["dead reckoning".into(), dash(), format!("{dr_s:.3}"), dash(), dash(), dash(), dash(), dash(), dash()]);
    let mut runs: Vec<(RunOptions, Run)> = Vec::new();
    for options in runs_wanted {
        let t = Instant::now();
        let run = run_slam(&data, options)?;
        let seconds = t.elapsed().as_secs_f64();
        let p = run.robot_covariance;
        table.row([
            format!("EKF-SLAM, {}", name(options)),
            match options.odometry_scale {
                NoiseScale::MaxLikelihood if options.association.is_none() => {
                    format!("x{:.1} (most likely)", run.odometry_scale)
                }
                _ => format!("x{:.1}", run.odometry_scale),
            },
            format!("{seconds:.3}"),
            run.landmarks.len().to_string(),
            run.made.to_string(),
            run.fused.to_string(),
            run.rejected.to_string(),
            format!("{:.2}", 100.0 * run.association_agreement),
            format!("{:.2}", (p[(0, 0)] + p[(1, 1)]).sqrt()),
        ]);
        runs.push((*options, run));
    }
    report.table(&table);
    report.line(
        "agreement: the share of sightings given to the map landmark of their own tree id (known ids: 100 %); \
         the file gives some trees two ids (108 and 756 lie 0.07 m apart and are never seen together), \
         which any association by position merges. The most likely odometry noise factor is chosen from \
         nine runs (1 to 100): its time is theirs.",
    );
    let (first, main) = runs.first().ok_or("no run asked for")?;
    fs::create_dir_all(out)?;
    write_poses(&out.join("poses.csv"), &main.poses)?;
    write_landmarks(&out.join("landmarks.csv"), main)?;
    write_poses(&out.join("dead_reckoning_poses.csv"), &dr)?;
    write_assignments(&out.join("associations.csv"), main)?;
    report.line(format!(
        "{}: poses and map in {}/poses.csv and landmarks.csv (frame of the first pose), \
         each sighting's landmark in associations.csv, dead reckoning in dead_reckoning_poses.csv",
        name(first),
        out.display()
    ));
    // the gap between the two tracks at the end: how far odometry alone drifted
    if let (Some(a), Some(b)) = (dr.last(), main.poses.last()) {
        let gap = (a.1.x - b.1.x).hypot(a.1.y - b.1.y);
        report.line(format!("at the last pose, dead reckoning is {gap:.1} m from the SLAM estimate"));
        report.headline = format!("{} trees mapped, dead reckoning ends {gap:.0} m off", main.landmarks.len());
    }
    // 95 % ellipses: k² = χ²(0.95; 2) = 5.991
    let k95 = 5.991_f64.sqrt();
    let plot = Plot::new("Victoria Park: EKF-SLAM track and map, 95 % ellipses")
        .x_label("x (m, first pose frame)")
        .y_label("y (m)")
        .equal_axes()
        .line("dead reckoning", GRAY, dr.iter().map(|(_, p)| (p.x, p.y)))
        .line(&format!("EKF-SLAM ({})", name(first)), BLUE, main.poses.iter().map(|(_, p)| (p.x, p.y)))
        .points("trees", BLACK, main.landmarks.iter().map(|l| (l.1.x, l.1.y)))
        .ellipses(
            "95 % tree ellipses",
            ORANGE,
            k95,
            main.landmarks.iter().map(|l| ((l.1.x, l.1.y), [[l.2[(0, 0)], l.2[(0, 1)]], [l.2[(1, 0)], l.2[(1, 1)]]])),
        );
    let plot = match runs.get(1) {
        Some((a, r)) => plot.points(&format!("trees ({})", name(a)), GREEN, r.landmarks.iter().map(|l| (l.1.x, l.1.y))),
        None => plot,
    };
    report.plots.push(plot.save("victoria_park_map")?);
    Ok(report)
}

fn write_poses(path: &PathBuf, poses: &[(u64, estim::robot::Pose<f64>)]) -> Result<(), Box<dyn Error>> {
    let mut w = csv::Writer::from_path(path)?;
    w.write_record(["id", "x", "y", "theta"])?;
    for (id, p) in poses {
        w.write_record([id.to_string(), p.x.to_string(), p.y.to_string(), p.heading.to_string()])?;
    }
    w.flush()?;
    Ok(())
}

fn write_landmarks(path: &PathBuf, run: &Run) -> Result<(), Box<dyn Error>> {
    let mut w = csv::Writer::from_path(path)?;
    w.write_record(["id", "x", "y"])?;
    for (id, b, _) in &run.landmarks {
        w.write_record([id.to_string(), b.x.to_string(), b.y.to_string()])?;
    }
    w.flush()?;
    Ok(())
}

/// `line,tree_id,landmark_id` for every sighting (an empty landmark: refused
/// or ignored), so that any association score can be computed from it.
fn write_assignments(path: &PathBuf, run: &Run) -> Result<(), Box<dyn Error>> {
    let mut w = csv::Writer::from_path(path)?;
    w.write_record(["line", "tree_id", "landmark_id"])?;
    for (line, tree, landmark) in &run.assignments {
        w.write_record([line.to_string(), tree.to_string(), landmark.map(|l| l.to_string()).unwrap_or_default()])?;
    }
    w.flush()?;
    Ok(())
}
