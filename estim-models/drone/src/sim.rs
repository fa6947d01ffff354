//! A flight simulator: a multicopter on a chosen trajectory, a MEMS IMU,
//! GPS with delay, baro, magnetometer and airspeed, with the true state
//! recorded at every IMU sample.
//!
//! The truth is integrated with the filter's own mechanisation
//! ([`Strapdown::predict`]) from the true increments, so a filter given the
//! simulated sensors' noise is exactly right about its model; that is what
//! makes NEES a test of the filter and not of a model mismatch. The
//! increments themselves come from an analytic trajectory: position and its
//! derivatives in closed form, attitude from the thrust direction a
//! multicopter needs for that acceleration, and a yaw.

use crate::imu::{Imu, Strapdown};
use crate::ins::{Fix, Fusion, Ins, NavFilter};
use crate::sensors::{Airspeed, Baro, GpsPosition, GpsVelocity, Magnetometer};
use crate::state::{GRAVITY, NavState, NavStateTangent};
use estim_core::{Error, Process, Space};
use nalgebra::{Matrix3, Rotation3, SVector, UnitQuaternion, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// Where the vehicle flies. Positions are NED metres, `t` in seconds.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Trajectory {
    /// Holding 10 m above the origin, yawing gently.
    Hover,
    /// Climbing at 2 m/s while drifting north at 1 m/s.
    Climb,
    /// A horizontal circle of `radius` m at `speed` m/s, 20 m up, nose along
    /// the track.
    Circle {
        /// Radius, m.
        radius: f64,
        /// Speed, m/s.
        speed: f64,
    },
    /// A figure-eight of half-width `size` m flown every `period` s, 20 m
    /// up with a height wave, nose along the track: at size 30, period 12
    /// it peaks at 16 m/s and 8 m/s² (about 40° of tilt).
    FigureEight {
        /// Half-width, m.
        size: f64,
        /// Time for one eight, s.
        period: f64,
    },
}

impl Trajectory {
    /// The aggressive figure-eight: size 30 m, 12 s.
    pub fn aggressive() -> Self {
        Trajectory::FigureEight { size: 30.0, period: 12.0 }
    }

    /// Position, velocity and acceleration at `t` (NED), and the yaw.
    pub fn at(&self, t: f64) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>, f64) {
        let (p, v, a) = match *self {
            Trajectory::Hover => (Vector3::new(0.0, 0.0, -10.0), Vector3::zeros(), Vector3::zeros()),
            Trajectory::Climb => (Vector3::new(t, 0.0, -2.0 * t), Vector3::new(1.0, 0.0, -2.0), Vector3::zeros()),
            Trajectory::Circle { radius, speed } => {
                let w = speed / radius;
                let (s, c) = (w * t).sin_cos();
                (
                    Vector3::new(radius * s, radius * (1.0 - c), -20.0),
                    Vector3::new(speed * c, speed * s, 0.0),
                    Vector3::new(-speed * w * s, speed * w * c, 0.0),
                )
            }
            Trajectory::FigureEight { size, period } => {
                let w = std::f64::consts::TAU / period;
                let (s1, c1) = (w * t).sin_cos();
                let (s2, c2) = (2.0 * w * t).sin_cos();
                let h = 2.0;
                (
                    Vector3::new(size * s1, 0.5 * size * s2, -20.0 - h * s1),
                    Vector3::new(size * w * c1, size * w * c2, -h * w * c1),
                    Vector3::new(-size * w * w * s1, -2.0 * size * w * w * s2, h * w * w * s1),
                )
            }
        };
        let yaw = if v.xy().norm() > 0.5 { v.y.atan2(v.x) } else { 0.3 * (0.2 * t).sin() };
        (p, v, a, yaw)
    }

    /// The attitude at `t`: body z along the thrust the acceleration needs,
    /// body x towards the yaw.
    pub fn attitude(&self, t: f64) -> UnitQuaternion<f64> {
        let (_, _, a, yaw) = self.at(t);
        let specific = a - Vector3::new(0.0, 0.0, GRAVITY);
        let z = -specific.normalize();
        let heading = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
        let y = z.cross(&heading).normalize();
        let x = y.cross(&z);
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z])))
    }
}

/// A MEMS IMU's errors.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImuErrors {
    /// The noise densities the filter should be given (the same struct).
    pub noise: Strapdown,
    /// Initial gyro bias spread, rad/s per axis.
    pub gyro_bias_std: f64,
    /// Initial accelerometer bias spread, m/s² per axis.
    pub accel_bias_std: f64,
    /// Gyro scale-factor error (0.01 = 1 %), per axis; zero by default.
    pub gyro_scale: Vector3<f64>,
}

