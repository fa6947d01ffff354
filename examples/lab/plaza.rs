//! Plaza: a real robot localised by wheel odometry and radio ranges to four
//! beacons, against its ground truth. See `examples/plaza.rs` for the story.
//!
//! Reading the run ([`Plaza::load`]), R from standing still
//! ([`range_noise_standing`]), the start from the first ranges
//! ([`initial_fit`]), the filter loop written once for every back-end and
//! model ([`track`]), the methods ([`filter`]), and the table and plots
//! ([`run_on`]), with the RTS smoother over the calibrated filters' runs.

use crate::report::{Report, Table, rms};
use crate::svg::{self, BLACK, BLUE, BROWN, CYAN, GRAY, GREEN, OLIVE, ORANGE, PURPLE, Plot, RED};
use crate::table::{self, Finite, Row as Line, TableError};
use estim::diagnostics::{InnovationCheck, InnovationSummary, NoiseEstimate};
use estim::prelude::*;
use estim::robot::{
    CalibratedRangeBeacon, Odometry, OdometryMotion, OdometryNoise, Pose, RangeBeacon, RangingOdometry, RangingPose,
    odometry_step,
};
use nalgebra::{Matrix5, Vector5};
use serde::Deserialize;
use std::error::Error;
use std::fmt;
use std::path::{Path, PathBuf};

// ------------------------------------------------------------------ parameters

/// Odometry error growth, as random walks along the path (the odometry
/// motion model of Thrun et al., *Probabilistic Robotics*, 5.4): 5 cm per
/// √m in distance (5 % over a metre, 0.5 m over 100 m), 0.01 rad per √m
/// (about 6° over 100 m) and 0.05 rad per √rad of turning in heading —
/// round figures of the size wheel odometry on pavement shows, chosen before
/// looking at the innovations and not fitted to the run; the innovation
/// check says whether they fit it.
const ODOMETRY_NOISE: OdometryNoise =
    OdometryNoise { distance_per_sqrt_m: 0.05, heading_per_sqrt_m: 0.01, heading_per_sqrt_rad: 0.05 };
/// The range calibration may drift slowly (temperature); over the 30 minutes
/// of a Plaza run these let the scale move by about 0.4 % and the offset by
/// about 4 cm.
const SCALE_WALK: f64 = 1e-4;
const OFFSET_WALK: f64 = 1e-3;
/// A range is fused only if its NIS is below the 99.9 % point of χ²(1)
/// (3.3σ): radio ranges suffer multipath, whose errors are metres, far
/// outside the Gaussian the filter assumes.
const GATE_PROBABILITY: f64 = 0.999;
/// The robot stands still when it moves less than this (m/s) and turns
/// less than `STILL_TURN` (rad/s): encoder noise only.
const STILL_SPEED: f64 = 0.02;
const STILL_TURN: f64 = 0.01;
/// A stretch of standing still counts for the noise estimate when at least
/// this long (s) and a beacon was ranged at least `STILL_RANGES` times in it.
const STILL_MIN_SECONDS: f64 = 5.0;
const STILL_RANGES: usize = 3;
/// The initial fit uses the ranges until the robot has travelled this far
/// (m): standing still fixes the position, but the heading needs a
/// baseline; at 25 m and σ ≈ 0.5 m per range it is fixed to a degree or so.
const INIT_TRAVEL: f64 = 25.0;
/// The innovation check's lags and probability.
const LAGS: usize = 10;
const PROBABILITY: f64 = 0.95;

// ------------------------------------------------------------------- the data

/// What went wrong reading a Plaza run.
#[derive(Debug)]
pub enum DataError {
    /// A file could not be read, or has a bad line (which it names).
    Table(TableError),
    /// Time went backwards.
    TimeBackwards { path: PathBuf, line: usize, t: f64, previous: f64 },
    /// A range names a beacon that the beacon file does not list.
    UnknownBeacon { path: PathBuf, line: usize, beacon: f64 },
}

impl From<TableError> for DataError {
    fn from(e: TableError) -> Self {
        DataError::Table(e)
    }
}

impl fmt::Display for DataError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DataError::Table(e) => write!(f, "{e}"),
            DataError::TimeBackwards { path, line, t, previous } => {
                write!(f, "{}:{line}: time {t} is before the previous line's {previous}", path.display())
            }
            DataError::UnknownBeacon { path, line, beacon } => {
                write!(f, "{}:{line}: beacon {beacon} is not in the beacon file", path.display())
            }
        }
    }
}

impl Error for DataError {
    fn source(&self) -> Option<&(dyn Error + 'static)> {
        match self {
            DataError::Table(e) => Some(e),
            _ => None,
        }
    }
}

/// A line of `NAME_DR.csv`: the odometry increment ending at `t`.
#[derive(Deserialize)]
struct OdometryRow {
    t: Finite,
    distance: Finite,
    dheading: Finite,
}

/// A line of `NAME_TL.csv`: a beacon's position.
#[derive(Deserialize)]
struct BeaconRow {
    beacon: Finite,
    x: Finite,
    y: Finite,
}

/// A line of `NAME_TD.csv`: a range to a beacon.
#[derive(Deserialize)]
struct RangeRow {
    t: Finite,
    beacon: Finite,
    range: Finite,
}

/// A line of `NAME_GT.csv`: the true position.
#[derive(Deserialize)]
struct TruthRow {
    t: Finite,
    x: Finite,
    y: Finite,
}

/// Checks that the times of `rows` never decrease.
fn check_time<T>(path: &Path, rows: &[Line<T>], time: impl Fn(&T) -> f64) -> Result<(), DataError> {
    match table::time_out_of_order(rows, time, false) {
        Some((line, t, previous)) => Err(DataError::TimeBackwards { path: path.into(), line, t, previous }),
        None => Ok(()),
    }
}

