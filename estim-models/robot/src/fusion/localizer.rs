//! One filter instance as robot_localization's `ekf_localization_node`
//! runs it: sensors declared by configuration, their messages queued,
//! reduced to readings of the 15 variables, and fused in time order.

use super::messages::{ImuMsg, Message, PoseMsg, TwistMsg, is_absent};
use super::motion::{Matrix15, Omnidirectional};
use super::reading::{Backend, Reading};
use super::state::{Body, Var, euler, from_euler};
use super::{Fusion, FusionError, RangeTo};
use estim_core::history::{Fuse, Fused, History};
use estim_core::space::log_rotation;
use estim_core::{Error, Estimator, Predict};
use nalgebra::{Isometry3, Matrix3, Matrix6, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// What kind of message a sensor sends (robot_localization's input
/// prefixes `odom`, `pose`, `twist`, `imu`; `range` is estim's).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum SensorKind {
    /// `nav_msgs/Odometry`: pose and twist.
    Odometry,
    /// A pose with covariance.
    Pose,
    /// A twist with covariance.
    Twist,
    /// An IMU: orientation, angular velocity, linear acceleration.
    Imu,
    /// Ranges to beacons at known positions.
    Range,
}

impl SensorKind {
    /// The parameter prefix (`"odom"`, `"pose"`, …).
    pub fn prefix(self) -> &'static str {
        match self {
            SensorKind::Odometry => "odom",
            SensorKind::Pose => "pose",
            SensorKind::Twist => "twist",
            SensorKind::Imu => "imu",
            SensorKind::Range => "range",
        }
    }

    fn accepts(self, m: &Message) -> bool {
        matches!(
            (self, m),
            (SensorKind::Odometry, Message::Odometry(_))
                | (SensorKind::Pose, Message::Pose(_))
                | (SensorKind::Twist, Message::Twist(_))
                | (SensorKind::Imu, Message::Imu(_))
                | (SensorKind::Range, Message::Range(_))
        )
    }
}

/// One sensor of a localizer: robot_localization's `odom0`, `odom0_config`,
/// `odom0_differential`, … parameters, plus what estim adds for data that
/// carries no covariance or frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SensorConfig {
    /// The parameter name (`"odom0"`, `"imu1"`).
    pub name: String,
    /// The kind of message.
    pub kind: SensorKind,
    /// The topic its messages come on.
    pub topic: String,
    /// Which of the 15 variables to fuse, in robot_localization's order.
    pub config: [bool; 15],
    /// Fuse the pose as the velocity between consecutive poses.
    pub differential: bool,
    /// Take poses relative to the sensor's first.
    pub relative: bool,
    /// Messages held between two filter steps (the oldest are dropped).
    pub queue_size: usize,
    /// Mahalanobis rejection threshold of the pose part, sigmas.
    pub pose_rejection_threshold: f64,
    /// Of the twist part.
    pub twist_rejection_threshold: f64,
    /// Of the linear acceleration (IMU).
    pub linear_acceleration_rejection_threshold: f64,
    /// The IMU's acceleration includes gravity (robot_localization's
    /// `remove_gravitational_acceleration`).
    pub remove_gravitational_acceleration: bool,
    /// The sensor frame's orientation in `base_link` (estim: `_mount_rpy`;
    /// robot_localization reads it from tf).
    pub mount: UnitQuaternion<f64>,
    /// Beacon positions by id, for a range sensor (estim: `_beacons`).
    pub beacons: Vec<(i64, Vector3<f64>)>,
    /// A range sensor's calibration `(scale, offset)`: it reads
    /// `scale · distance + offset` (estim: `_range_scale`, `_range_offset`;
    /// default `(1, 0)`).
    pub range_calibration: (f64, f64),
    /// The covariance (a diagonal, or full) a data reader gives messages
    /// that carry none (estim: `_covariance`); empty when they carry one.
    pub covariance: Vec<f64>,
}

impl SensorConfig {
    /// A sensor with robot_localization's defaults: nothing selected, queue
    /// 10, no thresholds, not differential or relative.
    pub fn new(name: &str, kind: SensorKind, topic: &str) -> Self {
        Self {
            name: name.to_string(),
            kind,
            topic: topic.to_string(),
            config: [false; 15],
            differential: false,
            relative: false,
            queue_size: 10,
            pose_rejection_threshold: f64::INFINITY,
            twist_rejection_threshold: f64::INFINITY,
            linear_acceleration_rejection_threshold: f64::INFINITY,
            remove_gravitational_acceleration: false,
            mount: UnitQuaternion::identity(),
            beacons: Vec::new(),
            range_calibration: (1.0, 0.0),
            covariance: Vec::new(),
        }
    }

    /// The same sensor fusing `vars`.
    pub fn fusing(mut self, vars: &[Var]) -> Self {
        for v in vars {
            self.config[v.index()] = true;
        }
        self
    }
}

