//! KITTI: a real car's IMU and GPS fused by the error-state INS, scored at
//! GPS fixes held out of the fusion. See `examples/kitti.rs` for the story.
//!
//! Reading the drive and its frames ([`Kitti::load`]), the process noise
//! from the metadata ([`strapdown`]), the start from the data alone
//! ([`initial_state`]), the fusion with its RTS smoother ([`fuse`]), GPS
//! noise by covariance matching on the kept fixes ([`gps_noise`]), the
//! baselines ([`dead_reckoning`], [`interpolate`]), and the table and plots
//! ([`run_on`]).

use crate::report::{Report, Table};
use crate::svg::{self, BLACK, BLUE, GRAY, GREEN, ORANGE, Plot, RED};
use crate::table::{self, Finite, Row, TableError};
use estim::diagnostics::InnovationCheck;
use estim::drone::{GpsPosition, Imu, Interval, Learning, NavState, NonHolonomic, Strapdown};
use estim::prelude::*;
use serde::Deserialize;
use std::error::Error;
use std::fmt;
use std::path::{Path, PathBuf};

// ------------------------------------------------------------------ parameters

/// The files of a drive, as GTSAM ships them.
pub const IMU_FILE: &str = "KittiEquivBiasedImu.txt";
/// The IMU's noise figures.
pub const METADATA_FILE: &str = "KittiEquivBiasedImu_metadata.txt";
/// The GPS fixes.
pub const GPS_FILE: &str = "KittiGps_converted.txt";
/// The default data folder, relative to the repository.
pub const DEFAULT_DIR: &str = "../shared/data/kitti";

/// Fixes with an odd index (0-based) are held out: fixes 0, 2, 4, … are
/// fused, 1, 3, 5, … scored. This is the split behind the reference figure
/// (linear interpolation 1.00 m horizontal RMSE, median 0.42 m), which this
/// example reproduces.
fn held_out(fix: usize) -> bool {
    fix % 2 == 1
}

/// The start's uncertainty. Velocity: the first displacement is the mean
/// velocity over its baseline (3.9 s on this drive), and a car accelerating
/// at up to 1 m/s² is 2 m/s away from it at the ends. Heading: the same
/// displacement's direction, but the car may be turning; 0.5 rad (29°) is
/// generous. Tilt: the accelerometer's average holds the car's own
/// acceleration as tilt (0.6 m/s² here, 3.5°); 0.1 rad covers it.
const INIT_VELOCITY_STD: f64 = 2.0;
/// The start waits for a displacement this long (m) between kept fixes, so
/// that its direction is a heading (at 0.1-0.5 m GPS noise, better than 6°).
const INIT_MIN_DISPLACEMENT: f64 = 5.0;
const INIT_YAW_STD: f64 = 0.5;
const INIT_TILT_STD: f64 = 0.1;
/// The biases are unknown at the start: a MEMS-class turn-on bias, 0.3°/s
/// and 0.2 m/s² (the data are an "equivalent biased" IMU, with biases
/// added).
const INIT_GYRO_BIAS_STD: f64 = 5e-3;
const INIT_ACCEL_BIAS_STD: f64 = 0.2;
/// The frozen states (magnetic field and bias, wind) need a positive
/// variance for `P` to be a covariance; they are never corrected.
const FROZEN_STD: f64 = 1e-3;
/// GPS noise starts from PX4's defaults (0.5 m, 1.5 m vertically) and is
/// re-estimated from the kept fixes ([`gps_noise`]) until it moves by less
/// than this fraction, at most `NOISE_ROUNDS` times.
const NOISE_TOLERANCE: f64 = 0.01;
const NOISE_ROUNDS: usize = 40;
/// The GPS gate, PX4's: 5 σ per axis.
const GPS_GATE: f64 = 5.0;
/// The non-holonomic constraint (the car's wheels neither slip sideways nor
/// leave the road): lateral velocity 0.2 m/s (sideslip below 1° at this
/// drive's 8 m/s is 0.14 m/s; the yaw rate seen at an IMU some decimetres
/// off the rear axle adds about as much in turns), vertical 0.1 m/s
/// (suspension and road); errors correlated over 1 s, fused every 0.1 s.
/// Figures for an ordinary car, fixed before the run.
const NHC_LATERAL_STD: f64 = 0.2;
const NHC_VERTICAL_STD: f64 = 0.1;
const NHC_TAU: f64 = 1.0;
const NHC_PERIOD: f64 = 0.1;
/// The dead-reckoning plot shows this many seconds (s) from the start.
const DEAD_RECKONING_PLOT: f64 = 30.0;
/// Innovation check lags and probability.
const LAGS: usize = 10;
const PROBABILITY: f64 = 0.95;
/// An IMU interval longer than this (s, ten nominal samples) is a gap.
const IMU_GAP: f64 = 0.1;
/// A run of at least this many IMU samples on one straight line in all six
/// channels is the logger's fill of a dropout, not a measurement.
const MIN_FILL: usize = 10;
/// Samples on a line: the slopes on either side agree to this (per second,
/// in m/s³ and rad/s²; real samples differ by several m/s³).
const LINE_TOLERANCE: f64 = 1e-4;
/// After this many kept fixes in a row rejected by the gate (6 s), the next
/// one is fused regardless: the filter has lost the car and the gate would
/// keep it lost (PX4 EKF2 resets to GPS after its rejection timeout).
const MAX_REJECTED_RUN: usize = 3;

/// What a step of the example returns.
type Run<T> = Result<T, Box<dyn Error>>;
/// An estimate at GPS fix number `.0`: the state and its covariance.
pub type Estimate = (usize, NavState<f64>, Cov<NavState<f64>>);
/// Positions at GPS fixes, `(fix, NED position)`.
pub type Positions = Vec<(usize, Vector3<f64>)>;
/// The start: its time, state and covariance.
pub type Start = (f64, NavState<f64>, Cov<NavState<f64>>);
/// GPS noise `(horizontal, vertical)` σ, m, and each round's figures.
pub type NoiseFit = ((f64, f64), Vec<(f64, f64)>);

// ------------------------------------------------------------------- the data

