//! Configuration files: robot_localization's parameters, in TOML.
//!
//! A file has one table per node, named as robot_localization's launch
//! files name them (`[ekf_se_odom]`, `[ekf_se_map]`, `[navsat_transform]`),
//! and inside it robot_localization's parameter names: `frequency`,
//! `two_d_mode`, `odom0 = "odometry/wheel"`, `odom0_config = [15 booleans]`,
//! `process_noise_covariance = [15 diagonal or 225 full]`, … A table is a
//! filter unless its `type` says `"navsat_transform"` or its name starts
//! with `navsat` (`type = "ekf"` or `"ukf"` chooses the back-end, `"ekf"` by
//! default; `"eskf"`, estim's, for consider states).
//!
//! Every key is checked: an unknown key (a typo), a value of the wrong type
//! or size, or a sensor whose numbers skip one (robot_localization reads
//! `odom0`, `odom1`, … and stops at the first gap) is a
//! [`FusionError::Config`] naming the key and its line. Parameters
//! robot_localization has that concern ROS itself (tf, diagnostics, debug
//! files, `nodelay`) are accepted and have no effect; those that would
//! change the estimate and are not implemented (`use_control = true`,
//! `pose_use_child_frame = true`) are refused, not ignored.
//!
//! What estim adds, for data without ROS's tf tree and message covariances:
//! `<sensor>_mount_rpy` (the sensor frame's roll, pitch, yaw in
//! `base_link`), `<sensor>_beacons = [[id, x, y, z], …]`, `_range_scale` and
//! `_range_offset` (its calibration) for a range sensor,
//! `<sensor>_covariance` (the diagonal a data reader gives messages that
//! carry none), and for the navsat transform the topics it reads (`gps`,
//! `imu`, `odometry`: the filter whose output it uses) and writes
//! (`output`), and `antenna_offset` (the GPS antenna in `base_link`).

use super::FusionError;
use super::localizer::{LocalizerConfig, SensorConfig, SensorKind};
use super::motion::Matrix15;
use super::navsat::NavsatConfig;
use nalgebra::{UnitQuaternion, Vector3};
use std::collections::BTreeMap;
use std::path::Path;
use toml::{Spanned, Value};

/// A table's entries with their positions.
type Section = BTreeMap<String, Spanned<Value>>;
/// A file's tables.
type Doc = BTreeMap<String, Spanned<Section>>;

/// Which back-end a filter table asks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FilterType {
    /// robot_localization's `ekf_localization_node`.
    Ekf,
    /// robot_localization's `ukf_localization_node`.
    Ukf,
    /// The error-state filter (estim's): the EKF with the reset after each
    /// update, and consider states (`consider_config`).
    Eskf,
}

/// A filter table: its parameters and back-end.
#[derive(Clone, Debug, PartialEq)]
pub struct FilterSection {
    /// The parameters.
    pub config: LocalizerConfig,
    /// The back-end.
    pub filter_type: FilterType,
    /// The UKF's sigma points, `(alpha, beta, kappa)` of Van der Merwe's
    /// scaled set (robot_localization's `alpha`, `beta`, `kappa`; defaults
    /// 0.001, 2, 0).
    pub sigma_points: (f64, f64, f64),
}

/// A configuration file, read.
#[derive(Clone, Debug, PartialEq)]
pub struct FusionConfig {
    /// The filter instances, in file order.
    pub filters: Vec<FilterSection>,
    /// The navsat transform, if the file has one.
    pub navsat: Option<NavsatConfig>,
}

/// Keys robot_localization's nodes take that concern ROS (frames, tf,
/// diagnostics, debugging): accepted, no effect.
const ROS_ONLY: &[&str] = &[
    "transform_time_offset",
    "transform_timeout",
    "print_diagnostics",
    "debug",
    "debug_out_file",
    "permit_corrected_publication",
    "publish_acceleration",
    "publish_tf",
    "base_link_frame",
    "base_link_frame_output",
    "tf_prefix",
    "silent_tf_failure",
    "reset_on_time_jump",
    "disabled_at_startup",
    "predict_to_current_time",
    "stamped_control",
    "control_timeout",
    "control_config",
    "acceleration_limits",
    "deceleration_limits",
    "acceleration_gains",
    "deceleration_gains",
    "invert_tf",
];