/// A localizer's parameters: robot_localization's node parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LocalizerConfig {
    /// The instance's name (the configuration section).
    pub name: String,
    /// Output rate, Hz.
    pub frequency: f64,
    /// A sensor silent this long is reported timed out, seconds.
    pub sensor_timeout: f64,
    /// Planar: z, roll, pitch and their rates and az are fused as 0 with
    /// every measurement (variance 1e-6, as robot_localization does).
    pub two_d_mode: bool,
    /// The world frame: `"odom"` or `"map"`.
    pub world_frame: String,
    /// Process noise rate, per second.
    pub process_noise_covariance: Matrix15,
    /// robot_localization's `dynamic_process_noise_covariance`.
    pub dynamic_process_noise_covariance: bool,
    /// The initial covariance.
    pub initial_estimate_covariance: Matrix15,
    /// The initial state (15 values, robot_localization's order).
    pub initial_state: [f64; 15],
    /// Rewind and replay for measurements older than the present.
    pub smooth_lagged_data: bool,
    /// How far back, seconds.
    pub history_length: f64,
    /// Gravity's magnitude, m/s².
    pub gravitational_acceleration: f64,
    /// Consider states (estim: `consider_config`, 15 booleans): predicted,
    /// their uncertainty and correlations kept exact, never corrected by an
    /// update (the Schmidt-Kalman filter). An odom instance that has no
    /// position sensor makes its position one, so that it can only move as
    /// its velocity integrates: continuous by construction, where a plain
    /// filter lets every velocity update shift the position through their
    /// correlation. Needs the ESKF back-end (`type = "eskf"`).
    pub consider: [bool; 15],
    /// The sensors.
    pub sensors: Vec<SensorConfig>,
}

impl LocalizerConfig {
    /// An instance with robot_localization's defaults and no sensors.
    pub fn new(name: &str) -> Self {
        Self {
            name: name.to_string(),
            frequency: 30.0,
            sensor_timeout: 1.0 / 30.0,
            two_d_mode: false,
            world_frame: "odom".to_string(),
            process_noise_covariance: Matrix15::from_diagonal(&super::DEFAULT_PROCESS_NOISE.into()),
            dynamic_process_noise_covariance: false,
            initial_estimate_covariance: Matrix15::from_diagonal(&super::DEFAULT_INITIAL_COVARIANCE.into()),
            initial_state: [0.0; 15],
            smooth_lagged_data: false,
            history_length: 0.0,
            gravitational_acceleration: 9.80665,
            consider: [false; 15],
            sensors: Vec::new(),
        }
    }

    /// The initial state as a [`Body`].
    pub fn initial_body(&self) -> Body<f64> {
        let s = &self.initial_state;
        Body {
            position: Vector3::new(s[0], s[1], s[2]),
            orientation: from_euler(s[3], s[4], s[5]),
            velocity: Vector3::new(s[6], s[7], s[8]),
            rate: Vector3::new(s[9], s[10], s[11]),
            accel: Vector3::new(s[12], s[13], s[14]),
        }
    }

    /// The motion model these parameters give.
    ///
    /// # Errors
    ///
    /// As [`Omnidirectional::new`].
    pub fn motion(&self) -> Result<Omnidirectional, Error> {
        Ok(Omnidirectional::new(self.process_noise_covariance)?
            .with_dynamic_noise(self.dynamic_process_noise_covariance))
    }

    /// The sensor reading topic `topic`, if any.
    pub fn sensor(&self, topic: &str) -> Option<&SensorConfig> {
        self.sensors.iter().find(|s| s.topic == topic)
    }
}

/// A sensor's counts since the start.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SensorStats {
    /// Readings fused.
    pub fused: usize,
    /// Readings the rejection threshold refused.
    pub rejected: usize,
    /// Messages dropped because the queue was full.
    pub dropped_queue: usize,
    /// Messages older than the sensor's previous one, or older than the
    /// history (dropped, as robot_localization does).
    pub dropped_late: usize,
    /// Readings the filter refused with an error (it stayed as it was).
    pub failed: usize,
    /// The last such error.
    pub last_error: Option<String>,
    /// The time of the last message taken.
    pub last_time: Option<f64>,
}

/// A localizer's estimate at one time.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Estimate {
    /// Time, seconds.
    pub time: f64,
    /// The state.
    pub state: Body<f64>,
    /// Its covariance.
    pub covariance: Matrix15,
}

impl Estimate {
    /// The pose as an isometry (world from body).
    pub fn pose(&self) -> Isometry3<f64> {
        Isometry3::from_parts(Translation3::from(self.state.position), self.state.orientation)
    }
}

