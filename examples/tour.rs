//! The showcase: every example, briefly, and one summary table.
//!
//! ```text
//! cargo run --release --example tour
//! ```
//!
//! Runs `battery`, `sonar_velocity`, `robot_beacons`, `custom_model` and
//! `tracking_lab` in their quick form (shorter runs, fewer Monte-Carlo
//! trials; the same seeds, so the same numbers every time) and prints, for each, its headline result
//! and the plots it wrote under `target/plots/`. Each example on its own
//! (`cargo run --release --example NAME`) prints its full table.
//!
//! The story it tells is the framework's: a constant read by a linear KF
//! whose gain matches the closed forms; a velocity the KF infers from
//! position alone; a robot whose pose one model set tracks under dead
//! reckoning, EKF and UKF; and a model written from scratch that runs under
//! both non-linear back-ends unchanged.

#[path = "lab/battery.rs"]
mod battery;
#[path = "lab/custom_model.rs"]
mod custom_model;
#[path = "lab/report.rs"]
mod report;
#[path = "lab/robot_beacons.rs"]
mod robot_beacons;
#[path = "lab/sonar_velocity.rs"]
mod sonar_velocity;
#[path = "plot/svg.rs"]
mod svg;
#[path = "lab/tracking_lab.rs"]
mod tracking_lab;

use report::{Report, Table};
use std::error::Error;
use std::time::Instant;

type Example = fn(bool) -> Result<Report, Box<dyn Error>>;

fn main() -> Result<(), Box<dyn Error>> {
    let examples: [Example; 5] =
        [battery::run, sonar_velocity::run, robot_beacons::run, custom_model::run, tracking_lab::run];
    let started = Instant::now();
    let mut table = Table::new(&["example", "headline (quick run)", "plots"]);
    let mut dir = None;
    for run in examples {
        let report = run(true)?;
        let mut names = report.plots.iter().filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()));
        dir = dir.or_else(|| report.plots.first().and_then(|p| p.parent().map(|d| d.to_path_buf())));
        table.row([report.name.to_string(), report.headline, names.next().unwrap_or_default()]);
        for more in names {
            table.row([String::new(), String::new(), more]);
        }
    }
    println!("estim tour: every example in its quick form (seeded; the same numbers on every run)");
    println!();
    print!("{table}");
    println!();
    if let Some(dir) = dir {
        println!("plots in {}", dir.display());
    }
    println!(
        "took {:.2} s; `cargo run --release --example NAME` prints an example's full table",
        started.elapsed().as_secs_f64()
    );
    Ok(())
}
