//! A real PX4 flight: attitude from the IMU and magnetometer (and the baro
//! when the log has one) with the drone crate's error-state filter and with
//! a fixed-gain complementary filter, both against PX4 EKF2's own
//! `vehicle_attitude`. See `examples/px4_flight.rs` for the story.
//!
//! Reading the log ([`Flight::load`]), PX4's at-rest test ([`AtRest`]), the
//! start from the first second ([`Start::from_still`]), the two filters
//! ([`error_state`], [`Complementary`]), the comparison with PX4
//! ([`compare`]) and the table and plots ([`run_on`]).
#![allow(dead_code)] // the test uses the evaluation, the example the report too

use crate::report::{Report, Table, rms};
use crate::svg::{self, BLACK, BLUE, GRAY, ORANGE, Plot};
use crate::table::{self, Finite, Row, TableError};
use estim::diagnostics::{InnovationCheck, InnovationSummary, NoiseEstimate};
use estim::drone::DownSampler;
use estim::drone::ulog::{Topic, Ulog, UlogError};
use estim::drone::{
    Baro, FakePosition, Imu, Learning, MagHeading, Magnetometer, NavState, Strapdown, ZeroRotation, ZeroVelocity,
};
use estim::prelude::*;
use nalgebra::Quaternion;
use serde::Deserialize;
use std::error::Error;
use std::fmt;
use std::path::{Path, PathBuf};

// ------------------------------------------------------------------ parameters

/// Where the example looks when given no folder.
pub const DEFAULT_DIR: &str = "../shared/data/px4";
/// PX4 marks a `*_timestamp_relative` with no sample behind it by
/// `INT32_MAX` (`sensor_combined_s::RELATIVE_TIMESTAMP_INVALID`).
const RELATIVE_INVALID: f64 = 2_147_483_647.0;
/// The start: attitude, gyro bias and sensor noise from the first second,
/// when PX4's at-rest test says the vehicle was still through it.
const START_SECONDS: f64 = 1.0;
/// PX4 EKF2's at-rest test (`checkIfVehicleAtRest`): moving while the
/// filtered change of the delta angle exceeds 1/4e4 rad or of the delta
/// velocity 1/210 m/s, or the rate exceeds 0.05 rad/s; at rest after 1 s
/// without movement.
const MOVING_DANG: f64 = 1.0 / 4.0e4;
const MOVING_DVEL: f64 = 1.0 / 210.0;
const MOVING_RATE: f64 = 0.05;
const REST_AFTER: f64 = 1.0;
/// PX4 fuses fake position, zero velocity and zero rotation every 0.2 s.
const AIDING_INTERVAL: f64 = 0.2;
/// Fake position noise (PX4 `controlFakePosFusion`): 0.01 m at rest, and
/// `EKF2_NOAID_NOISE` (10 m) otherwise — the in-air figure, since without a
/// land detector a moving vehicle may be flying.
const FAKE_POSITION_AT_REST: f64 = 0.01;
const FAKE_POSITION_MOVING: f64 = 10.0;
/// Zero velocity at rest (PX4 `ZeroVelocityUpdate`): 0.2 m/s.
const ZERO_VELOCITY_STD: f64 = 0.2;
/// PX4's initial deviations: `EKF2_ANGERR_INIT` 0.1 rad, `EKF2_ABIAS_INIT`
/// 0.2 m/s², `EKF2_GBIAS_INIT` 0.1 rad/s (the biases start at zero), and
/// 0.5 m, 0.5 m/s for position and velocity.
const ANGLE_INIT: f64 = 0.1;
const ACCEL_BIAS_INIT: f64 = 0.2;
const GYRO_BIAS_INIT: f64 = 0.1;
const POSITION_INIT: f64 = 0.5;
const VELOCITY_INIT: f64 = 0.5;
/// Magnetic declination when the log does not give it (a CSV folder has
/// no parameters): PX4's `EKF2_MAG_DECL` default, deg.
const DEFAULT_DECLINATION_DEG: f64 = 0.0;
/// The filter's period when the log does not give it: PX4's
/// `EKF2_PREDICT_US` default, µs.
const DEFAULT_PREDICT_US: f64 = 10_000.0;
/// A logging gap: consecutive IMU rows further apart than this many times
/// their integration interval.
const GAP_FACTOR: f64 = 1.5;
/// The complementary filter's gains, 1/s: tilt pulled towards the
/// accelerometer with a 2 s time constant, heading towards the
/// magnetometer with 10 s (round figures of the usual size).
const CF_TILT_GAIN: f64 = 0.5;
const CF_HEADING_GAIN: f64 = 0.1;
/// The innovation check's lags and probability.
const LAGS: usize = 10;
const PROBABILITY: f64 = 0.95;

// ------------------------------------------------------------------- the data