/// The `map → odom` transform of two estimates of the same instant:
/// `T_map_odom = T_map_base · T_odom_base⁻¹`, so that composing it with the
/// smooth odom pose gives the map pose.
pub fn map_to_odom(map: &Estimate, odom: &Estimate) -> Isometry3<f64> {
    map.pose() * odom.pose().inverse()
}

#[derive(Clone, Debug)]
struct Sensor {
    config: SensorConfig,
    queue: VecDeque<(f64, Message)>,
    /// The previous pose (time, pose) of a differential sensor.
    previous: Option<(f64, PoseMsg)>,
    /// The first pose of a relative sensor.
    initial: Option<PoseMsg>,
    stats: SensorStats,
}

/// One filter instance: robot_localization's node, without ROS.
///
/// Messages are [`push`](Localizer::push)ed as they arrive, with the time
/// they describe; [`advance`](Localizer::advance) then fuses every queued
/// message up to a time in time order (predicting to each message's time
/// first) and predicts the filter to that time, as the node's timer does
/// at `frequency`. Readings older than the present are fused through a
/// [`History`] when `smooth_lagged_data` is on (rewound and replayed),
/// against the present otherwise (robot_localization's behaviour).
///
/// The first reading sets the variables it measures (state and covariance
/// blocks) instead of updating, as robot_localization's filter
/// initialises.
///
/// Cost: per message, one prediction and one update of the size of what it
/// measures on 15 states (1.6 µs for a prediction and a 4-variable wheel
/// odometry update with the [`Ekf`](estim_core::Ekf), the `fusion`
/// benches); an IMU's ungated parts are one update; a lagged reading
/// replays the history after it.
///
/// Errors: [`push`](Localizer::push) refuses a message for an unknown topic or of the
/// wrong kind, and one with a non-finite value, with a [`FusionError`];
/// a reading the filter then refuses is counted in the sensor's
/// [`SensorStats`] and leaves the filter as it was (the node goes on, as
/// robot_localization's does).
pub struct Localizer<F: Estimator> {
    config: LocalizerConfig,
    motion: Omnidirectional,
    sensors: Vec<Sensor>,
    start: Option<F>,
    running: Option<Running<F>>,
    /// The readings of the message being fused (kept for its capacity).
    scratch: Vec<Fusion>,
}

/// A started filter: with its history when lagged data is smoothed, alone
/// (and its time) when not, which spares every step the history's records
/// (a belief and a reading copied per step, for a window of zero).
// one per localizer, used every step: the history inline, not boxed
#[allow(clippy::large_enum_variant)]
enum Running<F: Estimator> {
    Alone { filter: F, now: f64 },
    Replayed(History<F, Omnidirectional, Fusion>),
}

impl<F: Backend + Predict<Omnidirectional> + Clone> Running<F> {
    fn now(&self) -> f64 {
        match self {
            Running::Alone { now, .. } => *now,
            Running::Replayed(h) => h.now(),
        }
    }

    fn filter(&self) -> &F {
        match self {
            Running::Alone { filter, .. } => filter,
            Running::Replayed(h) => h.filter(),
        }
    }

    /// Predicts `dt` on with `process` (the history has its own).
    fn predict(&mut self, process: &Omnidirectional, dt: f64) -> Result<(), Error> {
        match self {
            Running::Alone { filter, now } => {
                filter.predict(process, &(), dt)?;
                *now += dt;
                Ok(())
            }
            Running::Replayed(h) => h.predict(&(), dt),
        }
    }

    /// Fuses `z` at `t`: the present for a filter alone.
    fn update(&mut self, t: f64, z: &Fusion) -> Result<Fused, Error> {
        match self {
            Running::Alone { filter, .. } => z.fuse(filter),
            // a history keeps what it fused, for replays
            Running::Replayed(h) => h.update(t, z.clone()),
        }
    }
}

