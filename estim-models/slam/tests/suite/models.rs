//! The sighting models' Jacobians three ways (derived by autodiff,
//! Bailey's closed forms, central differences), and SLAM with 3-D points
//! through the same generic code.

use approx::assert_relative_eq;
use estim_core::growing::GrowingEkf;
use estim_core::growing::InverseMeasurement;
use estim_core::jacobian::{central_difference, three_way_measurement};
use estim_core::random::SplitMix64;
use estim_core::space::Joint;
use estim_core::{Cov, Ldl, Measurement, Process, Real, Space, State};
use estim_robot::{Pose, RangeBearing};
use estim_slam::{PoseAndPoint, RangeBearingSensor, Sighting, Slam};
use nalgebra::{Matrix3, SMatrix, UnitQuaternion, Vector2, Vector3};
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn range_bearing_jacobians(x in -20.0..20.0f64, y in -20.0..20.0f64, h in -3.1..3.1f64, lx in -30.0..30.0f64, ly in -30.0..30.0f64) {
        prop_assume!((lx - x).hypot(ly - y) > 0.5);
        let j = PoseAndPoint::new(Pose::new(x, y, h), Vector2::new(lx, ly));
        let sensor = RangeBearingSensor::new(0.1, 0.01).unwrap().analytic();
        let t = three_way_measurement(&sensor, &j, 1e-6);
        assert_relative_eq!(t.derived, t.analytic.unwrap(), epsilon = 1e-10, max_relative = 1e-10);
        assert_relative_eq!(t.derived, t.numeric, epsilon = 1e-5, max_relative = 1e-5);
    }

    #[test]
    fn inverse_jacobians(x in -20.0..20.0f64, y in -20.0..20.0f64, h in -3.1..3.1f64, r in 0.5..30.0f64, b in -3.1..3.1f64) {
        let sensor = RangeBearingSensor::new(0.1, 0.01).unwrap().analytic();
        let (p, z) = (Pose::new(x, y, h), RangeBearing { range: r, bearing: b });
        let (gf, gz) = sensor.inverse_jacobian(&p, &z).unwrap();
        let at = Joint::<Pose<f64>, RangeBearing<f64>, 5>::new(p, z);
        let numeric = central_difference::<_, Vector2<f64>, _, 5, 2>(&at, 1e-6, |j| sensor.invert(&j.fixed, &j.block));
        assert_relative_eq!(gf, numeric.fixed_columns::<3>(0).into_owned(), epsilon = 1e-6);
        assert_relative_eq!(gz, numeric.fixed_columns::<2>(3).into_owned(), epsilon = 1e-6);
        // and the inverse inverts: h(x, g(x, z)) = z
        let seen = sensor.measure::<f64>(&PoseAndPoint::new(p, sensor.invert(&p, &z)));
        assert!((seen.range - r).abs() < 1e-9 && seen.ominus(&z).amax() < 1e-9);
    }
}

/// A body in 3-D: position and attitude (6 DOF).
#[derive(State, Clone, Copy, Debug)]
struct Body<T> {
    position: Vector3<T>,
    attitude: UnitQuaternion<T>,
}

/// Range, azimuth and elevation in the body frame.
#[derive(State, Clone, Copy, Debug, PartialEq)]
struct Rae<T> {
    range: T,
    #[angle]
    azimuth: T,
    #[angle]
    elevation: T,
}

/// A body moving by a known body-frame step with a known rotation.
struct Step {
    forward: Vector3<f64>,
    turn: Vector3<f64>,
}

struct Motion;

impl Process for Motion {
    type State = Body<f64>;
    type Input = Step;
    fn predict<T: Real>(&self, x: &Body<T>, u: &Step, _dt: f64) -> Body<T> {
        let forward = x.attitude * u.forward.map(T::from);
        Body { position: x.position + forward, attitude: x.attitude.oplus(&u.turn.map(T::from)) }
    }
    fn noise(&self, _x: &Body<f64>, _u: &Step, _dt: f64) -> Cov<Body<f64>> {
        SMatrix::<f64, 6, 6>::from_diagonal(&nalgebra::SVector::<f64, 6>::from_row_slice(&[
            1e-3, 1e-3, 1e-3, 1e-5, 1e-5, 1e-5,
        ]))
    }
}