impl ImuErrors {
    /// A consumer MEMS IMU of the class flight controllers carry: gyro
    /// 0.005 rad/s/√Hz, accelerometer 0.05 m/s²/√Hz, bias random walks
    /// 1e-4 rad/s²/√Hz and 1e-3 m/s³/√Hz, initial biases within 0.01 rad/s
    /// and 0.1 m/s².
    pub fn mems() -> Self {
        Self {
            noise: Strapdown {
                gyro_noise: 0.005,
                accel_noise: 0.05,
                gyro_bias_walk: 1e-4,
                accel_bias_walk: 1e-3,
                mag_earth_walk: 1e-5,
                mag_bias_walk: 1e-5,
                wind_walk: 0.01,
                learning: Default::default(),
            },
            gyro_bias_std: 0.01,
            accel_bias_std: 0.1,
            gyro_scale: Vector3::zeros(),
        }
    }
}

/// The sensors' rates, delays and noise.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sensors {
    /// IMU rate, Hz.
    pub imu_rate: f64,
    /// GPS rate, Hz.
    pub gps_rate: f64,
    /// GPS delay: a fix arrives this long after the instant it describes, s.
    pub gps_delay: f64,
    /// GPS horizontal and vertical position noise, m.
    pub gps_position_std: (f64, f64),
    /// GPS horizontal and vertical velocity noise, m/s.
    pub gps_velocity_std: (f64, f64),
    /// Baro rate (Hz), delay (s) and noise (m).
    pub baro: (f64, f64, f64),
    /// Magnetometer rate (Hz), delay (s) and noise per axis (gauss).
    pub mag: (f64, f64, f64),
    /// Airspeed rate (Hz, 0 for none), delay (s) and noise (m/s).
    pub airspeed: (f64, f64, f64),
}

impl Default for Sensors {
    /// IMU 250 Hz; GPS 10 Hz, 110 ms late, 0.5 m / 0.8 m and 0.1 / 0.15 m/s;
    /// baro 50 Hz, 10 ms, 0.5 m; magnetometer 50 Hz, 5 ms, 0.005 gauss; no
    /// airspeed.
    fn default() -> Self {
        Self {
            imu_rate: 250.0,
            gps_rate: 10.0,
            gps_delay: 0.11,
            gps_position_std: (0.5, 0.8),
            gps_velocity_std: (0.1, 0.15),
            baro: (50.0, 0.01, 0.5),
            mag: (50.0, 0.005, 0.005),
            airspeed: (0.0, 0.0, 0.5),
        }
    }
}

/// The filter's models of the simulated sensors, with their noise as
/// simulated and PX4's gates.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SensorModels {
    /// GPS position.
    pub gps_position: GpsPosition,
    /// GPS velocity.
    pub gps_velocity: GpsVelocity,
    /// Baro.
    pub baro: Baro,
    /// Magnetometer.
    pub mag: Magnetometer,
    /// Airspeed.
    pub airspeed: Airspeed,
}

impl Sensors {
    /// The models a filter should use for these sensors.
    pub fn models(&self) -> SensorModels {
        SensorModels {
            gps_position: GpsPosition {
                horizontal_std: self.gps_position_std.0,
                vertical_std: self.gps_position_std.1,
                ..GpsPosition::px4()
            },
            gps_velocity: GpsVelocity {
                horizontal_std: self.gps_velocity_std.0,
                vertical_std: self.gps_velocity_std.1,
                ..GpsVelocity::px4()
            },
            baro: Baro { std: self.baro.2, ..Baro::px4() },
            mag: Magnetometer { std: self.mag.2, ..Magnetometer::px4() },
            airspeed: Airspeed { std: self.airspeed.2, ..Airspeed::px4() },
        }
    }
}

/// How [`feed`] treats GPS fixes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GpsHandling {
    /// Fuse each fix as if valid when it arrives (what a filter without a
    /// history has to do).
    pub on_arrival: bool,
    /// Add this offset (NED m) to the fixes valid in `[from, to)` s: a glitch.
    pub glitch: Option<(f64, f64, Vector3<f64>)>,
}