impl<F: Backend + Predict<Omnidirectional> + Clone> Localizer<F> {
    /// A localizer with parameters `config`, running `filter` (whose state
    /// and covariance are the start, usually `config`'s initial ones).
    ///
    /// # Errors
    ///
    /// [`FusionError::Config`] for a parameter out of range (frequency,
    /// history length, a sensor's queue size or thresholds, two sensors on
    /// one topic), or a process noise that is not a covariance.
    pub fn new(config: LocalizerConfig, filter: F) -> Result<Self, FusionError> {
        let bad = |key: String, message: String| FusionError::Config { key, line: None, message };
        if !(config.frequency > 0.0 && config.frequency.is_finite()) {
            return Err(bad("frequency".into(), format!("{} is not a positive rate", config.frequency)));
        }
        if !(config.history_length >= 0.0 && config.history_length.is_finite()) {
            return Err(bad("history_length".into(), format!("{} is not a time span", config.history_length)));
        }
        for (i, s) in config.sensors.iter().enumerate() {
            if s.queue_size == 0 {
                return Err(bad(format!("{}_queue_size", s.name), "must be at least 1".into()));
            }
            // pose, twist and range topics name theirs `<sensor>_rejection_threshold`
            let one = matches!(s.kind, SensorKind::Pose | SensorKind::Twist | SensorKind::Range);
            for (what, t) in [
                (if one { "rejection_threshold" } else { "pose_rejection_threshold" }, s.pose_rejection_threshold),
                (if one { "rejection_threshold" } else { "twist_rejection_threshold" }, s.twist_rejection_threshold),
                ("linear_acceleration_rejection_threshold", s.linear_acceleration_rejection_threshold),
            ] {
                if t.is_nan() || t <= 0.0 {
                    return Err(bad(format!("{}_{what}", s.name), format!("{t} is not a positive number of sigmas")));
                }
            }
            if config.sensors[..i].iter().any(|o| o.topic == s.topic) {
                return Err(bad(s.name.clone(), format!("topic `{}` is read by another sensor", s.topic)));
            }
        }
        let motion = config.motion().map_err(|e| bad("process_noise_covariance".into(), e.to_string()))?;
        let sensors = config
            .sensors
            .iter()
            .map(|c| Sensor {
                config: c.clone(),
                queue: VecDeque::new(),
                previous: None,
                initial: None,
                stats: SensorStats::default(),
            })
            .collect();
        Ok(Self { config, motion, sensors, start: Some(filter), running: None, scratch: Vec::with_capacity(3) })
    }

    /// The parameters.
    pub fn config(&self) -> &LocalizerConfig {
        &self.config
    }

    /// Whether a first reading has started the filter.
    pub fn started(&self) -> bool {
        self.running.is_some()
    }

    /// The estimate at the present (`None` before the first reading).
    pub fn estimate(&self) -> Option<Estimate> {
        self.running.as_ref().map(|h| Estimate {
            time: h.now(),
            state: *h.filter().state(),
            covariance: *h.filter().covariance(),
        })
    }

    /// The filter (`None` before the first reading).
    pub fn filter(&self) -> Option<&F> {
        self.running.as_ref().map(|h| h.filter())
    }

    /// Each sensor's name and counts.
    pub fn stats(&self) -> impl Iterator<Item = (&str, &SensorStats)> {
        self.sensors.iter().map(|s| (s.config.name.as_str(), &s.stats))
    }

    /// The sensors that have sent nothing for `sensor_timeout` before `now`
    /// (or nothing at all).
    pub fn timed_out(&self, now: f64) -> Vec<&str> {
        self.sensors
            .iter()
            .filter(|s| s.stats.last_time.is_none_or(|t| now - t > self.config.sensor_timeout))
            .map(|s| s.config.name.as_str())
            .collect()
    }

    /// Whether some sensor reads `topic`.
    pub fn reads(&self, topic: &str) -> bool {
        self.sensors.iter().any(|s| s.config.topic == topic)
    }

    /// Queues message `m` on `topic`, describing time `t`; it is fused by
    /// the next [`advance`](Localizer::advance) to a time at or after `t`.
    ///
    /// # Errors
    ///
    /// [`FusionError::UnknownTopic`], [`FusionError::WrongMessage`], and
    /// [`FusionError::Message`] for a non-finite time or value (a NaN or
    /// huge covariance only drops its variable); nothing changes then.
    pub fn push(&mut self, topic: &str, t: f64, m: Message) -> Result<(), FusionError> {
        let sensor = self.checked(topic, t, &m)?;
        self.enqueue(sensor, t, m);
        Ok(())
    }

    /// What [`push`](Localizer::push) would say of message `m`, without
    /// queueing it.
    ///
    /// # Errors
    ///
    /// As [`push`](Localizer::push).
    pub fn check(&self, topic: &str, t: f64, m: &Message) -> Result<(), FusionError> {
        self.checked(topic, t, m).map(|_| ())
    }

    /// [`check`](Localizer::check), giving the index of the sensor that
    /// reads `topic`.
    pub(crate) fn checked(&self, topic: &str, t: f64, m: &Message) -> Result<usize, FusionError> {
        let i = self
            .sensors
            .iter()
            .position(|s| s.config.topic == topic)
            .ok_or_else(|| FusionError::UnknownTopic(topic.to_string()))?;
        let sensor = &self.sensors[i].config;
        if !sensor.kind.accepts(m) {
            return Err(FusionError::WrongMessage {
                topic: topic.to_string(),
                expected: sensor.kind.prefix(),
                got: m.kind(),
            });
        }
        check_message(t, m, &sensor.config)
            .map_err(|source| FusionError::Message { topic: topic.to_string(), source })?;
        Ok(i)
    }

