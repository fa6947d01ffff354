//! The compressed filter (Guivant and Nebot, IEEE T-RA 17(3), 2001) under
//! EKF-SLAM, against the second method the paper names: the full filter on
//! the same readings. The paper's claim is that the compressed filter,
//! once its area is left, gives the full filter's estimate exactly; here
//! to rounding: 1e-7 m over whole runs of thousands of steps, on maps some
//! hundreds of metres across (about 1e-9 relative; the two filters sum the
//! same corrections in different orders), and covariances to 1e-9 of
//! their size.

use estim_core::Error;
use estim_core::growing::GrowingEkf;
use estim_robot::{Compounding, Increment, Pose, RangeBearing};
use estim_slam::{
    Association, NoiseScale, RangeBearingSensor, RunOptions, Sighting, SimConfig, SimFilter, Slam, World, read_dataset,
    run_simulation, run_slam, simulate,
};
use nalgebra::{Matrix3, Vector2, Vector3};
use std::path::PathBuf;

fn max_pose_difference(a: &[Pose<f64>], b: &[Pose<f64>]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(p, q)| ((p.x - q.x).powi(2) + (p.y - q.y).powi(2)).sqrt().max((p.heading - q.heading).abs()))
        .fold(0.0, f64::max)
}

/// On the simulator (a Bailey course stretched to 720 m with 120
/// landmarks, areas of 75 m radius; 2 laps, so that areas are re-entered
/// with landmarks made in earlier ones), with the true ids and with JCBB, the
/// compressed run's poses and map are the full run's: JCBB sees only the
/// area's landmarks, which hold every landmark in range, so it pairs alike.
#[test]
fn on_the_simulator_the_compressed_run_is_the_full_run() {
    let world = World::long_course(120, 6.0, 5);
    let cfg = SimConfig { laps: 2, ..SimConfig::default() };
    let steps = simulate(&world, &cfg, 9).unwrap();
    let start = world.start().unwrap();
    for filter in [
        SimFilter::default(),
        SimFilter { first_estimates: false, ..SimFilter::default() },
        SimFilter { association: Some(Association::Jcbb), ..SimFilter::default() },
    ] {
        let full = run_simulation(&steps, start, &cfg, &filter).unwrap();
        let compressed = run_simulation(&steps, start, &cfg, &SimFilter { compressed: true, ..filter }).unwrap();
        let d = max_pose_difference(&full.poses, &compressed.poses);
        assert!(d < 1e-8, "{filter:?}: poses differ by {d:e}");
        assert_eq!(full.map.len(), compressed.map.len(), "{filter:?}");
        let mut a = full.map.clone();
        let mut b = compressed.map.clone();
        a.sort_by_key(|m| m.0);
        b.sort_by_key(|m| m.0);
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(x.0, y.0);
            assert!(
                (x.1 - y.1).norm() < 1e-7 && (x.2 - y.2).amax() < 1e-9 * x.2.amax().max(1.0),
                "{filter:?}: landmark {}: {} {} {}",
                x.0,
                (x.1 - y.1).norm(),
                (x.2 - y.2).amax(),
                x.2.amax()
            );
        }
        assert_eq!((full.wrong, full.used), (compressed.wrong, compressed.used), "{filter:?}");
    }
}

/// Victoria Park with the file's tree ids: the same poses and map as the
/// full filter.
#[test]
fn on_victoria_park_the_compressed_run_is_the_full_run() {
    let file = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/victoria_park/victoria_park.txt");
    let data = read_dataset(file).unwrap();
    let options = RunOptions { odometry_scale: NoiseScale::Given(31.6), ..RunOptions::default() };
    let full = run_slam(&data, &options).unwrap();
    let compressed = run_slam(&data, &RunOptions { compressed: true, ..options }).unwrap();
    let poses = |r: &estim_slam::Run| r.poses.iter().map(|p| p.1).collect::<Vec<_>>();
    let d = max_pose_difference(&poses(&full), &poses(&compressed));
    assert!(d < 1e-8, "poses differ by {d:e}");
    assert_eq!(full.landmarks.len(), 151);
    for (x, y) in full.landmarks.iter().zip(&compressed.landmarks) {
        assert_eq!(x.0, y.0);
        assert!((x.1 - y.1).norm() < 1e-8 && (x.2 - y.2).amax() < 1e-8, "tree {}", x.0);
    }
}

/// Three trees mapped from the origin, an area holding the first two.
fn mapped() -> (Slam<Pose<f64>, Vector2<f64>>, RangeBearingSensor) {
    let sensor = RangeBearingSensor::new(0.1, 0.01).unwrap();
    let mut slam = Slam::new(GrowingEkf::new(Pose::new(0.0, 0.0, 0.0), Matrix3::zeros()).unwrap()).unwrap();
    for (id, b) in [(10, 0.3), (11, -0.2), (12, 1.4)] {
        slam.observe(id, &sensor, &RangeBearing { range: 8.0, bearing: b }).unwrap();
    }
    let step = Increment {
        dx: 1.0,
        dy: 0.0,
        dtheta: 0.0,
        covariance: Matrix3::from_diagonal(&Vector3::new(0.01, 0.01, 1e-4)),
    };
    slam.predict(&Compounding, &step, 0.0).unwrap();
    (slam, sensor)
}

/// A reading of a landmark outside the area leaves the area and fuses it
/// as the full filter would; removal and unknown ids behave.
#[test]
fn readings_outside_the_area_removal_and_unknown_ids() {
    let (mut full, sensor) = mapped();
    let mut slam = full.clone();
    assert!(matches!(slam.enter_area(&[10, 99]), Err(Error::InvalidParameter { .. })));
    assert!(matches!(slam.enter_area(&[10, 10]), Err(Error::InvalidParameter { .. })));
    assert!(!slam.in_area());
    slam.enter_area(&[10, 11]).unwrap();
    assert_eq!((slam.len(), slam.landmarks().count()), (3, 2));
    assert!(slam.landmark(12).is_none(), "outside the area");
    let z = RangeBearing { range: 7.1, bearing: 0.33 };
    slam.observe(10, &sensor, &z).unwrap();
    full.observe(10, &sensor, &z).unwrap();
    // a new tree made in the area, then tree 12 seen: the area is left first
    let new = RangeBearing { range: 5.0, bearing: -1.0 };
    assert_eq!(slam.observe(13, &sensor, &new).unwrap(), Sighting::Made { id: 13 });
    full.observe(13, &sensor, &new).unwrap();
    let far = RangeBearing { range: 7.5, bearing: 1.5 };
    assert!(matches!(slam.observe(12, &sensor, &far).unwrap(), Sighting::Fused { id: 12, .. }));
    full.observe(12, &sensor, &far).unwrap();
    assert!(!slam.in_area());
    for id in [10, 11, 12, 13] {
        let (a, b) = (slam.landmark(id).unwrap(), full.landmark(id).unwrap());
        assert!((a.0 - b.0).norm() < 1e-12 && (a.1 - b.1).amax() < 1e-12, "tree {id}");
    }
    // removal in an area leaves it first
    slam.enter_area(&[13]).unwrap();
    assert!(slam.remove(11).is_some());
    assert!(!slam.in_area());
    assert_eq!(slam.len(), 3);
    assert!(slam.landmark(11).is_none() && slam.landmark(13).is_some());
}