struct Sensor3;

impl Measurement<Joint<Body<f64>, Vector3<f64>, 9>> for Sensor3 {
    type Output = Rae<f64>;
    fn measure<T: Real>(&self, j: &Joint<Body<T>, Vector3<T>, 9>) -> Rae<T> {
        let d = j.fixed.attitude.inverse() * (j.block - j.fixed.position);
        let horizontal = (d.x * d.x + d.y * d.y).sqrt();
        Rae { range: d.norm(), azimuth: d.y.atan2(d.x), elevation: d.z.atan2(horizontal) }
    }
    fn noise(&self, _x: &Joint<Body<f64>, Vector3<f64>, 9>) -> Cov<Rae<f64>> {
        Matrix3::from_diagonal(&Vector3::new(0.01, 1e-4, 1e-4))
    }
}

impl InverseMeasurement<Body<f64>, Vector3<f64>> for Sensor3 {
    type Reading = Rae<f64>;
    fn invert<T: Real>(&self, b: &Body<T>, z: &Rae<T>) -> Vector3<T> {
        let (se, ce) = z.elevation.sin_cos();
        let (sa, ca) = z.azimuth.sin_cos();
        let d = Vector3::new(z.range * ce * ca, z.range * ce * sa, z.range * se);
        b.position + b.attitude * d
    }
}

#[test]
fn three_d_points_through_the_same_generic_code() {
    // the derived H on the 9-direction joint space against central differences
    let j = Joint::<Body<f64>, Vector3<f64>, 9>::new(
        Body { position: Vector3::new(1.0, 2.0, 0.5), attitude: UnitQuaternion::from_euler_angles(0.1, -0.2, 0.7) },
        Vector3::new(8.0, 5.0, 3.0),
    );
    estim_core::jacobian::check_measurement_jacobian(&Sensor3, &j, 1e-6).unwrap();
    // a flight round 12 points above and below the path, known ids: every
    // landmark ends within 3σ of where it is, and the body within 3σ
    let mut rng = SplitMix64::new(3);
    let points: Vec<Vector3<f64>> = (0..12)
        .map(|k| {
            let a = k as f64 * std::f64::consts::TAU / 12.0;
            Vector3::new(15.0 * a.cos(), 15.0 * a.sin(), 4.0 * (rng.uniform() - 0.5))
        })
        .collect();
    let mut truth = Body {
        position: Vector3::new(10.0, 0.0, 0.0),
        attitude: UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2),
    };
    let mut slam =
        Slam::new(GrowingEkf::<Body<f64>, Vector3<f64>>::new(truth, SMatrix::<f64, 6, 6>::zeros()).unwrap()).unwrap();
    let step = Step { forward: Vector3::new(0.5, 0.0, 0.0), turn: Vector3::new(0.0, 0.0, 0.05) };
    for k in 0..250 {
        // the true body moves by the step with a little noise; the filter by the step
        let noisy = Step {
            forward: step.forward + Vector3::new(0.03 * rng.normal(), 0.03 * rng.normal(), 0.03 * rng.normal()),
            turn: step.turn + Vector3::new(0.003 * rng.normal(), 0.003 * rng.normal(), 0.003 * rng.normal()),
        };
        truth = Motion.predict::<f64>(&truth, &noisy, 0.1);
        slam.predict(&Motion, &step, 0.1).unwrap();
        if k % 2 == 0 {
            for (id, p) in points.iter().enumerate() {
                let mut z = Sensor3.measure::<f64>(&Joint::new(truth, *p));
                if z.range > 20.0 {
                    continue;
                }
                z.range += 0.1 * rng.normal();
                z.azimuth += 0.01 * rng.normal();
                z.elevation += 0.01 * rng.normal();
                let s = slam.observe(id as u64, &Sensor3, &z).unwrap();
                assert!(matches!(s, Sighting::Made { .. } | Sighting::Fused { .. }));
            }
        }
    }
    assert_eq!(slam.len(), 12);
    for (id, estimate, p) in slam.landmarks() {
        let e = points[id as usize] - estimate;
        let nees = Ldl::new(&p).unwrap().quadratic(&e);
        assert!(nees < 16.3, "landmark {id}: NEES {nees:.1} (χ²(3) 99.9 % is 16.3)");
    }
    let e = truth.ominus(slam.robot());
    let nees = Ldl::new(&slam.filter().fixed_covariance()).unwrap().quadratic(&e);
    assert!(nees < 22.5, "body NEES {nees:.1} (χ²(6) 99.9 % is 22.5)");
}