    /// Queues a message [`checked`](Localizer::checked) for sensor `i`.
    pub(crate) fn enqueue(&mut self, i: usize, t: f64, m: Message) {
        let sensor = &mut self.sensors[i];
        if sensor.queue.len() == sensor.config.queue_size {
            sensor.queue.pop_front();
            sensor.stats.dropped_queue += 1;
        }
        // in time order: a message older than one queued goes before it
        let at = sensor.queue.partition_point(|(tq, _)| *tq <= t);
        sensor.queue.insert(at, (t, m));
    }

    /// Fuses every queued message of time at most `t`, in time order, then
    /// predicts the filter to `t` (once started).
    ///
    /// # Errors
    ///
    /// [`FusionError::Filter`] for a time before the present or not finite
    /// (nothing changes), or when the prediction to `t` fails numerically
    /// (the localizer then stays at the last fused message).
    pub fn advance(&mut self, t: f64) -> Result<(), FusionError> {
        let now = self.running.as_ref().map_or(f64::NEG_INFINITY, |h| h.now());
        if !(t >= now && t.is_finite()) {
            // refused before anything is fused: a failed call changes nothing
            return Err(FusionError::Filter { what: "advance".into(), source: Error::InvalidTimeStep { dt: t - now } });
        }
        let mut due: Vec<(f64, usize, Message)> = Vec::new();
        for (i, s) in self.sensors.iter_mut().enumerate() {
            // the queue is in time order: its messages up to t are a prefix
            let n = s.queue.partition_point(|(tm, _)| *tm <= t);
            due.extend(s.queue.drain(..n).map(|(tm, m)| (tm, i, m)));
        }
        // stable: same-time messages keep their sensors' order
        due.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (tm, i, m) in due {
            self.take(tm, i, m);
        }
        if let Some(h) = self.running.as_mut() {
            let dt = t - h.now();
            if dt > 0.0 {
                h.predict(&self.motion, dt)
                    .map_err(|source| FusionError::Filter { what: "prediction".into(), source })?;
            }
        }
        Ok(())
    }

    /// One message: its readings, then their fusion.
    fn take(&mut self, t: f64, i: usize, m: Message) {
        let sensor = &mut self.sensors[i];
        if sensor.stats.last_time.is_some_and(|last| t < last) {
            sensor.stats.dropped_late += 1;
            return;
        }
        sensor.stats.last_time = Some(t);
        let mut scratch = std::mem::take(&mut self.scratch);
        if let Err(e) = readings(&self.config, sensor, t, &m, &mut scratch) {
            sensor.stats.failed += 1;
            sensor.stats.last_error = Some(e.to_string());
            self.scratch = scratch;
            return;
        }
        for z in &scratch {
            let outcome = self.fuse(t, z);
            let stats = &mut self.sensors[i].stats;
            match outcome {
                Ok(Some(f)) if f.accepted => stats.fused += 1,
                Ok(Some(_)) => stats.rejected += 1,
                Ok(None) => stats.fused += 1,
                Err(e) => {
                    if matches!(e, Error::OutOfWindow { .. }) {
                        stats.dropped_late += 1;
                    } else {
                        stats.failed += 1;
                    }
                    stats.last_error = Some(e.to_string());
                }
            }
        }
        self.scratch = scratch;
    }

    /// Fuses `z` at `t`: starts the filter with it, predicts to it, or
    /// rewinds to it. `None` when it started the filter.
    fn fuse(&mut self, t: f64, z: &Fusion) -> Result<Option<Fused>, Error> {
        let Some(h) = self.running.as_mut() else {
            // `start` holds the filter exactly while `running` is empty: set
            // in `new`, taken only here, and put back on each error below
            let mut filter = self.start.take().expect("a localizer holds its filter until it starts");
            if let Fusion::Variables(r) = z {
                let (x, p) = initialise(filter.state(), filter.covariance(), r);
                if let Err(e) = filter.reset(x, p) {
                    self.start = Some(filter);
                    return Err(e);
                }
            }
            let mut h = if self.config.smooth_lagged_data {
                Running::Replayed(History::new(filter, self.motion.clone(), t, self.config.history_length)?)
            } else {
                Running::Alone { filter, now: t }
            };
            let started = match z {
                Fusion::Variables(_) => None,
                Fusion::Range(_) => match h.update(t, z) {
                    Ok(f) => Some(f),
                    Err(e) => {
                        // not started: the filter goes back, as it was
                        self.start = Some(match h {
                            Running::Alone { filter, .. } => filter,
                            Running::Replayed(h) => h.into_filter(),
                        });
                        return Err(e);
                    }
                },
            };
            self.running = Some(h);
            return Ok(started);
        };
        let dt = t - h.now();
        if dt > 0.0 {
            h.predict(&self.motion, dt)?;
        }
        // a late reading: rewound to when smoothing lagged data; against the
        // present otherwise (robot_localization's behaviour)
        h.update(t, z).map(Some)
    }
}