/// Feeds an INS a simulated flight: the IMU samples `imu` (the flight's own
/// or another unit's) and the flight's aiding readings as they arrive, each
/// at the time it was valid; calls `each(k, ins)` after IMU sample `k`.
///
/// # Errors
///
/// The first error of the INS (none on a well-formed flight).
pub fn feed<F, E>(
    ins: &mut Ins<F, E>,
    imu: &[ImuSample],
    flight: &Flight,
    models: &SensorModels,
    gps: GpsHandling,
    mut each: impl FnMut(usize, &Ins<F, E>),
) -> Result<(), Error>
where
    F: NavFilter,
    E: Fusion<F>,
{
    let (mut g, mut b, mut mg, mut a) = (0, 0, 0, 0);
    for (k, s) in imu.iter().enumerate() {
        ins.imu(&s.imu, s.dt)?;
        let arrived = |r: f64| r <= s.time + 1e-9;
        while g < flight.gps.len() && arrived(flight.gps[g].arrives) {
            let fix = &flight.gps[g];
            let offset = match gps.glitch {
                Some((from, to, d)) if fix.valid >= from && fix.valid < to => d,
                _ => Vector3::zeros(),
            };
            let at = if gps.on_arrival { ins.now() } else { fix.valid };
            ins.gps(&models.gps_position, &models.gps_velocity, at, fix.value.0 + offset, fix.value.1)?;
            g += 1;
        }
        while b < flight.baro.len() && arrived(flight.baro[b].arrives) {
            ins.baro(&models.baro, flight.baro[b].valid, flight.baro[b].value)?;
            b += 1;
        }
        while mg < flight.mag.len() && arrived(flight.mag[mg].arrives) {
            ins.mag(&models.mag, flight.mag[mg].valid, flight.mag[mg].value)?;
            mg += 1;
        }
        while a < flight.airspeed.len() && arrived(flight.airspeed[a].arrives) {
            ins.fuse(flight.airspeed[a].valid, Fix::Airspeed(models.airspeed, flight.airspeed[a].value))?;
            a += 1;
        }
        each(k, ins);
    }
    Ok(())
}

/// A reading with the instant it describes and the instant it arrives.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Timed<T> {
    /// When it was valid, s.
    pub valid: f64,
    /// When it reached the estimator, s.
    pub arrives: f64,
    /// The reading.
    pub value: T,
}

/// One IMU sample: its end time, increments and interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImuSample {
    /// The end of the sample's interval, s.
    pub time: f64,
    /// The increments read.
    pub imu: Imu,
    /// The interval, s.
    pub dt: f64,
}

/// A simulated flight.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Flight {
    /// The true state at the start.
    pub start: NavState<f64>,
    /// IMU samples, in order.
    pub imu: Vec<ImuSample>,
    /// The error-free increments behind them (for reading more IMUs).
    pub ideal: Vec<Imu>,
    /// The true state at the end of each IMU sample.
    pub truth: Vec<NavState<f64>>,
    /// GPS position and velocity fixes.
    pub gps: Vec<Timed<(Vector3<f64>, Vector3<f64>)>>,
    /// Baro heights (up, m).
    pub baro: Vec<Timed<f64>>,
    /// Magnetometer readings, body frame, gauss.
    pub mag: Vec<Timed<Vector3<f64>>>,
    /// Airspeed readings, m/s.
    pub airspeed: Vec<Timed<f64>>,
}

/// What the truth starts from beyond the trajectory: field, wind and the
/// biases, drawn by the caller (usually from the filter's prior).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Conditions {
    /// Earth field, NED, gauss.
    pub mag_earth: Vector3<f64>,
    /// Magnetometer bias, gauss.
    pub mag_bias: Vector3<f64>,
    /// Wind north and east, m/s.
    pub wind: Vector2<f64>,
    /// Gyro bias at the start, rad/s.
    pub gyro_bias: Vector3<f64>,
    /// Accelerometer bias at the start, m/s².
    pub accel_bias: Vector3<f64>,
}

impl Conditions {
    /// A field of 0.5 gauss dipping 60° (mid latitudes, magnetic north),
    /// no bias, no wind.
    pub fn calm() -> Self {
        let dip = 60f64.to_radians();
        Self {
            mag_earth: Vector3::new(0.5 * dip.cos(), 0.0, 0.5 * dip.sin()),
            mag_bias: Vector3::zeros(),
            wind: Vector2::zeros(),
            gyro_bias: Vector3::zeros(),
            accel_bias: Vector3::zeros(),
        }
    }
}

