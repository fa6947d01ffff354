//! A robot_localization-style configuration run on a data folder of
//! `../shared/data/` (the KITTI or Plaza layout): the readers (csv with
//! serde rows, errors by file and line), the replay through
//! [`System`], and the scores.

#![allow(dead_code)] // the example, the tour and the tests each use a part
use crate::report::{Report, Table, rms};
use crate::svg::{self, BLACK, BLUE, GRAY, GREEN, ORANGE, Plot, RED};
use estim::robot::fusion::{
    Estimate, FusionConfig, FusionError, ImuMsg, Message, PoseMsg, RangeMsg, SensorKind, System, TwistMsg, euler,
};
use nalgebra::{Isometry3, Matrix3, Matrix6, UnitQuaternion, Vector3};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

/// What can go wrong reading a folder or running a configuration on it.
#[derive(Debug)]
pub enum RunError {
    /// A file is missing or unreadable.
    Io(PathBuf, std::io::Error),
    /// A row of a file is wrong.
    Row { path: PathBuf, line: u64, message: String },
    /// The folder is neither layout.
    Layout(PathBuf),
    /// The configuration, or the fusion.
    Fusion(FusionError),
    /// The configuration lacks what the data needs.
    Needs(String),
}

impl fmt::Display for RunError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RunError::Io(p, e) => write!(f, "{}: {e}", p.display()),
            RunError::Row { path, line, message } => write!(f, "{}: line {line}: {message}", path.display()),
            RunError::Layout(p) => write!(
                f,
                "{}: neither the KITTI layout (KittiEquivBiasedImu.txt, KittiGps_converted.txt) nor Plaza's (Plaza1_DR.csv, Plaza1_TD.csv, Plaza1_TL.csv, Plaza1_GT.csv)",
                p.display()
            ),
            RunError::Fusion(e) => write!(f, "{e}"),
            RunError::Needs(m) => write!(f, "{m}"),
        }
    }
}

impl std::error::Error for RunError {}

impl From<FusionError> for RunError {
    fn from(e: FusionError) -> Self {
        RunError::Fusion(e)
    }
}

/// Reads every row of a delimited file with a header into `R`, checking
/// each with `check`; errors name the file and line.
fn rows<R: for<'de> Deserialize<'de>>(
    path: &Path,
    delimiter: u8,
    check: impl Fn(&R) -> bool,
) -> Result<Vec<R>, RunError> {
    let file = std::fs::File::open(path).map_err(|e| RunError::Io(path.to_path_buf(), e))?;
    let mut reader = csv::ReaderBuilder::new().delimiter(delimiter).trim(csv::Trim::All).from_reader(file);
    let mut out = Vec::new();
    for row in reader.deserialize::<R>() {
        let line_of = |e: &csv::Error| e.position().map_or(0, |p| p.line());
        let r =
            row.map_err(|e| RunError::Row { path: path.to_path_buf(), line: line_of(&e), message: e.to_string() })?;
        if !check(&r) {
            let line = reader.position().line();
            return Err(RunError::Row {
                path: path.to_path_buf(),
                line,
                message: "a value is not finite, or time goes back".into(),
            });
        }
        out.push(r);
    }
    Ok(out)
}

/// A check that every value is finite and time does not go back.
fn forward(last: &std::cell::Cell<f64>, t: f64, values: &[f64]) -> bool {
    let ok = t.is_finite() && t >= last.get() && values.iter().all(|v| v.is_finite());
    last.set(t);
    ok
}

#[derive(Deserialize)]
struct KittiImuRow {
    #[serde(rename = "Time")]
    t: f64,
    #[serde(rename = "accelX")]
    ax: f64,
    #[serde(rename = "accelY")]
    ay: f64,
    #[serde(rename = "accelZ")]
    az: f64,
    #[serde(rename = "omegaX")]
    wx: f64,
    #[serde(rename = "omegaY")]
    wy: f64,
    #[serde(rename = "omegaZ")]
    wz: f64,
}

#[derive(Deserialize)]
struct KittiGpsRow {
    #[serde(rename = "Time")]
    t: f64,
    #[serde(rename = "X")]
    x: f64,
    #[serde(rename = "Y")]
    y: f64,
    #[serde(rename = "Z")]
    z: f64,
}