/// Refuses a message with a non-finite time, a non-finite value in a part
/// the sensor fuses (what it does not fuse may be NaN, as robot_localization
/// skips it), or a quaternion that is not one (zero or not finite; one
/// whose norm is off is normalised, as robot_localization does).
fn check_message(t: f64, m: &Message, config: &[bool; 15]) -> Result<(), Error> {
    if !t.is_finite() {
        return Err(Error::NonFinite { what: "message time" });
    }
    let uses = |r: std::ops::Range<usize>| config[r].iter().any(|&b| b);
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    let rotation = |q: &UnitQuaternion<f64>| finite(q.coords.as_slice()) && q.coords.norm() > 1e-6;
    let pose =
        |p: &PoseMsg| (!uses(0..3) || finite(p.position.as_slice())) && (!uses(3..6) || rotation(&p.orientation));
    let twist =
        |w: &TwistMsg| (!uses(6..9) || finite(w.linear.as_slice())) && (!uses(9..12) || finite(w.angular.as_slice()));
    let ok = match m {
        Message::Odometry(o) => pose(&o.pose) && twist(&o.twist),
        Message::Pose(p) => pose(p),
        Message::Twist(w) => twist(w),
        Message::Imu(i) => {
            (is_absent(&i.orientation_covariance) || !uses(3..6) || rotation(&i.orientation))
                && (is_absent(&i.angular_velocity_covariance) || !uses(9..12) || finite(i.angular_velocity.as_slice()))
                && (is_absent(&i.linear_acceleration_covariance)
                    || !uses(12..15)
                    || finite(i.linear_acceleration.as_slice()))
        }
        Message::Range(r) => r.range.is_finite(),
        Message::Fix(f) => f.is_finite(),
    };
    if ok { Ok(()) } else { Err(Error::NonFinite { what: "a value the sensor fuses (or a quaternion of norm 0)" }) }
}

/// `q` normalised (a message's quaternion may be off unit by rounding or a
/// driver's float32).
fn normalised(q: &UnitQuaternion<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::new_normalize(q.into_inner())
}

/// The state and covariance after a first reading sets the variables it
/// measures (robot_localization's filter initialisation): their values,
/// their covariance block `R`, no correlation with the rest.
fn initialise(x: &Body<f64>, p: &Matrix15, r: &Reading) -> (Body<f64>, Matrix15) {
    let mut values = x.variables();
    let mut p = *p;
    for i in 0..15 {
        if !r.measured()[i] {
            continue;
        }
        values[i] = r.values()[i];
        for j in 0..15 {
            let c = if r.measured()[j] { r.covariance()[(i, j)] } else { 0.0 };
            p[(i, j)] = c;
            p[(j, i)] = c;
        }
    }
    let v = values;
    let mut x = Body {
        position: Vector3::new(v[0], v[1], v[2]),
        orientation: from_euler(v[3], v[4], v[5]),
        velocity: Vector3::new(v[6], v[7], v[8]),
        rate: Vector3::new(v[9], v[10], v[11]),
        accel: Vector3::new(v[12], v[13], v[14]),
    };
    // a specific-force reading holds gravity: the acceleration it sets is
    // what is left of it, at the orientation just set (r_l removes gravity
    // before it initialises)
    if let Some(g) = r.gravity() {
        let up = x.orientation.inverse() * Vector3::new(0.0, 0.0, g);
        for i in 0..3 {
            if r.measured()[Var::Ax.index() + i] {
                x.accel[i] -= up[i];
            }
        }
    }
    (x, p)
}

/// A 6×6 covariance placed at `at` in a 15×15 one.
fn placed(c6: &Matrix6<f64>, at: usize) -> Matrix15 {
    let mut c = Matrix15::zeros();
    c.fixed_view_mut::<6, 6>(at, at).copy_from(c6);
    c
}

/// `blockdiag(R, R) C blockdiag(R, R)ᵀ`.
fn rotate6(c: &Matrix6<f64>, r: &Matrix3<f64>) -> Matrix6<f64> {
    let mut r6 = Matrix6::zeros();
    r6.fixed_view_mut::<3, 3>(0, 0).copy_from(r);
    r6.fixed_view_mut::<3, 3>(3, 3).copy_from(r);
    r6 * c * r6.transpose()
}

/// `R C Rᵀ`.
fn rotate3(c: &Matrix3<f64>, r: &Matrix3<f64>) -> Matrix3<f64> {
    r * c * r.transpose()
}

fn mask(config: &[bool; 15], range: std::ops::Range<usize>) -> [bool; 15] {
    std::array::from_fn(|i| range.contains(&i) && config[i])
}

