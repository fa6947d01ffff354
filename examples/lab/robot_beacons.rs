//! The unicycle among four beacons: dead reckoning, EKF and UKF, with range
//! and bearing or with range alone.

use crate::report::{Report, Table, mean};
use crate::svg::{self, BLACK, BLUE, BROWN, GRAY, GREEN, ORANGE, PURPLE, Plot, RED};
use estim::prelude::*;
use estim::robot::{Beacon, Pose, RangeBeacon, RangeBearing, Twist, Unicycle};
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};
use std::error::Error;

/// The RNG seed of the first run; Monte-Carlo run `i` uses `SEED + i`.
pub const SEED: u64 = 7;
pub const DT: f64 = 0.1;
pub const STEPS: usize = 700;
const BEACONS: [(f64, f64); 4] = [(5.0, 5.0), (-5.0, 8.0), (0.0, -6.0), (10.0, -2.0)];
/// Process noise per step on (x, y, heading).
pub const Q: [f64; 3] = [0.002, 0.002, 0.0005];
/// Range and bearing noise standard deviations.
const RANGE_STD: f64 = 0.1;
const BEARING_STD: f64 = 0.02;
/// The initial uncertainty: 0.2 m and 3 degrees.
pub const P0_STD: [f64; 3] = [0.2, 0.2, 0.05];
/// Ellipses are drawn every this many steps.
const ELLIPSE_EVERY: usize = 20;
/// The zoom panels: centred on the truth at this step, this many metres
/// either side (x, y), with ellipses every few steps.
const ZOOM_AT: usize = 350;
const ZOOM_HALF: (f64, f64) = (2.0, 1.0);
const ZOOM_ELLIPSE_EVERY: usize = 4;
/// The 99 % point of χ² with 3 degrees of freedom: a consistent filter's
/// NEES is above it 1 % of the time.
const NEES_99: f64 = 11.345;

/// A simulated run: the true poses, the commanded twists, and what each
/// sensor read at each step (beacon `k mod 4` at step `k`).
pub struct World {
    pub x0: Pose<f64>,
    pub truth: Vec<Pose<f64>>,
    pub twists: Vec<Twist>,
    pub range_bearing: Vec<RangeBearing<f64>>,
    pub range: Vec<f64>,
}

/// The sensors, one per beacon.
pub struct Sensors {
    pub range_bearing: Vec<Beacon>,
    pub range: Vec<RangeBeacon>,
}

impl Sensors {
    pub fn new() -> Result<Self, Box<dyn Error>> {
        let r = Matrix2::new(RANGE_STD * RANGE_STD, 0.0, 0.0, BEARING_STD * BEARING_STD);
        let mut out = Self { range_bearing: Vec::new(), range: Vec::new() };
        for (x, y) in BEACONS {
            out.range_bearing.push(Beacon::new(Vector2::new(x, y), r)?);
            out.range.push(RangeBeacon::new(Vector2::new(x, y), RANGE_STD)?);
        }
        Ok(out)
    }
}

/// A loop around the beacons' centroid, about 6 m across, with a wobble.
fn twist(t: f64) -> Twist {
    Twist { v: 0.8, w: 0.8 / 6.0 + 0.08 * (0.3 * t).sin() }
}

pub fn simulate(seed: u64, robot: &Unicycle, sensors: &Sensors) -> Result<World, Box<dyn Error>> {
    let mut rng = StdRng::seed_from_u64(seed);
    let std_normal = Normal::new(0.0, 1.0)?;
    let mut gauss = |std: f64| std * std_normal.sample(&mut rng);

    let start = Pose::new(2.5, -4.75, 0.0);
    // the filters start from a draw of their own prior around the truth
    let x0 =
        Pose::new(start.x + gauss(P0_STD[0]), start.y + gauss(P0_STD[1]), wrap_angle(start.heading + gauss(P0_STD[2])));
    let mut world = World {
        x0,
        truth: Vec::with_capacity(STEPS),
        twists: Vec::with_capacity(STEPS),
        range_bearing: Vec::with_capacity(STEPS),
        range: Vec::with_capacity(STEPS),
    };
    let mut pose = start;
    for k in 0..STEPS {
        let u = twist(k as f64 * DT);
        // the true motion: the model's step plus noise drawn from its Q
        let next = robot.predict::<f64>(&pose, &u, DT);
        pose = Pose::new(
            next.x + gauss(Q[0].sqrt()),
            next.y + gauss(Q[1].sqrt()),
            wrap_angle(next.heading + gauss(Q[2].sqrt())),
        );
        let b = k % BEACONS.len();
        // each sensor reads the true pose through its own model, plus noise
        let seen = sensors.range_bearing[b].measure::<f64>(&pose);
        world.range_bearing.push(RangeBearing {
            range: seen.range + gauss(RANGE_STD),
            bearing: wrap_angle(seen.bearing + gauss(BEARING_STD)),
        });
        world.range.push(sensors.range[b].measure::<f64>(&pose) + gauss(RANGE_STD));
        world.truth.push(pose);
        world.twists.push(u);
    }
    Ok(world)
}

