//! A whole dataset through EKF-SLAM, or through odometry alone: the poses at
//! every pose id, the map at every landmark id, and the counts of what
//! became of the sightings.

use crate::area::LocalAreas;
use crate::association::{Association, Gates};
use crate::dataset::{Dataset, DatasetError, Record};
use crate::map::{Sighting, Slam};
use crate::sensor::{Point, PointSensor, PoseAndPoint, RangeBearingSensor};
use estim_core::Process;
use estim_core::growing::GrowingEkf;
use estim_core::growing::InverseMeasurement;
use estim_core::{Measurement, State};
use estim_robot::{Compounding, Pose, RangeBearing};
use nalgebra::{Matrix2, Matrix3};
use std::collections::HashMap;

/// The result of a run: poses by id in the order visited, the map, and
/// what became of the sightings.
#[derive(Clone, Debug, Default)]
pub struct Run {
    /// Every pose id of the file, with the estimate when the robot was
    /// there (filtered: the map seen up to then), in order.
    pub poses: Vec<(u64, Pose<f64>)>,
    /// The final map: a landmark id, its estimate and covariance. With
    /// known association the ids are the file's; otherwise each map
    /// landmark carries the file id most of its sightings had, and only
    /// the landmark with most of a file id's sightings is listed for it.
    pub landmarks: Vec<(u64, Point, Matrix2<f64>)>,
    /// Landmarks made.
    pub made: usize,
    /// Sightings fused into a landmark.
    pub fused: usize,
    /// Sightings the gates refused (paired with nothing and too near a
    /// landmark to make one, or refused by the sensor's gate).
    pub rejected: usize,
    /// Landmarks pruned for being seen too rarely.
    pub pruned: usize,
    /// The share of sightings given to the map landmark of their own file
    /// id (the one with most of that id's sightings, whose own majority is
    /// that id), the making one included: 1 with known association.
    pub association_agreement: f64,
    /// The final robot covariance.
    pub robot_covariance: Matrix3<f64>,
    /// The factor the odometry covariances were run with.
    pub odometry_scale: f64,
    /// `Σ ln N(y; 0, S)` over the fused sightings.
    pub log_likelihood: f64,
    /// Local areas entered (with [`RunOptions::compressed`]).
    pub areas: usize,
    /// Every sighting in file order: its line, its file id, and the map
    /// landmark it was fused into or made (`None`: refused or ignored).
    /// With known association the map ids are the file's.
    pub assignments: Vec<(u64, u64, Option<u64>)>,
}

/// The factor on the file's odometry covariances.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum NoiseScale {
    /// This factor (1: the file's covariances as they are).
    Given(f64),
    /// The factor of greatest innovation likelihood, `Σ ln N(y; 0, S)` over
    /// every fused sighting (the prediction-error decomposition of the
    /// measurements' likelihood, Schweppe 1965; Bar-Shalom, Li and
    /// Kirubarajan 2001, 10.3), on a grid of 9 factors from 1 to 100 (four
    /// per decade). Only with known association, whose likelihoods compare
    /// across factors; with association it is the file's (factor 1).
    MaxLikelihood,
}

/// How a dataset is run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunOptions {
    /// `None`: the file's landmark ids; otherwise how scans are associated.
    pub association: Option<Association>,
    /// The gates of association and landmark making.
    pub gates: Gates,
    /// First-estimates Jacobians ([`Slam::with_first_estimates`]).
    pub first_estimates: bool,
    /// Gauss-Newton steps per update ([`Slam::with_iterations`]; 1 is the
    /// plain EKF; not used with first estimates, whose `H` is fixed).
    pub iterations: usize,
    /// The factor on the odometry covariances.
    pub odometry_scale: NoiseScale,
    /// Guivant and Nebot's compressed filter ([`LocalAreas`], for a sensor
    /// whose range is the file's farthest sighting): the same estimate as
    /// the full filter, to rounding, at the local area's cost per reading.
    pub compressed: bool,
    /// How a sighting is modelled.
    pub sensor: SensorModel,
    /// The factor on the file's sighting covariances (1: as the file
    /// gives them). On Victoria Park the innovation likelihood with known
    /// association grows as it falls to about 0.03 (`docs/performance.md`):
    /// the file's sighting noise is far larger than the sightings' scatter.
    pub sensor_scale: f64,
}