/// The readings of one message (none while a differential sensor primes).
fn readings(
    config: &LocalizerConfig,
    sensor: &mut Sensor,
    t: f64,
    m: &Message,
    out: &mut Vec<Fusion>,
) -> Result<(), Error> {
    out.clear();
    let c = &sensor.config;
    match m {
        Message::Odometry(o) => {
            if let Some(r) = pose_reading(sensor, t, &o.pose)? {
                out.push(r);
            }
            let c = &sensor.config;
            out.push(twist_reading(&mask(&c.config, 6..12), &o.twist, c.twist_rejection_threshold)?);
        }
        Message::Pose(p) => {
            if let Some(r) = pose_reading(sensor, t, p)? {
                out.push(r);
            }
        }
        Message::Twist(w) => out.push(twist_reading(&mask(&c.config, 6..12), w, c.twist_rejection_threshold)?),
        Message::Imu(imu) => imu_readings(config, sensor, t, imu, out)?,
        Message::Range(r) => {
            let beacon = c.beacons.iter().find(|(id, _)| *id == r.beacon).ok_or(Error::InvalidParameter {
                what: "range beacon id (not in the sensor's beacons)",
                value: r.beacon as f64,
                expected: "a configured beacon",
            })?;
            let (scale, offset) = c.range_calibration;
            let z =
                RangeTo::new(beacon.1, r.range, r.variance, c.pose_rejection_threshold)?.calibrated(scale, offset)?;
            out.push(Fusion::Range(z));
            return Ok(());
        }
        // no sensor kind accepts a fix (`check` refused it)
        Message::Fix(_) => return Ok(()),
    }
    // the parts of one message as one update where that is the same as
    // one update each (ungated: `Reading::merge`), an IMU's three parts in
    // one instead of three; then the plane's constraints, once each
    let mut kept = 0;
    for i in 0..out.len() {
        // (a range is kept as it is; ranges returned above, though)
        if let Fusion::Variables(r) = &out[i]
            && r.is_empty()
        {
            continue;
        }
        if kept > 0 {
            let (head, tail) = out.split_at_mut(i);
            if let (Fusion::Variables(last), Fusion::Variables(r)) = (&mut head[kept - 1], &tail[0])
                && last.merge(r)
            {
                continue;
            }
        }
        out.swap(kept, i);
        kept += 1;
    }
    out.truncate(kept);
    if config.two_d_mode {
        for z in out.iter_mut() {
            if let Fusion::Variables(r) = z {
                flatten(r);
            }
        }
    }
    Ok(())
}

/// robot_localization's `two_d_mode`: the out-of-plane variables fused as 0
/// with variance 1e-6 in every reading.
fn flatten(r: &mut Reading) {
    // az = 0 is the plane's; a specific-force reading's h adds gravity,
    // g cos(roll) cos(pitch), which is g in the plane
    let az = r.gravity().unwrap_or(0.0);
    let forced = Var::OUT_OF_PLANE.map(|v| (v, if v == Var::Az { az } else { 0.0 }));
    r.force(&forced, 1e-6);
}

/// The pose part of a pose or odometry message, after the relative and
/// differential modes.
fn pose_reading(sensor: &mut Sensor, t: f64, pose: &PoseMsg) -> Result<Option<Fusion>, Error> {
    let c = &sensor.config;
    let sel = mask(&c.config, 0..6);
    if !sel.iter().any(|&b| b) {
        return Ok(None);
    }
    if c.differential {
        let previous = sensor.previous.replace((t, pose.clone()));
        let Some((t0, p0)) = previous else { return Ok(None) };
        let dt = t - t0;
        if dt <= 0.0 {
            // the same instant twice: nothing to differentiate
            return Ok(None);
        }
        return Ok(Some(differential(&p0, pose, dt, &sel, c.pose_rejection_threshold)?));
    }
    let pose = if c.relative {
        let first = sensor.initial.get_or_insert_with(|| pose.clone());
        let r0 = first.orientation.inverse();
        PoseMsg {
            position: r0 * (pose.position - first.position),
            orientation: r0 * pose.orientation,
            covariance: pose.covariance,
        }
    } else {
        pose.clone()
    };
    let rpy = euler(&normalised(&pose.orientation));
    let mut values = [0.0; 15];
    values[..3].copy_from_slice(pose.position.as_slice());
    values[3..6].copy_from_slice(&rpy);
    Ok(Some(Fusion::Variables(Reading::new(sel, values, placed(&pose.covariance, 0), c.pose_rejection_threshold)?)))
}