#[derive(Clone, Copy, PartialEq)]
enum Sensing {
    DeadReckoning,
    RangeBearing,
    RangeOnly,
}

#[derive(Clone, Copy)]
enum Backend {
    Ekf,
    Ukf,
}

struct Method {
    name: &'static str,
    sensing: Sensing,
    backend: Backend,
    color: svg::Rgb,
}

const METHODS: [Method; 5] = [
    Method { name: "dead reckoning", sensing: Sensing::DeadReckoning, backend: Backend::Ekf, color: GRAY },
    Method { name: "EKF", sensing: Sensing::RangeBearing, backend: Backend::Ekf, color: BLUE },
    Method { name: "UKF", sensing: Sensing::RangeBearing, backend: Backend::Ukf, color: ORANGE },
    Method { name: "EKF", sensing: Sensing::RangeOnly, backend: Backend::Ekf, color: GREEN },
    Method { name: "UKF", sensing: Sensing::RangeOnly, backend: Backend::Ukf, color: PURPLE },
];

impl Sensing {
    fn label(self) -> &'static str {
        match self {
            Sensing::DeadReckoning => "none",
            Sensing::RangeBearing => "range + bearing",
            Sensing::RangeOnly => "range only",
        }
    }
}

/// One filter's run: the estimate, its covariance and the NIS per step.
struct Run {
    poses: Vec<Pose<f64>>,
    covariances: Vec<Matrix3<f64>>,
    nis: Vec<f64>,
}

/// The filter loop, written once for any back-end that can predict with the
/// unicycle and fuse both kinds of beacon.
fn track<F>(
    mut f: F,
    sensing: Sensing,
    world: &World,
    robot: &Unicycle,
    sensors: &Sensors,
) -> Result<Run, Box<dyn Error>>
where
    F: Predict<Unicycle> + Update<Beacon> + Update<RangeBeacon>,
{
    let mut run = Run { poses: Vec::with_capacity(STEPS), covariances: Vec::with_capacity(STEPS), nis: Vec::new() };
    for k in 0..STEPS {
        f.predict(robot, &world.twists[k], DT)?;
        let b = k % BEACONS.len();
        match sensing {
            Sensing::DeadReckoning => {}
            Sensing::RangeBearing => {
                let report = f.update(&sensors.range_bearing[b], &world.range_bearing[k])?;
                run.nis.push(report.nis);
            }
            Sensing::RangeOnly => {
                let report = f.update(&sensors.range[b], &world.range[k])?;
                run.nis.push(report.nis);
            }
        }
        run.poses.push(*f.state());
        run.covariances.push(*f.covariance());
    }
    Ok(run)
}

fn run_method(m: &Method, world: &World, robot: &Unicycle, sensors: &Sensors) -> Result<Run, Box<dyn Error>> {
    let p0 = cov_from_std::<Pose<f64>>(&Pose::new(P0_STD[0], P0_STD[1], P0_STD[2]));
    // switching back-end is this one line
    match m.backend {
        Backend::Ekf => track(Ekf::new(world.x0, p0)?, m.sensing, world, robot, sensors),
        Backend::Ukf => {
            track(Ukf::new(world.x0, p0, SigmaPoints::merwe(0.5, 2.0, 0.0))?, m.sensing, world, robot, sensors)
        }
    }
}

/// Per-step errors of a run against the truth: position error, heading error
/// and NEES (the error `truth ⊟ estimate` weighed by `P⁻¹`).
fn errors(run: &Run, truth: &[Pose<f64>]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut position = Vec::with_capacity(truth.len());
    let mut heading = Vec::with_capacity(truth.len());
    let mut nees = Vec::with_capacity(truth.len());
    for ((x, p), t) in run.poses.iter().zip(&run.covariances).zip(truth) {
        let e = t.ominus(x); // (dx, dy, wrapped dθ)
        position.push((e[0] * e[0] + e[1] * e[1]).sqrt());
        heading.push(e[2]);
        nees.push(p.cholesky().map_or(f64::NAN, |c| e.dot(&c.solve(&e))));
    }
    (position, heading, nees)
}

/// The pooled statistics of one method over the Monte-Carlo runs.
#[derive(Default)]
struct Pooled {
    position_sq: Vec<f64>,
    heading_sq: Vec<f64>,
    nees: Vec<f64>,
    nis: Vec<f64>,
    /// Σ over runs of the squared position error, per step.
    position_sq_by_step: Vec<f64>,
    /// Σ over runs of `Pxx + Pyy`, per step.
    predicted_sq_by_step: Vec<f64>,
}

