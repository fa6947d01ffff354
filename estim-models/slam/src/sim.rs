//! A simulator in the style of Tim Bailey's EKF-SLAM simulator (2004): a
//! car-like vehicle steered round a course of waypoints among point
//! landmarks, noisy controls at 40 Hz, range-bearing readings of the
//! landmarks in front within 30 m every 8 control steps; and the filter
//! run over it, with the pose's NEES after every scan.

use crate::area::LocalAreas;
use crate::association::{Association, Gates};
use crate::map::{Sighting, Slam};
use crate::sensor::{Point, RangeBearingSensor};
use estim_core::growing::GrowingEkf;
use estim_core::random::SplitMix64;
use estim_core::{Error, Ldl, Process, Space, wrap_angle};
use estim_robot::{Bicycle, Pose, RangeBearing, Steer};
use nalgebra::{Matrix3, Vector2};

/// The simulation's settings; the default is Bailey's `configfile.m`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimConfig {
    /// Speed, m/s (3).
    pub speed: f64,
    /// Wheelbase, m (4).
    pub wheelbase: f64,
    /// Steering limit, rad (30°).
    pub max_steering: f64,
    /// Steering rate limit, rad/s (20°/s).
    pub steering_rate: f64,
    /// Control period, s (0.025).
    pub dt: f64,
    /// A scan every this many control steps (8).
    pub observe_every: usize,
    /// Sensor range, m (30).
    pub max_range: f64,
    /// Speed noise std, m/s (0.3).
    pub speed_std: f64,
    /// Steering noise std, rad (3°).
    pub steering_std: f64,
    /// Range noise std, m (0.1).
    pub range_std: f64,
    /// Bearing noise std, rad (1°).
    pub bearing_std: f64,
    /// A waypoint is reached within this distance, m (1).
    pub waypoint_radius: f64,
    /// Laps of the course (1).
    pub laps: usize,
}

impl Default for SimConfig {
    fn default() -> Self {
        let deg = std::f64::consts::PI / 180.0;
        Self {
            speed: 3.0,
            wheelbase: 4.0,
            max_steering: 30.0 * deg,
            steering_rate: 20.0 * deg,
            dt: 0.025,
            observe_every: 8,
            max_range: 30.0,
            speed_std: 0.3,
            steering_std: 3.0 * deg,
            range_std: 0.1,
            bearing_std: deg,
            waypoint_radius: 1.0,
            laps: 1,
        }
    }
}

impl SimConfig {
    /// The vehicle model the filter runs, with the controls' noise.
    pub fn vehicle(&self) -> Result<Bicycle, Error> {
        Bicycle::new(self.wheelbase, self.speed_std, self.steering_std)
    }

    /// The sensor model the filter runs.
    pub fn sensor(&self) -> Result<RangeBearingSensor, Error> {
        RangeBearingSensor::new(self.range_std, self.bearing_std)
    }
}

/// Where the landmarks are and the course the vehicle drives.
#[derive(Clone, Debug, PartialEq)]
pub struct World {
    /// The landmarks (their index is their id).
    pub landmarks: Vec<Point>,
    /// The waypoints, driven in order and back to the first.
    pub waypoints: Vec<Point>,
}

impl World {
    /// Where the vehicle starts: on the first waypoint, heading for the
    /// second (`None` with fewer than two).
    pub fn start(&self) -> Option<Pose<f64>> {
        let (a, b) = (self.waypoints.first()?, self.waypoints.get(1)?);
        Some(Pose::new(a.x, a.y, (b.y - a.y).atan2(b.x - a.x)))
    }

    /// A course like Bailey's example map: a closed loop of 12 waypoints
    /// round a 120 × 80 m field, and `landmarks` points scattered within
    /// 25 m of it (seeded).
    pub fn course(landmarks: usize, seed: u64) -> World {
        Self::ellipse(landmarks, 1.0, seed)
    }

    /// A long course for large maps: the same loop stretched to about
    /// `landmarks · spacing` metres (at least [`course`](Self::course)'s
    /// 317), a waypoint every 26 m, the landmarks within 25 m of it, one per
    /// `spacing` metres of course on average (seeded). With `spacing` 2 m
    /// and Bailey's sensor a scan sees about 15 landmarks.
    pub fn long_course(landmarks: usize, spacing: f64, seed: u64) -> World {
        // the perimeter of the 120 × 80 m ellipse (Ramanujan), 317.2 m
        let (a, b) = (60.0_f64, 40.0_f64);
        let h = ((a - b) / (a + b)).powi(2);
        let perimeter = std::f64::consts::PI * (a + b) * (1.0 + 3.0 * h / (10.0 + (4.0 - 3.0 * h).sqrt()));
        Self::ellipse(landmarks, (landmarks as f64 * spacing / perimeter).max(1.0), seed)
    }