/// What went wrong reading a drive.
#[derive(Debug)]
pub enum DataError {
    /// A file could not be read, or has a bad line (which it names).
    Table(TableError),
    /// Time did not move forward.
    TimeNotIncreasing { path: PathBuf, line: usize, t: f64, previous: f64 },
    /// A number is out of its range (a noise figure that is not positive).
    OutOfRange { path: PathBuf, line: usize, column: &'static str, value: f64, expected: &'static str },
    /// Too few GPS fixes or IMU samples for the run.
    TooFew { path: PathBuf, what: &'static str, found: usize, needed: usize },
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
            DataError::TimeNotIncreasing { path, line, t, previous } => {
                write!(f, "{}:{line}: time {t} does not follow the previous line's {previous}", path.display())
            }
            DataError::OutOfRange { path, line, column, value, expected } => {
                write!(f, "{}:{line}: column `{column}`: {value} must be {expected}", path.display())
            }
            DataError::TooFew { path, what, found, needed } => {
                write!(f, "{}: {found} {what}, at least {needed} needed", path.display())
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

/// A line of the IMU file (names matched in lower case).
#[derive(Deserialize)]
struct ImuLine {
    time: Finite,
    dt: Finite,
    accelx: Finite,
    accely: Finite,
    accelz: Finite,
    omegax: Finite,
    omegay: Finite,
    omegaz: Finite,
}

/// The metadata file's line: the IMU's noise figures.
#[derive(Deserialize)]
struct MetadataLine {
    accelerometersigma: Finite,
    gyroscopesigma: Finite,
    accelerometerbiassigma: Finite,
    gyroscopebiassigma: Finite,
    averagedeltat: Finite,
}

/// A line of the GPS file: a fix in the local ENU frame.
#[derive(Deserialize)]
struct GpsLine {
    time: Finite,
    x: Finite,
    y: Finite,
    z: Finite,
}

/// Checks that the times of `rows` strictly increase.
fn check_time<T>(path: &Path, rows: &[Row<T>], time: impl Fn(&T) -> f64) -> Result<(), DataError> {
    match table::time_out_of_order(rows, time, true) {
        Some((line, t, previous)) => Err(DataError::TimeNotIncreasing { path: path.into(), line, t, previous }),
        None => Ok(()),
    }
}

/// The body axes of the data are x forward, y left, z up (FLU: the
/// accelerometer reads +9.8 m/s² on z at rest, and a positive z rate turns
/// the GPS track counter-clockwise seen from above); the drone crate's body
/// is FRD. FLU to FRD is a half turn about x: `(x, -y, -z)`, for specific
/// force and angular rate alike.
pub fn flu_to_frd(v: Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.x, -v.y, -v.z)
}

/// The GPS frame is local, metric, z up and right-handed: east, north, up
/// (GTSAM's converted fixes; its KITTI example runs its navigation frame z
/// up). The drone crate's is NED: `(n, e, d) = (y, x, -z)`. Without a
/// magnetometer nothing in the fusion depends on where north is, so any
/// right-handed z-up frame would map to a valid NED-like frame this way.
pub fn enu_to_ned(p: Vector3<f64>) -> Vector3<f64> {
    Vector3::new(p.y, p.x, -p.z)
}

/// One IMU sample in FRD: the readings held over `(t - dt, t]`.
#[derive(Clone, Copy, Debug)]
pub struct ImuSample {
    /// The sample's time, s.
    pub t: f64,
    /// Specific force, m/s², FRD.
    pub accel: Vector3<f64>,
    /// Angular rate, rad/s, FRD.
    pub gyro: Vector3<f64>,
    /// Whether the logger filled this sample in (see [`mark_filled`]).
    pub filled: bool,
}

/// The IMU's noise figures, as the metadata file gives them.
#[derive(Clone, Copy, Debug)]
pub struct ImuNoise {
    /// Accelerometer white noise, m/s²/√Hz (a continuous-time density: GTSAM
    /// passes its square as `accelerometerCovariance`, which it divides by
    /// `dt` per sample).
    pub accel_sigma: f64,
    /// Gyro white noise, rad/s/√Hz (the same).
    pub gyro_sigma: f64,
    /// Accelerometer bias random walk per IMU sample, m/s² (GTSAM's KITTI
    /// example grows the bias by `√n σ` over `n` samples).
    pub accel_bias_sigma: f64,
    /// Gyro bias random walk per IMU sample, rad/s.
    pub gyro_bias_sigma: f64,
    /// The mean sample interval, s.
    pub average_dt: f64,
}

/// One drive: IMU samples (FRD), the IMU's noise, GPS fixes (NED).
pub struct Kitti {
    /// IMU samples in time order; the first one only marks the start time
    /// (its `dt` is its own time stamp).
    pub imu: Vec<ImuSample>,
    /// Noise figures.
    pub noise: ImuNoise,
    /// GPS fixes `(t, NED position)` in time order.
    pub gps: Vec<(f64, Vector3<f64>)>,
    /// IMU rows whose `dt` column disagrees with the time stamps by more
    /// than 1 ms (the first row's never counts).
    pub dt_disagreements: usize,
}

impl Kitti {
    /// Reads `DIR/KittiEquivBiasedImu.txt`, `DIR/KittiEquivBiasedImu_metadata.txt`
    /// and `DIR/KittiGps_converted.txt`. Columns are found by name; every
    /// failure names the file and line.
    pub fn load(dir: &Path) -> Result<Self, DataError> {
        let imu_path = dir.join(IMU_FILE);
        let rows: Vec<Row<ImuLine>> = table::read(&imu_path)?;
        check_time(&imu_path, &rows, |r| r.time.0)?;
        if rows.len() < 3 {
            return Err(DataError::TooFew { path: imu_path, what: "IMU samples", found: rows.len(), needed: 3 });
        }
        let mut dt_disagreements = 0;
        for w in rows.windows(2) {
            let (a, b) = (&w[0].value, &w[1].value);
            if (b.dt.0 - (b.time.0 - a.time.0)).abs() > 1e-3 {
                dt_disagreements += 1;
            }
        }
        let mut imu = rows
            .iter()
            .map(|Row { value: v, .. }| ImuSample {
                t: v.time.0,
                accel: flu_to_frd(Vector3::new(v.accelx.0, v.accely.0, v.accelz.0)),
                gyro: flu_to_frd(Vector3::new(v.omegax.0, v.omegay.0, v.omegaz.0)),
                filled: false,
            })
            .collect::<Vec<_>>();
        mark_filled(&mut imu);

        let meta_path = dir.join(METADATA_FILE);
        let meta: Vec<Row<MetadataLine>> = table::read(&meta_path)?;
        let Row { line, value: m } = &meta[0];
        let figures = [
            (m.accelerometersigma.0, "AccelerometerSigma"),
            (m.gyroscopesigma.0, "GyroscopeSigma"),
            (m.accelerometerbiassigma.0, "AccelerometerBiasSigma"),
            (m.gyroscopebiassigma.0, "GyroscopeBiasSigma"),
            (m.averagedeltat.0, "AverageDeltaT"),
        ];
        for (value, column) in figures {
            if value <= 0.0 {
                return Err(DataError::OutOfRange {
                    path: meta_path,
                    line: *line,
                    column,
                    value,
                    expected: "positive",
                });
            }
        }
        let noise = ImuNoise {
            accel_sigma: figures[0].0,
            gyro_sigma: figures[1].0,
            accel_bias_sigma: figures[2].0,
            gyro_bias_sigma: figures[3].0,
            average_dt: figures[4].0,
        };

        let gps_path = dir.join(GPS_FILE);
        let fixes: Vec<Row<GpsLine>> = table::read(&gps_path)?;
        check_time(&gps_path, &fixes, |r| r.time.0)?;
        if fixes.len() < 6 {
            return Err(DataError::TooFew { path: gps_path, what: "GPS fixes", found: fixes.len(), needed: 6 });
        }
        let gps = fixes
            .iter()
            .map(|Row { value: v, .. }| (v.time.0, enu_to_ned(Vector3::new(v.x.0, v.y.0, v.z.0))))
            .collect();
        Ok(Self { imu, noise, gps, dt_disagreements })
    }

    /// The indices of the kept fixes.
    fn kept(&self) -> Vec<usize> {
        (0..self.gps.len()).filter(|&i| !held_out(i)).collect()
    }
}

/// Marks the samples that lie on a straight line with both neighbours in
/// all six channels, in runs of at least `MIN_FILL`: the drive's IMU has
/// eight such stretches of about 1.6 s (158 samples), dropouts the logger
/// filled by linear interpolation. Their readings say nothing about the
/// motion within them.
pub fn mark_filled(imu: &mut [ImuSample]) {
    let n = imu.len();
    let channels = |s: &ImuSample| [s.accel.x, s.accel.y, s.accel.z, s.gyro.x, s.gyro.y, s.gyro.z];
    let on_line: Vec<bool> = (0..n)
        .map(|k| {
            if k < 2 || k + 1 >= n {
                return false;
            }
            let (a, b, c) = (channels(&imu[k - 1]), channels(&imu[k]), channels(&imu[k + 1]));
            let (d0, d1) = (imu[k].t - imu[k - 1].t, imu[k + 1].t - imu[k].t);
            (0..6).all(|i| ((c[i] - b[i]) / d1 - (b[i] - a[i]) / d0).abs() < LINE_TOLERANCE)
        })
        .collect();
    let mut k = 0;
    while k < n {
        let run = on_line[k..].iter().take_while(|f| **f).count();
        if run >= MIN_FILL {
            for s in &mut imu[k..k + run] {
                s.filled = true;
            }
        }
        k += run.max(1);
    }
}

/// The stretches of filled samples: `(first index, length)`.
fn fills(imu: &[ImuSample]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut k = 0;
    while k < imu.len() {
        let run = imu[k..].iter().take_while(|s| s.filled).count();
        if run > 0 {
            out.push((k, run));
        }
        k += run.max(1);
    }
    out
}

/// What a linear fill misses, measured on the drive's own real samples:
/// every window of the fills' median length (not touching a fill) is
/// replaced by the line between its ends, and the integrated difference
/// gives the velocity (m/s) and angle (rad) a fill gets wrong. Returns
/// their RMS on the worst axis, `(Δv, Δθ)`, and the window length (s);
/// `None` without fills.
pub fn fill_error(imu: &[ImuSample], average_dt: f64) -> Option<(f64, f64, f64)> {
    let runs = fills(imu);
    let mut lengths: Vec<usize> = runs.iter().map(|r| r.1).collect();
    lengths.sort_unstable();
    let n = *lengths.get(lengths.len() / 2)?;
    let (mut dv, mut dtheta, mut windows) = (Vector3::<f64>::zeros(), Vector3::<f64>::zeros(), 0usize);
    let mut start = 1;
    while start + n < imu.len() {
        let w = &imu[start..=start + n];
        if w.iter().any(|s| s.filled) {
            start += n;
            continue;
        }
        let (a, b) = (&w[0], &w[n]);
        let mut v = Vector3::zeros();
        let mut th = Vector3::zeros();
        for (k, s) in w.iter().enumerate().take(n).skip(1) {
            let f = k as f64 / n as f64;
            let dt = s.t - w[k - 1].t;
            v += (s.accel - (a.accel + (b.accel - a.accel) * f)) * dt;
            th += (s.gyro - (a.gyro + (b.gyro - a.gyro) * f)) * dt;
        }
        dv += v.component_mul(&v);
        dtheta += th.component_mul(&th);
        windows += 1;
        start += n;
    }
    if windows == 0 {
        return None;
    }
    let worst = |m: Vector3<f64>| (m / windows as f64).max().sqrt();
    Some((worst(dv), worst(dtheta), n as f64 * average_dt))
}

// ------------------------------------------------------------------ the model

/// The strapdown process from the metadata: white noise as given
/// (densities), bias walks per sample turned into densities by `/ √dt`
/// (a per-sample step `σ` over `n = T / dt` samples is `σ √(T / dt)`, a
/// density `σ / √dt`); magnetic and wind states inhibited (no magnetometer,
/// no airspeed).
pub fn strapdown(noise: &ImuNoise) -> Strapdown {
    let per_sample = 1.0 / noise.average_dt.sqrt();
    Strapdown {
        gyro_noise: noise.gyro_sigma,
        accel_noise: noise.accel_sigma,
        gyro_bias_walk: noise.gyro_bias_sigma * per_sample,
        accel_bias_walk: noise.accel_bias_sigma * per_sample,
        mag_earth_walk: 0.0,
        mag_bias_walk: 0.0,
        wind_walk: 0.0,
        learning: Learning { gyro_bias: true, accel_bias: true, magnetic: false, wind: false },
    }
}

/// The process for filled samples: the metadata's noise plus what a fill
/// gets wrong ([`fill_error`]), spread over the fill as white noise of
/// density `Δ / √T`, so that a whole fill adds the measured `Δv²` and `Δθ²`.
pub fn strapdown_filled(data: &Kitti) -> Strapdown {
    let base = strapdown(&data.noise);
    match fill_error(&data.imu, data.noise.average_dt) {
        Some((dv, dtheta, seconds)) if seconds > 0.0 => Strapdown {
            accel_noise: base.accel_noise.hypot(dv / seconds.sqrt()),
            gyro_noise: base.gyro_noise.hypot(dtheta / seconds.sqrt()),
            ..base
        },
        _ => base,
    }
}

/// GPS horizontal position, `h = (p_n, p_e)`, with its own gate: fused apart
/// from the height, as PX4 EKF2 fuses them, so that a vertical channel
/// thrown off (by a filled IMU stretch, say) cannot take the horizontal
/// fix down with it.
#[derive(Clone, Copy, Debug)]
pub struct GpsHorizontal {
    /// Noise per axis, m.
    pub std: f64,
    /// The gate.
    pub gate: Gate,
}

impl Measurement<NavState<f64>> for GpsHorizontal {
    type Output = Vector2<f64>;
    fn measure<T: Real>(&self, x: &NavState<T>) -> Vector2<T> {
        Vector2::new(x.position.x, x.position.y)
    }
    fn noise(&self, _x: &NavState<f64>) -> Cov<Vector2<f64>> {
        Matrix2::identity() * (self.std * self.std)
    }
    fn jacobian(&self, _x: &NavState<f64>) -> Option<SMatrix<f64, 2, 23>> {
        let mut h = SMatrix::<f64, 2, 23>::zeros();
        h[(0, 6)] = 1.0;
        h[(1, 7)] = 1.0;
        Some(h)
    }
    fn gate(&self) -> Gate {
        self.gate
    }
}

/// GPS height as the down position, `h = p_d`, with its own gate.
#[derive(Clone, Copy, Debug)]
pub struct GpsDown {
    /// Noise, m.
    pub std: f64,
    /// The gate.
    pub gate: Gate,
}

impl Measurement<NavState<f64>> for GpsDown {
    type Output = f64;
    fn measure<T: Real>(&self, x: &NavState<T>) -> T {
        x.position.z
    }
    fn noise(&self, _x: &NavState<f64>) -> Cov<f64> {
        Matrix1::new(self.std * self.std)
    }
    fn jacobian(&self, _x: &NavState<f64>) -> Option<SMatrix<f64, 1, 23>> {
        let mut h = SMatrix::<f64, 1, 23>::zeros();
        h[(0, 8)] = 1.0;
        Some(h)
    }
    fn gate(&self) -> Gate {
        self.gate
    }
}

/// The start, from the data alone, at the first kept fix that lies at least
/// `INIT_MIN_DISPLACEMENT` from the kept fix before it (the first moment a
/// heading is known; on this drive the second kept fix): position that
/// fix, velocity the displacement over its time, heading its direction,
/// roll and pitch from the accelerometer's average over the samples between
/// the two fixes. Returns the time, the state and its covariance.
pub fn initial_state(data: &Kitti, gps_std: (f64, f64)) -> Run<Start> {
    let kept = data.kept();
    let Some((first, second)) = kept
        .windows(2)
        .map(|w| (w[0], w[1]))
        .find(|&(a, b)| (data.gps[b].1 - data.gps[a].1).xy().norm() >= INIT_MIN_DISPLACEMENT)
    else {
        return Err(format!("no two kept GPS fixes {INIT_MIN_DISPLACEMENT} m apart: no heading to start from").into());
    };
    let (t0, p0) = data.gps[first];
    let (t1, p1) = data.gps[second];
    let velocity = (p1 - p0) / (t1 - t0);
    let yaw = velocity.y.atan2(velocity.x);
    let window: Vec<&ImuSample> = data.imu.iter().skip(1).filter(|s| s.t > t0 && s.t <= t1).collect();
    if window.is_empty() {
        return Err(format!("no IMU samples between the kept fixes at {t0} and {t1} s to start from").into());
    }
    let f = window.iter().map(|s| s.accel).sum::<Vector3<f64>>() / window.len() as f64;
    // at rest the specific force is R(q)ᵀ (0, 0, -g)
    let roll = (-f.y).atan2(-f.z);
    let pitch = f.x.atan2((f.y * f.y + f.z * f.z).sqrt());
    let x = NavState {
        attitude: UnitQuaternion::from_euler_angles(roll, pitch, yaw),
        velocity,
        position: p1,
        ..NavState::at_rest(UnitQuaternion::identity(), Vector3::zeros())
    };
    let mut std = SVector::<f64, 23>::from_element(FROZEN_STD);
    // the attitude error is in the body frame; with small roll and pitch its
    // z is the yaw error
    std.fixed_rows_mut::<3>(0).copy_from(&Vector3::new(INIT_TILT_STD, INIT_TILT_STD, INIT_YAW_STD));
    std.fixed_rows_mut::<3>(3).fill(INIT_VELOCITY_STD);
    std.fixed_rows_mut::<3>(6).copy_from(&Vector3::new(gps_std.0, gps_std.0, gps_std.1));
    std.fixed_rows_mut::<3>(9).fill(INIT_GYRO_BIAS_STD);
    std.fixed_rows_mut::<3>(12).fill(INIT_ACCEL_BIAS_STD);
    let p = Cov::<NavState<f64>>::from_diagonal(&std.component_mul(&std));
    Ok((t1, x, p))
}

/// One piece of the drive after the start, in time order.
#[derive(Clone, Copy, Debug)]
enum Piece {
    /// An IMU sample, or the part of one up to or from a fix time, its
    /// interval, and whether the logger filled it in.
    Imu(Imu, f64, bool),
    /// GPS fix number `i` is valid now.
    Fix(usize),
}

/// The drive from `start` to the last GPS fix as pieces: IMU samples split
/// at every fix time, so each fix falls on a piece boundary. Also returns
/// how many IMU gaps (intervals over `IMU_GAP`) it crossed. Fixes after
/// the last IMU sample are not reached.
fn pieces(data: &Kitti, start: f64) -> (Vec<Piece>, usize) {
    let mut fixes = data.gps.iter().enumerate().filter(|(_, (t, _))| *t > start).peekable();
    let mut out = Vec::with_capacity(data.imu.len() + data.gps.len());
    let mut now = start;
    let mut gaps = 0;
    for w in data.imu.windows(2) {
        let (before, s) = (w[0].t, w[1]);
        if s.t <= now {
            continue;
        }
        if s.t - before.max(now) > IMU_GAP {
            gaps += 1;
        }
        while let Some(&(i, &(t, _))) = fixes.peek() {
            if t > s.t {
                break;
            }
            if t > now {
                out.push(Piece::Imu(Imu::from_rates(s.gyro, s.accel, t - now), t - now, s.filled));
                now = t;
            }
            out.push(Piece::Fix(i));
            fixes.next();
        }
        if fixes.peek().is_none() {
            break;
        }
        if s.t > now {
            out.push(Piece::Imu(Imu::from_rates(s.gyro, s.accel, s.t - now), s.t - now, s.filled));
            now = s.t;
        }
    }
    (out, gaps)
}

/// One fused run.
pub struct Fusion {
    /// The causal estimate (filter) at each fix after the start: `(fix, state, covariance)`.
    pub filtered: Vec<Estimate>,
    /// The RTS-smoothed estimate at the same fixes (uses the whole run).
    pub smoothed: Vec<Estimate>,
    /// The innovation check of the kept fixes' horizontal positions.
    pub horizontal: InnovationCheck,
    /// The same for their heights.
    pub vertical: InnovationCheck,
    /// `(t, normalised residual)` of each kept fix: the whitened horizontal
    /// pair and the vertical one, NaN where the gate rejected it.
    pub normalized: Vec<(f64, Vector3<f64>)>,
    /// The track at 10 Hz, `(t, position)`.
    pub track: Vec<(f64, Vector3<f64>)>,
    /// Kept fixes the gate rejected, horizontally and vertically.
    pub rejected: (usize, usize),
    /// Kept fixes fused past the gate after `MAX_REJECTED_RUN` rejections
    /// in a row, horizontally and vertically.
    pub forced: (usize, usize),
    /// Non-holonomic constraint updates fused.
    pub constraints: usize,
    /// IMU gaps crossed.
    pub gaps: usize,
}

/// Fuses the kept fixes (GPS noise `gps_std`, horizontal and vertical) from
/// the start, recording one RTS step per interval between fixes.
///
/// The smoother's steps span whole intervals between updates, not IMU
/// samples (`estim::drone::Interval`: the predictions in between compose
/// into one transition `Φ`, cross-covariance `P Φᵀ`). One step per IMU
/// sample would hold three 23×23 matrices each, 600 MB for this drive.
pub fn fuse(data: &Kitti, gps_std: (f64, f64), nhc: Option<&NonHolonomic>) -> Run<Fusion> {
    let process = strapdown(&data.noise);
    let filled = strapdown_filled(data);
    let (start, x0, p0) = initial_state(data, gps_std)?;
    let mut filter = Eskf::new(x0, p0)?;
    filter.freeze(NavState::<f64>::MAG_EARTH);
    filter.freeze(NavState::<f64>::MAG_BIAS);
    filter.freeze(NavState::<f64>::WIND);
    let gate = Gate::sigma(GPS_GATE)?;
    let horizontal = GpsHorizontal { std: gps_std.0, gate };
    let down = GpsDown { std: gps_std.1, gate };
    let mut rts = Rts::new();
    // the fix each recorded step ends at (None: a constraint update)
    let mut marks: Vec<Option<usize>> = Vec::new();
    let mut interval = Interval::new(&filter);
    let mut out = Fusion {
        filtered: Vec::new(),
        smoothed: Vec::new(),
        horizontal: InnovationCheck::new(),
        vertical: InnovationCheck::new(),
        normalized: Vec::new(),
        track: vec![(start, filter.state().position)],
        rejected: (0, 0),
        forced: (0, 0),
        constraints: 0,
        gaps: 0,
    };
    let mut now = start;
    let mut next_constraint = start + NHC_PERIOD;
    // kept fixes rejected in a row, horizontally and vertically
    let mut run_rejected = (0, 0);
    let (drive, gaps) = pieces(data, start);
    for (k, piece) in drive.iter().enumerate() {
        match *piece {
            Piece::Imu(imu, dt, fill) => {
                interval.predict(&mut filter, if fill { &filled } else { &process }, &imu, dt)?;
                now += dt;
                if k % 10 == 0 {
                    out.track.push((now, filter.state().position));
                }
                if let Some(constraint) = nhc.filter(|_| now >= next_constraint) {
                    while next_constraint <= now {
                        next_constraint += NHC_PERIOD;
                    }
                    rts.push(interval.step(&filter));
                    marks.push(None);
                    if filter.update(constraint, &Vector2::zeros())?.accepted {
                        out.constraints += 1;
                    }
                    interval.restart(&filter);
                }
            }
            Piece::Fix(fix) => {
                rts.push(interval.step(&filter));
                marks.push(Some(fix));
                let (t, z) = data.gps[fix];
                if !held_out(fix) {
                    let mut normalized = Vector3::from_element(f64::NAN);
                    let force = run_rejected.0 >= MAX_REJECTED_RUN;
                    out.forced.0 += usize::from(force);
                    let model = GpsHorizontal { gate: if force { Gate::Off } else { gate }, ..horizontal };
                    let report = filter.update(&model, &z.xy())?;
                    out.horizontal.record(&report)?;
                    if report.accepted {
                        run_rejected.0 = 0;
                        normalized.fixed_rows_mut::<2>(0).copy_from(&report.normalized_residual());
                    } else {
                        run_rejected.0 += 1;
                        out.rejected.0 += 1;
                    }
                    let force = run_rejected.1 >= MAX_REJECTED_RUN;
                    out.forced.1 += usize::from(force);
                    let model = GpsDown { gate: if force { Gate::Off } else { gate }, ..down };
                    let report = filter.update(&model, &z.z)?;
                    out.vertical.record(&report)?;
                    if report.accepted {
                        run_rejected.1 = 0;
                        normalized.z = report.normalized_residual()[0];
                    } else {
                        run_rejected.1 += 1;
                        out.rejected.1 += 1;
                    }
                    out.normalized.push((t, normalized));
                }
                out.filtered.push((fix, *filter.state(), *filter.covariance()));
                interval.restart(&filter);
            }
        }
    }
    out.gaps = gaps;
    let smoothed = estim::drone::interval::smooth(&rts, filter.belief())?;
    out.smoothed = marks
        .iter()
        .zip(smoothed.after_steps())
        .filter_map(|(mark, b)| mark.map(|fix| (fix, *b.state(), *b.covariance())))
        .collect();
    Ok(out)
}

/// GPS noise by maximum likelihood over the kept fixes, by EM (Shumway and
/// Stoffer 1982): with the RTS-smoothed positions `p_s` and their
/// covariances `P_s` at the kept fixes, the M-step is
/// `R = mean[(z - p_s)(z - p_s)ᵀ + P_s]`, pooled over north and east for the
/// horizontal figure. Each round fuses and smooths the run once; the
/// likelihood never decreases. From PX4's defaults until it moves by less
/// than `NOISE_TOLERANCE`. Only kept fixes enter it: the held-out fixes
/// are never looked at.
pub fn gps_noise(data: &Kitti, nhc: Option<&NonHolonomic>) -> Run<NoiseFit> {
    let px4 = GpsPosition::px4();
    let mut std = (px4.horizontal_std, px4.vertical_std);
    let mut rounds = vec![std];
    for _ in 0..NOISE_ROUNDS {
        let run = fuse(data, std, nhc)?;
        let kept: Vec<_> = run.smoothed.iter().filter(|(i, _, _)| !held_out(*i)).collect();
        if kept.len() < 10 {
            return Err(format!("only {} kept GPS fixes to estimate their noise from", kept.len()).into());
        }
        let n = kept.len() as f64;
        let mut r = Matrix3::<f64>::zeros();
        for (i, x, p) in &kept {
            let e = data.gps[*i].1 - x.position;
            r += e * e.transpose() + p.fixed_view::<3, 3>(6, 6);
        }
        r /= n;
        let next = ((0.5 * (r[(0, 0)] + r[(1, 1)])).sqrt(), r[(2, 2)].sqrt());
        let change = ((next.0 - std.0) / std.0).abs().max(((next.1 - std.1) / std.1).abs());
        std = next;
        rounds.push(std);
        if change < NOISE_TOLERANCE {
            break;
        }
    }
    Ok((std, rounds))
}

/// IMU-only dead reckoning from the fusion's start (no bias known): the
/// position at each fix after the start.
pub fn dead_reckoning(data: &Kitti, gps_std: (f64, f64)) -> Run<Positions> {
    let process = strapdown(&data.noise);
    let (start, mut x, _) = initial_state(data, gps_std)?;
    let mut out = Vec::new();
    for piece in pieces(data, start).0 {
        match piece {
            Piece::Imu(imu, dt, _) => {
                x = process.predict::<f64>(&x, &imu, dt);
                x.normalize();
            }
            Piece::Fix(fix) => out.push((fix, x.position)),
        }
    }
    Ok(out)
}

/// GPS-only linear interpolation between the kept fixes at each held-out
/// fix; after the last kept fix (nothing to interpolate to) the last one is
/// held, as the reference figure does.
pub fn interpolate(data: &Kitti) -> Positions {
    let kept = data.kept();
    (0..data.gps.len())
        .filter(|&i| held_out(i))
        .filter_map(|i| {
            let t = data.gps[i].0;
            let after = kept.partition_point(|&k| data.gps[k].0 < t);
            let (a, b) = (kept.get(after.checked_sub(1)?)?, kept.get(after));
            let (ta, pa) = data.gps[*a];
            Some(match b {
                Some(&b) => {
                    let (tb, pb) = data.gps[b];
                    (i, pa + (pb - pa) * ((t - ta) / (tb - ta)))
                }
                None => (i, pa),
            })
        })
        .collect()
}

// ------------------------------------------------------------------- scoring

/// Horizontal and 3-D errors at held-out fixes.
#[derive(Clone, Copy, Debug)]
pub struct Score {
    /// Fixes scored.
    pub count: usize,
    /// Horizontal RMSE, m.
    pub horizontal_rmse: f64,
    /// Horizontal median, m.
    pub horizontal_median: f64,
    /// 3-D RMSE, m.
    pub rmse_3d: f64,
    /// 3-D median, m.
    pub median_3d: f64,
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
}

/// Scores `estimates` (fix, position) at the held-out fixes among `only`
/// (all held-out fixes when `None`).
pub fn score(data: &Kitti, estimates: &[(usize, Vector3<f64>)], only: Option<&[usize]>) -> Score {
    let errors: Vec<Vector3<f64>> = estimates
        .iter()
        .filter(|(i, _)| held_out(*i) && only.is_none_or(|o| o.contains(i)))
        .map(|(i, p)| p - data.gps[*i].1)
        .collect();
    let h: Vec<f64> = errors.iter().map(|e| e.x.hypot(e.y)).collect();
    let d: Vec<f64> = errors.iter().map(|e| e.norm()).collect();
    Score {
        count: errors.len(),
        horizontal_rmse: crate::report::rms(h.iter().copied()),
        horizontal_median: median(h),
        rmse_3d: crate::report::rms(d.iter().copied()),
        median_3d: median(d),
    }
}

/// What the run found: the scores the test checks.
#[derive(Clone, Copy, Debug)]
pub struct Outcome {
    /// The causal filter at the held-out fixes.
    pub filtered: Score,
    /// The RTS smoother (uses the future).
    pub smoothed: Score,
    /// The causal filter with the non-holonomic constraint.
    pub nhc_filtered: Score,
    /// Its RTS smoother.
    pub nhc_smoothed: Score,
    /// IMU-only dead reckoning.
    pub dead_reckoning: Score,
    /// Linear interpolation on the same fixes.
    pub interpolation: Score,
    /// Linear interpolation on every held-out fix (the reference's set).
    pub interpolation_all: Score,
}

/// Runs the example on the default folder. The quick form (the tour's) is
/// the same run.
pub fn run(_quick: bool) -> Run<Report> {
    run_on(Path::new(DEFAULT_DIR)).map(|(r, _)| r)
}

/// Runs the example on `dir`: the report and the scores.
pub fn run_on(dir: &Path) -> Run<(Report, Outcome)> {
    let data = Kitti::load(dir)?;
    let mut out = Report::new("kitti_ins");
    let span = data.imu.last().map_or(0.0, |s| s.t) - data.imu[0].t;
    let held = (0..data.gps.len()).filter(|&i| held_out(i)).count();
    out.line(format!(
        "kitti: {} IMU samples over {span:.0} s, {} GPS fixes ({} fused, {held} held out: every other one)",
        data.imu.len(),
        data.gps.len(),
        data.gps.len() - held
    ));
    out.line(
        "frames: IMU body FLU -> FRD as (x, -y, -z); GPS ENU -> NED as (y, x, -z); the IMU's first row only \
         starts the clock",
    );
    if data.dt_disagreements > 0 {
        out.line(format!(
            "note: {} IMU rows' dt disagrees with their time stamps by over 1 ms; the time stamps are used",
            data.dt_disagreements
        ));
    }
    let process = strapdown(&data.noise);
    out.line(format!(
        "IMU noise from the metadata: gyro {:.2e} rad/s/√Hz, accel {:.2e} m/s²/√Hz (densities, as GTSAM reads \
         them); bias walks {:.2e} rad/s and {:.2e} m/s² per sample = {:.2e} rad/s²/√Hz and {:.2e} m/s³/√Hz",
        process.gyro_noise,
        process.accel_noise,
        data.noise.gyro_bias_sigma,
        data.noise.accel_bias_sigma,
        process.gyro_bias_walk,
        process.accel_bias_walk
    ));

    let runs = fills(&data.imu);
    match fill_error(&data.imu, data.noise.average_dt) {
        Some((dv, dtheta, seconds)) => {
            let filled = strapdown_filled(&data);
            out.line(format!(
                "{} IMU stretches ({} samples, {:.1} s in all) lie on straight lines in all six channels: dropouts the \
                 logger filled in; a {seconds:.2} s linear fill of the real samples misses {dv:.2} m/s and {:.3} rad \
                 (RMS, worst axis), so filled samples get {:.3} m/s²/√Hz and {:.4} rad/s/√Hz",
                runs.len(),
                runs.iter().map(|r| r.1).sum::<usize>(),
                runs.iter().map(|r| r.1).sum::<usize>() as f64 * data.noise.average_dt,
                dtheta,
                filled.accel_noise,
                filled.gyro_noise
            ));
        }
        None => out.line("no filled IMU stretches"),
    }
    let (gps_std, rounds) = gps_noise(&data, None)?;
    let trail: Vec<String> = rounds.iter().map(|(h, v)| format!("{h:.3}/{v:.3}")).collect();
    out.line(format!(
        "GPS noise by maximum likelihood on the kept fixes (EM: R = mean[(z - p_s)(z - p_s)ᵀ + P_s] over the \
         smoothed run): σ = {:.3} m horizontal, {:.3} m vertical ({} rounds from PX4's defaults, h/v m: {})",
        gps_std.0,
        gps_std.1,
        rounds.len() - 1,
        trail.join(" -> ")
    ));
    let (start, x0, _) = initial_state(&data, gps_std)?;
    let (roll, pitch, yaw) = x0.attitude.euler_angles();
    out.line(format!(
        "start at t = {:.2} s (the first kept fix {INIT_MIN_DISPLACEMENT} m from the one before): speed {:.2} m/s, heading {:.1}° ± {:.0}° from the first \
         displacement, roll {:.2}° pitch {:.2}° from the accelerometer",
        start - data.imu[0].t,
        x0.velocity.norm(),
        yaw.to_degrees(),
        INIT_YAW_STD.to_degrees(),
        roll.to_degrees(),
        pitch.to_degrees()
    ));

    let fusion = fuse(&data, gps_std, None)?;
    // R is the GPS's: the estimate above serves the constrained filter too
    // (its own EM gives 0.099 / 0.066 m on this drive)
    let constraint = NonHolonomic::fused_every(NHC_LATERAL_STD, NHC_VERTICAL_STD, NHC_TAU, NHC_PERIOD);
    let with_nhc = fuse(&data, gps_std, Some(&constraint))?;
    let dead = dead_reckoning(&data, gps_std)?;
    let interpolated = interpolate(&data);
    // the fixes every method has an estimate at: held out and after the start
    let common: Vec<usize> = fusion.filtered.iter().map(|f| f.0).filter(|&i| held_out(i)).collect();
    let positions = |v: &[Estimate]| -> Positions { v.iter().map(|(i, x, _)| (*i, x.position)).collect() };
    let outcome = Outcome {
        filtered: score(&data, &positions(&fusion.filtered), Some(&common)),
        smoothed: score(&data, &positions(&fusion.smoothed), Some(&common)),
        nhc_filtered: score(&data, &positions(&with_nhc.filtered), Some(&common)),
        nhc_smoothed: score(&data, &positions(&with_nhc.smoothed), Some(&common)),
        dead_reckoning: score(&data, &dead, Some(&common)),
        interpolation: score(&data, &interpolated, Some(&common)),
        interpolation_all: score(&data, &interpolated, None),
    };

    out.line("");
    out.line(format!("position error at the {} held-out fixes after the start:", common.len()));
    let mut table =
        Table::new(&["method", "horizontal RMSE [m]", "horizontal median [m]", "3-D RMSE [m]", "3-D median [m]"]);
    let row = |name: &str, s: &Score| {
        [
            name.to_string(),
            format!("{:.3}", s.horizontal_rmse),
            format!("{:.3}", s.horizontal_median),
            format!("{:.3}", s.rmse_3d),
            format!("{:.3}", s.median_3d),
        ]
    };
    table.row(row("ESKF, IMU + kept GPS (causal: the filter at the held-out time)", &outcome.filtered));
    table.row(row("ESKF + RTS smoother (uses the later fixes too)", &outcome.smoothed));
    table.row(row("ESKF + non-holonomic constraint (causal)", &outcome.nhc_filtered));
    table.row(row("ESKF + non-holonomic constraint + RTS smoother", &outcome.nhc_smoothed));
    table.row(row("IMU-only dead reckoning from the same start", &outcome.dead_reckoning));
    table.row(row("GPS-only linear interpolation between kept fixes", &outcome.interpolation));
    out.table(&table);
    let all = &outcome.interpolation_all;
    out.line(format!(
        "scoring check: interpolation over all {} held-out fixes (the last one, after the last kept fix, held at \
         it): {:.3} m horizontal RMSE, median {:.3} m (reference: 1.00 m, 0.42 m)",
        all.count, all.horizontal_rmse, all.horizontal_median
    ));

    out.line(format!(
        "innovation check of the kept fixes (horizontal 2 dof and vertical 1 dof, fused apart; {GPS_GATE} σ gates):"
    ));
    let mut check = Table::new(&[
        "filter",
        "fixes",
        "avg NIS [95 % band]",
        "mean ν [±band]",
        "ρ(1) [±band]",
        "lags out",
        "rejected / forced",
        "verdict",
    ]);
    for (name, run) in [("ESKF", &fusion), ("ESKF + non-holonomic", &with_nhc)] {
        let parts = [
            ("horizontal", &run.horizontal, run.rejected.0, run.forced.0),
            ("vertical", &run.vertical, run.rejected.1, run.forced.1),
        ];
        for (part, innovations, rejected, forced) in parts {
            let label = format!("{name}, {part}");
            match innovations.summary(LAGS, PROBABILITY) {
                Ok(s) => {
                    let means: Vec<String> = s.mean.iter().map(|m| format!("{m:+.2}")).collect();
                    check.row([
                        label,
                        s.samples.to_string(),
                        format!("{:.2} [{:.2}, {:.2}]", s.average_nis, s.nis_band.0, s.nis_band.1),
                        format!("{} [±{:.2}]", means.join(", "), s.mean_band[0]),
                        format!("{:+.2} [±{:.3}]", s.autocorrelation[0], s.correlation_band),
                        format!("{}/{LAGS}", (s.lags_outside_band() * LAGS as f64).round()),
                        format!("{rejected} / {forced}"),
                        s.verdict.advice().to_string(),
                    ]);
                }
                Err(e) => check.row([label, e.to_string()]),
            }
        }
    }
    out.table(&check);
    out.line(format!(
        "the constrained filter fused {} non-holonomic updates (every {NHC_PERIOD} s: σ {NHC_LATERAL_STD} m/s \
         lateral, {NHC_VERTICAL_STD} m/s vertical, correlated over {NHC_TAU} s, so {:.2} / {:.2} m/s per update)",
        with_nhc.constraints, constraint.lateral_std, constraint.vertical_std
    ));
    if let Some((_, x, p)) = fusion.filtered.last() {
        let sd = |i: usize| p[(i, i)].sqrt();
        out.line(format!(
            "at the end: gyro bias ({:+.2e}, {:+.2e}, {:+.2e}) ± {:.1e} rad/s, accel bias ({:+.3}, {:+.3}, {:+.3}) \
             ± {:.3} m/s², yaw σ {:.2}°",
            x.gyro_bias.x,
            x.gyro_bias.y,
            x.gyro_bias.z,
            sd(9),
            x.accel_bias.x,
            x.accel_bias.y,
            x.accel_bias.z,
            sd(12),
            sd(2).to_degrees()
        ));
    }
    if fusion.gaps > 0 {
        out.line(format!("the IMU had {} gaps over {IMU_GAP} s after the start", fusion.gaps));
    }

    // plots
    let t0 = start;
    let ne = |p: &Vector3<f64>| (p.y, p.x);
    let kept_xy: Vec<(f64, f64)> = data.kept().iter().map(|&i| ne(&data.gps[i].1)).collect();
    let held_xy: Vec<(f64, f64)> = common.iter().map(|&i| ne(&data.gps[i].1)).collect();
    let track = Plot::new("KITTI drive: the fused track over the GPS fixes")
        .x_label("east [m]")
        .y_label("north [m]")
        .equal_axes()
        .points("kept fixes (fused)", BLACK, kept_xy)
        .points("held-out fixes (scored)", RED, held_xy)
        .line("ESKF (causal)", BLUE, fusion.track.iter().map(|(_, p)| ne(p)));
    // dead reckoning leaves the map within a minute: its first 30 s
    let early = |i: &usize| data.gps[*i].0 <= t0 + DEAD_RECKONING_PLOT;
    let dead_panel = Plot::new(&format!(
        "IMU-only dead reckoning from the same start, the first {DEAD_RECKONING_PLOT:.0} s (at the fix times)"
    ))
    .x_label("east [m]")
    .y_label("north [m]")
    .equal_axes()
    .points(
        "GPS fixes",
        BLACK,
        (0..data.gps.len()).filter(|i| data.gps[*i].0 >= t0 && early(i)).map(|i| ne(&data.gps[i].1)),
    )
    .line("ESKF (causal)", BLUE, fusion.filtered.iter().filter(|f| early(&f.0)).map(|f| ne(&f.1.position)))
    .line("dead reckoning", GRAY, dead.iter().filter(|d| early(&d.0)).map(|(_, p)| ne(p)));
    let tracks = svg::save_panels("kitti_tracks", vec![track, dead_panel])?;

    let horizontal = |v: &[(usize, Vector3<f64>)]| -> Vec<(f64, f64)> {
        v.iter()
            .filter(|(i, _)| common.contains(i))
            .map(|(i, p)| {
                let e = p - data.gps[*i].1;
                (data.gps[*i].0 - t0, e.x.hypot(e.y))
            })
            .collect()
    };
    let errors = Plot::new("horizontal error at the held-out fixes")
        .x_label("time from the start [s]")
        .y_label("error [m]")
        .log_y()
        .points("interpolation", ORANGE, horizontal(&interpolated))
        .points("ESKF (causal)", BLUE, horizontal(&positions(&fusion.filtered)))
        .points("ESKF + RTS", GREEN, horizontal(&positions(&fusion.smoothed)))
        .save("kitti_errors")?;

    let t_end = fusion.track.last().map_or(t0, |p| p.0) - t0;
    let innovation_panel = |axis: usize, name: &str| {
        let name = &format!("{name}, ESKF");
        Plot::new(&format!("normalised GPS innovations, {name}"))
            .x_label("time from the start [s]")
            .y_label("ν")
            .band("±1.96", GRAY, [(0.0, -1.959_964, 1.959_964), (t_end, -1.959_964, 1.959_964)])
            .points(name, BLUE, fusion.normalized.iter().map(|(t, v)| (t - t0, v[axis])))
    };
    let innovations = svg::save_panels(
        "kitti_innovations",
        vec![
            innovation_panel(0, "horizontal (whitened, first)"),
            innovation_panel(1, "horizontal (whitened, second)"),
            innovation_panel(2, "down"),
        ],
    )?;
    out.plots = vec![tracks, errors, innovations];

    out.headline = format!(
        "held-out fixes, horizontal RMSE: ESKF {:.2} m (+ non-holonomic {:.2} m, + RTS {:.2} m), interpolation \
         {:.2} m, dead reckoning {:.1} km",
        outcome.filtered.horizontal_rmse,
        outcome.nhc_filtered.horizontal_rmse,
        outcome.smoothed.horizontal_rmse,
        outcome.interpolation.horizontal_rmse,
        outcome.dead_reckoning.horizontal_rmse / 1000.0
    );
    Ok((out, outcome))
}