/// The reader against lines written to break it: each error names the line
/// it is on (counted by hand here), whatever the line endings or spacing.
#[test]
fn the_reader_names_the_bad_line() {
    use estim_slam::dataset::parse_dataset;
    let odo = "ODOMETRY 0 1 0.5 0 0.01 0.0001 0 0 4e-06 0 4e-06";
    let line_of = |text: &str| match parse_dataset(text.as_bytes()) {
        Err(estim_slam::DatasetError::Line { line, .. }) => Some(line),
        _ => None,
    };
    assert_eq!(line_of(&format!("{odo}\r\n{odo}\r\nODOMETRY 1 2 x 0 0 1 0 0 1 0 1\r\n")), Some(3));
    assert_eq!(line_of(&format!("{odo}\n\n\n\nLANDMARK 1 9 3 4 0.4 0 -0.4\n")), Some(5));
    assert_eq!(line_of(&format!("{odo} 7\n")), Some(1));
    assert_eq!(line_of("LANDMARK 1 9 3 4 0.4 0\n"), Some(1));
    assert_eq!(line_of(&format!("{odo}\nODOMETRY 1 2 \"0.5\" 0 0 1 0 0 1 0 1\n")), Some(2));
    // tabs, runs of spaces and a leading space read as GTSAM reads them
    let spaced = " ODOMETRY\t0 1   0.5 0 0.01 0.0001 0 0 4e-06 0 4e-06\r\n";
    let d = parse_dataset(spaced.as_bytes()).unwrap();
    assert_eq!(d.odometry_count(), 1);
    let d = parse_dataset(format!("{odo}\r\n\r\nLANDMARK 1 9 3 4 0.4 0 0.4\r\n").as_bytes()).unwrap();
    assert!(matches!(d.records[1], estim_slam::Record::Landmark { line: 3, .. }));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The point sensor's derived `H` against its closed form
    /// (`∂/∂p = -Rᵀ`, `∂/∂θ = [-s dx + c dy, -c dx - s dy]`, `∂/∂l = Rᵀ`)
    /// and against central differences; its derived inverse Jacobians
    /// against `∂g/∂f = [I | R' z]`, `∂g/∂z = R`; and `h(x, g(x, z)) = z`.
    #[test]
    fn point_sensor_jacobians(x in -20.0..20.0f64, y in -20.0..20.0f64, h in -3.1..3.1f64, zx in -30.0..30.0f64, zy in -30.0..30.0f64) {
        use estim_core::jacobian::check_measurement_jacobian;
        use estim_slam::PointSensor;
        let sensor = PointSensor::new(nalgebra::Matrix2::new(0.2, 0.05, 0.05, 0.1)).unwrap();
        let (p, z) = (Pose::new(x, y, h), Vector2::new(zx, zy));
        let l = sensor.invert(&p, &z);
        let j = PoseAndPoint::new(p, l);
        prop_assert!((sensor.measure::<f64>(&j) - z).amax() < 1e-9);
        let (s, c) = h.sin_cos();
        let (dx, dy) = (l.x - x, l.y - y);
        #[rustfmt::skip]
        let closed = SMatrix::<f64, 2, 5>::new(
            -c, -s, -s * dx + c * dy, c, s,
            s, -c, -c * dx - s * dy, -s, c,
        );
        let derived = estim_core::jacobian::measurement_jacobian::<_, _, 5, 2>(&sensor, &j).1;
        assert_relative_eq!(derived, closed, epsilon = 1e-12, max_relative = 1e-12);
        prop_assert!(check_measurement_jacobian(&sensor, &j, 1e-5).is_ok());
        // the derived inverse Jacobians, seen in the new landmark's
        // covariance G_f P G_fᵀ + G_z R G_zᵀ
        #[rustfmt::skip]
        let gf = SMatrix::<f64, 2, 3>::new(1.0, 0.0, -s * zx - c * zy, 0.0, 1.0, c * zx - s * zy);
        let gz = nalgebra::Matrix2::new(c, -s, s, c);
        let pose_cov = Matrix3::new(0.3, 0.01, 0.02, 0.01, 0.2, -0.01, 0.02, -0.01, 0.05);
        let mut slam = Slam::new(GrowingEkf::new(p, pose_cov).unwrap()).unwrap();
        slam.observe(1, &sensor, &z).unwrap();
        let (made, pbb) = slam.landmark(1).unwrap();
        assert_relative_eq!(*made, l, epsilon = 1e-12);
        let expected = gf * pose_cov * gf.transpose() + gz * sensor.noise_covariance() * gz.transpose();
        assert_relative_eq!(pbb, expected, epsilon = 1e-12, max_relative = 1e-10);
    }
}