/// One range reading.
#[derive(Clone, Copy)]
struct Range {
    t: f64,
    /// Index into `Plaza::beacons`.
    beacon: usize,
    range: f64,
}

/// A Plaza run: odometry increments (each ending at its time), ranges,
/// beacon positions, and the ground truth (for scoring only).
pub struct Plaza {
    name: String,
    odometry: Vec<(f64, Odometry)>,
    ranges: Vec<Range>,
    /// How many times the range file's time stepped back (the blocks sorted).
    ranges_out_of_order: usize,
    beacons: Vec<(i64, Vector2<f64>)>,
    truth: Vec<(f64, f64, f64)>,
}

impl Plaza {
    /// Reads `DIR/NAME_{DR,TD,TL,GT}.csv`.
    pub fn load(dir: &Path, name: &str) -> Result<Self, DataError> {
        let file = |kind: &str| dir.join(format!("{name}_{kind}.csv"));
        let (dr, td, tl, gt) = (file("DR"), file("TD"), file("TL"), file("GT"));
        let odometry: Vec<Line<OdometryRow>> = table::read(&dr)?;
        check_time(&dr, &odometry, |r| r.t.0)?;
        let beacons: Vec<(i64, Vector2<f64>)> = table::read::<BeaconRow>(&tl)?
            .into_iter()
            .map(|r| (r.value.beacon.0.round() as i64, Vector2::new(r.value.x.0, r.value.y.0)))
            .collect();
        let ranges_raw: Vec<Line<RangeRow>> = table::read(&td)?;
        let mut ranges = Vec::with_capacity(ranges_raw.len());
        for Line { line, value: v } in ranges_raw {
            let beacon = beacons
                .iter()
                .position(|(id, _)| (*id as f64 - v.beacon.0).abs() < 1e-9)
                .ok_or(DataError::UnknownBeacon { path: td.clone(), line, beacon: v.beacon.0 })?;
            ranges.push(Range { t: v.t.0, beacon, range: v.range.0 });
        }
        // range logs arrive in blocks that are not always in time order
        // (Plaza1 has two blocks logged late): fuse them in time order
        let ranges_out_of_order = ranges.windows(2).filter(|w| w[1].t < w[0].t).count();
        ranges.sort_by(|a, b| a.t.total_cmp(&b.t));
        let truth: Vec<Line<TruthRow>> = table::read(&gt)?;
        check_time(&gt, &truth, |r| r.t.0)?;
        Ok(Self {
            name: name.to_string(),
            odometry: odometry
                .into_iter()
                .map(|r| (r.value.t.0, Odometry { distance: r.value.distance.0, dheading: r.value.dheading.0 }))
                .collect(),
            ranges,
            ranges_out_of_order,
            beacons,
            truth: truth.into_iter().map(|r| (r.value.t.0, r.value.x.0, r.value.y.0)).collect(),
        })
    }

    /// The true position at `t`, linearly interpolated; `None` outside the
    /// ground truth's span.
    fn truth_at(&self, t: f64) -> Option<(f64, f64)> {
        let i = self.truth.partition_point(|g| g.0 < t);
        if i < self.truth.len() && (self.truth[i].0 - t).abs() < 1e-9 {
            return Some((self.truth[i].1, self.truth[i].2));
        }
        if i == 0 || i == self.truth.len() {
            return None;
        }
        let (a, b) = (self.truth[i - 1], self.truth[i]);
        let w = (t - a.0) / (b.0 - a.0);
        Some((a.1 + w * (b.1 - a.1), a.2 + w * (b.2 - a.2)))
    }

    /// The odometry row `k`'s time span (the first row's is taken as the
    /// typical one).
    fn span(&self, k: usize) -> f64 {
        if k > 0 {
            self.odometry[k].0 - self.odometry[k - 1].0
        } else if self.odometry.len() > 1 {
            self.odometry[1].0 - self.odometry[0].0
        } else {
            0.0
        }
    }
}

// ---------------------------------------------------------------- R, standing

/// The range noise estimated from the stretches where the robot stood still:
/// one group per (stretch, beacon), each about its own mean, pooled. Within
/// a group, readings more than `OUTLIER_MADS` robust standard deviations
/// (1.4826 x the median absolute deviation) from the group's median are
/// multipath, not noise: they are counted and left out, as the gate leaves
/// them out of the filter.
struct Standing {
    estimate: NoiseEstimate<1>,
    groups: usize,
    outliers: usize,
}

const OUTLIER_MADS: f64 = 4.0;

fn range_noise_standing(data: &Plaza) -> Result<Option<Standing>, Box<dyn Error>> {
    let mut stretches = Vec::new();
    let mut start: Option<f64> = None;
    for (k, (t, u)) in data.odometry.iter().enumerate() {
        let span = data.span(k).max(1e-9);
        let still = u.distance.abs() / span < STILL_SPEED && u.dheading.abs() / span < STILL_TURN;
        match (still, start) {
            (true, None) => start = Some(t - span),
            (false, Some(s)) => {
                stretches.push((s, data.odometry[k.saturating_sub(1)].0));
                start = None;
            }
            _ => {}
        }
    }
    if let (Some(s), Some((t, _))) = (start, data.odometry.last()) {
        stretches.push((s, *t));
    }
    let mut groups = Vec::new();
    let mut outliers = 0;
    for &(a, b) in stretches.iter().filter(|(a, b)| b - a >= STILL_MIN_SECONDS) {
        for beacon in 0..data.beacons.len() {
            let z: Vec<f64> =
                data.ranges.iter().filter(|r| r.beacon == beacon && r.t > a && r.t <= b).map(|r| r.range).collect();
            if z.len() < STILL_RANGES {
                continue;
            }
            let centre = median(z.iter().copied());
            let spread = 1.4826 * median(z.iter().map(|v| (v - centre).abs()));
            let kept: Vec<f64> = z.iter().copied().filter(|v| (v - centre).abs() <= OUTLIER_MADS * spread).collect();
            outliers += z.len() - kept.len();
            if kept.len() >= STILL_RANGES {
                groups.push(NoiseEstimate::from_scalars(&kept, PROBABILITY)?);
            }
        }
    }
    if groups.is_empty() {
        return Ok(None);
    }
    Ok(Some(Standing { estimate: NoiseEstimate::pool(&groups)?, groups: groups.len(), outliers }))
}