/// How a file's sighting (a vehicle-frame point and its covariance) is
/// modelled.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SensorModel {
    /// Range and bearing with GTSAM's noise ([`gtsam_sensor`]): the model
    /// GTSAM's own examples, and the batch solution runs are scored
    /// against, use.
    #[default]
    Gtsam,
    /// The point as the file gives it, with the file's covariance
    /// ([`PointSensor`]).
    Point,
}

impl Default for RunOptions {
    /// Known association, Bailey's gates, first-estimates Jacobians, the
    /// odometry noise's factor of greatest likelihood (on Victoria Park,
    /// first estimates bring the map from 19 m to 4 m RMS of the batch
    /// optimum and the tuned noise on to 2: `tests/suite/victoria_park.rs`,
    /// `docs/performance.md`).
    fn default() -> Self {
        Self {
            association: None,
            gates: Gates::default(),
            first_estimates: true,
            iterations: 1,
            odometry_scale: NoiseScale::MaxLikelihood,
            compressed: false,
            sensor: SensorModel::Gtsam,
            sensor_scale: 1.0,
        }
    }
}

/// GTSAM's range-bearing noise for a sighting whose vehicle-frame point has
/// covariance `c`: `σ_r = √c₁₁`, `σ_b = √(c₁₁ / 10)` (its
/// `examples/Data/victoria_park.txt` reader: 0.63 m and 0.2 rad there).
pub fn gtsam_sensor(c: &Matrix2<f64>) -> Result<RangeBearingSensor, estim_core::Error> {
    RangeBearingSensor::new(c[(0, 0)].sqrt(), (c[(0, 0)] / 10.0).sqrt())
}

/// The range of the farthest sighting (1 m if there is none).
fn farthest(data: &Dataset) -> f64 {
    data.records
        .iter()
        .filter_map(|r| if let Record::Landmark { at, .. } = r { Some(at.norm()) } else { None })
        .fold(1.0, f64::max)
}

/// A sighting's vehicle-frame point as range and bearing.
pub fn reading(at: &Point) -> RangeBearing<f64> {
    RangeBearing { range: at.norm(), bearing: at.y.atan2(at.x) }
}

fn line_error(line: u64, message: impl std::fmt::Display) -> DatasetError {
    DatasetError::Line { line, message: message.to_string() }
}

/// Refuses an odometry record that does not start where the robot is.
fn check_from(line: u64, from: u64, at: u64) -> Result<(), DatasetError> {
    if from == at {
        Ok(())
    } else {
        Err(line_error(line, format!("odometry from pose {from}, but the robot is at pose {at}")))
    }
}

/// Where the run starts: the first odometry record's start pose.
fn first_pose(data: &Dataset) -> u64 {
    data.records
        .iter()
        .map(|r| match r {
            Record::Odometry { from, .. } => *from,
            Record::Landmark { pose, .. } => *pose,
        })
        .next()
        .unwrap_or(0)
}

/// Odometry alone: every pose compounded from the first, at the origin.
///
/// # Errors
///
/// [`DatasetError::Line`] for an odometry record that does not start where
/// the robot is.
pub fn dead_reckoning(data: &Dataset) -> Result<Vec<(u64, Pose<f64>)>, DatasetError> {
    let mut at = first_pose(data);
    let mut x = Pose::new(0.0, 0.0, 0.0);
    let mut poses = vec![(at, x)];
    for r in &data.records {
        if let Record::Odometry { line, from, to, increment } = r {
            check_from(*line, *from, at)?;
            x = Compounding.predict::<f64>(&x, increment, 0.0);
            at = *to;
            poses.push((at, x));
        }
    }
    Ok(poses)
}

