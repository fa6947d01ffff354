//! Regression tests for what a hostile review of the fusion module found:
//! each was a panic, a state changed by a failed call, or a result that
//! differs from robot_localization's rule (research notes on r_l's source:
//! `ekf.cpp`, `ros_filter.cpp`). The expected numbers are r_l's rules or
//! closed forms, said at each.

use estim_core::Ekf;
use estim_robot::fusion::{
    Body, Estimate, FusionConfig, FusionError, ImuMsg, Localizer, LocalizerConfig, Matrix15, Message, PoseMsg,
    RangeMsg, Reading, SensorConfig, SensorKind, Var, euler, from_euler,
};
use nalgebra::{Matrix3, Matrix6, Quaternion, UnitQuaternion, Vector3};

fn localizer(c: LocalizerConfig) -> Localizer<Ekf<Body<f64>>> {
    let f = Ekf::new(c.initial_body(), c.initial_estimate_covariance).unwrap();
    Localizer::new(c, f).unwrap()
}

fn estimate(l: &Localizer<Ekf<Body<f64>>>) -> Estimate {
    l.estimate().unwrap()
}

fn pose(x: f64, var_x: f64) -> Message {
    let mut c = Matrix6::identity();
    c[(0, 0)] = var_x;
    Message::Pose(PoseMsg {
        position: Vector3::new(x, 0.0, 0.0),
        orientation: UnitQuaternion::identity(),
        covariance: c,
    })
}

#[test]
fn a_failed_first_range_keeps_the_filter() {
    // a range from the beacon itself has no direction (H not finite): the
    // filter must survive it, not panic at the next message
    let mut c = LocalizerConfig::new("r");
    let mut range = SensorConfig::new("range0", SensorKind::Range, "b");
    range.beacons = vec![(1, Vector3::zeros())];
    c.sensors.push(range);
    c.sensors.push(SensorConfig::new("pose0", SensorKind::Pose, "p").fusing(&[Var::X]));
    let mut l = localizer(c);
    l.push("b", 1.0, Message::Range(RangeMsg { beacon: 1, range: 1.0, variance: 0.1 })).unwrap();
    l.advance(1.0).unwrap();
    assert!(!l.started());
    l.push("p", 2.0, pose(3.0, 0.5)).unwrap();
    l.advance(2.0).unwrap();
    // the pose started it (r_l's first reading sets the variable)
    assert_eq!(estimate(&l).state.position.x, 3.0);
}

#[test]
fn a_huge_sensor_number_is_an_error_not_a_panic() {
    let e = FusionConfig::parse("[ekf]\nodom0 = \"a\"\nodom18446744073709551615 = \"b\"\n");
    assert!(matches!(e, Err(FusionError::Config { .. })), "{e:?}");
}

#[test]
fn a_negative_variance_counts_by_its_size() {
    // r_l takes |R_ii| (ekf.cpp): prior x = 0 with variance 1 (the first
    // reading's), a reading x = 1 with variance -0.5 → 0.5: the posterior
    // mean is 1 · 1/(1 + 0.5) = 2/3
    let mut c = LocalizerConfig::new("n");
    c.process_noise_covariance = Matrix15::identity() * 1e-15;
    c.sensors.push(SensorConfig::new("pose0", SensorKind::Pose, "p").fusing(&[Var::X]));
    let mut l = localizer(c);
    l.push("p", 1.0, pose(0.0, 1.0)).unwrap();
    l.push("p", 1.0, pose(1.0, -0.5)).unwrap();
    l.advance(1.0).unwrap();
    assert!((estimate(&l).state.position.x - 2.0 / 3.0).abs() < 1e-9);
}