/// The median of a non-empty sequence (NaN for an empty one).
fn median(values: impl Iterator<Item = f64>) -> f64 {
    let mut v: Vec<f64> = values.collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
}

// ------------------------------------------------------------ initialisation

/// The start found from the first ranges: pose at the first odometry time,
/// range scale and offset, their covariance, and the range residual std.
struct InitialFit {
    theta: Vector5<f64>,
    covariance: Matrix5<f64>,
    residual_std: f64,
    ranges: usize,
    /// The odometry row at which the window closes.
    end: usize,
}

/// The dead-reckoned path in the frame of the first pose, at every odometry
/// row's end.
fn relative_path(data: &Plaza) -> Vec<Pose<f64>> {
    let mut p = Pose::new(0.0, 0.0, 0.0);
    data.odometry
        .iter()
        .enumerate()
        .map(|(k, (_, u))| {
            // the first row's motion is taken to have happened at its time
            if k > 0 {
                p = odometry_step(&p, u);
            }
            p
        })
        .collect()
}

/// The relative pose at time `t` inside odometry row `k`.
fn relative_at(data: &Plaza, path: &[Pose<f64>], k: usize, t: f64) -> Pose<f64> {
    if k == 0 {
        return path[0];
    }
    let span = data.span(k);
    // a row with no time span (a repeated time stamp) is taken whole
    let fraction = if span > 0.0 { ((t - data.odometry[k - 1].0) / span).clamp(0.0, 1.0) } else { 1.0 };
    odometry_step(&path[k - 1], &data.odometry[k].1.part(fraction))
}

/// Fits `(x0, y0, θ0, scale, offset)` to the ranges of the first
/// `INIT_TRAVEL` metres by Levenberg-Marquardt, the robot's path in that
/// window taken from odometry: `range = scale ‖b - (p0 + R(θ0) q(t))‖ +
/// offset`. Started from the beacons' centroid at eight headings; the best
/// fit wins, then ranges beyond 4σ (by the median absolute deviation) are
/// dropped and the fit repeated.
fn initial_fit(data: &Plaza) -> Result<InitialFit, Box<dyn Error>> {
    let path = relative_path(data);
    let mut travelled = 0.0;
    let mut end = data.odometry.len() - 1;
    for (k, (_, u)) in data.odometry.iter().enumerate().skip(1) {
        travelled += u.distance.abs();
        if travelled >= INIT_TRAVEL {
            end = k;
            break;
        }
    }
    let t_end = data.odometry[end].0;
    let mut window: Vec<(Pose<f64>, Vector2<f64>, f64)> = Vec::new();
    for r in data.ranges.iter().filter(|r| r.t >= data.odometry[0].0 && r.t <= t_end) {
        let k = data.odometry.partition_point(|(t, _)| *t < r.t);
        window.push((relative_at(data, &path, k, r.t), data.beacons[r.beacon].1, r.range));
    }
    if window.len() < 10 {
        return Err(format!("only {} ranges in the first {INIT_TRAVEL} m: too few to initialise", window.len()).into());
    }
    let centroid = data.beacons.iter().map(|b| b.1).sum::<Vector2<f64>>() / data.beacons.len() as f64;
    let mut best: Option<(f64, Vector5<f64>)> = None;
    for i in 0..8 {
        let start = Vector5::new(centroid.x, centroid.y, i as f64 * std::f64::consts::FRAC_PI_4, 1.0, 0.0);
        let theta = levenberg_marquardt(&window, start);
        let cost = residuals(&window, &theta).0.norm_squared();
        if cost.is_finite() && best.is_none_or(|(c, _)| cost < c) {
            best = Some((cost, theta));
        }
    }
    let (_, theta) = best.ok_or("the initial fit did not converge")?;
    // drop outliers by a robust scale, then refit
    let (e, _) = residuals(&window, &theta);
    let centre = median(e.iter().copied());
    let spread = 1.4826 * median(e.iter().map(|v| (v - centre).abs()));
    let kept: Vec<_> = window
        .iter()
        .zip(e.iter())
        .filter(|(_, v)| (*v - centre).abs() <= OUTLIER_MADS * spread)
        .map(|(w, _)| *w)
        .collect();
    let theta = levenberg_marquardt(&kept, theta);
    let (e, j) = residuals(&kept, &theta);
    let dof = kept.len().saturating_sub(5).max(1);
    let residual_std = (e.norm_squared() / dof as f64).sqrt();
    let information = j.transpose() * &j;
    let information: Matrix5<f64> = information.fixed_view::<5, 5>(0, 0).into_owned();
    let covariance = information.try_inverse().ok_or("the initial fit is degenerate (beacons in a line?)")?
        * (residual_std * residual_std);
    Ok(InitialFit { theta, covariance, residual_std, ranges: kept.len(), end })
}

type Window = [(Pose<f64>, Vector2<f64>, f64)];