/// What went wrong reading a flight log.
#[derive(Debug)]
pub enum DataError {
    /// A file could not be read, or has a bad line (which it names).
    Table(TableError),
    /// Time went backwards.
    TimeBackwards {
        /// The file.
        path: PathBuf,
        /// The line, from 1.
        line: usize,
        /// Its time stamp.
        t: f64,
        /// The previous line's.
        previous: f64,
    },
    /// A value outside what it can be (an integration interval that is not
    /// positive, a quaternion that is not unit).
    Invalid {
        /// The file.
        path: PathBuf,
        /// The line, from 1.
        line: usize,
        /// The column (`q` for the quaternion as a whole).
        column: String,
        /// The value (the norm, for a quaternion).
        value: f64,
        /// What it should be.
        expected: &'static str,
    },
    /// A ULog file that does not read (what and at which byte).
    Ulog(PathBuf, UlogError),
    /// A ULog file without a topic or column the run needs.
    MissingTopic {
        /// The file.
        path: PathBuf,
        /// The topic, or `topic.column`.
        what: String,
    },
    /// A ULog parameter outside what it can be.
    BadParameter {
        /// The file.
        path: PathBuf,
        /// The parameter.
        name: &'static str,
        /// Its value, in the parameter's unit.
        value: f64,
        /// What it should be.
        expected: &'static str,
    },
    /// The log does not hold enough to run on.
    TooShort {
        /// What is missing.
        what: &'static str,
    },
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
            DataError::Invalid { path, line, column, value, expected } => {
                write!(f, "{}:{line}: column `{column}`: {value} is not {expected}", path.display())
            }
            DataError::Ulog(path, e) => write!(f, "{}: {e}", path.display()),
            DataError::MissingTopic { path, what } => write!(f, "{}: no `{what}` in the log", path.display()),
            DataError::BadParameter { path, name, value, expected } => {
                write!(f, "{}: parameter {name} = {value} is not {expected}", path.display())
            }
            DataError::TooShort { what } => write!(f, "the log is too short: {what}"),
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

/// A line of `sample_sensor_combined_0.csv` (the baro columns are absent
/// from some logs).
#[derive(Deserialize)]
struct CombinedLine {
    timestamp: Finite,
    #[serde(rename = "gyro_rad[0]")]
    gyro_x: Finite,
    #[serde(rename = "gyro_rad[1]")]
    gyro_y: Finite,
    #[serde(rename = "gyro_rad[2]")]
    gyro_z: Finite,
    gyro_integral_dt: Finite,
    #[serde(rename = "accelerometer_m_s2[0]")]
    accel_x: Finite,
    #[serde(rename = "accelerometer_m_s2[1]")]
    accel_y: Finite,
    #[serde(rename = "accelerometer_m_s2[2]")]
    accel_z: Finite,
    accelerometer_integral_dt: Finite,
    magnetometer_timestamp_relative: Finite,
    #[serde(rename = "magnetometer_ga[0]")]
    mag_x: Finite,
    #[serde(rename = "magnetometer_ga[1]")]
    mag_y: Finite,
    #[serde(rename = "magnetometer_ga[2]")]
    mag_z: Finite,
    #[serde(default)]
    baro_timestamp_relative: Option<Finite>,
    #[serde(default)]
    baro_alt_meter: Option<Finite>,
}

/// A line of `sample_vehicle_attitude_0.csv` (the rates are absent from
/// some logs).
#[derive(Deserialize)]
struct AttitudeLine {
    timestamp: Finite,
    #[serde(rename = "q[0]")]
    qw: Finite,
    #[serde(rename = "q[1]")]
    qx: Finite,
    #[serde(rename = "q[2]")]
    qy: Finite,
    #[serde(rename = "q[3]")]
    qz: Finite,
    #[serde(default)]
    rollspeed: Option<Finite>,
    #[serde(default)]
    pitchspeed: Option<Finite>,
    #[serde(default)]
    yawspeed: Option<Finite>,
}

/// Checks that the times of `rows` never decrease.
fn check_time<T>(path: &Path, rows: &[Row<T>], time: impl Fn(&T) -> f64) -> Result<(), DataError> {
    match table::time_out_of_order(rows, time, false) {
        Some((line, t, previous)) => Err(DataError::TimeBackwards { path: path.into(), line, t, previous }),
        None => Ok(()),
    }
}

fn invalid(path: &Path, line: usize, column: &str, value: f64, expected: &'static str) -> DataError {
    DataError::Invalid { path: path.into(), line, column: column.to_string(), value, expected }
}

/// One IMU row of `sensor_combined`.
#[derive(Clone, Copy, Debug)]
pub struct ImuRow {
    /// Time, s from the first IMU row.
    pub t: f64,
    /// Mean rate over the interval, rad/s (FRD).
    pub rate: Vector3<f64>,
    /// The gyro's integration interval, s.
    pub gyro_dt: f64,
    /// Mean specific force over the interval, m/s² (FRD).
    pub accel: Vector3<f64>,
    /// The accelerometer's integration interval, s.
    pub accel_dt: f64,
}

impl ImuRow {
    /// The delta-angle / delta-velocity sample, each over its own interval.
    pub fn sample(&self) -> Imu {
        Imu { delta_angle: self.rate * self.gyro_dt, delta_velocity: self.accel * self.accel_dt }
    }
}

/// A PX4 flight log: IMU rows, the new magnetometer and baro samples, and
/// PX4 EKF2's attitude for comparison.
pub struct Flight {
    /// The IMU rows, in time order.
    pub imu: Vec<ImuRow>,
    /// New magnetometer samples `(t, gauss FRD)` (repeats dropped).
    pub mag: Vec<(f64, Vector3<f64>)>,
    /// Magnetometer rows that repeated the previous sample.
    pub mag_repeats: usize,
    /// New baro samples `(t, altitude m)`; empty when the log has none.
    pub baro: Vec<(f64, f64)>,
    /// PX4 EKF2's `vehicle_attitude`: `(t, body FRD to NED)`.
    pub px4: Vec<(f64, UnitQuaternion<f64>)>,
    /// PX4's body rates published with each attitude (`rollspeed`,
    /// `pitchspeed`, `yawspeed`, rad/s); empty when the file lacks them.
    pub px4_rates: Vec<(f64, Vector3<f64>)>,
    /// The first IMU row's time stamp, µs (the zero of every `t`).
    pub t0_us: f64,
    /// The estimator's settings the log gives, or PX4's defaults.
    pub settings: Settings,
}

/// What the run takes from the log's parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct Settings {
    /// Magnetic declination, rad (`EKF2_MAG_DECL`, or the older
    /// `ATT_MAG_DECL`, both in degrees; PX4 keeps there the value it last
    /// looked up from the world magnetic model at the GPS position).
    pub declination: f64,
    /// The filter's period, s (`EKF2_PREDICT_US`): the IMU is down-sampled
    /// to it.
    pub filter_period: f64,
    /// Where each came from: a parameter's name, or "default".
    pub source: [&'static str; 2],
}

impl Default for Settings {
    /// PX4's defaults: declination 0, a 10 ms filter period.
    fn default() -> Self {
        Self {
            declination: DEFAULT_DECLINATION_DEG.to_radians(),
            filter_period: DEFAULT_PREDICT_US * 1e-6,
            source: ["default", "default"],
        }
    }
}

impl Settings {
    /// From a log's parameters: the first of each list that the log has.
    fn from_ulog(log: &Ulog) -> Self {
        let mut s = Self::default();
        if let Some((name, v)) = ["EKF2_MAG_DECL", "ATT_MAG_DECL"].iter().find_map(|n| Some((*n, log.param(n)?))) {
            s.declination = v.value().to_radians();
            s.source[0] = name;
        }
        if let Some(v) = log.param("EKF2_PREDICT_US") {
            s.filter_period = v.value() * 1e-6;
            s.source[1] = "EKF2_PREDICT_US";
        }
        s
    }
}

impl Flight {
    /// Reads `DIR/sample_sensor_combined_0.csv` and
    /// `DIR/sample_vehicle_attitude_0.csv`.
    ///
    /// A magnetometer (or baro) sample is new when its time (`timestamp` +
    /// `*_timestamp_relative`) moved on and its reading changed: the log
    /// repeats the last sample on every IMU row, and now and then with its
    /// time shifted by a fraction of a millisecond, the three numbers bit
    /// for bit the same.
    pub fn load(dir: &Path) -> Result<Self, DataError> {
        let combined = dir.join("sample_sensor_combined_0.csv");
        let rows: Vec<Row<CombinedLine>> = table::read(&combined)?;
        let path = dir.join("sample_vehicle_attitude_0.csv");
        let attitude: Vec<Row<AttitudeLine>> = table::read(&path)?;
        Self::from_rows(&combined, &rows, &path, &attitude, Vec::new(), Vec::new())
    }