#[test]
fn a_relative_imu_removes_gravity_with_its_own_orientation() {
    // at rest on a 0.2 rad slope: the IMU reads gravity tilted; its
    // orientation readings are relative to the first (so 0), but gravity is
    // where its absolute orientation says. Nothing may move.
    let mut c = LocalizerConfig::new("slope");
    let mut s = SensorConfig::new("imu0", SensorKind::Imu, "imu").fusing(&[
        Var::Roll,
        Var::Pitch,
        Var::Yaw,
        Var::Ax,
        Var::Ay,
        Var::Az,
    ]);
    s.relative = true;
    s.remove_gravitational_acceleration = true;
    c.sensors.push(s);
    let mut l = localizer(c);
    let q = from_euler(0.0, 0.2, 0.0);
    for k in 1..=50 {
        let t = k as f64 * 0.02;
        let imu = ImuMsg {
            orientation: q,
            orientation_covariance: Matrix3::identity() * 1e-3,
            angular_velocity: Vector3::zeros(),
            angular_velocity_covariance: ImuMsg::absent(),
            linear_acceleration: q.inverse() * Vector3::new(0.0, 0.0, 9.80665),
            linear_acceleration_covariance: Matrix3::identity() * 1e-2,
        };
        l.push("imu", t, Message::Imu(imu)).unwrap();
        l.advance(t).unwrap();
    }
    let e = estimate(&l);
    assert!(e.state.accel.norm() < 1e-9, "{:?}", e.state.accel);
    assert!(e.state.position.norm() < 1e-9, "{:?}", e.state.position);
}

#[test]
fn advancing_backwards_or_to_nan_changes_nothing() {
    let mut c = LocalizerConfig::new("t");
    c.sensors.push(SensorConfig::new("pose0", SensorKind::Pose, "p").fusing(&[Var::X]));
    let mut l = localizer(c);
    l.push("p", 1.0, pose(1.0, 0.5)).unwrap();
    l.advance(2.0).unwrap();
    let before = estimate(&l);
    l.push("p", 1.5, pose(5.0, 0.5)).unwrap();
    assert!(l.advance(1.5).is_err());
    assert!(l.advance(f64::NAN).is_err());
    let after = estimate(&l);
    assert_eq!((before.time, before.state.position.x), (after.time, after.state.position.x));
    assert_eq!(before.covariance, after.covariance);
    // the queued message is still there: fused (against the present, r_l
    // without smoothing) by the next good advance
    l.advance(3.0).unwrap();
    assert!(estimate(&l).state.position.x > 1.5);
}

#[test]
fn a_quaternion_off_unit_is_normalised() {
    // (0, 0, √2, √2) is yaw 90° scaled by 2
    let mut c = LocalizerConfig::new("q");
    c.sensors.push(SensorConfig::new("pose0", SensorKind::Pose, "p").fusing(&[Var::Yaw]));
    let mut l = localizer(c);
    let q = UnitQuaternion::new_unchecked(Quaternion::new(2f64.sqrt(), 0.0, 0.0, 2f64.sqrt()));
    let m =
        Message::Pose(PoseMsg { position: Vector3::zeros(), orientation: q, covariance: Matrix6::identity() * 0.01 });
    l.push("p", 1.0, m).unwrap();
    l.advance(1.0).unwrap();
    let yaw = euler(&estimate(&l).state.orientation)[2];
    assert!((yaw - std::f64::consts::FRAC_PI_2).abs() < 1e-9, "{yaw}");
}

#[test]
fn a_nan_in_a_part_the_sensor_does_not_fuse_is_accepted() {
    // r_l skips what it does not fuse; an odometry sensor fusing vx only
    let mut c = LocalizerConfig::new("o");
    c.sensors.push(SensorConfig::new("odom0", SensorKind::Odometry, "o").fusing(&[Var::Vx]));
    let mut l = localizer(c);
    let m = Message::Odometry(estim_robot::fusion::OdometryMsg {
        pose: PoseMsg {
            position: Vector3::new(f64::NAN, 0.0, 0.0),
            orientation: UnitQuaternion::identity(),
            covariance: Matrix6::identity() * f64::NAN,
        },
        twist: estim_robot::fusion::TwistMsg {
            linear: Vector3::new(2.0, 0.0, 0.0),
            angular: Vector3::zeros(),
            covariance: Matrix6::identity() * 0.01,
        },
    });
    l.push("o", 1.0, m).unwrap();
    l.advance(1.0).unwrap();
    assert_eq!(estimate(&l).state.velocity.x, 2.0);
}

#[test]
fn a_nan_correlation_is_taken_as_none() {
    // x, y with a NaN correlation: both fused with their variances, as if
    // uncorrelated (the closed form with a diagonal R)
    let mut measured = [false; 15];
    measured[0] = true;
    measured[1] = true;
    let mut cov = Matrix15::identity() * 0.5;
    cov[(0, 1)] = f64::NAN;
    cov[(1, 0)] = f64::NAN;
    let r = Reading::new(measured, [0.0; 15], cov, f64::INFINITY).unwrap();
    assert_eq!((r.covariance()[(0, 1)], r.covariance()[(0, 0)]), (0.0, 0.5));
}

