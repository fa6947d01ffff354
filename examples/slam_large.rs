//! EKF-SLAM on a large map: the compressed filter of Guivant and Nebot
//! (2001) against the full filter, on a Bailey-style simulated run whose
//! map grows to `--landmarks` points (default 1000: 1.4 s compressed, 26 s
//! full; `--landmarks 5000 --spacing 0.5`: 92 s compressed, the full
//! filter most of an hour).
//!
//! ```text
//! cargo run --release --example slam_large -- [--landmarks N] [--filter both|compressed|full]
//! ```
//!
//! The course is Bailey's loop stretched so that there is one landmark per
//! `--spacing` metres of it (default 2: a scan sees about 15), driven once with Bailey's vehicle and
//! sensor, the true ids given. The compressed filter keeps the robot and
//! the landmarks within 2.5 sensor ranges in a local area, fuses every
//! reading at the area's cost, and carries the area's readings to the
//! whole map in one full-cost step each time the robot has moved a sensor
//! range; it ends with the full filter's estimate, to rounding.
//!
//! Prints the time of each filter, per reading and whole, and how far
//! apart their estimates end; the track and the map go to
//! `target/plots/slam_large.svg`.

use estim_lab::svg;

use clap::Parser;
use estim::slam::{SimConfig, SimFilter, SimRun, World, run_simulation, simulate};
use std::time::Instant;
use svg::{BLACK, BLUE, GRAY, Plot};

/// The compressed filter against the full one on a simulated run.
#[derive(Parser)]
struct Args {
    /// Landmarks in the world (all of them end in the map).
    #[arg(long, default_value_t = 1000)]
    landmarks: usize,
    /// Metres of course per landmark (2: a scan sees about 15).
    #[arg(long, default_value_t = 2.0)]
    spacing: f64,
    /// Which filters to run.
    #[arg(long, default_value = "both", value_parser = ["both", "compressed", "full"])]
    filter: String,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let world = World::long_course(args.landmarks, args.spacing, 3);
    let cfg = SimConfig::default();
    let start = world.start().ok_or("a course of two waypoints or more")?;
    let steps = simulate(&world, &cfg, 11)?;
    let readings: usize = steps.iter().filter_map(|s| s.readings.as_ref()).map(Vec::len).sum();
    println!(
        "{} landmarks on a {:.1} km course: {} control steps, {} readings",
        world.landmarks.len(),
        course_length(&world) / 1000.0,
        steps.len(),
        readings
    );
    println!(
        "\n  {:<12} {:>9} {:>14} {:>6} {:>9} {:>14}",
        "filter", "time s", "per reading µs", "areas", "map", "end error m"
    );
    let mut runs: Vec<(&str, SimRun)> = Vec::new();
    for (name, compressed) in [("compressed", true), ("full", false)] {
        if args.filter != "both" && args.filter != name {
            continue;
        }
        let t = Instant::now();
        let run = run_simulation(&steps, start, &cfg, &SimFilter { compressed, ..SimFilter::default() })?;
        let s = t.elapsed().as_secs_f64();
        let (end, truth) = (run.poses.last().ok_or("no steps")?, steps.last().ok_or("no steps")?.truth);
        let error = ((end.x - truth.x).powi(2) + (end.y - truth.y).powi(2)).sqrt();
        println!(
            "  {name:<12} {s:>9.2} {:>14.1} {:>6} {:>9} {error:>14.3}",
            s / readings as f64 * 1e6,
            run.areas,
            run.map.len()
        );
        runs.push((name, run));
    }
    if let [(_, a), (_, b)] = &runs[..] {
        let d = a.poses.iter().zip(&b.poses).map(|(p, q)| ((p.x - q.x).powi(2) + (p.y - q.y).powi(2)).sqrt());
        println!("\nthe two estimates of the track differ by at most {:.1e} m", d.fold(0.0, f64::max));
    }
    let (_, run) = runs.first().ok_or("no filter run")?;
    let path = Plot::new(&format!("EKF-SLAM with {} landmarks ({})", world.landmarks.len(), runs[0].0))
        .x_label("x (m)")
        .y_label("y (m)")
        .equal_axes()
        .points("landmarks (true)", GRAY, world.landmarks.iter().map(|l| (l.x, l.y)))
        .points("landmarks (estimated)", BLUE, run.map.iter().map(|m| (m.1.x, m.1.y)))
        .line("true track", BLACK, steps.iter().map(|s| (s.truth.x, s.truth.y)))
        .dashed("estimated track", BLUE, run.poses.iter().map(|p| (p.x, p.y)))
        .save("slam_large")?;
    println!("plot: {}", path.display());
    Ok(())
}

/// The length of the closed course through the waypoints.
fn course_length(world: &World) -> f64 {
    let w = &world.waypoints;
    (0..w.len()).map(|i| (w[(i + 1) % w.len()] - w[i]).norm()).sum()
}