/// The residuals `range - h(θ)` and their Jacobian `∂h/∂θ`.
fn residuals(window: &Window, theta: &Vector5<f64>) -> (nalgebra::DVector<f64>, nalgebra::DMatrix<f64>) {
    let (s0, c0) = theta[2].sin_cos();
    let mut e = nalgebra::DVector::zeros(window.len());
    let mut j = nalgebra::DMatrix::zeros(window.len(), 5);
    for (i, (q, b, r)) in window.iter().enumerate() {
        let p = Vector2::new(theta[0] + c0 * q.x - s0 * q.y, theta[1] + s0 * q.x + c0 * q.y);
        let dp_dtheta = Vector2::new(-s0 * q.x - c0 * q.y, c0 * q.x - s0 * q.y);
        let diff = p - b;
        let d = diff.norm().max(1e-9);
        e[i] = r - (theta[3] * d + theta[4]);
        let u = diff / d;
        j[(i, 0)] = theta[3] * u.x;
        j[(i, 1)] = theta[3] * u.y;
        j[(i, 2)] = theta[3] * u.dot(&dp_dtheta);
        j[(i, 3)] = d;
        j[(i, 4)] = 1.0;
    }
    (e, j)
}

fn levenberg_marquardt(window: &Window, mut theta: Vector5<f64>) -> Vector5<f64> {
    let mut lambda = 1e-3;
    let (mut e, mut j) = residuals(window, &theta);
    let mut cost = e.norm_squared();
    for _ in 0..200 {
        let a: Matrix5<f64> = (j.transpose() * &j).fixed_view::<5, 5>(0, 0).into_owned();
        let g: Vector5<f64> = (j.transpose() * &e).fixed_view::<5, 1>(0, 0).into_owned();
        let damped = a + Matrix5::from_diagonal(&a.diagonal()) * lambda;
        let Some(step) = damped.cholesky().map(|c| c.solve(&g)) else {
            lambda *= 10.0;
            continue;
        };
        let candidate = theta + step;
        let (e2, j2) = residuals(window, &candidate);
        let c2 = e2.norm_squared();
        if c2.is_finite() && c2 < cost {
            let converged = (cost - c2) < 1e-12 * cost.max(1e-300);
            (theta, e, j, cost) = (candidate, e2, j2, c2);
            lambda = (lambda / 10.0).max(1e-12);
            if converged {
                break;
            }
        } else {
            lambda *= 10.0;
            if lambda > 1e12 {
                break;
            }
        }
    }
    theta
}

/// The fitted start carried to the window's end: the state there and its
/// covariance (the fit's, mapped through the path, plus the odometry noise
/// accumulated along it, which the fit took as exact).
fn start_at_window_end(data: &Plaza, fit: &InitialFit) -> Result<(RangingPose<f64>, Matrix5<f64>), Box<dyn Error>> {
    let path = relative_path(data);
    let q = path[fit.end];
    let th = fit.theta;
    let (s0, c0) = th[2].sin_cos();
    let pose = Pose::new(th[0] + c0 * q.x - s0 * q.y, th[1] + s0 * q.x + c0 * q.y, wrap_angle(th[2] + q.heading));
    let mut j = Matrix5::identity();
    j[(0, 2)] = -s0 * q.x - c0 * q.y;
    j[(1, 2)] = c0 * q.x - s0 * q.y;
    let mut p = j * fit.covariance * j.transpose();
    // the odometry noise over the window, by predicting from a near-certain start
    let motion = OdometryMotion::new(ODOMETRY_NOISE)?;
    let start = Pose::new(th[0], th[1], th[2]);
    let mut dr = Ekf::new(start, Matrix3::identity() * 1e-12)?;
    for (_, u) in &data.odometry[1..=fit.end] {
        dr.predict(&motion, u, 0.0)?;
    }
    let accumulated = *dr.covariance();
    let mut block = p.fixed_view_mut::<3, 3>(0, 0);
    block += accumulated;
    Ok((RangingPose::new(pose, th[3], th[4]), p))
}

// ---------------------------------------------------------------- the filters

/// One method's run: the pose at every odometry time, and its innovations.
struct Track {
    poses: Vec<Pose<f64>>,
    /// The position covariance at every odometry time.
    covariances: Vec<Matrix2<f64>>,
    /// The RTS smoother's poses and position covariances at the same times.
    smoothed: (Vec<Pose<f64>>, Vec<Matrix2<f64>>),
    /// The state's standard deviations at the end.
    final_std: Vec<f64>,
    /// The state at the end, as numbers.
    final_state: Vec<f64>,
    check: InnovationCheck,
    /// One check per beacon: a bias of one beacon's ranges shows here.
    per_beacon: Vec<InnovationCheck>,
    /// (time, normalised innovation) of every accepted range.
    normalized: Vec<(f64, f64)>,
    /// Ranges fused past the gate to recover from a run of rejections.
    forced: usize,
}

/// The range sensors of one method: one per beacon, the same ones without a
/// gate for recovery, and the gate.
struct Sensors<M> {
    gated: Vec<M>,
    ungated: Vec<M>,
    gate: Gate,
}

/// A run of this many rejected ranges in a row (about 5 s of ranges) says
/// the filter, not the ranges, has gone wrong: ranges are then fused past
/// the gate until one passes it again (as PX4's EKF2 falls back on a sensor
/// whose innovations have failed their test for too long).
const MAX_REJECTED_RUN: usize = 20;