/// EKF-SLAM over a whole dataset: pose increments through
/// [`Compounding`], the sightings of each pose as one scan (range and
/// bearing with GTSAM's noise, [`gtsam_sensor`]), associated by their file
/// ids or as `options` say. The robot starts at the origin with zero
/// covariance.
///
/// # Errors
///
/// [`DatasetError::Line`] for a record out of order (odometry that does not
/// start at the robot, a sighting from another pose) or one the filter
/// refuses, naming the line.
pub fn run_slam(data: &Dataset, options: &RunOptions) -> Result<Run, DatasetError> {
    match (options.odometry_scale, options.association) {
        (NoiseScale::Given(k), _) => run_scaled(data, options, k),
        (NoiseScale::MaxLikelihood, Some(_)) => run_scaled(data, options, 1.0),
        (NoiseScale::MaxLikelihood, None) => {
            let mut best = run_scaled(data, options, 1.0)?;
            for k in 1..=8 {
                let run = run_scaled(data, options, 10f64.powf(k as f64 / 4.0))?;
                if run.log_likelihood > best.log_likelihood {
                    best = run;
                }
            }
            Ok(best)
        }
    }
}

fn run_scaled(data: &Dataset, options: &RunOptions, odometry_scale: f64) -> Result<Run, DatasetError> {
    for (what, k) in [("odometry", odometry_scale), ("sensor", options.sensor_scale)] {
        if !(k > 0.0 && k.is_finite()) {
            return Err(line_error(0, format!("{what} noise factor {k} is not finite and positive")));
        }
    }
    let (association, gates) = (options.association, &options.gates);
    let start = GrowingEkf::<Pose<f64>, Point>::new(Pose::new(0.0, 0.0, 0.0), Matrix3::zeros())
        .map_err(|e| line_error(0, e))?;
    let mut slam = Slam::new(start).map_err(|e| line_error(0, e))?.with_iterations(options.iterations);
    if options.first_estimates {
        slam = slam.with_first_estimates();
    }
    let mut areas =
        if options.compressed { Some(LocalAreas::new(farthest(data)).map_err(|e| line_error(0, e))?) } else { None };
    let mut at = first_pose(data);
    let mut run = Run { poses: vec![(at, *slam.robot())], odometry_scale, ..Run::default() };
    // the sightings of the pose the robot is at: (line, file id, point, covariance)
    let mut scan: Vec<(u64, u64, Point, Matrix2<f64>)> = Vec::new();
    // file ids of the sightings each map landmark took
    let mut taken: HashMap<u64, Vec<u64>> = HashMap::new();
    for r in data.records.iter().map(Some).chain([None]) {
        if !matches!(r, Some(Record::Landmark { .. })) && !scan.is_empty() {
            if let Some(areas) = &mut areas {
                run.areas += usize::from(areas.follow(&mut slam).map_err(|e| line_error(scan[0].0, e))?);
            }
            let before = slam.len();
            let k = options.sensor_scale;
            let sightings = match options.sensor {
                SensorModel::Gtsam => {
                    fuse_scan(&mut slam, &scan, |c| gtsam_sensor(&(c * k)), reading, association, gates)
                }
                SensorModel::Point => {
                    fuse_scan(&mut slam, &scan, |c| PointSensor::new(c * k), |p| *p, association, gates)
                }
            }?;
            tally(&sightings, &scan, &mut run, &mut taken);
            // what a scan made and no longer is in the map was pruned
            run.pruned += before + sightings.iter().filter(|s| matches!(s, Sighting::Made { .. })).count() - slam.len();
            scan.clear();
        }
        match r {
            Some(Record::Odometry { line, from, to, increment }) => {
                check_from(*line, *from, at)?;
                let mut increment = *increment;
                increment.covariance *= odometry_scale;
                slam.predict_first_estimates(&Compounding, &increment, 0.0).map_err(|e| line_error(*line, e))?;
                at = *to;
                run.poses.push((at, *slam.robot()));
            }
            Some(Record::Landmark { line, pose, landmark, at: point, covariance }) => {
                if *pose != at {
                    return Err(line_error(
                        *line,
                        format!("a sighting from pose {pose}, but the robot is at pose {at}"),
                    ));
                }
                scan.push((*line, *landmark, *point, *covariance));
            }
            None => {}
        }
    }
    // the poses as filtered, then the map as it ended
    slam.leave_area().map_err(|e| line_error(0, e))?;
    run.robot_covariance = slam.filter().fixed_covariance();
    finish_map(&slam, association.is_some(), &taken, &mut run);
    Ok(run)
}