/// Runs the robot example; `quick` runs fewer Monte-Carlo trials.
pub fn run(quick: bool) -> Result<Report, Box<dyn Error>> {
    let runs = if quick { 4 } else { 30 };
    let robot = Unicycle::with_step_noise(Matrix3::from_diagonal(&Vector3::new(Q[0], Q[1], Q[2])))?;
    let sensors = Sensors::new()?;

    let mut closest = f64::INFINITY; // to the beacon seen, over all runs
    let mut pooled: Vec<Pooled> = METHODS.iter().map(|_| Pooled::default()).collect();
    let mut first: Vec<Run> = Vec::new();
    let mut first_world = None;
    for r in 0..runs {
        let world = simulate(SEED + r as u64, &robot, &sensors)?;
        for (k, t) in world.truth.iter().enumerate() {
            let (bx, by) = BEACONS[k % BEACONS.len()];
            closest = closest.min((t.x - bx).hypot(t.y - by));
        }
        for (m, stats) in METHODS.iter().zip(&mut pooled) {
            let run = run_method(m, &world, &robot, &sensors)?;
            let (position, heading, nees) = errors(&run, &world.truth);
            stats.position_sq.extend(position.iter().map(|e| e * e));
            stats.position_sq_by_step.resize(STEPS, 0.0);
            stats.predicted_sq_by_step.resize(STEPS, 0.0);
            let per_step = stats.position_sq_by_step.iter_mut().zip(&mut stats.predicted_sq_by_step);
            for ((e_sq, p_sq), (e, p)) in per_step.zip(position.iter().zip(&run.covariances)) {
                *e_sq += e * e;
                *p_sq += p[(0, 0)] + p[(1, 1)];
            }
            stats.heading_sq.extend(heading.iter().map(|e| e * e));
            stats.nees.extend(nees);
            stats.nis.extend(&run.nis);
            if r == 0 {
                first.push(run);
            }
        }
        if r == 0 {
            first_world = Some(world);
        }
    }
    let world = first_world.ok_or("no Monte-Carlo run")?;

    let mut out = Report::new("robot_beacons");
    out.line(format!(
        "robot_beacons: {STEPS} steps of {DT} s, one beacon per step in turn; {runs} Monte-Carlo runs, seeds {SEED}..{}",
        SEED + runs as u64 - 1
    ));
    out.line(format!(
        "Q = diag({}, {}, {}), range std {RANGE_STD} m, bearing std {BEARING_STD} rad; UKF: Merwe (0.5, 2, 0)",
        Q[0], Q[1], Q[2]
    ));
    out.line("");
    let mut table = Table::new(&[
        "method",
        "sensor",
        "position RMSE [m]",
        "heading RMSE [deg]",
        "avg NEES (3)",
        "NEES > χ²₃ 99% (1%)",
        "worst NEES",
        "avg NIS",
    ]);
    let mut rmse = Vec::new();
    let mut worst_nees = Vec::new();
    for (m, s) in METHODS.iter().zip(&pooled) {
        let position = mean(s.position_sq.iter().copied()).sqrt();
        let heading = mean(s.heading_sq.iter().copied()).sqrt().to_degrees();
        let nees = mean(s.nees.iter().copied());
        let above = s.nees.iter().filter(|&&v| v > NEES_99).count() as f64 / s.nees.len() as f64;
        let worst = s.nees.iter().copied().fold(0.0, f64::max);
        let nis = match m.sensing {
            Sensing::DeadReckoning => "-".to_string(),
            Sensing::RangeBearing => format!("{:.2} (2)", mean(s.nis.iter().copied())),
            Sensing::RangeOnly => format!("{:.2} (1)", mean(s.nis.iter().copied())),
        };
        table.row([
            m.name.to_string(),
            m.sensing.label().to_string(),
            format!("{position:.3}"),
            format!("{heading:.2}"),
            format!("{nees:.2}"),
            format!("{:.1} %", 100.0 * above),
            format!("{worst:.0}"),
            nis,
        ]);
        rmse.push(position);
        worst_nees.push(worst);
    }
    out.table(&table);
    let ukf_worst = worst_nees[2];
    out.line(format!(
        "Dead reckoning drifts without bound; one beacon a step pins the pose. Range alone carries no \
         heading: it is inferred from how the ranges change as the robot moves. The EKF's worst NEES \
         comes when the robot passes close to the beacon it is seeing (closest pass: {closest:.2} m), \
         where the bearing turns fastest and its linearisation fails (the UKF's worst: {ukf_worst:.0}).",
    ));
    out.line("");

    // the track plots, from the first run: the whole loop, then a zoom
    let truth_xy: Vec<(f64, f64)> = world.truth.iter().map(|p| (p.x, p.y)).collect();
    let xy = |run: &Run| -> Vec<(f64, f64)> { run.poses.iter().map(|p| (p.x, p.y)).collect() };
    let ellipses = |run: &Run, every: usize| -> Vec<svg::Gaussian2> {
        (0..STEPS)
            .step_by(every)
            .map(|k| {
                let (p, c) = (&run.poses[k], &run.covariances[k]);
                ((p.x, p.y), [[c[(0, 0)], c[(0, 1)]], [c[(1, 0)], c[(1, 1)]]])
            })
            .collect()
    };
    let centre = world.truth[ZOOM_AT];
    let (zx, zy) = ZOOM_HALF;
    let track_plot = |title: &str, sensing: Sensing, zoom: bool| {
        let every = if zoom { ZOOM_ELLIPSE_EVERY } else { ELLIPSE_EVERY };
        let mut plot = Plot::new(title)
            .x_label("x [m]")
            .y_label("y [m]")
            .equal_axes()
            .markers("beacons", RED, BEACONS)
            .line("truth", BLACK, truth_xy.iter().copied());
        if zoom {
            plot =
                plot.window((centre.x - zx, centre.x + zx), (centre.y - zy, centre.y + zy)).legend(svg::Legend::Hidden);
        }
        for (m, run) in METHODS.iter().zip(&first) {
            if m.sensing != sensing {
                continue;
            }
            // the UKF dashed over the EKF: where they agree both show
            plot = match m.backend {
                Backend::Ekf => plot.line(m.name, m.color, xy(run)),
                Backend::Ukf => plot.dashed(m.name, m.color, xy(run)),
            };
            plot = plot.ellipses(&format!("{} 2σ every {every} steps", m.name), m.color, 2.0, ellipses(run, every));
        }
        // dead reckoning on both: its ellipses every 100 steps show the drift
        let dead = &first[0];
        plot.dashed("dead reckoning", GRAY, xy(dead)).ellipses(
            "dead reckoning 2σ every 100 steps",
            GRAY,
            2.0,
            ellipses(dead, 100),
        )
    };
    let zoom_title = |what: &str| format!("{what}: zoom around t = {:.0} s", ZOOM_AT as f64 * DT);
    let rb = svg::save_panels(
        "robot_beacons_range_bearing",
        vec![
            track_plot("Range and bearing: tracks with 2σ ellipses", Sensing::RangeBearing, false),
            track_plot(&zoom_title("Range and bearing"), Sensing::RangeBearing, true),
        ],
    )?;
    let ro = svg::save_panels(
        "robot_beacons_range_only",
        vec![
            track_plot("Range only: tracks with 2σ ellipses", Sensing::RangeOnly, false),
            track_plot(&zoom_title("Range only"), Sensing::RangeOnly, true),
        ],
    )?;

    // the error over time, as RMS across the Monte-Carlo runs, next to what
    // the filters themselves predict (√(Pxx + Pyy))
    let time = |k: usize| (k + 1) as f64 * DT;
    let mut error_plot = Plot::new(&format!("Position error over time, RMS over {runs} runs"))
        .x_label("time [s]")
        .y_label("position error [m] (log scale)")
        .log_y()
        .legend(svg::Legend::MiddleRight);
    for (m, s) in METHODS.iter().zip(&pooled) {
        let label = format!("{}, {}", m.name, m.sensing.label());
        let rms_at = s.position_sq_by_step.iter().enumerate().map(|(k, &e)| (time(k), (e / runs as f64).sqrt()));
        error_plot = match m.backend {
            Backend::Ekf => error_plot.line(&label, m.color, rms_at),
            Backend::Ukf => error_plot.dashed(&label, m.color, rms_at),
        };
    }
    for (i, colour) in [(0, BROWN), (1, BLACK)] {
        let (m, s) = (&METHODS[i], &pooled[i]);
        error_plot = error_plot.dashed(
            &format!("{}, {}: predicted σ", m.name, m.sensing.label()),
            colour,
            s.predicted_sq_by_step.iter().enumerate().map(|(k, &p)| (time(k), (p / runs as f64).sqrt())),
        );
    }
    let err = error_plot.save("robot_beacons_error")?;
    out.plots = vec![rb, ro, err];

    out.headline = format!(
        "position RMSE: dead reckoning {:.2} m; EKF/UKF {:.3}/{:.3} m (range+bearing), {:.3}/{:.3} m (range only)",
        rmse[0], rmse[1], rmse[2], rmse[3], rmse[4]
    );
    Ok(out)
}