/// A pose differentiated into a body-frame twist: `Δ = T₀⁻¹ T₁`, `v = Δp / dt`,
/// `ω = Log(Δq) / dt`, covariance `(R₁ + R₀) / dt²` rotated into the body
/// frame of `T₀`.
///
/// Why `/dt²`: `v = (p₁ - p₀) / dt`, so for poses whose errors are
/// independent, `Cov(v) = (R₁ + R₀) / dt²`. robot_localization multiplies
/// by `dt` (`ros_filter.cpp`, "(covariance_rotated + prev_covar_rotated) *
/// dt"), which has units m²·s instead of m²/s² and makes a fast sensor's
/// velocity more certain the faster it reports, the opposite of what
/// differencing does; its issues #356 and #881 argue for `/dt²`, as here.
/// For a dead-reckoned source whose errors are a random walk the true
/// variance is smaller (the increments' own), so `/dt²` with the sum is
/// the conservative choice.
fn differential(p0: &PoseMsg, p1: &PoseMsg, dt: f64, sel: &[bool; 15], threshold: f64) -> Result<Fusion, Error> {
    let r0 = p0.orientation.inverse();
    let dp = r0 * (p1.position - p0.position);
    let dq = log_rotation(&(r0 * p1.orientation));
    let body = r0.to_rotation_matrix().into_inner();
    let cov = (rotate6(&p1.covariance, &body) + rotate6(&p0.covariance, &body)) / (dt * dt);
    let mut values = [0.0; 15];
    values[6..9].copy_from_slice((dp / dt).as_slice());
    values[9..12].copy_from_slice((dq / dt).as_slice());
    let twist_sel: [bool; 15] = std::array::from_fn(|i| (6..12).contains(&i) && sel[i - 6]);
    Ok(Fusion::Variables(Reading::new(twist_sel, values, placed(&cov, 6), threshold)?))
}

fn twist_reading(sel: &[bool; 15], w: &TwistMsg, threshold: f64) -> Result<Fusion, Error> {
    let mut values = [0.0; 15];
    values[6..9].copy_from_slice(w.linear.as_slice());
    values[9..12].copy_from_slice(w.angular.as_slice());
    Ok(Fusion::Variables(Reading::new(*sel, values, placed(&w.covariance, 6), threshold)?))
}

/// An IMU's three parts, each its own reading with its own threshold, in
/// `base_link` through the sensor's mount: `q_base = q_imu ⊗ mount⁻¹`,
/// `ω_base = mount · ω`, `a_base = mount · a`, covariances rotated alike.
fn imu_readings(
    config: &LocalizerConfig,
    sensor: &mut Sensor,
    t: f64,
    imu: &ImuMsg,
    out: &mut Vec<Fusion>,
) -> Result<(), Error> {
    let c = sensor.config.clone();
    let mount = c.mount.to_rotation_matrix().into_inner();
    if !is_absent(&imu.orientation_covariance) && mask(&c.config, 3..6).iter().any(|&b| b) {
        let mut cov = Matrix6::zeros();
        cov.fixed_view_mut::<3, 3>(3, 3).copy_from(&rotate3(&imu.orientation_covariance, &mount));
        let pose =
            PoseMsg { position: Vector3::zeros(), orientation: imu.orientation * c.mount.inverse(), covariance: cov };
        let saved = sensor.config.config;
        // only the orientation of an IMU's pose is fused
        sensor.config.config = mask(&saved, 3..6);
        let r = pose_reading(sensor, t, &pose);
        sensor.config.config = saved;
        if let Some(r) = r? {
            out.push(r);
        }
    }
    if !is_absent(&imu.angular_velocity_covariance) {
        let mut cov = Matrix6::zeros();
        cov.fixed_view_mut::<3, 3>(3, 3).copy_from(&rotate3(&imu.angular_velocity_covariance, &mount));
        let w = TwistMsg { linear: Vector3::zeros(), angular: mount * imu.angular_velocity, covariance: cov };
        let r = twist_reading(&mask(&c.config, 9..12), &w, c.twist_rejection_threshold)?;
        if let Fusion::Variables(r) = &r
            && !r.is_empty()
        {
            out.push(Fusion::Variables(r.clone()));
        }
    }
    if !is_absent(&imu.linear_acceleration_covariance) {
        let g = config.gravitational_acceleration;
        let mut accel = imu.linear_acceleration;
        // a relative IMU's orientation readings are relative to its first,
        // but gravity is where the IMU's own absolute orientation says:
        // removed with it, in the IMU frame (as robot_localization does
        // then), when there is one
        let absolute = c.relative && !is_absent(&imu.orientation_covariance);
        if c.remove_gravitational_acceleration && absolute {
            accel -= normalised(&imu.orientation).inverse() * Vector3::new(0.0, 0.0, g);
        }
        let mut values = [0.0; 15];
        values[12..15].copy_from_slice((mount * accel).as_slice());
        let mut cov = Matrix15::zeros();
        cov.fixed_view_mut::<3, 3>(12, 12).copy_from(&rotate3(&imu.linear_acceleration_covariance, &mount));
        let mut r = Reading::new(mask(&c.config, 12..15), values, cov, c.linear_acceleration_rejection_threshold)?;
        // otherwise gravity is in the model, at the filter's orientation
        if c.remove_gravitational_acceleration && !absolute {
            r = r.with_gravity(g);
        }
        if !r.is_empty() {
            out.push(Fusion::Variables(r));
        }
    }
    Ok(())
}