    fn ellipse(landmarks: usize, scale: f64, seed: u64) -> World {
        let count = (12.0 * scale).round() as usize;
        let waypoints = (0..count)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / count as f64;
                Vector2::new(60.0 * scale * a.cos(), 40.0 * scale * a.sin())
            })
            .collect();
        let mut rng = SplitMix64::new(seed);
        let landmarks = (0..landmarks)
            .map(|_| {
                let a = rng.uniform() * std::f64::consts::TAU;
                let off = 25.0 * (2.0 * rng.uniform() - 1.0);
                Vector2::new((60.0 * scale + off) * a.cos(), (40.0 * scale + off) * a.sin())
            })
            .collect();
        World { landmarks, waypoints }
    }
}

/// One control step of a simulation.
#[derive(Clone, Debug, PartialEq)]
pub struct SimStep {
    /// The vehicle's true pose after the step.
    pub truth: Pose<f64>,
    /// The controls the filter is given (the true ones plus noise).
    pub control: Steer,
    /// The scan at the end of the step, if any: each landmark's id and
    /// its noisy reading.
    pub readings: Option<Vec<(usize, RangeBearing<f64>)>>,
}

impl SimConfig {
    /// Checks the settings: every number finite, the speed, the control
    /// period, the steering limits, the range and the waypoint radius
    /// positive, the noises not negative, a scan every 1 or more steps.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidParameter`] naming the first that is not.
    pub fn check(&self) -> Result<(), Error> {
        let positive = [
            ("speed", self.speed),
            ("control period", self.dt),
            ("steering limit", self.max_steering),
            ("steering rate limit", self.steering_rate),
            ("sensor range", self.max_range),
            ("waypoint radius", self.waypoint_radius),
            ("wheelbase", self.wheelbase),
        ];
        for (what, value) in positive {
            if !(value > 0.0 && value.is_finite()) {
                return Err(Error::InvalidParameter { what, value, expected: "finite and positive" });
            }
        }
        let noises = [
            ("speed noise", self.speed_std),
            ("steering noise", self.steering_std),
            ("range noise", self.range_std),
            ("bearing noise", self.bearing_std),
        ];
        for (what, value) in noises {
            if !(value >= 0.0 && value.is_finite()) {
                return Err(Error::InvalidParameter { what, value, expected: "finite and not negative" });
            }
        }
        if self.observe_every == 0 {
            return Err(Error::InvalidParameter { what: "steps per scan", value: 0.0, expected: "at least 1" });
        }
        Ok(())
    }
}

/// Drives the course (Bailey's `compute_steering`: steer at the current
/// waypoint, rate- and angle-limited) from the first waypoint heading to
/// the second, and records every step. Deterministic for a seed. Stops
/// after `config.laps` laps, or a million steps.
///
/// # Errors
///
/// Those of [`SimConfig::check`]; [`Error::InvalidParameter`] for a world
/// with fewer than 2 waypoints or a non-finite waypoint or landmark.
pub fn simulate(world: &World, config: &SimConfig, seed: u64) -> Result<Vec<SimStep>, Error> {
    config.check()?;
    let Some(mut x) = world.start() else {
        let n = world.waypoints.len() as f64;
        return Err(Error::InvalidParameter { what: "waypoints", value: n, expected: "at least 2" });
    };
    if !world.waypoints.iter().chain(&world.landmarks).all(|p| p.is_finite()) {
        return Err(Error::NonFinite { what: "world point" });
    }
    let mut rng = SplitMix64::new(seed);
    let car = Bicycle::new(config.wheelbase, 0.0, 0.0)?;
    let w = &world.waypoints;
    let (mut target, mut laps, mut steering) = (1, 0, 0.0_f64);
    let mut steps = Vec::new();
    let max_steps = 1_000_000;
    while laps < config.laps && steps.len() < max_steps {
        let wp = w[target];
        if (wp.x - x.x).hypot(wp.y - x.y) < config.waypoint_radius {
            target = (target + 1) % w.len();
            if target == 1 {
                laps += 1;
            }
            continue;
        }
        let wanted = wrap_angle((wp.y - x.y).atan2(wp.x - x.x) - x.heading - steering);
        let most = config.steering_rate * config.dt;
        steering = (steering + wanted.clamp(-most, most)).clamp(-config.max_steering, config.max_steering);
        let truth = Steer { speed: config.speed, steering };
        x = car.predict::<f64>(&x, &truth, config.dt);
        x.normalize();
        let control = Steer {
            speed: truth.speed + config.speed_std * rng.normal(),
            steering: truth.steering + config.steering_std * rng.normal(),
        };
        let readings = ((steps.len() + 1) % config.observe_every == 0).then(|| {
            world
                .landmarks
                .iter()
                .enumerate()
                .filter_map(|(id, l)| {
                    let (dx, dy) = (l.x - x.x, l.y - x.y);
                    let ahead = dx * x.heading.cos() + dy * x.heading.sin() > 0.0;
                    let range = dx.hypot(dy);
                    (ahead && range < config.max_range).then(|| {
                        let z = RangeBearing {
                            range: range + config.range_std * rng.normal(),
                            bearing: wrap_angle(dy.atan2(dx) - x.heading + config.bearing_std * rng.normal()),
                        };
                        (id, z)
                    })
                })
                .collect()
        });
        steps.push(SimStep { truth: x, control, readings });
    }
    Ok(steps)
}