/// The scan's sightings fused (known association) or associated and fused,
/// each with the sensor `sensor` makes of its covariance and the reading
/// `read` makes of its point.
fn fuse_scan<M, Z>(
    slam: &mut Slam<Pose<f64>, Point>,
    scan: &[(u64, u64, Point, Matrix2<f64>)],
    sensor: impl Fn(&Matrix2<f64>) -> Result<M, estim_core::Error>,
    read: impl Fn(&Point) -> Z,
    association: Option<Association>,
    gates: &Gates,
) -> Result<Vec<Sighting>, DatasetError>
where
    M: Measurement<PoseAndPoint, Output = Z> + InverseMeasurement<Pose<f64>, Point, Reading = Z>,
    Z: State<Dim = nalgebra::Const<2>>,
{
    let sensors: Vec<M> =
        scan.iter().map(|(line, _, _, c)| sensor(c).map_err(|e| line_error(*line, e))).collect::<Result<_, _>>()?;
    let readings: Vec<Z> = scan.iter().map(|s| read(&s.2)).collect();
    match association {
        None => scan
            .iter()
            .zip(sensors.iter().zip(&readings))
            .map(|((line, id, _, _), (sensor, z))| slam.observe(*id, sensor, z).map_err(|e| line_error(*line, e)))
            .collect(),
        // one sensor per scan: the file gives every sighting of a pose the
        // same noise (a scan of mixed noise is associated with its first
        // line's)
        Some(method) => slam.scan(&sensors[0], &readings, method, gates).map_err(|e| line_error(scan[0].0, e)),
    }
}

/// Counts what became of a scan's sightings, and which file ids each map
/// landmark took.
fn tally(
    sightings: &[Sighting],
    scan: &[(u64, u64, Point, Matrix2<f64>)],
    run: &mut Run,
    taken: &mut HashMap<u64, Vec<u64>>,
) {
    for (s, (line, file_id, _, _)) in sightings.iter().zip(scan) {
        let landmark = match s {
            Sighting::Made { id } | Sighting::Fused { id, .. } => Some(*id),
            Sighting::Gated { .. } | Sighting::Ignored => None,
        };
        run.assignments.push((*line, *file_id, landmark));
        match s {
            Sighting::Made { id } => {
                run.made += 1;
                taken.entry(*id).or_default().push(*file_id);
            }
            Sighting::Fused { id, fused } => {
                run.fused += 1;
                run.log_likelihood += fused.log_likelihood;
                taken.entry(*id).or_default().push(*file_id);
            }
            Sighting::Gated { .. } | Sighting::Ignored => run.rejected += 1,
        }
    }
}

/// The map by file id, and the share of sightings that went to their own
/// file id's landmark.
fn finish_map(slam: &Slam<Pose<f64>, Point>, associated: bool, taken: &HashMap<u64, Vec<u64>>, run: &mut Run) {
    let total = taken.values().map(Vec::len).sum::<usize>() + run.rejected;
    if !associated {
        run.landmarks = slam.landmarks().map(|(id, b, p)| (id, *b, p)).collect();
        run.association_agreement = if total == 0 { 1.0 } else { (total - run.rejected) as f64 / total as f64 };
        return;
    }
    // each map landmark's majority file id, then each file id's landmark:
    // the one with most of its sightings
    let mut best: HashMap<u64, (u64, usize)> = HashMap::new();
    for (&map_id, files) in taken {
        if slam.landmark(map_id).is_none() {
            continue;
        }
        let mut counts: HashMap<u64, usize> = HashMap::new();
        for f in files {
            *counts.entry(*f).or_default() += 1;
        }
        let Some((&majority, &n)) = counts.iter().max_by_key(|(f, c)| (**c, std::cmp::Reverse(**f))) else {
            continue;
        };
        let entry = best.entry(majority).or_insert((map_id, 0));
        if n > entry.1 || (n == entry.1 && map_id < entry.0) {
            *entry = (map_id, n);
        }
    }
    run.association_agreement =
        if total == 0 { 1.0 } else { best.values().map(|(_, n)| n).sum::<usize>() as f64 / total as f64 };
    let mut landmarks: Vec<(u64, Point, Matrix2<f64>)> = best
        .iter()
        .filter_map(|(&file_id, &(map_id, _))| slam.landmark(map_id).map(|(b, p)| (file_id, *b, p)))
        .collect();
    landmarks.sort_by_key(|l| l.0);
    run.landmarks = landmarks;
}