/// The prior's standard deviations, by field, for Monte-Carlo flights: an
/// aligned start (PX4 levels
/// from the accelerometer and takes the heading from the magnetometer on the
/// ground), about 1° of attitude and 0.01 gauss of field. (From a 3° and
/// 0.02 gauss start the EKF linearisation of the magnetometer, a product of
/// attitude and field, makes the magnetic states overconfident: their NEES
/// was about 3 times their dimension in a trial.)
pub fn aligned_prior() -> NavStateTangent {
    let v3 = |s: f64| Vector3::new(s, s, s);
    NavStateTangent {
        attitude: v3(0.02),
        velocity: v3(0.5),
        position: v3(1.0),
        gyro_bias: v3(0.01),
        accel_bias: v3(0.1),
        mag_earth: v3(0.01),
        mag_bias: v3(0.01),
        wind: Vector2::new(1.0, 1.0),
    }
}

/// A Monte-Carlo flight, and the filter's start: the truth's start moved by a draw
/// from the prior, so that the initial error is distributed as the filter
/// believes. The slow states' truth (biases, field, wind) is the calm
/// nominal moved by another draw, so the filter's nominal values are off
/// by exactly what its prior says.
pub fn monte_carlo_flight(
    trajectory: &Trajectory,
    imu: &ImuErrors,
    sensors: &Sensors,
    prior: &NavStateTangent,
    seconds: f64,
    normal: &mut impl FnMut() -> f64,
) -> (NavState<f64>, Flight) {
    let sigma = NavState::<f64>::unname(prior);
    let mut draw = || SVector::<f64, 23>::from_fn(|i, _| sigma[i] * normal());
    let nominal = NavState::at_rest(trajectory.attitude(0.0), Conditions::calm().mag_earth);
    let slow = nominal.oplus(&draw());
    let conditions = Conditions {
        mag_earth: slow.mag_earth,
        mag_bias: slow.mag_bias,
        wind: slow.wind,
        gyro_bias: slow.gyro_bias,
        accel_bias: slow.accel_bias,
    };
    let error = draw();
    let f = fly(trajectory, imu, sensors, &conditions, seconds, normal);
    (f.start.oplus(&error), f)
}

/// Flies `trajectory` for `duration` seconds; standard normal draws come
/// from `normal`, so any generator and seed can drive it.
pub fn fly(
    trajectory: &Trajectory,
    imu_errors: &ImuErrors,
    sensors: &Sensors,
    conditions: &Conditions,
    duration: f64,
    normal: &mut impl FnMut() -> f64,
) -> Flight {
    let dt = 1.0 / sensors.imu_rate;
    let steps = (duration * sensors.imu_rate).round() as usize;
    let (p0, v0, _, _) = trajectory.at(0.0);
    let mut truth = NavState {
        attitude: trajectory.attitude(0.0),
        velocity: v0,
        position: p0,
        gyro_bias: conditions.gyro_bias,
        accel_bias: conditions.accel_bias,
        mag_earth: conditions.mag_earth,
        mag_bias: conditions.mag_bias,
        wind: conditions.wind,
    };
    let start = truth;
    let mut flight = Flight {
        start,
        imu: Vec::with_capacity(steps),
        ideal: Vec::with_capacity(steps),
        truth: Vec::with_capacity(steps),
        gps: Vec::new(),
        baro: Vec::new(),
        mag: Vec::new(),
        airspeed: Vec::new(),
    };
    let n = imu_errors.noise;
    let every = |rate: f64| if rate > 0.0 { ((sensors.imu_rate / rate).round() as usize).max(1) } else { usize::MAX };
    let due = |k: usize, rate: f64| k.is_multiple_of(every(rate));
    for k in 1..=steps {
        let t = k as f64 * dt;
        // the true increments: the attitude's own, and the velocity change
        // the mechanisation needs, so that it reproduces the trajectory
        let dtheta = (truth.attitude.inverse() * trajectory.attitude(t)).scaled_axis();
        let (_, v_next, _, _) = trajectory.at(t);
        let mid = truth.attitude.oplus(&(dtheta * 0.5));
        let dvel = mid.inverse_transform_vector(&(v_next - truth.velocity - Vector3::new(0.0, 0.0, GRAVITY * dt)));
        let ideal = Imu { delta_angle: dtheta, delta_velocity: dvel };
        // the reading: scale error, bias, white noise
        let read = Imu {
            delta_angle: dtheta
                + dtheta.component_mul(&imu_errors.gyro_scale)
                + truth.gyro_bias * dt
                + draw3(normal) * (n.gyro_noise * dt.sqrt()),
            delta_velocity: dvel + truth.accel_bias * dt + draw3(normal) * (n.accel_noise * dt.sqrt()),
        };
        // the truth moves with the ideal increments (biases enter the
        // mechanisation, so they are zeroed here), then the slow states walk
        // with the densities the filter is told
        let mut next = n.predict::<f64>(
            &NavState { gyro_bias: Vector3::zeros(), accel_bias: Vector3::zeros(), ..truth },
            &ideal,
            dt,
        );
        next.normalize();
        next.gyro_bias = truth.gyro_bias + draw3(normal) * (n.gyro_bias_walk * dt.sqrt());
        next.accel_bias = truth.accel_bias + draw3(normal) * (n.accel_bias_walk * dt.sqrt());
        next.mag_earth = truth.mag_earth + draw3(normal) * (n.mag_earth_walk * dt.sqrt());
        next.mag_bias = truth.mag_bias + draw3(normal) * (n.mag_bias_walk * dt.sqrt());
        next.wind = truth.wind + Vector2::new(normal(), normal()) * (n.wind_walk * dt.sqrt());
        truth = next;
        flight.imu.push(ImuSample { time: t, imu: read, dt });
        flight.ideal.push(ideal);
        flight.truth.push(truth);
        if due(k, sensors.gps_rate) {
            let (h, v) = sensors.gps_position_std;
            let (hv, vv) = sensors.gps_velocity_std;
            let pos = truth.position + Vector3::new(h * normal(), h * normal(), v * normal());
            let vel = truth.velocity + Vector3::new(hv * normal(), hv * normal(), vv * normal());
            flight.gps.push(Timed { valid: t, arrives: t + sensors.gps_delay, value: (pos, vel) });
        }
        let (rate, delay, std) = sensors.baro;
        if due(k, rate) {
            flight.baro.push(Timed { valid: t, arrives: t + delay, value: -truth.position.z + std * normal() });
        }
        let (rate, delay, std) = sensors.mag;
        if due(k, rate) {
            let m = truth.attitude.inverse_transform_vector(&truth.mag_earth) + truth.mag_bias;
            flight.mag.push(Timed { valid: t, arrives: t + delay, value: m + draw3(normal) * std });
        }
        let (rate, delay, std) = sensors.airspeed;
        if due(k, rate) {
            let air = truth.velocity - Vector3::new(truth.wind.x, truth.wind.y, 0.0);
            flight.airspeed.push(Timed { valid: t, arrives: t + delay, value: air.norm() + std * normal() });
        }
    }
    flight
}