    /// Reads a ULog file as PX4 wrote it ([`estim::drone::ulog`]), in
    /// either of PX4's layouts: the older `sensor_combined` with the
    /// magnetometer and baro inside it, or the current one with them in
    /// `vehicle_magnetometer` and `vehicle_air_data`, each sample at its
    /// `timestamp_sample` (the time it was measured, as the older layout's
    /// relative stamps give; `timestamp` if the log has none). The current
    /// layout logs the integration intervals as integer microseconds, the
    /// older as float seconds: the field's declared type says which. Errors
    /// name the file and the message: the "line" of a row is its index in
    /// its topic, from 1.
    pub fn load_ulog(path: &Path) -> Result<Self, DataError> {
        let log = Ulog::read(path).map_err(|e| DataError::Ulog(path.into(), e))?;
        let missing = |what: String| DataError::MissingTopic { path: path.into(), what };
        let topic = |name: &str| log.topic(name, 0).ok_or_else(|| missing(name.to_string()));
        // a column, every value finite (as the CSV reader's `Finite` cells)
        let column = |t: &Topic, topic: &str, name: &str| -> Result<Vec<f64>, DataError> {
            let values = t.column(name).ok_or_else(|| missing(format!("{topic}.{name}")))?;
            match values.iter().position(|v| !v.is_finite()) {
                Some(k) => Err(invalid(path, k + 1, &format!("{topic}.{name}"), values[k], "a finite number")),
                None => Ok(values.to_vec()),
            }
        };
        let combined = topic("sensor_combined")?;
        let c = |name: &str| column(combined, "sensor_combined", name);
        let (timestamp, gyro, accel) = (
            c("timestamp")?,
            [c("gyro_rad[0]")?, c("gyro_rad[1]")?, c("gyro_rad[2]")?],
            [c("accelerometer_m_s2[0]")?, c("accelerometer_m_s2[1]")?, c("accelerometer_m_s2[2]")?],
        );
        // PX4's current layout logs the intervals as integer microseconds,
        // the older as float seconds: the field's declared type says which
        let interval = |name: &str| -> Result<Vec<f64>, DataError> {
            let us = combined.is_integer(name) == Some(true);
            Ok(c(name)?.into_iter().map(|dt| if us { dt * 1e-6 } else { dt }).collect())
        };
        let (gyro_dt, accel_dt) = (interval("gyro_integral_dt")?, interval("accelerometer_integral_dt")?);
        // the older layout's magnetometer and baro, when sensor_combined has them
        let inner_mag = combined.column("magnetometer_ga[0]").is_some();
        let optional = |name: &str| combined.column(name).map(|_| c(name)).transpose();
        let mag_rel = optional("magnetometer_timestamp_relative")?;
        let mag = [optional("magnetometer_ga[0]")?, optional("magnetometer_ga[1]")?, optional("magnetometer_ga[2]")?];
        let (baro_rel, baro_alt) = (optional("baro_timestamp_relative")?, optional("baro_alt_meter")?);
        let at = |v: &Option<Vec<f64>>, k: usize, default: f64| v.as_ref().map_or(default, |v| v[k]);
        let rows: Vec<Row<CombinedLine>> = (0..combined.len())
            .map(|k| Row {
                line: k + 1,
                value: CombinedLine {
                    timestamp: Finite(timestamp[k]),
                    gyro_x: Finite(gyro[0][k]),
                    gyro_y: Finite(gyro[1][k]),
                    gyro_z: Finite(gyro[2][k]),
                    gyro_integral_dt: Finite(gyro_dt[k]),
                    accel_x: Finite(accel[0][k]),
                    accel_y: Finite(accel[1][k]),
                    accel_z: Finite(accel[2][k]),
                    accelerometer_integral_dt: Finite(accel_dt[k]),
                    magnetometer_timestamp_relative: Finite(if inner_mag {
                        at(&mag_rel, k, RELATIVE_INVALID)
                    } else {
                        RELATIVE_INVALID
                    }),
                    mag_x: Finite(at(&mag[0], k, 0.0)),
                    mag_y: Finite(at(&mag[1], k, 0.0)),
                    mag_z: Finite(at(&mag[2], k, 0.0)),
                    baro_timestamp_relative: baro_rel.as_ref().map(|v| Finite(v[k])),
                    baro_alt_meter: baro_alt.as_ref().map(|v| Finite(v[k])),
                },
            })
            .collect();
        // the current layout: the magnetometer and baro topics beside it
        let mut extra_mag = Vec::new();
        let mut extra_baro = Vec::new();
        if !inner_mag {
            let m = topic("vehicle_magnetometer")?;
            let f = |name: &str| column(m, "vehicle_magnetometer", name);
            // each sample at the time it was measured, where the log says
            let stamp =
                |t: &Topic| if t.column("timestamp_sample").is_some() { "timestamp_sample" } else { "timestamp" };
            let (t, x, y, z) =
                (f(stamp(m))?, f("magnetometer_ga[0]")?, f("magnetometer_ga[1]")?, f("magnetometer_ga[2]")?);
            extra_mag = (0..m.len()).map(|k| (t[k], Vector3::new(x[k], y[k], z[k]))).collect();
            if let Some(a) = log.topic("vehicle_air_data", 0) {
                let (t, alt) =
                    (column(a, "vehicle_air_data", stamp(a))?, column(a, "vehicle_air_data", "baro_alt_meter")?);
                extra_baro = t.into_iter().zip(alt).collect();
            }
        }
        let a = topic("vehicle_attitude")?;
        let v = |name: &str| column(a, "vehicle_attitude", name);
        let (t, q) = (v("timestamp")?, [v("q[0]")?, v("q[1]")?, v("q[2]")?, v("q[3]")?]);
        let rate = |name: &str| a.column(name).map(|_| v(name)).transpose();
        let rates = [rate("rollspeed")?, rate("pitchspeed")?, rate("yawspeed")?];
        let attitude: Vec<Row<AttitudeLine>> = (0..a.len())
            .map(|k| Row {
                line: k + 1,
                value: AttitudeLine {
                    timestamp: Finite(t[k]),
                    qw: Finite(q[0][k]),
                    qx: Finite(q[1][k]),
                    qy: Finite(q[2][k]),
                    qz: Finite(q[3][k]),
                    rollspeed: rates[0].as_ref().map(|r| Finite(r[k])),
                    pitchspeed: rates[1].as_ref().map(|r| Finite(r[k])),
                    yawspeed: rates[2].as_ref().map(|r| Finite(r[k])),
                },
            })
            .collect();
        let mut flight = Self::from_rows(path, &rows, path, &attitude, extra_mag, extra_baro)?;
        flight.settings = Settings::from_ulog(&log);
        let (decl, period) = (flight.settings.declination, flight.settings.filter_period);
        if !(decl.is_finite() && decl.abs() <= std::f64::consts::PI) {
            let (name, value) = (flight.settings.source[0], decl.to_degrees());
            return Err(DataError::BadParameter { path: path.into(), name, value, expected: "within ±180 deg" });
        }
        if !(period.is_finite() && (0.0..1.0).contains(&period)) {
            let value = period * 1e6;
            let expected = "a period in [0, 1 000 000) µs";
            return Err(DataError::BadParameter { path: path.into(), name: "EKF2_PREDICT_US", value, expected });
        }
        Ok(flight)
    }

    /// The flight from its rows, however they were read; `extra_mag` and
    /// `extra_baro` are samples `(µs, value)` from topics of their own.
    fn from_rows(
        combined: &Path,
        rows: &[Row<CombinedLine>],
        path: &Path,
        attitude: &[Row<AttitudeLine>],
        extra_mag: Vec<(f64, Vector3<f64>)>,
        extra_baro: Vec<(f64, f64)>,
    ) -> Result<Self, DataError> {
        if rows.is_empty() {
            return Err(DataError::TooShort { what: "no IMU rows" });
        }
        check_time(combined, rows, |r| r.timestamp.0)?;
        let t0_us = rows[0].value.timestamp.0;
        let seconds = |us: f64| (us - t0_us) * 1e-6;
        let mut imu = Vec::with_capacity(rows.len());
        let mut mag: Vec<(f64, Vector3<f64>)> = Vec::new();
        let mut baro: Vec<(f64, f64)> = Vec::new();
        let (mut mag_repeats, mut last_mag_us, mut last_baro_us) = (0, f64::NAN, f64::NAN);
        let mut last_baro = f64::NAN;
        for Row { line, value: v } in rows {
            let us = v.timestamp.0;
            for (dt, name) in [
                (v.gyro_integral_dt.0, "gyro_integral_dt"),
                (v.accelerometer_integral_dt.0, "accelerometer_integral_dt"),
            ] {
                if !(dt > 0.0 && dt < 1.0) {
                    return Err(invalid(combined, *line, name, dt, "an interval in (0, 1) s"));
                }
            }
            imu.push(ImuRow {
                t: seconds(us),
                rate: Vector3::new(v.gyro_x.0, v.gyro_y.0, v.gyro_z.0),
                gyro_dt: v.gyro_integral_dt.0,
                accel: Vector3::new(v.accel_x.0, v.accel_y.0, v.accel_z.0),
                accel_dt: v.accelerometer_integral_dt.0,
            });
            if v.magnetometer_timestamp_relative.0 != RELATIVE_INVALID {
                let at = us + v.magnetometer_timestamp_relative.0;
                let field = Vector3::new(v.mag_x.0, v.mag_y.0, v.mag_z.0);
                let last = mag.last().map(|m| m.1);
                if at != last_mag_us && last != Some(field) {
                    mag.push((seconds(at), field));
                } else if at != last_mag_us {
                    mag_repeats += 1;
                }
                last_mag_us = at;
            }
            if let (Some(Finite(rel)), Some(Finite(alt))) = (v.baro_timestamp_relative, v.baro_alt_meter)
                && rel != RELATIVE_INVALID
            {
                let at = us + rel;
                if at != last_baro_us && alt != last_baro {
                    baro.push((seconds(at), alt));
                }
                last_baro_us = at;
                last_baro = alt;
            }
        }
        check_time(path, attitude, |r| r.timestamp.0)?;
        let mut px4_rates = Vec::new();
        let mut px4 = Vec::with_capacity(attitude.len());
        for Row { line, value: v } in attitude {
            let q = Quaternion::new(v.qw.0, v.qx.0, v.qy.0, v.qz.0);
            if (q.norm() - 1.0).abs() > 0.01 {
                return Err(invalid(path, *line, "q", q.norm(), "a unit quaternion's norm (1 within 0.01)"));
            }
            px4.push((seconds(v.timestamp.0), UnitQuaternion::from_quaternion(q)));
            if let (Some(x), Some(y), Some(z)) = (v.rollspeed, v.pitchspeed, v.yawspeed) {
                px4_rates.push((seconds(v.timestamp.0), Vector3::new(x.0, y.0, z.0)));
            }
        }
        mag.extend(extra_mag.into_iter().map(|(us, field)| (seconds(us), field)));
        baro.extend(extra_baro.into_iter().map(|(us, alt)| (seconds(us), alt)));
        // the magnetometer's relative times can step back across rows
        mag.sort_by(|x, y| x.0.total_cmp(&y.0));
        baro.sort_by(|x, y| x.0.total_cmp(&y.0));
        Ok(Self { imu, mag, mag_repeats, baro, px4, px4_rates, t0_us, settings: Settings::default() })
    }