/// The line (from 1) of byte offset `at` in `text`.
fn line_of(text: &str, at: usize) -> usize {
    text[..at.min(text.len())].bytes().filter(|&b| b == b'\n').count() + 1
}

/// Reads a table's values with their lines, so each error names both.
struct Table<'a> {
    name: String,
    text: &'a str,
    entries: BTreeMap<String, Spanned<Value>>,
    used: Vec<String>,
}

impl<'a> Table<'a> {
    fn line(&self, key: &str) -> Option<usize> {
        self.entries.get(key).map(|v| line_of(self.text, v.span().start))
    }

    fn error(&self, key: &str, message: impl Into<String>) -> FusionError {
        FusionError::Config { key: format!("{}.{key}", self.name), line: self.line(key), message: message.into() }
    }

    fn get(&mut self, key: &str) -> Option<Value> {
        let v = self.entries.get(key).map(|v| v.get_ref().clone());
        if v.is_some() {
            self.used.push(key.to_string());
        }
        v
    }

    fn number(&mut self, key: &str) -> Result<Option<f64>, FusionError> {
        match self.get(key) {
            None => Ok(None),
            Some(Value::Float(f)) if f.is_nan() => Err(self.error(key, "expected a number, found nan")),
            Some(Value::Float(f)) => Ok(Some(f)),
            Some(Value::Integer(i)) => Ok(Some(i as f64)),
            Some(v) => Err(self.error(key, format!("expected a number, found {}", v.type_str()))),
        }
    }

    /// A number that must be finite.
    fn finite(&mut self, key: &str) -> Result<Option<f64>, FusionError> {
        match self.number(key)? {
            Some(v) if !v.is_finite() => Err(self.error(key, format!("{v} is not finite"))),
            v => Ok(v),
        }
    }

    /// Numbers that must be finite, `N` of them.
    fn finite_fixed<const N: usize>(&mut self, key: &str) -> Result<Option<[f64; N]>, FusionError> {
        match self.fixed::<N>(key)? {
            Some(v) if v.iter().any(|x| !x.is_finite()) => Err(self.error(key, "every entry must be finite")),
            v => Ok(v),
        }
    }

    fn boolean(&mut self, key: &str) -> Result<Option<bool>, FusionError> {
        match self.get(key) {
            None => Ok(None),
            Some(Value::Boolean(b)) => Ok(Some(b)),
            Some(v) => Err(self.error(key, format!("expected true or false, found {}", v.type_str()))),
        }
    }

    fn string(&mut self, key: &str) -> Result<Option<String>, FusionError> {
        match self.get(key) {
            None => Ok(None),
            Some(Value::String(s)) => Ok(Some(s)),
            Some(v) => Err(self.error(key, format!("expected a string, found {}", v.type_str()))),
        }
    }

    fn numbers(&mut self, key: &str) -> Result<Option<Vec<f64>>, FusionError> {
        let Some(v) = self.get(key) else { return Ok(None) };
        let Value::Array(a) = v else {
            return Err(self.error(key, format!("expected an array of numbers, found {}", v.type_str())));
        };
        a.iter()
            .enumerate()
            .map(|(i, v)| match v {
                Value::Float(f) => Ok(*f),
                Value::Integer(n) => Ok(*n as f64),
                v => Err(self.error(key, format!("entry {i}: expected a number, found {}", v.type_str()))),
            })
            .collect::<Result<Vec<_>, _>>()
            .map(Some)
    }

    fn fixed<const N: usize>(&mut self, key: &str) -> Result<Option<[f64; N]>, FusionError> {
        match self.numbers(key)? {
            None => Ok(None),
            Some(v) => {
                let n = v.len();
                v.try_into().map(Some).map_err(|_| self.error(key, format!("expected {N} numbers, found {n}")))
            }
        }
    }