#[derive(Deserialize)]
struct PlazaOdometryRow {
    t: f64,
    distance: f64,
    dheading: f64,
}

#[derive(Deserialize)]
struct PlazaRangeRow {
    t: f64,
    beacon: i64,
    range: f64,
}

#[derive(Deserialize)]
struct PlazaBeaconRow {
    beacon: i64,
    x: f64,
    y: f64,
}

#[derive(Deserialize)]
struct PlazaTruthRow {
    t: f64,
    x: f64,
    y: f64,
    theta: f64,
}

/// A data folder as timed messages on topics, and what to score against.
pub struct Data {
    /// `"KITTI"` or `"Plaza"`.
    pub layout: &'static str,
    /// Messages `(t, topic, message)` in time order.
    pub messages: Vec<(f64, &'static str, Message)>,
    /// Reference positions `(t, position)`: KITTI's held-out GPS fixes,
    /// Plaza's ground truth.
    pub reference: Vec<(f64, Vector3<f64>)>,
    /// The start to give every instance, when the data has one.
    pub start: Option<Start>,
    /// Beacons `(id, position)`, for the range sensors.
    pub beacons: Vec<(i64, Vector3<f64>)>,
    /// The reference's own baseline: KITTI's kept fixes interpolated
    /// linearly at the held-out times.
    pub baseline: Option<Vec<(f64, Vector3<f64>)>>,
}

/// Where every instance starts: from this time on, at this position,
/// heading and forward speed, with these variances (the rest of the state
/// as its configuration says).
#[derive(Clone, Copy, Debug)]
pub struct Start {
    /// Time, s: earlier messages are not fed.
    pub time: f64,
    /// Position, m.
    pub position: Vector3<f64>,
    /// Heading (yaw), rad, and its variance.
    pub yaw: (f64, f64),
    /// Forward speed, m/s, and its variance (`None`: the configuration's).
    pub speed: Option<(f64, f64)>,
}

/// The covariance a topic's messages carry, from the sensor reading it in
/// the configuration (`<sensor>_covariance`), `n` values.
fn covariance(config: &FusionConfig, topic: &str, n: usize) -> Result<Option<Vec<f64>>, RunError> {
    let Some(s) = config.filters.iter().find_map(|f| f.config.sensor(topic)) else { return Ok(None) };
    if s.covariance.len() != n {
        return Err(RunError::Needs(format!(
            "sensor `{}` on topic `{topic}`: the data carries no covariance, so the configuration must give `{}_covariance` with {n} variances (found {})",
            s.name,
            s.name,
            s.covariance.len()
        )));
    }
    Ok(Some(s.covariance.clone()))
}

fn diag6(v: &[f64]) -> Matrix6<f64> {
    Matrix6::from_diagonal(&nalgebra::Vector6::from_column_slice(v))
}

fn diag3(v: &[f64]) -> Matrix3<f64> {
    Matrix3::from_diagonal(&Vector3::from_column_slice(v))
}

/// Reads a folder in the KITTI layout (IMU axes x forward, y left, z up,
/// as ROS's `base_link`; GPS in a local metric frame, z up).
fn kitti(dir: &Path, config: &FusionConfig) -> Result<Data, RunError> {
    let last = std::cell::Cell::new(f64::NEG_INFINITY);
    let imu: Vec<KittiImuRow> = rows(&dir.join("KittiEquivBiasedImu.txt"), b' ', |r: &KittiImuRow| {
        forward(&last, r.t, &[r.ax, r.ay, r.az, r.wx, r.wy, r.wz])
    })?;
    last.set(f64::NEG_INFINITY);
    let gps: Vec<KittiGpsRow> =
        rows(&dir.join("KittiGps_converted.txt"), b',', |r: &KittiGpsRow| forward(&last, r.t, &[r.x, r.y, r.z]))?;
    let mut messages = Vec::new();
    // the first IMU row only starts the clock (its dt is its own time)
    if let Some(c) = covariance(config, "imu", 6)? {
        for r in imu.iter().skip(1) {
            let m = ImuMsg::rates(
                Vector3::new(r.wx, r.wy, r.wz),
                diag3(&c[..3]),
                Vector3::new(r.ax, r.ay, r.az),
                diag3(&c[3..]),
            );
            messages.push((r.t, "imu", Message::Imu(m)));
        }
    }
    if let Some(c) = covariance(config, "nonholonomic", 6)? {
        // at 10 Hz, not the IMU's 100: what the prior misses (the IMU's
        // lever arm times the yaw rate, slip) is correlated over a turn,
        // and fusing it as independent 100 times a second would claim ten
        // times the information it has
        for r in imu.iter().skip(1).step_by(10) {
            let w = TwistMsg { linear: Vector3::zeros(), angular: Vector3::zeros(), covariance: diag6(&c) };
            messages.push((r.t, "nonholonomic", Message::Twist(w)));
        }
    }
    let mut reference = Vec::new();
    let mut kept = Vec::new();
    let c = covariance(config, "gps", 6)?;
    for (i, r) in gps.iter().enumerate() {
        let p = Vector3::new(r.x, r.y, r.z);
        if i % 2 == 1 {
            reference.push((r.t, p));
            continue;
        }
        kept.push((r.t, p));
        if let Some(c) = &c {
            let pose = PoseMsg { position: p, orientation: UnitQuaternion::identity(), covariance: diag6(c) };
            messages.push((r.t, "gps", Message::Pose(pose)));
        }
    }
    messages.sort_by(|a, b| a.0.total_cmp(&b.0));
    // linear interpolation between the kept fixes either side (a fix after
    // the last kept one is held at it, as the kitti_ins example scores)
    let baseline = reference
        .iter()
        .filter_map(|(t, _)| {
            let j = kept.partition_point(|(tk, _)| tk < t);
            match (j.checked_sub(1).map(|i| kept[i]), kept.get(j)) {
                (Some((t0, p0)), Some((t1, p1))) => Some((*t, p0 + (p1 - p0) * ((t - t0) / (t1 - t0)))),
                (Some((_, p0)), None) => Some((*t, p0)),
                _ => None,
            }
        })
        .collect();
    // the start, as the kitti_ins example's, from the data alone and
    // causally: at the second kept fix, heading and speed from the
    // displacement since the first (the heading of a car is otherwise
    // unobservable until it has moved, and an EKF started with it unknown
    // converges slowly, or to the same track driven in reverse)
    let start = (kept.len() >= 2).then(|| {
        let ((t0, p0), (t1, p1)) = (kept[0], kept[1]);
        let d = p1 - p0;
        Start {
            time: t1,
            position: p1,
            yaw: (d.y.atan2(d.x), 0.5f64.powi(2)),
            speed: Some((d.xy().norm() / (t1 - t0), 2.0f64.powi(2))),
        }
    });
    let start_time = start.map_or(f64::NEG_INFINITY, |s| s.time);
    messages.retain(|m| m.0 >= start_time);
    reference.retain(|r| r.0 > start_time);
    Ok(Data { layout: "KITTI", messages, reference, start, beacons: Vec::new(), baseline: Some(baseline) })
}

/// Reads a folder in the Plaza layout: wheel odometry `t, distance,
/// dheading` per step (a twist over the step that ends at `t`), ranges,
/// beacon positions, ground truth.
fn plaza(dir: &Path, config: &FusionConfig) -> Result<Data, RunError> {
    let last = std::cell::Cell::new(f64::NEG_INFINITY);
    let odo: Vec<PlazaOdometryRow> =
        rows(&dir.join("Plaza1_DR.csv"), b',', |r: &PlazaOdometryRow| forward(&last, r.t, &[r.distance, r.dheading]))?;
    // the range log comes in blocks, not always in time order (Plaza1 has
    // two blocks logged late): taken in time order, as the plaza example does
    let mut ranges: Vec<PlazaRangeRow> =
        rows(&dir.join("Plaza1_TD.csv"), b',', |r: &PlazaRangeRow| r.t.is_finite() && r.range.is_finite())?;
    ranges.sort_by(|a, b| a.t.total_cmp(&b.t));
    let beacons: Vec<PlazaBeaconRow> =
        rows(&dir.join("Plaza1_TL.csv"), b',', |r: &PlazaBeaconRow| r.x.is_finite() && r.y.is_finite())?;
    last.set(f64::NEG_INFINITY);
    let truth: Vec<PlazaTruthRow> =
        rows(&dir.join("Plaza1_GT.csv"), b',', |r: &PlazaTruthRow| forward(&last, r.t, &[r.x, r.y, r.theta]))?;
    let mut messages = Vec::new();
    if let Some(c) = covariance(config, "wheels", 6)? {
        for w in odo.windows(2) {
            let dt = w[1].t - w[0].t;
            if dt <= 0.0 {
                continue;
            }
            let twist = TwistMsg {
                linear: Vector3::new(w[1].distance / dt, 0.0, 0.0),
                angular: Vector3::new(0.0, 0.0, w[1].dheading / dt),
                covariance: diag6(&c),
            };
            messages.push((w[1].t, "wheels", Message::Twist(twist)));
        }
    }
    if let Some(c) = covariance(config, "beacons", 1)? {
        for r in &ranges {
            messages.push((
                r.t,
                "beacons",
                Message::Range(RangeMsg { beacon: r.beacon, range: r.range, variance: c[0] }),
            ));
        }
    }
    messages.sort_by(|a, b| a.0.total_cmp(&b.0));
    // every instance starts at the ground truth's first pose, so that the
    // frames coincide there (range-only localisation from nothing is not
    // what this compares)
    let start = truth.first().map(|r| Start {
        time: r.t,
        position: Vector3::new(r.x, r.y, 0.0),
        yaw: (r.theta, 0.01),
        speed: None,
    });
    Ok(Data {
        layout: "Plaza",
        messages,
        reference: truth.iter().map(|r| (r.t, Vector3::new(r.x, r.y, 0.0))).collect(),
        start,
        beacons: beacons.iter().map(|b| (b.beacon, Vector3::new(b.x, b.y, 0.0))).collect(),
        baseline: None,
    })
}

/// Reads a data folder, choosing the layout by its files.
pub fn load(dir: &Path, config: &FusionConfig) -> Result<Data, RunError> {
    if dir.join("KittiEquivBiasedImu.txt").exists() {
        kitti(dir, config)
    } else if dir.join("Plaza1_DR.csv").exists() {
        plaza(dir, config)
    } else {
        Err(RunError::Layout(dir.to_path_buf()))
    }
}

/// One instance's outputs and how they moved.
pub struct Track {
    /// Estimates at the output times.
    pub outputs: Vec<Estimate>,
    /// Its estimates at the reference times.
    pub at_reference: Vec<(f64, Vector3<f64>)>,
    /// The largest distance between consecutive outputs, m.
    pub largest_step: f64,
    /// The largest part of a step the motion does not explain: `|Δp - (R₀ v₀
    /// + R₁ v₁) Δt / 2|`, m (a correction's jump).
    pub largest_jump: f64,
    /// When it was, s.
    pub largest_jump_at: f64,
}

/// A run: each instance's track, `map → odom` over time, the sensor counts.
pub struct Run {
    /// Per instance, in configuration order.
    pub tracks: BTreeMap<String, Track>,
    /// Instance names in configuration order.
    pub names: Vec<String>,
    /// `map → odom` at the output times (when the configuration has both).
    pub map_to_odom: Vec<(f64, Isometry3<f64>)>,
    /// Per instance, per sensor: (name, fused, rejected, dropped, failed).
    pub stats: Vec<(String, String, [usize; 4])>,
}

/// Runs `config` on `data`: every message pushed at its time, the system
/// advanced to each output time (at the first instance's frequency) and to
/// each reference time.
pub fn run(config: &FusionConfig, data: &Data) -> Result<Run, RunError> {
    let mut config = config.clone();
    for f in &mut config.filters {
        if let Some(start) = data.start {
            let c = &mut f.config;
            c.initial_state[..3].copy_from_slice(start.position.as_slice());
            c.initial_state[5] = start.yaw.0;
            set_variance(&mut c.initial_estimate_covariance, 5, start.yaw.1);
            if let Some((v, var)) = start.speed {
                c.initial_state[6] = v;
                set_variance(&mut c.initial_estimate_covariance, 6, var);
            }
        }
        for s in &mut f.config.sensors {
            if s.kind == SensorKind::Range && s.beacons.is_empty() {
                s.beacons = data.beacons.clone();
            }
        }
    }
    let mut system = System::new(&config)?;
    let names: Vec<String> = system.names().to_vec();
    let period = 1.0 / config.filters[0].config.frequency;
    let (Some(first), Some(last)) = (data.messages.first(), data.messages.last()) else {
        return Err(RunError::Needs("no messages: the configuration reads none of the data's topics".into()));
    };
    // output times, and the reference times merged in (marked)
    let mut times: Vec<(f64, bool)> = Vec::new();
    let mut t = first.0;
    while t <= last.0 {
        times.push((t, false));
        t += period;
    }
    times.extend(data.reference.iter().filter(|(t, _)| *t > first.0 && *t <= last.0).map(|(t, _)| (*t, true)));
    times.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut tracks: BTreeMap<String, Track> = names
        .iter()
        .map(|n| {
            (
                n.clone(),
                Track {
                    outputs: Vec::new(),
                    at_reference: Vec::new(),
                    largest_step: 0.0,
                    largest_jump: 0.0,
                    largest_jump_at: f64::NAN,
                },
            )
        })
        .collect();
    let mut map_to_odom = Vec::new();
    let mut next = 0;
    for (t, is_reference) in times {
        while next < data.messages.len() && data.messages[next].0 <= t {
            let (tm, topic, m) = &data.messages[next];
            if system.push(topic, *tm, m.clone()).is_err() {
                // a topic the configuration does not read: skipped
            }
            next += 1;
        }
        system.advance(t)?;
        for name in &names {
            let Some(e) = system.estimate(name) else { continue };
            let track = tracks.get_mut(name).expect("one per name");
            if is_reference {
                track.at_reference.push((t, e.state.position));
                continue;
            }
            if let Some(prev) = track.outputs.last() {
                let step = e.state.position - prev.state.position;
                let dt = e.time - prev.time;
                // the trapezoid of the two ends' world velocities: what the
                // motion explains, to O(dt² × jerk)
                let moved = (prev.state.orientation * prev.state.velocity + e.state.orientation * e.state.velocity)
                    * (0.5 * dt);
                track.largest_step = track.largest_step.max(step.norm());
                let jump = (step - moved).norm();
                if jump > track.largest_jump {
                    track.largest_jump = jump;
                    track.largest_jump_at = e.time;
                }
            }
            track.outputs.push(e);
        }
        if !is_reference && let Some(m) = system.map_to_odom() {
            map_to_odom.push((t, m));
        }
    }
    let mut stats = Vec::new();
    for name in &names {
        for (s, st) in system.stats(name) {
            stats.push((name.clone(), s, [st.fused, st.rejected, st.dropped_queue + st.dropped_late, st.failed]));
        }
    }
    Ok(Run { tracks, names, map_to_odom, stats })
}

/// Sets variable `i`'s variance, its correlations cleared.
fn set_variance(p: &mut estim::robot::fusion::Matrix15, i: usize, variance: f64) {
    for j in 0..15 {
        p[(i, j)] = 0.0;
        p[(j, i)] = 0.0;
    }
    p[(i, i)] = variance;
}

/// Errors of `estimates` against `reference` at the same times
/// (horizontal, m).
pub fn errors(estimates: &[(f64, Vector3<f64>)], reference: &[(f64, Vector3<f64>)]) -> Vec<f64> {
    estimates
        .iter()
        .filter_map(|(t, p)| {
            let j = reference.partition_point(|(tr, _)| tr < t);
            reference.get(j).filter(|(tr, _)| (tr - t).abs() < 1e-9).map(|(_, r)| (p - r).xy().norm())
        })
        .collect()
}

/// The yaw of an isometry, rad.
pub fn yaw(m: &Isometry3<f64>) -> f64 {
    euler(&m.rotation)[2]
}

/// The default folders of `../shared/data/`.
pub const KITTI_DIR: &str = "../shared/data/kitti";
/// Plaza's.
pub const PLAZA_DIR: &str = "../shared/data/plaza";

/// The bundled configurations' folder.
pub fn configs_dir() -> PathBuf {
    crate::workspace_root().join("estim-models/robot/configs")
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() { f64::NAN } else { v[v.len() / 2] }
}

/// What one configuration on one folder gives, in numbers: per instance,
/// the RMS error at the reference and the largest unexplained step; the
/// baseline's RMS (KITTI's interpolation).
pub struct Scores {
    /// `(instance, RMS m, largest jump m)`.
    pub instances: Vec<(String, f64, f64)>,
    /// The baseline's RMS, m.
    pub baseline: Option<f64>,
}

/// Runs `config_path` on `dir` and reports it: the instances' table, the
/// sensors' counts, `map -> odom` at the end, and the plot (tracks, and
/// `map -> odom` over time) in `target/plots/robot_fusion_<layout>.svg`.
pub fn report(config_path: &Path, dir: &Path) -> Result<(Report, Scores), Box<dyn std::error::Error>> {
    let config = FusionConfig::read(config_path)?;
    let data = load(dir, &config)?;
    let run = run(&config, &data)?;
    let mut out = Report::new("robot_fusion");
    out.line(format!(
        "{} on {} ({}): {} messages",
        config_path.display(),
        dir.display(),
        data.layout,
        data.messages.len()
    ));
    let what = if data.layout == "KITTI" { "held-out fixes" } else { "ground truth" };
    let mut table = Table::new(&[
        "instance",
        "outputs",
        "largest step m",
        "largest jump m",
        &format!("RMS at {what} m"),
        "median m",
    ]);
    let mut scores = Scores { instances: Vec::new(), baseline: None };
    for name in &run.names {
        let t = &run.tracks[name];
        let e = errors(&t.at_reference, &data.reference);
        let r = rms(e.iter().copied());
        scores.instances.push((name.clone(), r, t.largest_jump));
        table.row([
            name.clone(),
            t.outputs.len().to_string(),
            format!("{:.3}", t.largest_step),
            format!("{:.3} at {:.1} s", t.largest_jump, t.largest_jump_at - data.messages[0].0),
            format!("{r:.3}"),
            format!("{:.3}", median(e)),
        ]);
    }
    if let Some(b) = &data.baseline {
        let e = errors(b, &data.reference);
        let r = rms(e.iter().copied());
        scores.baseline = Some(r);
        table.row([
            "linear interpolation".into(),
            "-".into(),
            "-".into(),
            "-".into(),
            format!("{r:.3}"),
            format!("{:.3}", median(e)),
        ]);
    }
    out.table(&table);
    let mut counts = Table::new(&["instance", "sensor", "fused", "rejected", "dropped", "failed"]);
    for (n, s, c) in &run.stats {
        counts.row([n.clone(), s.clone(), c[0].to_string(), c[1].to_string(), c[2].to_string(), c[3].to_string()]);
    }
    out.table(&counts);
    if let Some((t, m)) = run.map_to_odom.last() {
        out.line(format!(
            "map -> odom at {t:.1} s: ({:.2}, {:.2}) m, yaw {:.2} deg",
            m.translation.x,
            m.translation.y,
            yaw(m).to_degrees()
        ));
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
    out.plots.push(svg::save_panels(&format!("robot_fusion_{}", data.layout.to_lowercase()), vec![tracks, transform])?);
    Ok((out, scores))
}

/// The tour's run: `kitti.toml` on KITTI and `plaza.toml` on Plaza (each
/// when its folder is there), in one report.
pub fn tour(_quick: bool) -> Result<Report, Box<dyn std::error::Error>> {
    let mut out = Report::new("robot_fusion");
    let mut headline = Vec::new();
    for (file, dir) in [("kitti.toml", KITTI_DIR), ("plaza.toml", PLAZA_DIR)] {
        if !Path::new(dir).is_dir() {
            continue;
        }
        let (r, s) = report(&configs_dir().join(file), Path::new(dir))?;
        out.body.push_str(&r.body);
        out.plots.extend(r.plots);
        let of = |n: &str| s.instances.iter().find(|(i, _, _)| i == n);
        match (file, of("map"), of("odom")) {
            ("kitti.toml", Some(map), Some(odom)) => headline.push(format!(
                "KITTI map {:.2} m at held-out fixes (interpolation {:.2} m), odom's largest jump {:.2} m",
                map.1,
                s.baseline.unwrap_or(f64::NAN),
                odom.2
            )),
            (_, Some(map), Some(odom)) => headline.push(format!("Plaza map {:.2} m, odom {:.2} m", map.1, odom.1)),
            _ => {}
        }
    }
    out.headline = headline.join("; ");
    Ok(out)
}