    /// The duration of the IMU log, s.
    pub fn duration(&self) -> f64 {
        self.imu.last().map_or(0.0, |r| r.t) - self.imu.first().map_or(0.0, |r| r.t)
    }
}

// ------------------------------------------------------------------ at rest

/// PX4 EKF2's at-rest test on the IMU (`checkIfVehicleAtRest`, for a
/// vehicle on the ground): the vehicle moves while the low-passed change of
/// the delta angle from one sample to the next exceeds 1/4e4 rad, that of
/// the delta velocity 1/210 m/s (both averaged with weight 0.01 per sample),
/// or the rate exceeds 0.05 rad/s; it is at rest once 1 s has passed
/// without movement. The IMU decides, not the reference attitude.
#[derive(Clone, Debug)]
pub struct AtRest {
    dang_vibration: f64,
    dvel_vibration: f64,
    previous: Option<Imu>,
    last_move: f64,
    at_rest: bool,
}

impl AtRest {
    /// A test that starts at time `t`, moving (so at rest from `t + 1`).
    pub fn new(t: f64) -> Self {
        Self { dang_vibration: 0.0, dvel_vibration: 0.0, previous: None, last_move: t, at_rest: false }
    }

    /// Takes the IMU sample ending at `t`; returns whether at rest.
    pub fn step(&mut self, t: f64, imu: &Imu, dt: f64) -> bool {
        if let Some(p) = self.previous {
            self.dang_vibration = 0.99 * self.dang_vibration + 0.01 * (imu.delta_angle - p.delta_angle).norm();
            self.dvel_vibration = 0.99 * self.dvel_vibration + 0.01 * (imu.delta_velocity - p.delta_velocity).norm();
        }
        self.previous = Some(*imu);
        if self.dang_vibration > MOVING_DANG
            || self.dvel_vibration > MOVING_DVEL
            || imu.delta_angle.norm() / dt > MOVING_RATE
        {
            self.last_move = t;
        }
        self.at_rest = t - self.last_move > REST_AFTER;
        self.at_rest
    }

    /// The last verdict.
    pub fn at_rest(&self) -> bool {
        self.at_rest
    }

    /// When movement was last detected (the start time if never).
    pub fn last_move(&self) -> f64 {
        self.last_move
    }
}

// ------------------------------------------------------------------ the start

/// The start both filters share, from the IMU rows and magnetometer samples
/// of the first [`START_SECONDS`]: levelling and magnetic heading.
#[derive(Clone, Debug)]
pub struct Start {
    /// Index of the first IMU row after the window.
    pub index: usize,
    /// Its time, s.
    pub t: f64,
    /// Body to NED at the window's end: roll and pitch from the mean
    /// specific force, yaw the magnetic heading of the mean field levelled
    /// by them, each sample first turned into the end's body frame by the
    /// gyro (a start while turning).
    pub attitude: UnitQuaternion<f64>,
    /// The attitude's initial deviation, rad: PX4's `EKF2_ANGERR_INIT`
    /// (0.1), or more when the window's specific force varied, the angle
    /// its spread makes with gravity (a start in motion).
    pub attitude_std: f64,
    /// The mean magnetometer reading, gauss (body).
    pub field: Vector3<f64>,
    /// Whether PX4's at-rest test held through the window.
    pub still: bool,
    /// Sample deviations of the gyro (rad/s), accelerometer (m/s²) and
    /// magnetic heading (rad) in the window, when still (`NoiseEstimate`):
    /// for the report.
    pub noise: Option<StillNoise>,
}

/// Sensor noise seen in a still window.
#[derive(Clone, Debug)]
pub struct StillNoise {
    /// Per-axis gyro deviation, rad/s, with the 95 % interval of the worst axis.
    pub gyro: (Vector3<f64>, (f64, f64)),
    /// Per-axis accelerometer deviation, m/s².
    pub accel: Vector3<f64>,
    /// Magnetic heading deviation, rad, with its 95 % interval.
    pub heading: (f64, (f64, f64)),
    /// The IMU interval, s.
    pub dt: f64,
}

impl Start {
    /// Levels and heads from the window `[0, START_SECONDS]`.
    pub fn from_still(flight: &Flight) -> Result<Self, Box<dyn Error>> {
        let t_first = flight.imu.first().ok_or(DataError::TooShort { what: "no IMU rows" })?.t;
        let end = t_first + START_SECONDS;
        let index = flight
            .imu
            .iter()
            .position(|r| r.t > end)
            .ok_or(DataError::TooShort { what: "less than the one-second start window of IMU rows" })?;
        let window = &flight.imu[..index];
        // still: the test saw no movement anywhere in the window
        let mut rest = AtRest::new(t_first - REST_AFTER);
        for r in window {
            rest.step(r.t, &r.sample(), r.gyro_dt);
        }
        let still = rest.last_move() < t_first;
        let n = window.len() as f64;
        // each row's samples seen in the body's frame at the window's end,
        // turned by the gyro's rotation since (its bias taken as zero), so
        // that a start while turning levels and heads the end of the window
        // rather than its average; `to_end[k]` takes row k's body to the
        // end's (q_end = q_k to_end[k])
        // (a still window did not turn: there the gyro would add only its
        // bias, a tenth of a degree over the second)
        let mut to_end = vec![UnitQuaternion::identity(); window.len()];
        if !still {
            for k in (0..window.len().saturating_sub(1)).rev() {
                to_end[k] = exp_rotation(&window[k + 1].sample().delta_angle) * to_end[k + 1];
            }
        }
        let in_end = |k: usize, v: &Vector3<f64>| to_end[k].inverse_transform_vector(v);
        let forces: Vec<Vector3<f64>> = window.iter().enumerate().map(|(k, r)| in_end(k, &r.accel)).collect();
        let accel = forces.iter().fold(Vector3::zeros(), |a, f| a + f) / n;
        // what the accelerometer read beyond gravity while the window lasted
        // bounds the levelling's error: the attitude's initial deviation
        // (PX4's EKF2_ANGERR_INIT when still)
        let spread = (forces.iter().map(|f| (f - accel).norm_squared()).sum::<f64>() / n).sqrt();
        let attitude_std = ANGLE_INIT.max(spread.atan2(estim::drone::GRAVITY));
        let row_at = |t: f64| window.partition_point(|r| r.t <= t).saturating_sub(1);
        let mags: Vec<Vector3<f64>> =
            flight.mag.iter().filter(|m| m.0 <= end).map(|m| in_end(row_at(m.0), &m.1)).collect();
        if mags.is_empty() {
            return Err(Box::new(DataError::TooShort { what: "no magnetometer sample in the first second" }));
        }
        let field = mags.iter().fold(Vector3::zeros(), |a, m| a + m) / mags.len() as f64;
        // at rest the specific force is -g: f = Rᵀ (0, 0, -g)
        let roll = (-accel.y).atan2(-accel.z);
        let pitch = accel.x.atan2((accel.y * accel.y + accel.z * accel.z).sqrt());
        let level = UnitQuaternion::from_euler_angles(roll, pitch, 0.0);
        let yaw = MagHeading::heading_of(&level, &field, flight.settings.declination);
        let attitude = UnitQuaternion::from_euler_angles(roll, pitch, yaw);
        let mut noise = None;
        if still && window.len() > 2 && mags.len() > 2 {
            let g = NoiseEstimate::<3>::from_samples(&window.iter().map(|r| r.rate).collect::<Vec<_>>(), PROBABILITY)?;
            let a = NoiseEstimate::<3>::from_samples(&window.iter().map(|r| r.accel).collect::<Vec<_>>(), PROBABILITY)?;
            let h = NoiseEstimate::from_scalars(
                &mags
                    .iter()
                    .map(|m| MagHeading::heading_of(&attitude, m, flight.settings.declination))
                    .collect::<Vec<_>>(),
                PROBABILITY,
            )?;
            let gyro_std = g.covariance.diagonal().map(f64::sqrt);
            let worst = gyro_std.imax();
            let (lo, hi) = g.variance_interval[worst];
            noise = Some(StillNoise {
                gyro: (gyro_std, (lo.sqrt(), hi.sqrt())),
                accel: a.covariance.diagonal().map(f64::sqrt),
                heading: (
                    h.covariance[(0, 0)].sqrt(),
                    (h.variance_interval[0].0.sqrt(), h.variance_interval[0].1.sqrt()),
                ),
                dt: window.iter().map(|r| r.gyro_dt).sum::<f64>() / n,
            });
        }
        Ok(Self { index, t: flight.imu[index].t, attitude, attitude_std, field, still, noise })
    }
}

// ------------------------------------------------------------- the filters

/// Roll, pitch and yaw (ZYX Euler, rad) of a body-to-NED attitude.
pub fn euler(q: &UnitQuaternion<f64>) -> [f64; 3] {
    let (r, p, y) = q.euler_angles();
    [r, p, y]
}

/// The IMU rows after the start, each with the interval to predict over:
/// the row's own integration interval, and when the log dropped rows
/// before it (a gap over [`GAP_FACTOR`] intervals), the rest of the gap
/// with the row's rates held (zero-order hold).
fn steps(flight: &Flight, start: &Start) -> impl Iterator<Item = (ImuRow, Option<(Imu, f64)>)> {
    let rows = &flight.imu;
    (start.index..rows.len()).map(move |k| {
        let r = rows[k];
        let gap = r.t - rows[k - 1].t;
        let hold = (gap > GAP_FACTOR * r.gyro_dt).then(|| {
            let extra = gap - r.gyro_dt;
            (Imu::from_rates(r.rate, r.accel, extra), extra)
        });
        (r, hold)
    })
}

/// What the error-state filter produced.
pub struct ErrorStateRun {
    /// `(t, attitude)` after every IMU row from the start on.
    pub track: Vec<(f64, UnitQuaternion<f64>)>,
    /// Its 1σ roll, pitch, yaw deviation (rad, approximately: the body-frame
    /// attitude error's deviation per axis).
    pub sigma: Vec<[f64; 3]>,
    /// Whether the vehicle was at rest at each.
    pub at_rest: Vec<bool>,
    /// How the magnetometer was fused.
    pub fusion: MagFusion,
    /// The magnetometer's innovation check (1-D for the heading, 3-D for
    /// the three axes).
    pub mag_check: InnovationCheck,
    /// Magnetometer updates fused.
    pub mag_fused: usize,
    /// Magnetometer updates the gate rejected.
    pub mag_rejected: usize,
    /// Baro heights fused and rejected.
    pub baro: (usize, usize),
    /// Zero velocity, zero rotation and fake position updates fused.
    pub aiding: (usize, usize, usize),
    /// Logging gaps bridged, and the longest, s.
    pub gaps: (usize, f64),
    /// The final gyro and accelerometer biases.
    pub biases: (Vector3<f64>, Vector3<f64>),
    /// The process noise used.
    pub process: Strapdown,
    /// The magnetic heading model used.
    pub heading: MagHeading,
}

/// How the error-state filter fuses the magnetometer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MagFusion {
    /// As a magnetic heading, levelled by the filter's roll and pitch: PX4's
    /// choice on the ground (`EKF2_MAG_TYPE` automatic), and the example's.
    Heading,
    /// All three axes (`Magnetometer::px4`, `EKF2_MAG_NOISE` 0.05 gauss,
    /// 3σ gate), the earth field the start's mean reading seen from the
    /// start attitude and the bias zero, both frozen: at rest they cannot
    /// be told apart (only `R(q)ᵀ m + b` is seen), so the field is defined
    /// as measured. PX4's in-flight mode, printed beside for comparison.
    ThreeAxis,
}