/// The filter loop, written once for any back-end, state and range model:
/// odometry rows in order, each range fused at its own time (the odometry
/// row it falls in split in proportion, taken as uniform motion), estimates
/// kept at odometry times. Before the initial window closes every method
/// reports `prefix`, the initial fit's path.
fn track<F, P, M, const D: usize>(
    mut f: F,
    process: &P,
    sensors: &Sensors<M>,
    data: &Plaza,
    prefix: &[Pose<f64>],
    to_pose: impl Fn(&P::State) -> Pose<f64>,
) -> Result<Track, Box<dyn Error>>
where
    P: Process<Input = Odometry>,
    P::State: State<Dim = nalgebra::Const<D>>,
    M: Measurement<P::State, Output = f64>,
    F: PredictStep<P> + Update<M>,
{
    let start = prefix.len();
    // every prediction is recorded for the smoother; `marks` says which
    // recorded step ends at each odometry time
    let mut rts = Rts::new();
    let mut marks = Vec::with_capacity(data.odometry.len());
    let mut out = Track {
        poses: prefix.to_vec(),
        covariances: vec![Matrix2::zeros(); start],
        smoothed: (prefix.to_vec(), vec![Matrix2::zeros(); start]),
        final_std: Vec::new(),
        final_state: Vec::new(),
        check: InnovationCheck::new(),
        per_beacon: vec![InnovationCheck::new(); data.beacons.len()],
        normalized: Vec::new(),
        forced: 0,
    };
    let mut now = data.odometry[start - 1].0;
    let mut next_range = data.ranges.partition_point(|r| r.t <= now);
    let mut rejected_run = 0;
    for k in start..data.odometry.len() {
        let (t_end, u) = data.odometry[k];
        let span = data.span(k);
        let mut done = 0.0;
        while next_range < data.ranges.len() && data.ranges[next_range].t <= t_end {
            let r = data.ranges[next_range];
            next_range += 1;
            let fraction = if span > 0.0 { ((r.t - now) / span).clamp(0.0, 1.0 - done) } else { 0.0 };
            rts.predict(&mut f, process, &u.part(fraction), r.t - now)?;
            done += fraction;
            now = r.t;
            let recovering = rejected_run >= MAX_REJECTED_RUN;
            let sensor = if recovering { &sensors.ungated[r.beacon] } else { &sensors.gated[r.beacon] };
            let report = f.update(sensor, &r.range)?;
            // what the gate would have said
            let passes = report.accepted && (!recovering || sensors.gate.test_ratio_of_nis(report.nis) <= 1.0);
            if passes {
                rejected_run = 0;
            } else if report.accepted {
                out.forced += 1;
            } else {
                rejected_run += 1;
            }
            out.check.record(&report)?;
            out.per_beacon[r.beacon].record(&report)?;
            if report.accepted {
                out.normalized.push((r.t, report.normalized_residual()[0]));
            }
        }
        rts.predict(&mut f, process, &u.part(1.0 - done), t_end - now)?;
        marks.push(rts.len());
        now = t_end;
        out.poses.push(to_pose(f.state()));
        let p = f.belief().covariance();
        out.covariances.push(Matrix2::new(p[(0, 0)], p[(0, 1)], p[(1, 0)], p[(1, 1)]));
    }
    // marks count the steps recorded by each output time
    let smoothed = rts.smooth(f.belief())?;
    for &j in &marks {
        let b = &smoothed.all()[j];
        let p = b.covariance();
        out.smoothed.0.push(to_pose(b.state()));
        out.smoothed.1.push(Matrix2::new(p[(0, 0)], p[(0, 1)], p[(1, 0)], p[(1, 1)]));
    }
    let p = f.belief().covariance();
    out.final_std = (0..D).map(|i| p[(i, i)].sqrt()).collect();
    let x: SVector<f64, D> = f.state().to_tangent();
    out.final_state = x.iter().copied().collect();
    Ok(out)
}

#[derive(Clone, Copy)]
enum Backend {
    Ekf,
    Ukf,
}

impl Backend {
    fn name(self) -> &'static str {
        match self {
            Backend::Ekf => "EKF",
            Backend::Ukf => "UKF",
        }
    }
}

fn merwe() -> SigmaPoints {
    SigmaPoints::merwe(0.5, 2.0, 0.0)
}

/// What a method models.
#[derive(Clone, Copy)]
struct Variant {
    /// The range scale and offset in the state.
    calibrate: bool,
    /// A chi-square gate on the ranges.
    gate: bool,
}

impl Variant {
    fn label(self) -> &'static str {
        match (self.calibrate, self.gate) {
            (false, false) => "textbook: pose, ranges as read",
            (false, true) => "pose, gated ranges",
            (true, false) => "pose + range scale, offset",
            (true, true) => "pose + range scale, offset; gated",
        }
    }
}

fn sensors<M: Clone>(
    data: &Plaza,
    gate: Option<Gate>,
    make: impl Fn(Vector2<f64>) -> Result<M, estim::Error>,
    with_gate: impl Fn(M, Gate) -> M,
) -> Result<Sensors<M>, Box<dyn Error>> {
    let ungated: Vec<M> = data.beacons.iter().map(|(_, b)| make(*b)).collect::<Result<_, _>>()?;
    let gated = match gate {
        Some(g) => ungated.iter().cloned().map(|s| with_gate(s, g)).collect(),
        None => ungated.clone(),
    };
    Ok(Sensors { gated, ungated, gate: gate.unwrap_or(Gate::Off) })
}

/// Runs one method from the state at the window's end.
fn filter(
    backend: Backend,
    variant: Variant,
    data: &Plaza,
    x0: &RangingPose<f64>,
    p0: &Matrix5<f64>,
    range_std: f64,
    prefix: &[Pose<f64>],
) -> Result<Track, Box<dyn Error>> {
    let gate = if variant.gate { Some(Gate::chi_square(GATE_PROBABILITY, 1)?) } else { None };
    if variant.calibrate {
        let motion = RangingOdometry::new(ODOMETRY_NOISE, SCALE_WALK, OFFSET_WALK)?;
        let s = sensors(data, gate, |b| CalibratedRangeBeacon::new(b, range_std), CalibratedRangeBeacon::with_gate)?;
        let to_pose = |x: &RangingPose<f64>| x.pose();
        // switching back-end is this one line
        match backend {
            Backend::Ekf => track(Ekf::new(*x0, *p0)?, &motion, &s, data, prefix, to_pose),
            Backend::Ukf => track(Ukf::new(*x0, *p0, merwe())?, &motion, &s, data, prefix, to_pose),
        }
    } else {
        let motion = OdometryMotion::new(ODOMETRY_NOISE)?;
        let s = sensors(data, gate, |b| RangeBeacon::new(b, range_std), RangeBeacon::with_gate)?;
        let p = p0.fixed_view::<3, 3>(0, 0).into_owned();
        let to_pose = |x: &Pose<f64>| *x;
        match backend {
            Backend::Ekf => track(Ekf::new(x0.pose(), p)?, &motion, &s, data, prefix, to_pose),
            Backend::Ukf => track(Ukf::new(x0.pose(), p, merwe())?, &motion, &s, data, prefix, to_pose),
        }
    }
}

