//! The showcase: every example, briefly, and one summary table.
//!
//! ```text
//! cargo run --release --example tour
//! ```
//!
//! Runs `battery`, `filters_compare`, `gyro_accel_fusion`, `sonar_velocity`,
//! `robot_beacons`, `custom_model`, `attitude_eskf`, `compare`,
//! `drone_ins`, `tracking_lab` and, when their data is in `../shared/data`,
//! `plaza` (the whole run), `px4_flight` and `attitude_quaternion_kf` (the
//! whole flight) and `kitti_ins` (the whole drive) in their quick form
//! (shorter runs, fewer Monte-Carlo trials; the same seeds, so the same
//! numbers every time) and prints, for each, its headline result
//! and the plots it wrote under `target/plots/`. Each example on its own
//! (`cargo run --release --example NAME`) prints its full table.
//!
//! The story it tells is the framework's: a constant read by a linear KF
//! whose gain matches the closed forms; the averages and low-pass the seed
//! starts from, and where the KF's model beats them; a gyro's bias that a
//! blend cannot remove and the KF learns; a velocity the KF infers from
//! position alone; a robot whose pose one model set tracks under dead
//! reckoning, EKF and UKF; a model written from scratch that runs under
//! both non-linear back-ends unchanged; a 3-D attitude where the
//! error-state filter's reset earns its keep; every back-end, with its
//! smoother, scored in one table; a drone INS that fuses late GPS at its
//! time, rejects a glitch and switches away from a failing IMU; trackers
//! keeping identities through an occlusion; a real robot's range-only run,
//! where the innovation check finds what the textbook model misses; and a
//! real PX4 flight, where the error-state INS follows EKF2's attitude closer
//! than a complementary filter on every axis; and a real car's IMU and GPS,
//! scored at the fixes it was not given.

use estim_lab::{
    attitude_eskf, attitude_quaternion_kf, battery, compare, custom_model, drone_ins, filters_compare,
    gyro_accel_fusion, kitti_ins, plaza, px4_flight, report, robot_beacons, robot_fusion, slam_lab, sonar_velocity,
    tracking_lab, victoria_park,
};

use report::{Report, Table};
use std::error::Error;
use std::time::Instant;

type Example = fn(bool) -> Result<Report, Box<dyn Error>>;

fn main() -> Result<(), Box<dyn Error>> {
    let mut examples: Vec<Example> = vec![
        battery::run,
        filters_compare::run,
        gyro_accel_fusion::run,
        sonar_velocity::run,
        robot_beacons::run,
        custom_model::run,
        attitude_eskf::run,
        compare::run,
        drone_ins::run,
        tracking_lab::run,
        slam_lab::run,
    ];
    // plaza reads recorded data, which may not be there
    let plaza_data = std::path::Path::new(plaza::DEFAULT_DIR).is_dir();
    if plaza_data {
        examples.push(plaza::run);
    }
    let px4_data = std::path::Path::new(px4_flight::DEFAULT_DIR).is_dir();
    if px4_data {
        examples.push(px4_flight::run);
        examples.push(attitude_quaternion_kf::run);
    }
    let kitti_data = std::path::Path::new(kitti_ins::DEFAULT_DIR).is_dir();
    if kitti_data {
        examples.push(kitti_ins::run);
    }
    // robot_fusion runs on KITTI and Plaza, each when it is there
    let fusion_data =
        [robot_fusion::KITTI_DIR, robot_fusion::PLAZA_DIR].iter().any(|d| std::path::Path::new(d).is_dir());
    if fusion_data {
        examples.push(robot_fusion::tour);
    }
    let victoria_data = std::path::Path::new(victoria_park::DEFAULT_FILE).is_file();
    if victoria_data {
        examples.push(victoria_park::run);
    }
    let started = Instant::now();
    // two columns wrapped to fit a 100-column terminal: the example, then
    // its headline and its plots
    let mut table = Table::new(&["example", "headline (quick run), plots"]);
    let mut dir = None;
    for run in examples {
        let report = run(true)?;
        let names: Vec<String> =
            report.plots.iter().filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned())).collect();
        dir = dir.or_else(|| report.plots.first().and_then(|p| p.parent().map(|d| d.to_path_buf())));
        let mut lines = wrap(&report.headline, HEADLINE_WIDTH);
        if !names.is_empty() {
            lines.extend(wrap(&format!("plots: {}", names.join(", ")), HEADLINE_WIDTH));
        }
        for (k, line) in lines.into_iter().enumerate() {
            table.row([if k == 0 { report.name.to_string() } else { String::new() }, line]);
        }
    }
    println!("estim tour: every example in its quick form (seeded; the same numbers on every run)");
    println!();
    print!("{table}");
    println!();
    if !plaza_data {
        println!("plaza skipped: no data at {} (run it with `--example plaza -- DIR NAME`)", plaza::DEFAULT_DIR);
    }
    if !px4_data {
        println!(
            "px4_flight skipped: no data at {} (run it with `--example px4_flight -- DIR`)",
            px4_flight::DEFAULT_DIR
        );
    }
    if !kitti_data {
        println!("kitti_ins skipped: no data at {} (run it with `--example kitti_ins -- DIR`)", kitti_ins::DEFAULT_DIR);
    }
    if !fusion_data {
        println!("robot_fusion skipped: no KITTI or Plaza data (run it with `--example robot_fusion -- CONFIG DIR`)");
    }
    if !victoria_data {
        println!(
            "victoria_park skipped: no data at {} (run it with `--example victoria_park -- FILE`)",
            victoria_park::DEFAULT_FILE
        );
    }
    if let Some(dir) = dir {
        println!("plots in {}", dir.display());
    }
    println!(
        "took {:.2} s; `cargo run --release --example NAME` prints an example's full table",
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

/// The headline column's width: 100 columns less the example names (22)
/// and the table's two gutters of 2.
const HEADLINE_WIDTH: usize = 74;

/// `text` in lines of at most `width` characters, broken at spaces (a
/// word longer than the width gets a line of its own).
fn wrap(text: &str, width: usize) -> Vec<String> {
    let mut lines = vec![String::new()];
    for word in text.split_whitespace() {
        let last = lines.last_mut().expect("lines start with one");
        if !last.is_empty() && last.chars().count() + 1 + word.chars().count() > width {
            lines.push(word.to_string());
        } else {
            if !last.is_empty() {
                last.push(' ');
            }
            last.push_str(word);
        }
    }
    lines
}