/// A gyro and an accelerometer bias, rad/s and m/s².
pub type Biases = (Vector3<f64>, Vector3<f64>);

/// A sensor fault: from `time` on, the gyro's bias is off by `gyro_step`
/// (rad/s, body frame).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Fault {
    /// When it starts, s.
    pub time: f64,
    /// The bias step, rad/s.
    pub gyro_step: Vector3<f64>,
}

/// Another IMU on the same flight (a redundant unit): the flight's ideal
/// increments read with its own errors, starting biases and an optional
/// fault. Returns its samples and its true gyro and accelerometer biases at
/// each sample.
pub fn another_imu(
    flight: &Flight,
    errors: &ImuErrors,
    biases: (Vector3<f64>, Vector3<f64>),
    fault: Option<Fault>,
    normal: &mut impl FnMut() -> f64,
) -> (Vec<ImuSample>, Vec<Biases>) {
    let n = errors.noise;
    let (mut bg, mut ba) = biases;
    let mut samples = Vec::with_capacity(flight.ideal.len());
    let mut truth = Vec::with_capacity(flight.ideal.len());
    for (ideal, s) in flight.ideal.iter().zip(&flight.imu) {
        let dt = s.dt;
        let step = fault.filter(|f| s.time > f.time).map_or(Vector3::zeros(), |f| f.gyro_step);
        let read = Imu {
            delta_angle: ideal.delta_angle
                + ideal.delta_angle.component_mul(&errors.gyro_scale)
                + (bg + step) * dt
                + draw3(normal) * (n.gyro_noise * dt.sqrt()),
            delta_velocity: ideal.delta_velocity + ba * dt + draw3(normal) * (n.accel_noise * dt.sqrt()),
        };
        samples.push(ImuSample { time: s.time, imu: read, dt });
        truth.push((bg + step, ba));
        bg += draw3(normal) * (n.gyro_bias_walk * dt.sqrt());
        ba += draw3(normal) * (n.accel_bias_walk * dt.sqrt());
    }
    (samples, truth)
}

fn draw3(normal: &mut impl FnMut() -> f64) -> Vector3<f64> {
    Vector3::new(normal(), normal(), normal())
}