/// Runs the drone crate's error-state filter (`Eskf` over `NavState` with
/// the `Strapdown` process) on the flight from `start`:
///
/// - **predict** with the IMU rows' delta angles and delta velocities over
///   their integral intervals, down-sampled to `period` (the log's
///   `EKF2_PREDICT_US`; 0 for every row) with coning and sculling
///   corrections (`DownSampler`), with PX4's default IMU noise as EKF2
///   applies it (`Strapdown::px4_per_step` at the filter's step); the
///   readings are fused at the filter's steps, as PX4 does, and the
///   attitude is reported at every row (the filter's, brought forward by
///   the rows not yet predicted);
/// - **magnetometer**: each new sample as a magnetic heading (PX4's choice
///   on the ground, `EKF2_MAG_TYPE` automatic), levelled by the filter's
///   roll and pitch, `EKF2_HEAD_NOISE` 0.3 rad, 3σ gate; the earth field,
///   magnetometer bias and wind states are inhibited (frozen with
///   `Eskf::freeze` and without process noise): nothing here observes them;
/// - **baro** heights relative to the first, when the log has them
///   (`Baro::px4`);
/// - **no aiding** (no GPS), PX4's way, every 0.2 s: fake position at the
///   last known position (0.01 m at rest, 10 m moving, the last known
///   position reset to the estimate when the at-rest verdict changes); at
///   rest also zero velocity (0.2 m/s) and zero rotation (the mean gyro
///   over those 0.2 s is its bias, 0.015 rad/s).
pub fn error_state(
    flight: &Flight,
    start: &Start,
    fusion: MagFusion,
    period: f64,
) -> Result<ErrorStateRun, Box<dyn Error>> {
    let first = &flight.imu[start.index];
    let mut down = DownSampler::new(period)?;
    // the filter's step: the whole number of rows the down-sampler takes
    let rows_per_step = ((period - 0.5 * first.gyro_dt) / first.gyro_dt - 1e-6).ceil().max(1.0);
    let process = Strapdown::px4_per_step(rows_per_step * first.gyro_dt).with_learning(Learning {
        gyro_bias: true,
        accel_bias: true,
        magnetic: false,
        wind: false,
    });
    let heading = MagHeading::px4();
    let magnetometer = Magnetometer::px4();
    let baro_model = Baro::px4();
    // the earth field is frozen: the start's mean reading seen from the
    // start attitude (only the three-axis fusion reads it)
    let x0 = NavState::at_rest(start.attitude, start.attitude * start.field);
    let mut p0 = SVector::<f64, 23>::zeros();
    let mut set = |range: std::ops::Range<usize>, std: f64| range.for_each(|i| p0[i] = std * std);
    set(NavState::<f64>::ATTITUDE, start.attitude_std);
    set(NavState::<f64>::VELOCITY, VELOCITY_INIT);
    set(NavState::<f64>::POSITION, POSITION_INIT);
    set(NavState::<f64>::GYRO_BIAS, GYRO_BIAS_INIT);
    set(NavState::<f64>::ACCEL_BIAS, ACCEL_BIAS_INIT);
    // known by definition (see MagFusion::ThreeAxis): a floor, not a doubt
    set(NavState::<f64>::MAG_EARTH, 1e-4);
    set(NavState::<f64>::MAG_BIAS, 1e-4);
    set(NavState::<f64>::WIND, 1.0);
    let mut f = Eskf::new(x0, SMatrix::from_diagonal(&p0))?;
    f.freeze(NavState::<f64>::MAG_EARTH);
    f.freeze(NavState::<f64>::MAG_BIAS);
    f.freeze(NavState::<f64>::WIND);

    let mut rest = AtRest::new(start.t - REST_AFTER);
    // the test ran through the start window too
    for r in &flight.imu[..start.index] {
        rest.step(r.t, &r.sample(), r.gyro_dt);
    }
    let mut was_at_rest = rest.at_rest();
    let mut last_known = Vector2::zeros();
    let mut next_aiding = start.t + AIDING_INTERVAL;
    let (mut rate_sum, mut rate_time) = (Vector3::zeros(), 0.0);
    let mut mag = flight.mag.iter().skip_while(|m| m.0 <= start.t).peekable();
    let mut baro = flight.baro.iter().peekable();
    let baro_zero = flight.baro.first().map(|b| b.1);
    while baro.peek().is_some_and(|b| b.0 <= start.t) {
        baro.next();
    }
    let mut run = ErrorStateRun {
        track: Vec::new(),
        sigma: Vec::new(),
        at_rest: Vec::new(),
        mag_check: InnovationCheck::new(),
        mag_fused: 0,
        mag_rejected: 0,
        baro: (0, 0),
        aiding: (0, 0, 0),
        gaps: (0, 0.0),
        biases: (Vector3::zeros(), Vector3::zeros()),
        process,
        heading,
        fusion,
    };
    for (row, hold) in steps(flight, start) {
        if let Some((imu, dt)) = hold {
            // a gap: the rows so far, then the gap, each a step of its own
            if let Some((pending, dt)) = down.flush() {
                f.predict(&process, &pending, dt)?;
            }
            f.predict(&process, &imu, dt)?;
            run.gaps.0 += 1;
            run.gaps.1 = run.gaps.1.max(dt + row.gyro_dt);
        }
        let imu = row.sample();
        let step = down.push(&imu, row.gyro_dt)?;
        let at_rest = rest.step(row.t, &imu, row.gyro_dt);
        if let Some((combined, dt)) = step {
            f.predict(&process, &combined, dt)?;
            // the verdict's changes are taken at the filter's steps
            if at_rest != was_at_rest {
                let p = f.state().position;
                last_known = Vector2::new(p.x, p.y);
                (rate_sum, rate_time) = (Vector3::zeros(), 0.0);
                was_at_rest = at_rest;
            }
        }
        if at_rest {
            rate_sum += imu.delta_angle;
            rate_time += row.gyro_dt;
        }
        // the readings are fused at the filter's steps
        if step.is_some() {
            // every magnetometer sample up to now, as a heading
            while let Some(&&(t, field)) = mag.peek() {
                if t > row.t {
                    break;
                }
                mag.next();
                let accepted = match fusion {
                    MagFusion::Heading => {
                        let z = MagHeading::heading_of(&f.state().attitude, &field, flight.settings.declination);
                        let report = f.update(&heading, &Angle(z))?;
                        run.mag_check.record(&report)?;
                        report.accepted
                    }
                    MagFusion::ThreeAxis => {
                        let report = f.update(&magnetometer, &field)?;
                        run.mag_check.record(&report)?;
                        report.accepted
                    }
                };
                if accepted {
                    run.mag_fused += 1;
                } else {
                    run.mag_rejected += 1;
                }
            }
            while let Some(&&(t, alt)) = baro.peek() {
                if t > row.t {
                    break;
                }
                baro.next();
                let report = f.update(&baro_model, &(alt - baro_zero.unwrap_or(alt)))?;
                if report.accepted {
                    run.baro.0 += 1;
                } else {
                    run.baro.1 += 1;
                }
            }
            if row.t >= next_aiding {
                next_aiding += AIDING_INTERVAL;
                let std = if at_rest { FAKE_POSITION_AT_REST } else { FAKE_POSITION_MOVING };
                f.update(&FakePosition { std }, &last_known)?;
                run.aiding.2 += 1;
                if at_rest {
                    f.update(&ZeroVelocity { std: ZERO_VELOCITY_STD }, &Vector3::zeros())?;
                    run.aiding.0 += 1;
                    if rate_time > 0.5 * AIDING_INTERVAL {
                        f.update(&ZeroRotation::px4(), &(rate_sum / rate_time))?;
                        run.aiding.1 += 1;
                    }
                    (rate_sum, rate_time) = (Vector3::zeros(), 0.0);
                }
            }
        }
        // the filter's attitude, brought forward between its steps by the
        // rows since (bias-corrected); its deviations as they are
        let attitude = match down.samples() {
            0 => f.state().attitude,
            _ => {
                let (pending, dt) = down.combined();
                f.state().attitude * exp_rotation(&(pending.delta_angle - f.state().gyro_bias * dt))
            }
        };
        let p = f.covariance();
        let a = NavState::<f64>::ATTITUDE.start;
        run.track.push((row.t, attitude));
        run.sigma.push([p[(a, a)].sqrt(), p[(a + 1, a + 1)].sqrt(), p[(a + 2, a + 2)].sqrt()]);
        run.at_rest.push(at_rest);
    }
    run.biases = (f.state().gyro_bias, f.state().accel_bias);
    Ok(run)
}

