//! Data association on scenes built for it.
//!
//! The known negative case of nearest neighbour (Neira and Tardós, IEEE
//! T-RA 17(6), 2001, section I): when the robot's own error shifts every
//! predicted landmark the same way, a reading can lie nearer a wrong
//! landmark than its own; taken alone it pairs wrongly, while the scan's
//! readings taken together are only consistent with the true pairing.

use estim_core::Measurement;
use estim_core::growing::GrowingEkf;
use estim_robot::{Compounding, Increment, Pose, RangeBearing};
use estim_slam::{Association, Gates, RangeBearingSensor, Sighting, Slam};
use nalgebra::{Matrix3, Vector2, Vector3};

/// Two trees 2 m apart, 10 m ahead, mapped precisely from the origin; then
/// odometry that wrongly says the robot moved 1.2 m left (it did not), with
/// a 1.5 m standard deviation across. The robot reads both trees from
/// where it really is.
/// The map, the sensor and the two readings.
type Scene = (Slam<Pose<f64>, Vector2<f64>>, RangeBearingSensor, [RangeBearing<f64>; 2]);

fn scene() -> Scene {
    let precise = RangeBearingSensor::new(0.01, 0.001).unwrap();
    let sensor = RangeBearingSensor::new(0.3, 0.01).unwrap();
    let mut slam = Slam::new(GrowingEkf::new(Pose::new(0.0, 0.0, 0.0), Matrix3::zeros()).unwrap()).unwrap();
    let trees = [Vector2::new(10.0, 1.0), Vector2::new(10.0, -1.0)];
    let at_origin =
        |t: &Vector2<f64>| precise.measure::<f64>(&estim_slam::PoseAndPoint::new(Pose::new(0.0, 0.0, 0.0), *t));
    for (id, t) in trees.iter().enumerate() {
        slam.observe(id as u64, &precise, &at_origin(t)).unwrap();
    }
    let wrong = Increment {
        dx: 0.0,
        dy: 1.2,
        dtheta: 0.0,
        covariance: Matrix3::from_diagonal(&Vector3::new(0.01, 2.25, 1e-6)),
    };
    slam.predict(&Compounding, &wrong, 0.0).unwrap();
    let readings = trees.map(|t| sensor.measure::<f64>(&estim_slam::PoseAndPoint::new(Pose::new(0.0, 0.0, 0.0), t)));
    (slam, sensor, readings)
}

fn fused_into(s: &Sighting) -> Option<u64> {
    match s {
        Sighting::Fused { id, .. } => Some(*id),
        _ => None,
    }
}

#[test]
fn nearest_neighbour_takes_the_wrong_tree_and_jcbb_does_not() {
    let (mut nn, sensor, readings) = scene();
    let mut jcbb = nn.clone();
    let by_nn = nn.scan(&sensor, &readings, Association::NearestNeighbour, &Gates::default()).unwrap();
    let by_jcbb = jcbb.scan(&sensor, &readings, Association::Jcbb, &Gates::default()).unwrap();
    // both readings nearest tree 0: nearest neighbour gives it both
    assert_eq!(by_nn.iter().map(fused_into).collect::<Vec<_>>(), [Some(0), Some(0)]);
    // JCBB pairs each with its own
    assert_eq!(by_jcbb.iter().map(fused_into).collect::<Vec<_>>(), [Some(0), Some(1)]);
    // and the robot comes back towards where it is (y = 0)
    assert!(jcbb.robot().y.abs() < 0.2, "JCBB robot at y = {}", jcbb.robot().y);
    assert!(nn.robot().y.abs() > jcbb.robot().y.abs());
}

#[test]
fn a_reading_far_from_every_landmark_makes_one_and_one_in_between_is_ignored() {
    let (mut slam, sensor, _) = scene();
    let gates = Gates::default();
    // 30 m to the right: outside every gate, a new landmark (id 2)
    let far = RangeBearing { range: 30.0, bearing: -1.0 };
    assert_eq!(slam.scan(&sensor, &[far], Association::Jcbb, &gates).unwrap(), [Sighting::Made { id: 2 }]);
    // a reading with NIS between the gates against tree 0 is ignored
    let x = slam.filter().joint::<5>(0).unwrap();
    let mut z = sensor.measure::<f64>(&x);
    z.range += 1.2; // (1.2 / 0.3)² = 16 from the range alone, inside 25
    let out = slam.scan(&sensor, &[z], Association::NearestNeighbour, &gates).unwrap();
    assert_eq!(out, [Sighting::Ignored]);
    assert_eq!(slam.len(), 3);
}