/// A filter's run over a simulation.
#[derive(Clone, Debug, Default)]
pub struct SimRun {
    /// `(time, NEES of the pose)` after every scan:
    /// `(x ⊟ x̂)ᵀ P_rr⁻¹ (x ⊟ x̂)`, 3 degrees of freedom.
    pub nees: Vec<(f64, f64)>,
    /// The estimated pose after every step.
    pub poses: Vec<Pose<f64>>,
    /// The final map: landmark id (the true one with known association),
    /// estimate and covariance.
    pub map: Vec<(u64, Point, nalgebra::Matrix2<f64>)>,
    /// Readings given to a landmark other than their own (by the map
    /// landmark's first reading), with association.
    pub wrong: usize,
    /// Readings fused or that made a landmark.
    pub used: usize,
    /// Local areas entered (with [`SimFilter::compressed`]).
    pub areas: usize,
}

/// How [`run_simulation`] runs the filter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimFilter {
    /// First-estimates Jacobians ([`Slam::with_first_estimates`]).
    pub first_estimates: bool,
    /// `None`: the true ids; otherwise how scans are associated (Bailey's
    /// gates).
    pub association: Option<Association>,
    /// Guivant and Nebot's compressed filter, with [`LocalAreas`] for the
    /// sensor's range.
    pub compressed: bool,
}

impl Default for SimFilter {
    /// First estimates, the true ids, the full filter.
    fn default() -> Self {
        Self { first_estimates: true, association: None, compressed: false }
    }
}

/// Runs EKF-SLAM over `steps` from the true start (zero covariance), with
/// the simulation's models, as `filter` says.
///
/// # Errors
///
/// Those of the filter's steps.
pub fn run_simulation(
    steps: &[SimStep],
    start: Pose<f64>,
    config: &SimConfig,
    filter: &SimFilter,
) -> Result<SimRun, Error> {
    let vehicle = config.vehicle()?;
    let sensor = config.sensor()?;
    let mut slam = Slam::new(GrowingEkf::<Pose<f64>, Point>::new(start, Matrix3::zeros())?)?;
    if filter.first_estimates {
        slam = slam.with_first_estimates();
    }
    let mut areas = if filter.compressed { Some(LocalAreas::new(config.max_range)?) } else { None };
    let association = filter.association;
    let mut run = SimRun::default();
    let mut owner: std::collections::HashMap<u64, usize> = std::collections::HashMap::new();
    for (k, step) in steps.iter().enumerate() {
        slam.predict_first_estimates(&vehicle, &step.control, config.dt)?;
        if let Some(readings) = &step.readings {
            if let Some(areas) = &mut areas {
                run.areas += usize::from(areas.follow(&mut slam)?);
            }
            let sightings: Vec<Sighting> = match association {
                None => {
                    readings.iter().map(|(id, z)| slam.observe(*id as u64, &sensor, z)).collect::<Result<_, _>>()?
                }
                Some(a) => {
                    let zs: Vec<RangeBearing<f64>> = readings.iter().map(|r| r.1).collect();
                    slam.scan(&sensor, &zs, a, &Gates::default())?
                }
            };
            for (s, (truth, _)) in sightings.iter().zip(readings) {
                match s {
                    Sighting::Made { id } => {
                        owner.insert(*id, *truth);
                        run.used += 1;
                    }
                    Sighting::Fused { id, .. } => {
                        run.used += 1;
                        run.wrong += usize::from(owner.get(id) != Some(truth));
                    }
                    _ => {}
                }
            }
            let e = step.truth.ominus(slam.robot());
            let p = slam.filter().fixed_covariance();
            let nees = Ldl::new(&p).map_or(f64::NAN, |f| f.quadratic(&e));
            run.nees.push(((k + 1) as f64 * config.dt, nees));
        }
        run.poses.push(*slam.robot());
    }
    slam.leave_area()?;
    run.map = slam.landmarks().map(|(id, b, p)| (id, *b, p)).collect();
    Ok(run)
}