    fn booleans15(&mut self, key: &str) -> Result<Option<[bool; 15]>, FusionError> {
        let Some(v) = self.get(key) else { return Ok(None) };
        let Value::Array(a) = v else {
            return Err(self.error(key, format!("expected 15 booleans, found {}", v.type_str())));
        };
        if a.len() != 15 {
            return Err(self.error(
                key,
                format!(
                    "expected 15 booleans (x y z roll pitch yaw vx vy vz vroll vpitch vyaw ax ay az), found {}",
                    a.len()
                ),
            ));
        }
        let mut out = [false; 15];
        for (i, v) in a.iter().enumerate() {
            out[i] = v
                .as_bool()
                .ok_or_else(|| self.error(key, format!("entry {i}: expected a boolean, found {}", v.type_str())))?;
        }
        Ok(Some(out))
    }

    /// A covariance: 15 numbers (the diagonal) or 225 (row by row),
    /// symmetric, with a non-negative diagonal.
    fn matrix15(&mut self, key: &str) -> Result<Option<Matrix15>, FusionError> {
        let Some(v) = self.numbers(key)? else { return Ok(None) };
        let m = match v.len() {
            15 => Matrix15::from_diagonal(&nalgebra::SVector::<f64, 15>::from_column_slice(&v)),
            225 => Matrix15::from_row_slice(&v),
            n => {
                return Err(
                    self.error(key, format!("expected 15 numbers (a diagonal) or 225 (the full matrix), found {n}"))
                );
            }
        };
        estim_core::check_covariance("", &m, true).map_err(|e| self.error(key, e.to_string()))?;
        Ok(Some(m))
    }

    /// Every key not read is an error (a typo would otherwise be silently
    /// ignored).
    fn finish(&mut self) -> Result<(), FusionError> {
        let nodelay: Vec<String> = self.entries.keys().filter(|k| k.ends_with("_nodelay")).cloned().collect();
        for key in nodelay {
            self.boolean(&key)?;
        }
        for key in self.entries.keys() {
            if !self.used.iter().any(|u| u == key) && !ROS_ONLY.contains(&key.as_str()) && !key.ends_with("_nodelay") {
                return Err(self.error(key, "unknown parameter"));
            }
        }
        Ok(())
    }
}

impl FusionConfig {
    /// Reads a configuration file.
    ///
    /// # Errors
    ///
    /// [`FusionError::Io`] when it cannot be read, otherwise as
    /// [`FusionConfig::parse`].
    pub fn read(path: &Path) -> Result<Self, FusionError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| FusionError::Io { path: path.display().to_string(), source })?;
        Self::parse(&text)
    }

    /// Reads a configuration from its text.
    ///
    /// # Errors
    ///
    /// [`FusionError::Config`] naming the key and line of the first thing
    /// wrong: TOML syntax, an unknown key, a value of the wrong type or size,
    /// a covariance that is not one, a sensor number that skips, a value out
    /// of range, or a feature not implemented.
    pub fn parse(text: &str) -> Result<Self, FusionError> {
        let doc: Doc = toml::from_str(text).map_err(|e| FusionError::Config {
            key: String::new(),
            line: e.span().map(|s| line_of(text, s.start)),
            message: e.message().to_string(),
        })?;
        // file order, not the map's
        let mut sections: Vec<(String, Spanned<Section>)> = doc.into_iter().collect();
        sections.sort_by_key(|(_, v)| v.span().start);
        let mut filters = Vec::new();
        let mut navsat = None;
        for (name, body) in sections {
            let line = line_of(text, body.span().start);
            let mut t = Table { name: name.clone(), text, entries: body.into_inner(), used: Vec::new() };
            let kind = t.string("type")?;
            let kind = kind.as_deref().unwrap_or(if name.starts_with("navsat") { "navsat_transform" } else { "ekf" });
            match kind {
                "ekf" | "ukf" | "eskf" => {
                    let filter_type = match kind {
                        "ekf" => FilterType::Ekf,
                        "ukf" => FilterType::Ukf,
                        _ => FilterType::Eskf,
                    };
                    let mut sigma_points = (0.001, 2.0, 0.0);
                    if filter_type == FilterType::Ukf {
                        sigma_points.0 = t.finite("alpha")?.unwrap_or(sigma_points.0);
                        sigma_points.1 = t.finite("beta")?.unwrap_or(sigma_points.1);
                        sigma_points.2 = t.finite("kappa")?.unwrap_or(sigma_points.2);
                        if sigma_points.0 <= 0.0 {
                            return Err(t.error("alpha", "the sigma points' spread must be positive"));
                        }
                        // λ + n = α² (n + κ) must be positive for 15 states
                        if sigma_points.2 <= -15.0 {
                            return Err(t.error("kappa", "n + kappa must be positive (n = 15)"));
                        }
                    }
                    let config = filter(&mut t)?;
                    if config.consider.iter().any(|&c| c) && filter_type != FilterType::Eskf {
                        return Err(t.error("consider_config", "consider states need `type = \"eskf\"`"));
                    }
                    filters.push(FilterSection { config, filter_type, sigma_points });
                }
                "navsat_transform" => {
                    if navsat.is_some() {
                        return Err(FusionError::Config {
                            key: name,
                            line: Some(line),
                            message: "a second navsat transform".into(),
                        });
                    }
                    navsat = Some(navsat_section(&mut t)?);
                }
                other => return Err(t.error("type", format!("`{other}` is not ekf, ukf, eskf or navsat_transform"))),
            }
            t.finish()?;
        }
        Ok(Self { filters, navsat })
    }
}