/// The reference fixed-gain complementary filter: the gyro integrated, the
/// tilt pulled towards the accelerometer's gravity direction with gain
/// `tilt_gain` (1/s), the heading towards the magnetometer's (levelled by
/// the filter's roll and pitch) with `heading_gain` (1/s). No bias
/// estimate: a constant gyro bias `b` leaves a steady error `b / gain`.
#[derive(Clone, Debug)]
pub struct Complementary {
    /// Body to NED.
    pub attitude: UnitQuaternion<f64>,
    /// Tilt gain, 1/s.
    pub tilt_gain: f64,
    /// Heading gain, 1/s.
    pub heading_gain: f64,
    /// Magnetic declination, rad.
    pub declination: f64,
    last_mag: Option<f64>,
}

impl Complementary {
    /// A filter at `attitude` with the example's gains, in a field of
    /// declination `declination` (rad).
    pub fn new(attitude: UnitQuaternion<f64>, declination: f64) -> Self {
        Self { attitude, tilt_gain: CF_TILT_GAIN, heading_gain: CF_HEADING_GAIN, declination, last_mag: None }
    }

    /// One IMU row: integrate the rate, pull the tilt towards the
    /// accelerometer's.
    pub fn imu(&mut self, rate: &Vector3<f64>, accel: &Vector3<f64>, dt: f64) {
        self.attitude *= UnitQuaternion::from_scaled_axis(rate * dt);
        // the measured and predicted "up" in the body (specific force at rest)
        let (measured, predicted) = (-accel, self.attitude.inverse_transform_vector(&Vector3::z()));
        if let (Some(m), Some(p)) = (measured.try_normalize(1e-9), (-predicted).try_normalize(1e-9)) {
            // q Exp(δθ) turns p to p + δθ × ... : δθ along m × p moves p onto m
            let correction = m.cross(&p) * (self.tilt_gain * dt);
            self.attitude *= UnitQuaternion::from_scaled_axis(-correction);
        }
    }

    /// One magnetometer sample at `t`: pull the yaw towards its heading.
    pub fn mag(&mut self, t: f64, field: &Vector3<f64>) {
        let dt = self.last_mag.map_or(0.0, |l| (t - l).clamp(0.0, 1.0));
        self.last_mag = Some(t);
        let heading = MagHeading::heading_of(&self.attitude, field, self.declination);
        let error = wrap_angle(heading - euler(&self.attitude)[2]);
        let turn = UnitQuaternion::from_scaled_axis(Vector3::z() * (error * self.heading_gain * dt));
        self.attitude = turn * self.attitude;
    }
}

/// Runs the complementary filter from `start`; `(t, attitude)` per IMU row.
pub fn complementary(flight: &Flight, start: &Start) -> Vec<(f64, UnitQuaternion<f64>)> {
    let mut cf = Complementary::new(start.attitude, flight.settings.declination);
    let mut mag = flight.mag.iter().skip_while(|m| m.0 <= start.t).peekable();
    let mut track = Vec::with_capacity(flight.imu.len() - start.index);
    for (row, hold) in steps(flight, start) {
        if let Some((_, dt)) = hold {
            cf.imu(&row.rate, &row.accel, dt);
        }
        cf.imu(&row.rate, &row.accel, row.gyro_dt);
        while let Some(&&(t, field)) = mag.peek() {
            if t > row.t {
                break;
            }
            mag.next();
            cf.mag(t, &field);
        }
        track.push((row.t, cf.attitude));
    }
    track
}

// -------------------------------------------------------------- the comparison

/// PX4's attitude at `t`, interpolated by slerp between the two samples
/// around it (the shorter way round: `q` and `-q` are one rotation); `None`
/// outside PX4's log.
pub fn px4_at(px4: &[(f64, UnitQuaternion<f64>)], t: f64) -> Option<UnitQuaternion<f64>> {
    let k = px4.partition_point(|s| s.0 <= t);
    if k == 0 || k >= px4.len() {
        return (k > 0 && (px4[k - 1].0 - t).abs() < 1e-9).then(|| px4[k - 1].1);
    }
    let ((t0, a), (t1, b)) = (px4[k - 1], px4[k]);
    let s = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
    let b = if a.coords.dot(&b.coords) < 0.0 { UnitQuaternion::new_unchecked(-b.into_inner()) } else { b };
    Some(a.try_slerp(&b, s, 1e-12).unwrap_or_else(|| a.nlerp(&b, s)))
}