#[test]
fn landmarks_seen_too_rarely_are_pruned() {
    let (mut slam, sensor, readings) = scene();
    let gates = Gates { min_sightings: 2, probation: 1, ..Gates::default() };
    let far = RangeBearing { range: 30.0, bearing: -1.0 };
    slam.scan(&sensor, &[far], Association::Jcbb, &gates).unwrap();
    assert_eq!(slam.len(), 3);
    // two more scans of the two trees only: the far landmark (seen once)
    // is pruned once its probation is over; trees 0 and 1 were seen once
    // at the origin and now again
    slam.scan(&sensor, &readings, Association::Jcbb, &gates).unwrap();
    slam.scan(&sensor, &readings, Association::Jcbb, &gates).unwrap();
    assert_eq!(slam.len(), 2);
    assert!(slam.landmark(2).is_none() && slam.landmark(0).is_some() && slam.landmark(1).is_some());
    assert_eq!(slam.filter().dim(), 7);
}

/// What a scan refuses, it refuses before anything changes: the filter's
/// snapshot, the map's size and the sightings are as they were.
#[test]
fn a_refused_scan_changes_nothing() {
    let (mut slam, sensor, readings) = scene();
    let snapshot =
        |s: &Slam<Pose<f64>, Vector2<f64>>| (serde_json::to_string(s.filter()).unwrap(), s.len(), s.sightings(0));
    let before = snapshot(&slam);
    // a reading whose landmark would be 1e200 m away: its covariance overflows
    let huge = RangeBearing { range: 1e200, bearing: 0.0 };
    let out = slam.scan(
        &sensor,
        &[readings[0], RangeBearing { range: 20.0, bearing: 1.0 }, huge],
        Association::Jcbb,
        &Gates::default(),
    );
    assert!(matches!(out, Err(estim_core::Error::NonFinite { .. })), "{out:?}");
    assert_eq!(snapshot(&slam), before);
    // bad gates
    for gates in [
        Gates { joint_probability: 2.0, ..Gates::default() },
        Gates { pair: f64::NAN, ..Gates::default() },
        Gates { augment: 1.0, ..Gates::default() },
    ] {
        let out = slam.scan(&sensor, &readings, Association::Jcbb, &gates);
        assert!(matches!(out, Err(estim_core::Error::InvalidParameter { .. })), "{out:?}");
    }
    // a sensor gate for 3 degrees of freedom on 2-D readings
    let wrong_gate = sensor.with_gate(estim_core::Gate::chi_square(0.99, 3).unwrap());
    let out = slam.scan(&wrong_gate, &readings, Association::NearestNeighbour, &Gates::default());
    assert!(matches!(out, Err(estim_core::Error::GateDimension { gate: 3, measurement: 2 })), "{out:?}");
    assert_eq!(snapshot(&slam), before);
}

/// Ids up to `u64::MAX` are the caller's; when they are taken, a scan that
/// would make a landmark says so instead of overflowing.
#[test]
fn ids_at_the_end_of_the_range_are_refused_not_overflowed() {
    let (mut slam, sensor, _) = scene();
    slam.observe(u64::MAX, &sensor, &RangeBearing { range: 8.0, bearing: 2.0 }).unwrap();
    let before = (serde_json::to_string(slam.filter()).unwrap(), slam.len());
    let far = RangeBearing { range: 30.0, bearing: -1.0 };
    let out = slam.scan(&sensor, &[far], Association::Jcbb, &Gates::default());
    assert!(matches!(out, Err(estim_core::Error::InvalidParameter { what: "landmark id", .. })), "{out:?}");
    assert_eq!((serde_json::to_string(slam.filter()).unwrap(), slam.len()), before);
    assert!(slam.landmark(u64::MAX).is_some());
}

/// JCBB's joint test is never tighter than the pairing gate: with a gate of
/// 25 (beyond χ²(2)'s 99 % quantile, 9.21) a lone reading at NIS 16 from
/// its landmark pairs under JCBB as under nearest neighbour, instead of
/// being neither paired (the joint test at 99 %) nor made (inside the
/// augmentation gate).
#[test]
fn jcbb_pairs_a_lone_reading_that_the_pairing_gate_lets_through() {
    let (slam, sensor, _) = scene();
    let gates = Gates { pair: 25.0, augment: 50.0, ..Gates::default() };
    let x = slam.filter().joint::<5>(0).unwrap();
    let mut z = sensor.measure::<f64>(&x);
    z.range += 1.2; // (1.2 / 0.3)² = 16 from the range alone, inside 25
    let nis = {
        let mut probe = slam.clone();
        match probe.observe(0, &sensor, &z).unwrap() {
            Sighting::Fused { fused, .. } => fused.nis,
            other => panic!("known association gave {other:?}"),
        }
    };
    assert!(
        nis > 9.22 && nis < 25.0,
        "the reading's NIS is {nis}: the scene must put it between the 99 % quantile and the gate"
    );
    for association in [Association::NearestNeighbour, Association::Jcbb] {
        let mut s = slam.clone();
        let out = s.scan(&sensor, &[z], association, &gates).unwrap();
        assert_eq!(out.iter().map(fused_into).collect::<Vec<_>>(), [Some(0)], "{association:?}");
    }
}