fn positive(t: &Table, key: &str, v: f64) -> Result<f64, FusionError> {
    if v > 0.0 && v.is_finite() { Ok(v) } else { Err(t.error(key, format!("{v} is not positive and finite"))) }
}

fn filter(t: &mut Table) -> Result<LocalizerConfig, FusionError> {
    let mut c = LocalizerConfig::new(&t.name);
    if let Some(f) = t.number("frequency")? {
        c.frequency = positive(t, "frequency", f)?;
    }
    c.sensor_timeout = 1.0 / c.frequency;
    if let Some(s) = t.number("sensor_timeout")? {
        c.sensor_timeout = positive(t, "sensor_timeout", s)?;
    }
    if let Some(b) = t.boolean("two_d_mode")? {
        c.two_d_mode = b;
    }
    // world_frame names one of the other two (ROS's defaults map and odom);
    // kept as "map" or "odom"
    let map_frame = t.string("map_frame")?.unwrap_or_else(|| "map".into());
    let odom_frame = t.string("odom_frame")?.unwrap_or_else(|| "odom".into());
    if let Some(w) = t.string("world_frame")? {
        c.world_frame = if w == map_frame {
            "map".into()
        } else if w == odom_frame {
            "odom".into()
        } else {
            return Err(t.error(
                "world_frame",
                format!("`{w}` is neither map_frame (`{map_frame}`) nor odom_frame (`{odom_frame}`)"),
            ));
        };
    }
    if let Some(q) = t.matrix15("process_noise_covariance")? {
        c.process_noise_covariance = q;
    }
    if let Some(b) = t.boolean("dynamic_process_noise_covariance")? {
        c.dynamic_process_noise_covariance = b;
    }
    if let Some(p) = t.matrix15("initial_estimate_covariance")? {
        c.initial_estimate_covariance = p;
    }
    if let Some(s) = t.finite_fixed::<15>("initial_state")? {
        c.initial_state = s;
    }
    if let Some(b) = t.boolean("smooth_lagged_data")? {
        c.smooth_lagged_data = b;
    }
    if let Some(h) = t.finite("history_length")? {
        // robot_localization takes the absolute value of a negative one
        c.history_length = h.abs();
    }
    if let Some(g) = t.number("gravitational_acceleration")? {
        c.gravitational_acceleration = positive(t, "gravitational_acceleration", g)?;
    }
    if let Some(consider) = t.booleans15("consider_config")? {
        c.consider = consider;
    }
    if t.boolean("use_control")? == Some(true) {
        return Err(t.error("use_control", "control input (cmd_vel) is not implemented: set it false"));
    }
    for kind in [SensorKind::Odometry, SensorKind::Pose, SensorKind::Twist, SensorKind::Imu, SensorKind::Range] {
        sensors(t, kind, &mut c.sensors)?;
    }
    c.sensors.sort_by_key(|s| t.line(&s.name));
    Ok(c)
}