/// A point sensor's noise must be a covariance: non-finite, asymmetric,
/// indefinite and zero matrices are refused by name.
#[test]
fn point_sensor_refuses_a_bad_noise() {
    use estim_core::Error;
    use estim_slam::PointSensor;
    use nalgebra::Matrix2;
    assert!(matches!(PointSensor::new(Matrix2::new(f64::NAN, 0.0, 0.0, 1.0)), Err(Error::NonFinite { .. })));
    for bad in
        [Matrix2::new(1.0, 0.5, 0.4, 1.0), Matrix2::new(1.0, 2.0, 2.0, 1.0), Matrix2::zeros(), -Matrix2::identity()]
    {
        assert!(matches!(PointSensor::new(bad), Err(Error::NotPositiveDefinite { .. })), "{bad}");
    }
    // and so is a snapshot that carries one
    let good = PointSensor::new(Matrix2::new(0.2, 0.05, 0.05, 0.1)).unwrap();
    let json = estim_core::snapshot::to_json(&good).unwrap();
    assert_eq!(estim_core::snapshot::from_json::<PointSensor>(&json).unwrap(), good);
    let tampered = json.replace("0.2", "-0.2");
    assert_ne!(tampered, json);
    assert!(matches!(estim_core::snapshot::from_json::<PointSensor>(&tampered), Err(Error::Snapshot { .. })));
}

/// A run with a noise factor that is not finite and positive is refused by
/// name before anything is fused, and the per-sighting assignments follow
/// the file (known ids: each sighting to its own id).
#[test]
fn a_bad_noise_factor_is_refused_and_assignments_follow_the_file() {
    use estim_slam::dataset::parse_dataset;
    use estim_slam::{DatasetError, NoiseScale, RunOptions, SensorModel, run_slam};
    let text = "ODOMETRY 0 1 1 0 0 0.01 0 0 0.01 0 0.001\nLANDMARK 1 7 5 1 0.1 0 0.1\nLANDMARK 1 8 3 -2 0.1 0 0.1\n";
    let data = parse_dataset(text.as_bytes()).unwrap();
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let options = RunOptions { sensor_scale: bad, ..RunOptions::default() };
        let err = run_slam(&data, &options).unwrap_err();
        assert!(matches!(&err, DatasetError::Line { message, .. } if message.contains("sensor noise factor")), "{err}");
    }
    for sensor in [SensorModel::Gtsam, SensorModel::Point] {
        let options = RunOptions { sensor, odometry_scale: NoiseScale::Given(1.0), ..RunOptions::default() };
        let run = run_slam(&data, &options).unwrap();
        assert_eq!(run.assignments, [(2, 7, Some(7)), (3, 8, Some(8))]);
        // the point sensor puts the tree where the file says: 1 m ahead of
        // the origin plus (5, 1) in the robot's frame
        let (_, at, _) = run.landmarks.iter().find(|l| l.0 == 7).unwrap();
        assert!((at - Vector2::new(6.0, 1.0)).norm() < 1e-9, "{sensor:?}: {at}");
    }
}