// --------------------------------------------------------------------- report

/// Position errors at the odometry times that have ground truth.
fn position_errors(data: &Plaza, poses: &[Pose<f64>]) -> Vec<(f64, f64)> {
    data.odometry
        .iter()
        .zip(poses)
        .filter_map(|((t, _), p)| data.truth_at(*t).map(|(x, y)| (*t, (p.x - x).hypot(p.y - y))))
        .collect()
}

/// One line of the table and its plots.
struct Row {
    name: String,
    color: svg::Rgb,
    poses: Vec<Pose<f64>>,
    /// The position covariance at each odometry time (empty for dead
    /// reckoning; zero over the initial window, which is not filtered).
    covariances: Vec<Matrix2<f64>>,
    summary: Option<InnovationSummary>,
    normalized: Vec<(f64, f64)>,
}

/// The innovation check's findings, read off the summaries (rows: dead
/// reckoning, textbook EKF and UKF, gated, calibrated, calibrated and gated
/// EKF, then UKF), so that the words follow the run.
fn what_the_check_said(rows: &[Row], rmse: &[f64]) -> Vec<String> {
    let mut out = Vec::new();
    let (Some(raw), Some(gated), Some(calibrated), Some(both)) =
        (&rows[1].summary, &rows[3].summary, &rows[4].summary, &rows[5].summary)
    else {
        return out;
    };
    let mean_out = |s: &InnovationSummary| s.mean[0].abs() / s.mean_band[0].max(f64::MIN_POSITIVE);
    let bias = if raw.biased {
        format!(
            "the mean innovation is {:+.2}σ, {:.0} times its band: the ranges are biased {}, a bias no pose explains",
            raw.mean[0],
            mean_out(raw),
            if raw.mean[0] > 0.0 { "long" } else { "short" }
        )
    } else {
        format!("the mean innovation, {:+.2}σ, is inside its band: no bias shows", raw.mean[0])
    };
    out.push(format!(
        "- textbook: NIS {:.1} against {:.2}..{:.2}, ρ(1) {:+.2}: \"{}\"; {bias}.",
        raw.average_nis,
        raw.nis_band.0,
        raw.nis_band.1,
        raw.autocorrelation[0],
        raw.verdict.advice(),
    ));
    let effect = if rmse[3] > 1.1 * rmse[1] {
        "it throws away good ranges that the model cannot explain, not outliers"
    } else if rmse[3] < 0.9 * rmse[1] {
        "there were outliers to reject"
    } else {
        "little changes: outliers are not what the model misses"
    };
    out.push(format!(
        "- a gate alone rejects {:.1} % of the ranges and the RMSE goes from {:.2} to {:.2} m: {effect}.",
        100.0 * gated.rejection_rate(),
        rmse[1],
        rmse[3]
    ));
    out.push(format!(
        "- the range scale and offset in the state: NIS {:.2}, ρ(1) {:+.2}, mean {:+.2}σ: \"{}\" ({:.2} m); \
         with the gate as well, {:.1} % rejected: \"{}\" ({:.2} m).",
        calibrated.average_nis,
        calibrated.autocorrelation[0],
        calibrated.mean[0],
        calibrated.verdict.advice(),
        rmse[4],
        100.0 * both.rejection_rate(),
        both.verdict.advice(),
        rmse[5]
    ));
    out
}

/// The average position NEES against the ground truth, `eᵀ P⁻¹ e` over the
/// odometry times where the filter ran (2 for a consistent filter); `None`
/// without covariances.
fn position_nees(data: &Plaza, poses: &[Pose<f64>], covariances: &[Matrix2<f64>]) -> Option<f64> {
    let values: Vec<f64> = data
        .odometry
        .iter()
        .zip(poses.iter().zip(covariances))
        .filter_map(|((t, _), (p, c))| {
            let (x, y) = data.truth_at(*t)?;
            let e = Vector2::new(p.x - x, p.y - y);
            c.cholesky().map(|f| e.dot(&f.solve(&e)))
        })
        .collect();
    if values.is_empty() { None } else { Some(values.iter().sum::<f64>() / values.len() as f64) }
}

/// The default data folder, relative to the repository.
pub const DEFAULT_DIR: &str = "../shared/data/plaza";
/// The default run.
pub const DEFAULT_RUN: &str = "Plaza1";

/// Runs the example on `DEFAULT_DIR`/`DEFAULT_RUN`. The quick form (the
/// tour's) is the whole run: it takes well under a second.
pub fn run(_quick: bool) -> Result<Report, Box<dyn Error>> {
    run_on(Path::new(DEFAULT_DIR), DEFAULT_RUN)
}