/// How late PX4 stamps its attitude: the lag (s, 0 to 50 ms by 1 ms) at
/// which the body rates `vehicle_attitude` publishes with each attitude,
/// interpolated to `t + lag`, best match the gyro's `sensor_combined` rates
/// at `t` (least squares over the rows turning faster than 0.3 rad/s). It
/// uses the rates only, never the attitudes compared. `None` without rates
/// or with fewer than 50 such rows.
pub fn publication_lag(flight: &Flight) -> Option<f64> {
    let rates = &flight.px4_rates;
    if rates.len() < 2 {
        return None;
    }
    let at = |t: f64| -> Option<Vector3<f64>> {
        let k = rates.partition_point(|s| s.0 <= t);
        if k == 0 || k >= rates.len() {
            return None;
        }
        let ((t0, a), (t1, b)) = (rates[k - 1], rates[k]);
        let s = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
        Some(a * (1.0 - s) + b * s)
    };
    let turning: Vec<&ImuRow> = flight.imu.iter().filter(|r| r.rate.norm() > 0.3).collect();
    if turning.len() < 50 {
        return None;
    }
    let cost = |lag: f64| -> f64 {
        let (sum, n) = turning
            .iter()
            .filter_map(|r| at(r.t + lag).map(|p| (p - r.rate).norm_squared()))
            .fold((0.0, 0usize), |(s, n), e| (s + e, n + 1));
        if n < 50 { f64::INFINITY } else { sum / n as f64 }
    };
    (0..=50).map(|ms| ms as f64 * 1e-3).map(|lag| (lag, cost(lag))).min_by(|a, b| a.1.total_cmp(&b.1)).map(|b| b.0)
}

/// One filter against PX4: per compared time `(t, [roll, pitch, yaw]
/// difference)` in degrees, each wrapped to (-180, 180], and the RMS of
/// each.
pub struct Comparison {
    /// `(t, ours - PX4 per axis, deg)`.
    pub difference: Vec<(f64, [f64; 3])>,
    /// RMS of each axis, deg.
    pub rms: [f64; 3],
}

/// Compares `track` with PX4's attitude interpolated to its times plus
/// `lag` (s; 0 takes the two logs' stamps as they are).
pub fn compare(track: &[(f64, UnitQuaternion<f64>)], px4: &[(f64, UnitQuaternion<f64>)], lag: f64) -> Comparison {
    let difference: Vec<(f64, [f64; 3])> = track
        .iter()
        .filter_map(|(t, q)| {
            let r = px4_at(px4, *t + lag)?;
            let (a, b) = (euler(q), euler(&r));
            Some((*t, [0, 1, 2].map(|i| wrap_angle(a[i] - b[i]).to_degrees())))
        })
        .collect();
    let rms = [0, 1, 2].map(|i| rms(difference.iter().map(|d| d.1[i])));
    Comparison { difference, rms }
}

/// Everything the run found: the test checks it, the example prints it.
pub struct Outcome {
    /// The log.
    pub flight: Flight,
    /// The shared start.
    pub start: Start,
    /// The error-state filter's run.
    pub ours: ErrorStateRun,
    /// The complementary filter's track.
    pub cf: Vec<(f64, UnitQuaternion<f64>)>,
    /// Ours against PX4.
    pub ours_vs_px4: Comparison,
    /// Ours with the filter at every IMU row instead of the log's period,
    /// against PX4.
    pub every_row: Comparison,
    /// The complementary filter against PX4.
    pub cf_vs_px4: Comparison,
    /// The heading innovation check's summary (`None` with too few updates).
    pub heading_summary: Option<InnovationSummary>,
    /// PX4's publication lag ([`publication_lag`]) and both filters against
    /// PX4 with it taken out, when it could be estimated.
    pub lagged: Option<(f64, Comparison, Comparison)>,
    /// The same filter with the three-axis magnetometer, its comparison and
    /// innovation check, when asked for.
    pub three_axis: Option<(ErrorStateRun, Comparison, Option<InnovationSummary>)>,
}

/// Reads the flight in `dir` (a folder of CSVs, or a ULog file) and runs both filters against PX4; with
/// `three_axis` also the error-state filter fusing all three magnetometer
/// axes.
pub fn evaluate(dir: &Path, three_axis: bool) -> Result<Outcome, Box<dyn Error>> {
    let flight = if dir.is_file() { Flight::load_ulog(dir)? } else { Flight::load(dir)? };
    evaluate_flight(flight, three_axis)
}

/// [`evaluate`] on a flight already read (a part of one, say).
pub fn evaluate_flight(flight: Flight, three_axis: bool) -> Result<Outcome, Box<dyn Error>> {
    if flight.mag.is_empty() {
        return Err(Box::new(DataError::TooShort { what: "no magnetometer samples" }));
    }
    let start = Start::from_still(&flight)?;
    let period = flight.settings.filter_period;
    let ours = error_state(&flight, &start, MagFusion::Heading, period)?;
    let every_row = compare(&error_state(&flight, &start, MagFusion::Heading, 0.0)?.track, &flight.px4, 0.0);
    let three_axis = if three_axis {
        let run = error_state(&flight, &start, MagFusion::ThreeAxis, period)?;
        let vs = compare(&run.track, &flight.px4, 0.0);
        let summary = run.mag_check.summary(LAGS, PROBABILITY).ok();
        Some((run, vs, summary))
    } else {
        None
    };
    let cf = complementary(&flight, &start);
    let ours_vs_px4 = compare(&ours.track, &flight.px4, 0.0);
    let cf_vs_px4 = compare(&cf, &flight.px4, 0.0);
    let lagged = publication_lag(&flight)
        .map(|lag| (lag, compare(&ours.track, &flight.px4, lag), compare(&cf, &flight.px4, lag)));
    let heading_summary = ours.mag_check.summary(LAGS, PROBABILITY).ok();
    Ok(Outcome { flight, start, ours, cf, ours_vs_px4, every_row, cf_vs_px4, heading_summary, lagged, three_axis })
}

// ------------------------------------------------------------------ the report

/// Runs the example on [`DEFAULT_DIR`]. The quick form (the tour's) is the
/// whole flight: it takes a fraction of a second.
pub fn run(_quick: bool) -> Result<Report, Box<dyn Error>> {
    run_on(Path::new(DEFAULT_DIR))
}

fn deg3(v: &[f64; 3]) -> [String; 3] {
    v.map(|x| format!("{x:.3}"))
}

