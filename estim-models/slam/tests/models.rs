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
