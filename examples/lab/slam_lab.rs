//! The logic of `examples/slam_lab.rs`: EKF-SLAM on the Bailey-style
//! simulator, standard against first-estimates Jacobians by Monte-Carlo
//! NEES, and JCBB against nearest neighbour.

use crate::report::{Report, Table};
use crate::svg::{BLACK, BLUE, GRAY, ORANGE, Plot, RED, save_panels};
use estim::chi_square::average_band;
use estim::robot::Pose;
use estim::slam::{Association, SimConfig, SimFilter, SimRun, World, run_simulation, simulate};
use std::error::Error;

/// Runs the lab: `quick` does 10 Monte-Carlo runs of two laps, the full
/// lab 50 of three.
pub fn run(quick: bool) -> Result<Report, Box<dyn Error>> {
    let (runs, laps) = if quick { (10, 2) } else { (50, 3) };
    let cfg = SimConfig { laps, ..SimConfig::default() };
    let world = World::course(35, 1);
    let start = world.start().ok_or("a course of two waypoints or more")?;
    let mut report = Report::new("slam_lab");
    report.line(format!(
        "Bailey-style simulator: {} landmarks, {laps} laps of a 120 x 80 m course at {} m/s, \
         σ_V {} m/s, σ_G {:.0}°, σ_r {} m, σ_b {:.0}°, a scan every {} steps of {} s",
        world.landmarks.len(),
        cfg.speed,
        cfg.speed_std,
        cfg.steering_std.to_degrees(),
        cfg.range_std,
        cfg.bearing_std.to_degrees(),
        cfg.observe_every,
        cfg.dt
    ));
    report.line("");
    // Monte-Carlo NEES, standard against FEJ, known association
    let mut mean = [Vec::new(), Vec::new()];
    let mut example: Option<(Vec<Pose<f64>>, SimRun)> = None;
    for seed in 0..runs {
        let steps = simulate(&world, &cfg, 100 + seed)?;
        for (k, fej) in [false, true].into_iter().enumerate() {
            let run = run_simulation(&steps, start, &cfg, &SimFilter { first_estimates: fej, ..SimFilter::default() })?;
            mean[k].resize(run.nees.len(), (0.0, 0.0));
            for (m, (t, n)) in mean[k].iter_mut().zip(&run.nees) {
                *m = (*t, m.1 + n / runs as f64);
            }
            if seed == 0 && fej {
                example = Some((steps.iter().map(|s| s.truth).collect(), run));
            }
        }
    }
    let (low, high) = average_band(0.95, 3, runs as usize)?;
    let mut table = Table::new(&["Jacobians", "mean NEES", "last-lap NEES", "scans in 95 % band", "pose RMSE m"]);
    let mut headline = Vec::new();
    for (k, name) in ["standard", "first estimates"].into_iter().enumerate() {
        let v: Vec<f64> = mean[k].iter().map(|m| m.1).collect();
        let last = &v[v.len() * (laps - 1) / laps..];
        let inside = v.iter().filter(|n| (low..=high).contains(*n)).count() as f64 / v.len() as f64;
        let rmse = pose_rmse(&world, &cfg, k == 1)?;
        table.row([
            name.to_string(),
            format!("{:.2}", v.iter().sum::<f64>() / v.len() as f64),
            format!("{:.2}", last.iter().sum::<f64>() / last.len() as f64),
            format!("{:.0} %", 100.0 * inside),
            format!("{rmse:.3}"),
        ]);
        headline.push(format!("{name} {:.0} %", 100.0 * inside));
    }
    report.line(format!(
        "pose NEES over {runs} runs (3 DOF; the 95 % band of a {runs}-run mean is [{low:.2}, {high:.2}]):"
    ));
    report.table(&table);
    // association on one run
    let steps = simulate(&world, &cfg, 7)?;
    let mut assoc = Table::new(&["association", "readings used", "given to the wrong landmark", "landmarks"]);
    for (name, a) in [
        ("known ids", None),
        ("nearest neighbour", Some(Association::NearestNeighbour)),
        ("JCBB", Some(Association::Jcbb)),
    ] {
        let r = run_simulation(&steps, start, &cfg, &SimFilter { association: a, ..SimFilter::default() })?;
        assoc.row([name.to_string(), r.used.to_string(), r.wrong.to_string(), r.map.len().to_string()]);
    }
    report.line("association on one run (FEJ):");
    report.table(&assoc);
    report.line(
        "the scene where nearest neighbour fails and JCBB does not (a pose error that moves every \
         predicted landmark alike) is `estim-models/slam/tests/suite/association.rs`",
    );
    report.headline = format!("scans in the NEES band: {}", headline.join(", "));
    // plots: the run's map, and the NEES over time
    let (truth, run) = example.ok_or("no run")?;
    let k95 = 5.991_f64.sqrt();
    let map = Plot::new("SLAM on the simulator: truth, estimate and map with 95 % ellipses (FEJ)")
        .x_label("x (m)")
        .y_label("y (m)")
        .equal_axes()
        .line("true path", BLACK, truth.iter().map(|p| (p.x, p.y)))
        .line("estimate", BLUE, run.poses.iter().map(|p| (p.x, p.y)))
        .points("true landmarks", GRAY, world.landmarks.iter().map(|l| (l.x, l.y)))
        .ellipses(
            "landmark estimates, 95 %",
            ORANGE,
            k95,
            run.map.iter().map(|l| ((l.1.x, l.1.y), [[l.2[(0, 0)], l.2[(0, 1)]], [l.2[(1, 0)], l.2[(1, 1)]]])),
        );
    let nees = Plot::new(&format!("Pose NEES, mean of {runs} runs, with the 95 % band"))
        .x_label("time (s)")
        .y_label("NEES (3 DOF)")
        .band("95 % band", GRAY, mean[0].iter().map(|m| (m.0, low, high)))
        .line("standard EKF", RED, mean[0].iter().copied())
        .line("first-estimates Jacobians", BLUE, mean[1].iter().copied());
    report.plots.push(save_panels("slam_lab", vec![map, nees])?);
    Ok(report)
}

/// The pose RMSE over every step of 5 runs.
fn pose_rmse(world: &World, cfg: &SimConfig, fej: bool) -> Result<f64, Box<dyn Error>> {
    let start = world.start().ok_or("a course of two waypoints or more")?;
    let mut sum = 0.0;
    let mut n = 0;
    for seed in 0..5 {
        let steps = simulate(world, cfg, 500 + seed)?;
        let run = run_simulation(&steps, start, cfg, &SimFilter { first_estimates: fej, ..SimFilter::default() })?;
        for (s, p) in steps.iter().zip(&run.poses) {
            sum += (s.truth.x - p.x).powi(2) + (s.truth.y - p.y).powi(2);
            n += 1;
        }
    }
    Ok((sum / n as f64).sqrt())
}