/// Runs the example on `DIR/NAME_*.csv`.
pub fn run_on(dir: &Path, name: &str) -> Result<Report, Box<dyn Error>> {
    let data = Plaza::load(dir, name)?;
    let mut out = Report::new("plaza");
    let duration = data.odometry.last().map_or(0.0, |l| l.0) - data.odometry[0].0;
    let path_length: f64 = data.odometry.iter().map(|(_, u)| u.distance.abs()).sum();
    out.line(format!(
        "plaza {}: {} odometry steps over {duration:.0} s ({path_length:.0} m), {} ranges to {} beacons",
        data.name,
        data.odometry.len(),
        data.ranges.len(),
        data.beacons.len()
    ));
    if data.ranges_out_of_order > 0 {
        out.line(format!(
            "the range file steps back in time {} times (blocks logged late): ranges are fused in time order",
            data.ranges_out_of_order
        ));
    }

    // R from standing still, else from the initial fit's residuals
    let fit = initial_fit(&data)?;
    let standing = range_noise_standing(&data)?;
    let range_std = match &standing {
        Some(Standing { estimate: r, groups, outliers }) => {
            let (lo, hi) = r.variance_interval[0];
            out.line(format!(
                "range noise from {} ranges while standing still ({groups} stretch-beacon groups, {outliers} \
                 outliers left out): σ = {:.3} m (95 % interval {:.3} to {:.3} m)",
                r.samples,
                r.covariance[(0, 0)].sqrt(),
                lo.sqrt(),
                hi.sqrt()
            ));
            r.covariance[(0, 0)].sqrt()
        }
        None => {
            out.line(format!(
                "the robot never stands still: range noise from the initial fit's residuals, σ = {:.3} m",
                fit.residual_std
            ));
            fit.residual_std
        }
    };
    let th = fit.theta;
    let init_std = fit.covariance.diagonal().map(f64::sqrt);
    out.line(format!(
        "start from {} ranges over the first {INIT_TRAVEL} m: ({:.2}, {:.2}) m ± {:.2} m, heading {:.1}° ± {:.1}°, \
         range scale {:.4} ± {:.4}, offset {:.2} ± {:.2} m (residual σ {:.3} m)",
        fit.ranges,
        th[0],
        th[1],
        init_std[0].max(init_std[1]),
        wrap_angle(th[2]).to_degrees(),
        init_std[2].to_degrees(),
        th[3],
        init_std[3],
        th[4],
        init_std[4],
        fit.residual_std
    ));
    if let Some((x, y)) = data.truth_at(data.odometry[0].0) {
        out.line(format!("  (ground truth, for scoring only: ({x:.2}, {y:.2}) m)"));
    }
    out.line("");

    // dead reckoning from the fitted start; the filters take over where the
    // initial window closes
    let start = Pose::new(th[0], th[1], th[2]);
    let path = relative_path(&data);
    let (s0, c0) = th[2].sin_cos();
    let dead_reckoning: Vec<Pose<f64>> = path
        .iter()
        .map(|q| Pose::new(start.x + c0 * q.x - s0 * q.y, start.y + s0 * q.x + c0 * q.y, wrap_angle(th[2] + q.heading)))
        .collect();
    let prefix = &dead_reckoning[..=fit.end];
    let (x0, p0) = start_at_window_end(&data, &fit)?;

    let mut rows = vec![Row {
        name: "dead reckoning".into(),
        color: GRAY,
        poses: dead_reckoning.clone(),
        covariances: Vec::new(),
        summary: None,
        normalized: Vec::new(),
    }];
    let textbook = Variant { calibrate: false, gate: false };
    let calibrated = Variant { calibrate: true, gate: true };
    let mut final_calibration = None;
    let mut smoothed_rows = Vec::new();
    // the textbook filter, then what the innovation check asked for: a gate
    // for the outliers a textbook filter would blame, the range calibration
    // for the bias it shows, and both; the UKF on the first and the last
    for (backend, variant, color) in [
        (Backend::Ekf, textbook, GREEN),
        (Backend::Ukf, textbook, PURPLE),
        (Backend::Ekf, Variant { calibrate: false, gate: true }, OLIVE),
        (Backend::Ekf, Variant { calibrate: true, gate: false }, CYAN),
        (Backend::Ekf, calibrated, BLUE),
        (Backend::Ukf, calibrated, ORANGE),
    ] {
        let t = filter(backend, variant, &data, &x0, &p0, range_std, prefix)?;
        if variant.calibrate && matches!(backend, Backend::Ekf) {
            final_calibration = Some((t.final_state.clone(), t.final_std.clone(), t.per_beacon.clone(), t.forced));
        }
        if variant.calibrate && variant.gate {
            smoothed_rows.push(Row {
                name: format!("{} ({}) + RTS smoother", backend.name(), variant.label()),
                color: if matches!(backend, Backend::Ekf) { RED } else { BROWN },
                poses: t.smoothed.0.clone(),
                covariances: t.smoothed.1.clone(),
                summary: None,
                normalized: Vec::new(),
            });
        }
        rows.push(Row {
            name: format!("{} ({})", backend.name(), variant.label()),
            color,
            // too short a run for the check leaves its columns empty
            summary: t.check.summary(LAGS, PROBABILITY).ok(),
            poses: t.poses,
            covariances: t.covariances,
            normalized: t.normalized,
        });
    }
    // the smoothers last (the rows above keep their indices, which
    // `what_the_check_said` and the plots use): the whole run behind every
    // estimate, so no innovation columns
    rows.extend(smoothed_rows);

    let mut table = Table::new(&[
        "method",
        "position RMSE [m]",
        "position NEES (2)",
        "avg NIS [95 % band]",
        "mean ν [±band]",
        "ρ(1) [±band]",
        "lags out",
        "gated",
        "verdict",
    ]);
    let mut rmse = Vec::new();
    for row in &rows {
        let e = rms(position_errors(&data, &row.poses).into_iter().map(|(_, e)| e));
        rmse.push(e);
        let nees = position_nees(&data, &row.poses, &row.covariances).map_or("-".to_string(), |v| format!("{v:.2}"));
        match &row.summary {
            Some(s) => table.row([
                row.name.clone(),
                format!("{e:.3}"),
                nees,
                format!("{:.2} [{:.2}, {:.2}]", s.average_nis, s.nis_band.0, s.nis_band.1),
                format!("{:+.2} [±{:.2}]", s.mean[0], s.mean_band[0]),
                format!("{:+.2} [±{:.3}]", s.autocorrelation[0], s.correlation_band),
                format!("{}/{LAGS}", (s.lags_outside_band() * LAGS as f64).round()),
                format!("{:.1} %", 100.0 * s.rejection_rate()),
                s.verdict.advice().to_string(),
            ]),
            None => table.row([row.name.clone(), format!("{e:.3}"), nees]),
        }
    }
    out.table(&table);
    for line in what_the_check_said(&rows, &rmse) {
        out.line(line);
    }
    if let Some((x, std, per_beacon, forced)) = &final_calibration {
        out.line(format!(
            "calibrated EKF at the end: range scale {:.4} ± {:.4}, offset {:+.2} ± {:.2} m; {forced} ranges fused past \
             the gate to recover from a run of {MAX_REJECTED_RUN} rejections",
            x[3], std[3], x[4], std[4]
        ));
        let mut line = String::from("  its innovations by beacon (mean ν [±band], verdict):");
        for (check, (id, _)) in per_beacon.iter().zip(&data.beacons) {
            match check.summary(LAGS, PROBABILITY) {
                Ok(s) => line.push_str(&format!(" {id}: {:+.2} [±{:.2}] {:?};", s.mean[0], s.mean_band[0], s.verdict)),
                Err(_) => line.push_str(&format!(" {id}: too few ranges;")),
            }
        }
        out.line(line.trim_end_matches(';'));
    }
    out.line("");

    // plots: the whole run in two panels (the raw filters, the calibrated
    // ones), each over the ground truth, then a zoom on the last minute
    let beacons_xy: Vec<(f64, f64)> = data.beacons.iter().map(|(_, b)| (b.x, b.y)).collect();
    // a panel of tracks from odometry row `from` on: the UKFs dashed, as
    // they lie on their EKFs
    let panel = |title: &str, picks: &[usize], from: usize| {
        let t_from = data.odometry[from].0;
        let mut plot = Plot::new(title)
            .x_label("x [m]")
            .y_label("y [m]")
            .equal_axes()
            .markers("beacons", RED, beacons_xy.iter().copied())
            .line("ground truth", BLACK, data.truth.iter().filter(|g| g.0 >= t_from).map(|g| (g.1, g.2)));
        for &i in picks {
            let xy = rows[i].poses[from..].iter().map(|p| (p.x, p.y));
            plot = if rows[i].name.starts_with("UKF") {
                plot.dashed(&rows[i].name, rows[i].color, xy)
            } else {
                plot.line(&rows[i].name, rows[i].color, xy)
            };
        }
        plot
    };
    let t_last = data.odometry.last().map_or(0.0, |l| l.0);
    let last_minute = data.odometry.partition_point(|(t, _)| *t < t_last - 60.0).min(data.odometry.len() - 1);
    let mut zoom = panel(&format!("{}: the last minute", data.name), &[0, 1, 5, 6], last_minute);
    let recent = rows.iter().flat_map(|r| r.poses[last_minute..].iter().map(|p| (p.x, p.y)));
    let (lo, hi) = recent
        .fold(((f64::INFINITY, f64::INFINITY), (f64::NEG_INFINITY, f64::NEG_INFINITY)), |(lo, hi), p| {
            ((lo.0.min(p.0), lo.1.min(p.1)), (hi.0.max(p.0), hi.1.max(p.1)))
        });
    // the calibrated EKF's 2σ position ellipses, every 5 s
    let ekf = &rows[5];
    let every = ((5.0 / data.span(data.odometry.len() - 1).max(1e-3)).round() as usize).max(1);
    zoom = zoom.ellipses(
        "EKF 2σ",
        ekf.color,
        2.0,
        (last_minute..ekf.covariances.len()).step_by(every).map(|k| {
            let (p, c) = (&ekf.poses[k], &ekf.covariances[k]);
            ((p.x, p.y), [[c[(0, 0)], c[(0, 1)]], [c[(1, 0)], c[(1, 1)]]])
        }),
    );
    if lo.0.is_finite() && hi.0.is_finite() {
        zoom = zoom.window((lo.0 - 1.0, hi.0 + 1.0), (lo.1 - 1.0, hi.1 + 1.0)).legend(svg::Legend::Hidden);
    }
    let tracks = svg::save_panels(
        "plaza_tracks",
        vec![
            panel(&format!("{}: dead reckoning and the textbook filters", data.name), &[0, 1, 2], 0),
            panel(&format!("{}: with the range scale and offset, gated", data.name), &[5, 6], 0),
            zoom,
        ],
    )?;

    let t0 = data.odometry[0].0;
    let t1 = data.odometry.last().map_or(t0, |l| l.0);
    let innovation_panel = |row: &Row| {
        Plot::new(&format!("{}: normalised range innovations", row.name))
            .x_label("time [s]")
            .y_label("ν = y / √S")
            .band(
                "±1.96 (95 % of a consistent filter's)",
                GRAY,
                [(0.0, -1.959_964, 1.959_964), (t1 - t0, -1.959_964, 1.959_964)],
            )
            .points(&row.name, row.color, row.normalized.iter().map(|(t, v)| (t - t0, *v)))
    };
    let innovations = svg::save_panels(
        "plaza_innovations",
        vec![innovation_panel(&rows[1]), innovation_panel(&rows[3]), innovation_panel(&rows[5])],
    )?;

    let mut error_plot =
        Plot::new(&format!("{}: position error", data.name)).x_label("time [s]").y_label("position error [m]");
    for &i in &[0, 1, 3, 4, 5] {
        let row = &rows[i];
        error_plot = error_plot.line(
            &row.name,
            row.color,
            position_errors(&data, &row.poses).into_iter().map(|(t, e)| (t - t0, e)),
        );
    }
    let errors = error_plot.save("plaza_error")?;
    out.plots = vec![tracks, innovations, errors];

    out.headline = format!(
        "{} position RMSE: dead reckoning {:.2} m, textbook EKF {:.2} m, EKF/UKF with range calibration {:.2}/{:.2} m",
        data.name, rmse[0], rmse[1], rmse[5], rmse[6]
    );
    Ok(out)
}