#[test]
fn a_merged_reading_drops_stale_correlations() {
    // a measures x, b measures y; a's matrix holds a correlation with y it
    // did not measure: merged, the two are independent (sequential
    // updates' assumption)
    let m = |i: usize| std::array::from_fn(|j| j == i);
    let mut ca = Matrix15::identity() * 0.01;
    ca[(0, 1)] = 0.0099;
    ca[(1, 0)] = 0.0099;
    let mut a = Reading::new(m(0), [1.0; 15], ca, f64::INFINITY).unwrap();
    let b = Reading::new(m(1), [-1.0; 15], Matrix15::identity() * 0.01, f64::INFINITY).unwrap();
    assert!(a.merge(&b));
    assert_eq!(a.covariance()[(0, 1)], 0.0);
    assert_eq!(a.covariance()[(1, 1)], 0.01);
}

#[test]
fn bad_navsat_and_frame_parameters_are_refused() {
    for bad in [
        "[navsat_transform]\nmagnetic_declination_radians = nan\n",
        "[navsat_transform]\nyaw_offset = inf\n",
        "[navsat_transform]\nantenna_offset = [nan, 0, 0]\n",
        "[navsat_transform]\nwait_for_datum = true\ndatum = [123.0, 5.0, 0.0]\n",
        "[ekf]\nworld_frame = \"mpa\"\n",
        "[ekf]\nimu0 = \"i\"\nimu0_mount_rpy = [nan, 0, 0]\n",
        "[ekf]\ninitial_state = [nan, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]\n",
        "[ekf]\nhistory_length = inf\n",
        "[u]\ntype = \"ukf\"\nalpha = 0.0\n",
        "[ekf]\nodom0 = \"o\"\nodom0_nodelay = 3\n",
    ] {
        match FusionConfig::parse(bad) {
            Err(FusionError::Config { line: Some(_), .. }) => {}
            other => panic!("{bad:?}: {other:?}"),
        }
    }
    // frames renamed as ROS allows: world_frame names one of them
    let c = FusionConfig::parse("[ekf]\nmap_frame = \"world\"\nworld_frame = \"world\"\n").unwrap();
    assert_eq!(c.filters[0].config.world_frame, "map");
}

#[test]
fn out_of_order_pushes_on_one_sensor_are_fused_in_time_order() {
    let mut c = LocalizerConfig::new("o");
    c.sensors.push(SensorConfig::new("pose0", SensorKind::Pose, "p").fusing(&[Var::X]));
    let mut l = localizer(c);
    l.push("p", 5.0, pose(5.0, 0.5)).unwrap();
    l.push("p", 1.0, pose(1.0, 0.5)).unwrap();
    l.advance(2.0).unwrap();
    // the t = 1 message went first and started it; t = 5 waits
    assert_eq!(estimate(&l).state.position.x, 1.0);
}

#[test]
fn fixes_pushed_before_the_source_starts_are_not_lost() {
    // a whole replay pushed at once, then one advance: the navsat source
    // has not started when the fixes are converted, and must be brought to
    // each fix's time first
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/robot_localization_dual_ekf_navsat.toml");
    let mut cfg = FusionConfig::read(&path).unwrap();
    // queues long enough to hold the whole replay (r_l's subscriber queues
    // of 10 would drop all but the last messages of each sensor)
    for f in &mut cfg.filters {
        for s in &mut f.config.sensors {
            s.queue_size = 1000;
        }
    }
    let n = cfg.navsat.as_mut().unwrap();
    n.delay = 0.0;
    let drive = estim_robot::fusion::Drive {
        datum: (55.944831, -3.186998, 80.0),
        speed: 2.0,
        turn_rate: 0.1,
        heading: 0.7,
        declination_and_offset: n.magnetic_declination_radians + n.yaw_offset,
    };
    let mut sys = estim_robot::fusion::System::new(&cfg).unwrap();
    for (t, topic, m) in drive.messages(3.0, 50, 10, 1) {
        sys.push(topic, t, m).unwrap();
    }
    sys.advance(3.0).unwrap();
    assert_eq!(sys.fixes_unused, 0);
    assert!(sys.navsat().unwrap().world_from_cartesian().is_some());
}