/// Runs the example on the flight in `dir`: table, notes and plots.
pub fn run_on(dir: &Path) -> Result<Report, Box<dyn Error>> {
    let o = evaluate(dir, true)?;
    let mut out = Report::new("px4_flight");
    let f = &o.flight;
    out.line(format!(
        "px4_flight {}: {} IMU rows over {:.1} s, {} magnetometer samples ({} repeats skipped), {}, {} PX4 attitudes",
        dir.display(),
        f.imu.len(),
        f.duration(),
        f.mag.len(),
        f.mag_repeats,
        if f.baro.is_empty() {
            "no baro (every baro time stamp invalid)".to_string()
        } else {
            format!("{} baro samples", f.baro.len())
        },
        f.px4.len()
    ));
    let (roll, pitch, yaw) = o.start.attitude.euler_angles();
    out.line(format!(
        "declination {:.2} deg ({}), filter period {:.1} ms ({}; IMU rows {:.1} ms apart)",
        f.settings.declination.to_degrees(),
        f.settings.source[0],
        f.settings.filter_period * 1e3,
        f.settings.source[1],
        f.imu.get(o.start.index).map_or(f64::NAN, |r| r.gyro_dt * 1e3),
    ));
    out.line(format!(
        "start at {:.2} s from the first {START_SECONDS} s ({}): roll {:.2}, pitch {:.2}, yaw {:.2} deg from levelling and magnetic heading",
        o.start.t,
        if o.start.still { "still by PX4's at-rest test" } else { "NOT still: PX4's initial deviations used" },
        roll.to_degrees(),
        pitch.to_degrees(),
        yaw.to_degrees()
    ));
    if let Some(n) = &o.start.noise {
        let root = n.dt.sqrt();
        out.line(format!(
            "still-window noise (NoiseEstimate): gyro {:.1e} rad/s per sample (worst axis 95 % {:.1e}..{:.1e}; {:.1e} rad/s/sqrt(Hz)), accel {:.1e} m/s^2 ({:.1e} m/s^2/sqrt(Hz)), heading {:.2} deg ({:.2}..{:.2}); PX4's, as EKF2 applies them at this rate: {:.1e} and {:.1e} /sqrt(Hz), heading 17.2 deg",
            n.gyro.0.max(),
            n.gyro.1.0,
            n.gyro.1.1,
            n.gyro.0.max() * root,
            n.accel.max(),
            n.accel.max() * root,
            n.heading.0.to_degrees(),
            n.heading.1.0.to_degrees(),
            n.heading.1.1.to_degrees(),
            o.ours.process.gyro_noise,
            o.ours.process.accel_noise,
        ));
    }
    out.line(String::new());
    let mut t = Table::new(&["method vs PX4 EKF2", "roll RMS deg", "pitch RMS deg", "yaw RMS deg", "target"]);
    let ours = &o.ours_vs_px4.rms;
    let cf = &o.cf_vs_px4.rms;
    let meets = ours[0] <= 0.2 && ours[1] <= 0.2 && ours[2] <= 1.5 && (0..3).all(|i| ours[i] < cf[i]);
    t.row(
        ["error-state (Eskf, NavState, Strapdown)".to_string()]
            .into_iter()
            .chain(deg3(ours))
            .chain([format!("0.2 / 0.2 / 1.5 and below the CF: {}", if meets { "met" } else { "NOT met" })]),
    );
    t.row(
        ["error-state, filter at every IMU row".to_string()]
            .into_iter()
            .chain(deg3(&o.every_row.rms))
            .chain(["the same within noise".to_string()]),
    );
    t.row(
        [format!("complementary (tilt {CF_TILT_GAIN}/s, heading {CF_HEADING_GAIN}/s)")]
            .into_iter()
            .chain(deg3(cf))
            .chain(["issue 4: 0.22 / 0.29 / 2.57".to_string()]),
    );
    out.table(&t);
    let split = |c: &Comparison, rest: bool| -> [f64; 3] {
        [0, 1, 2]
            .map(|i| rms(c.difference.iter().zip(&o.ours.at_rest).filter(|(_, r)| **r == rest).map(|(d, _)| d.1[i])))
    };
    let moving_time =
        o.ours.at_rest.iter().filter(|r| !**r).count() as f64 * o.flight.duration() / o.flight.imu.len().max(1) as f64;
    let mut t = Table::new(&["RMS deg by segment", "roll", "pitch", "yaw"]);
    for (name, c) in [("error-state", &o.ours_vs_px4), ("complementary", &o.cf_vs_px4)] {
        for rest in [true, false] {
            let label = format!("{name}, {}", if rest { "at rest" } else { "moving (and 1 s after)" });
            t.row([label].into_iter().chain(deg3(&split(c, rest))));
        }
    }
    out.table(&t);
    out.line(format!(
        "moving or within 1 s of moving: {moving_time:.1} s of the flight, by PX4's at-rest test on the IMU"
    ));
    out.line(format!(
        "compared at every IMU row after the start ({} times): PX4's attitude slerped to our time stamps (both logs on the same microsecond clock); roll, pitch, yaw are ZYX Euler angles, each difference wrapped to (-180, 180] deg",
        o.ours_vs_px4.difference.len()
    ));
    match &o.lagged {
        Some((lag, ours, cf)) => {
            let mut t =
                Table::new(&["PX4 stamps moved back by its lag", "roll RMS deg", "pitch RMS deg", "yaw RMS deg"]);
            t.row(["error-state".to_string()].into_iter().chain(deg3(&ours.rms)));
            t.row(["complementary".to_string()].into_iter().chain(deg3(&cf.rms)));
            out.line(format!(
                "PX4's vehicle_attitude rates match sensor_combined's gyro best {:.0} ms after its IMU rows (least squares over the rows turning faster than 0.3 rad/s; the attitudes play no part): EKF2's stamp comes that long after the IMU sample its state belongs to (its publication time, presumably). With that lag taken out:",
                lag * 1e3
            ));
            out.table(&t);
        }
        None => out.line("no publication lag estimated (no body rates in vehicle_attitude, or too little turning)"),
    }
    let r = &o.ours;
    out.line(format!(
        "error-state: {} heading updates fused, {} rejected by the 3-sigma gate; {} zero-velocity, {} zero-rotation, {} fake-position updates; {} logging gaps bridged (longest {:.0} ms); baro {} fused / {} rejected",
        r.mag_fused,
        r.mag_rejected,
        r.aiding.0,
        r.aiding.1,
        r.aiding.2,
        r.gaps.0,
        r.gaps.1 * 1e3,
        r.baro.0,
        r.baro.1
    ));
    out.line(format!(
        "final gyro bias {:.2e} {:.2e} {:.2e} rad/s, accel bias {:.3} {:.3} {:.3} m/s^2",
        r.biases.0.x, r.biases.0.y, r.biases.0.z, r.biases.1.x, r.biases.1.y, r.biases.1.z
    ));
    match &o.heading_summary {
        Some(s) => out.line(format!(
            "magnetic heading innovation check (InnovationCheck, {} updates): average NIS {:.3} (95 % band {:.3}..{:.3}), lag-1 autocorrelation {:+.3} (band +-{:.3}), mean {:+.3} sigma (band +-{:.3}): {}",
            s.samples,
            s.average_nis,
            s.nis_band.0,
            s.nis_band.1,
            s.autocorrelation[0],
            s.correlation_band,
            s.mean[0],
            s.mean_band[0],
            s.verdict
        )),
        None => out.line("magnetic heading innovation check: too few updates"),
    }
    if let Some((run3, vs3, summary3)) = &o.three_axis {
        out.line(format!(
        "for comparison, the three-axis magnetometer (EKF2_MAG_NOISE 0.05 gauss, field and bias frozen as measured at the start): RMS {} / {} / {} deg, {} fused, {} rejected{}",
        deg3(&vs3.rms)[0],
        deg3(&vs3.rms)[1],
        deg3(&vs3.rms)[2],
        run3.mag_fused,
        run3.mag_rejected,
        summary3.as_ref().map_or(String::new(), |s| format!(
            "; innovation check: average NIS {:.3} (band {:.3}..{:.3}), lag-1 autocorrelation {:+.3}, largest component mean {:+.3} sigma: {}",
            s.average_nis,
            s.nis_band.0,
            s.nis_band.1,
            s.autocorrelation[0],
            s.mean.iter().copied().fold(0.0, |a: f64, m| if m.abs() > a.abs() { m } else { a }),
            s.verdict
        ))
    ));
    }
    out.headline = format!(
        "RMS vs PX4 EKF2 roll/pitch/yaw: error-state {:.2} / {:.2} / {:.2} deg, complementary {:.2} / {:.2} / {:.2}",
        ours[0], ours[1], ours[2], cf[0], cf[1], cf[2]
    );
    out.plots = plots(&o)?;
    Ok(out)
}

fn plots(o: &Outcome) -> Result<Vec<PathBuf>, Box<dyn Error>> {
    let names = ["roll", "pitch", "yaw"];
    // every k-th time, some 3000 a line: the plot's resolution, a smaller file
    let k = (o.ours.track.len() / 3000).max(1);
    let series = |track: &[(f64, UnitQuaternion<f64>)], i: usize| -> Vec<(f64, f64)> {
        let k = if track.len() > 3000 { k } else { 1 };
        track.iter().step_by(k).map(|(t, q)| (*t, euler(q)[i].to_degrees())).collect()
    };
    let px4: Vec<(f64, UnitQuaternion<f64>)> = o.flight.px4.iter().filter(|(t, _)| *t >= o.start.t).copied().collect();
    let mut panels = Vec::new();
    for (i, name) in names.iter().enumerate() {
        panels.push(
            Plot::new(&format!("{name}: PX4 EKF2, error-state, complementary"))
                .x_label("time (s)")
                .y_label("deg")
                .line("PX4 EKF2", BLACK, series(&px4, i))
                .line("complementary", ORANGE, series(&o.cf, i))
                .line("error-state", BLUE, series(&o.ours.track, i)),
        );
    }
    let attitude = svg::save_panels("px4_flight_attitude", panels)?;
    let mut panels = Vec::new();
    for (i, name) in names.iter().enumerate() {
        let sigma: Vec<(f64, f64)> =
            o.ours.track.iter().zip(&o.ours.sigma).step_by(k).map(|((t, _), s)| (*t, s[i].to_degrees())).collect();
        panels.push(
            Plot::new(&format!("{name} minus PX4 EKF2 (zoom to ±3 deg)"))
                .x_label("time (s)")
                .y_label("deg")
                .y_range(-3.0, 3.0)
                .sigma_band(
                    "error-state ±2σ (attitude error, body axis)",
                    GRAY,
                    2.0,
                    sigma.into_iter().map(|(t, s)| (t, 0.0, s)),
                )
                .line("complementary", ORANGE, o.cf_vs_px4.difference.iter().step_by(k).map(|(t, d)| (*t, d[i])))
                .line("error-state", BLUE, o.ours_vs_px4.difference.iter().step_by(k).map(|(t, d)| (*t, d[i]))),
        );
    }
    let difference = svg::save_panels("px4_flight_difference", panels)?;
    Ok(vec![attitude, difference])
}