/// The sensors `<prefix>0`, `<prefix>1`, … of one kind.
fn sensors(t: &mut Table, kind: SensorKind, out: &mut Vec<SensorConfig>) -> Result<(), FusionError> {
    let prefix = kind.prefix();
    let numbered: Vec<usize> = t
        .entries
        .keys()
        .filter_map(|k| k.strip_prefix(prefix))
        .filter_map(|rest| rest.split('_').next().and_then(|n| n.parse::<u64>().ok()))
        .map(|n| n.min(u64::from(u16::MAX)) as usize)
        .collect();
    let count = numbered.iter().max().map_or(0, |m| m + 1);
    for n in 0..count {
        let name = format!("{prefix}{n}");
        let Some(topic) = t.string(&name)? else {
            // the error goes on the first key of this sensor or a later one
            let number = |k: &str| {
                k.strip_prefix(prefix).and_then(|r| r.split('_').next()).and_then(|n| n.parse::<usize>().ok())
            };
            let key = t
                .entries
                .iter()
                .filter(|(k, _)| number(k).is_some_and(|m| m >= n))
                .min_by_key(|(_, v)| v.span().start)
                .map(|(k, _)| k.clone())
                .unwrap_or(name.clone());
            return Err(
                t.error(&key, format!("`{name}` (its topic) is missing: sensors are numbered from 0 without gaps"))
            );
        };
        let mut s = SensorConfig::new(&name, kind, &topic);
        let key = |k: &str| format!("{name}_{k}");
        if let Some(c) = t.booleans15(&key("config"))? {
            s.config = c;
        }
        if let Some(b) = t.boolean(&key("differential"))? {
            s.differential = b;
        }
        if let Some(b) = t.boolean(&key("relative"))? {
            s.relative = b;
        }
        if s.differential && s.relative {
            // robot_localization logs this and lets differential win
            return Err(t.error(&key("relative"), "a sensor cannot be both differential and relative"));
        }
        if let Some(q) = t.number(&key("queue_size"))? {
            if !(q >= 1.0 && q.fract() == 0.0) {
                return Err(t.error(&key("queue_size"), format!("{q} is not a whole number of at least 1")));
            }
            s.queue_size = q as usize;
        }
        // pose and twist topics name theirs `<sensor>_rejection_threshold`
        let thresholds: &[(&str, usize)] = match kind {
            SensorKind::Pose | SensorKind::Range => &[("rejection_threshold", 0)],
            SensorKind::Twist => &[("rejection_threshold", 1)],
            SensorKind::Odometry => &[("pose_rejection_threshold", 0), ("twist_rejection_threshold", 1)],
            SensorKind::Imu => &[
                ("pose_rejection_threshold", 0),
                ("twist_rejection_threshold", 1),
                ("linear_acceleration_rejection_threshold", 2),
            ],
        };
        for (k, slot) in thresholds {
            if let Some(v) = t.number(&key(k))? {
                if v.is_nan() || v <= 0.0 {
                    return Err(t.error(&key(k), format!("{v} is not a positive number of sigmas")));
                }
                match slot {
                    0 => s.pose_rejection_threshold = v,
                    1 => s.twist_rejection_threshold = v,
                    _ => s.linear_acceleration_rejection_threshold = v,
                }
            }
        }
        if let Some(b) = t.boolean(&key("remove_gravitational_acceleration"))? {
            if kind != SensorKind::Imu {
                return Err(t.error(&key("remove_gravitational_acceleration"), "only an IMU has it"));
            }
            s.remove_gravitational_acceleration = b;
        }
        if t.boolean(&key("pose_use_child_frame"))? == Some(true) {
            return Err(t.error(&key("pose_use_child_frame"), "not implemented: set it false"));
        }
        if let Some([r, p, y]) = t.finite_fixed::<3>(&key("mount_rpy"))? {
            s.mount = UnitQuaternion::from_euler_angles(r, p, y);
        }
        if let Some(c) = t.numbers(&key("covariance"))? {
            if c.iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
                return Err(t.error(&key("covariance"), "variances must be finite and not negative"));
            }
            s.covariance = c;
        }
        for (k, slot) in [("range_scale", 0), ("range_offset", 1)] {
            if let Some(v) = t.number(&key(k))? {
                if kind != SensorKind::Range || !v.is_finite() || (slot == 0 && v <= 0.0) {
                    return Err(t.error(&key(k), "a range sensor's calibration: a positive scale and a finite offset"));
                }
                if slot == 0 {
                    s.range_calibration.0 = v;
                } else {
                    s.range_calibration.1 = v;
                }
            }
        }
        if let Some(v) = t.get(&key("beacons")) {
            if kind != SensorKind::Range {
                return Err(t.error(&key("beacons"), "only a range sensor has beacons"));
            }
            s.beacons = beacons(t, &key("beacons"), &v)?;
        } else if kind == SensorKind::Range {
            return Err(t.error(&name, format!("a range sensor needs `{name}_beacons = [[id, x, y, z], ...]`")));
        }
        out.push(s);
    }
    Ok(())
}

fn beacons(t: &Table, key: &str, v: &Value) -> Result<Vec<(i64, Vector3<f64>)>, FusionError> {
    let bad = || t.error(key, "expected [[id, x, y, z], ...] with a whole-number id and finite coordinates");
    let Value::Array(rows) = v else { return Err(bad()) };
    let mut out: Vec<(i64, Vector3<f64>)> = Vec::new();
    for row in rows {
        let Some(a) = row.as_array() else { return Err(bad()) };
        let nums: Vec<f64> = a
            .iter()
            .map(|v| v.as_float().or(v.as_integer().map(|i| i as f64)))
            .collect::<Option<_>>()
            .ok_or_else(bad)?;
        let [id, x, y, z] = nums[..] else { return Err(bad()) };
        if id.fract() != 0.0 || id.abs() > 2f64.powi(53) || ![x, y, z].iter().all(|c| c.is_finite()) {
            return Err(bad());
        }
        if out.iter().any(|(i, _)| *i == id as i64) {
            return Err(t.error(key, format!("beacon {id} given twice")));
        }
        out.push((id as i64, Vector3::new(x, y, z)));
    }
    Ok(out)
}

fn navsat_section(t: &mut Table) -> Result<NavsatConfig, FusionError> {
    let mut c = NavsatConfig::default();
    if let Some(f) = t.number("frequency")? {
        c.frequency = positive(t, "frequency", f)?;
    }
    if let Some(d) = t.finite("delay")? {
        c.delay = d.max(0.0);
    }
    if let Some(d) = t.finite("magnetic_declination_radians")? {
        c.magnetic_declination_radians = d;
    }
    if let Some(y) = t.finite("yaw_offset")? {
        c.yaw_offset = y;
    }
    if let Some(b) = t.boolean("zero_altitude")? {
        c.zero_altitude = b;
    }
    if let Some(b) = t.boolean("use_odometry_yaw")? {
        c.use_odometry_yaw = b;
    }
    if let Some(b) = t.boolean("use_local_cartesian")? {
        c.use_local_cartesian = b;
    }
    let wait = t.boolean("wait_for_datum")?.unwrap_or(false);
    let datum = t.finite_fixed::<3>("datum")?;
    if let Some([lat, _, _]) = datum
        && lat.abs() > 90.0
    {
        return Err(t.error("datum", format!("latitude {lat} is not within ±90°")));
    }
    if wait {
        let Some([lat, lon, yaw]) = datum else {
            return Err(t.error("wait_for_datum", "wait_for_datum needs `datum = [latitude, longitude, yaw]`"));
        };
        c.datum = Some((lat, lon, yaw));
    }
    for key in [
        "broadcast_utm_transform",
        "broadcast_cartesian_transform",
        "broadcast_utm_transform_as_parent_frame",
        "broadcast_cartesian_transform_as_parent_frame",
        "publish_filtered_gps",
    ] {
        t.boolean(key)?;
    }
    if let Some(s) = t.string("gps")? {
        c.gps_topic = s;
    }
    if let Some(s) = t.string("imu")? {
        c.imu_topic = s;
    }
    if let Some(s) = t.string("odometry")? {
        c.odometry = Some(s);
    }
    if let Some(s) = t.string("output")? {
        c.output_topic = s;
    }
    if let Some([x, y, z]) = t.finite_fixed::<3>("antenna_offset")? {
        c.antenna_offset = Vector3::new(x, y, z);
    }
    Ok(c)
}
