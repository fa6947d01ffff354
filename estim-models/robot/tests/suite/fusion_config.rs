//! Configuration files: the bundled ports of robot_localization's
//! parameter files read back with the values those YAML files give
//! (`params/ekf.yaml`, `params/dual_ekf_navsat_example.yaml`, ROS 2), and a
//! bad file refused with the key and line of what is wrong.

use estim_robot::fusion::{DEFAULT_PROCESS_NOISE, FilterType, FusionConfig, FusionError, SensorKind, Var};
use std::path::PathBuf;

fn bundled(name: &str) -> FusionConfig {
    FusionConfig::read(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("configs").join(name)).unwrap()
}

const T: bool = true;
const F: bool = false;

#[test]
fn ekf_yaml_port_has_the_yaml_values() {
    let c = bundled("robot_localization_ekf.toml");
    assert_eq!(c.filters.len(), 1);
    let f = &c.filters[0];
    assert_eq!(f.filter_type, FilterType::Ekf);
    let l = &f.config;
    // ekf.yaml: frequency 30, sensor_timeout 0.1, two_d_mode false, world_frame odom
    assert_eq!((l.frequency, l.sensor_timeout, l.two_d_mode), (30.0, 0.1, false));
    assert_eq!(l.world_frame, "odom");
    // the process noise in ekf.yaml is robot_localization's default diagonal
    for (i, q) in DEFAULT_PROCESS_NOISE.iter().enumerate() {
        assert_eq!(l.process_noise_covariance[(i, i)], *q);
    }
    assert!((l.initial_estimate_covariance - estim_robot::fusion::Matrix15::identity() * 1e-9).amax() == 0.0);
    let names: Vec<&str> = l.sensors.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(names, ["odom0", "odom1", "pose0", "twist0", "imu0"]);
    let odom0 = &l.sensors[0];
    assert_eq!(odom0.config, [T, T, F, F, F, F, F, F, F, F, F, T, F, F, F]);
    assert_eq!((odom0.queue_size, odom0.pose_rejection_threshold, odom0.twist_rejection_threshold), (2, 5.0, 1.0));
    let odom1 = &l.sensors[1];
    assert!(odom1.relative && !odom1.differential);
    assert_eq!((odom1.pose_rejection_threshold, odom1.twist_rejection_threshold), (2.0, 0.2));
    let pose0 = &l.sensors[2];
    assert_eq!(pose0.kind, SensorKind::Pose);
    assert!(pose0.differential);
    assert_eq!((pose0.queue_size, pose0.pose_rejection_threshold), (5, 2.0));
    let twist0 = &l.sensors[3];
    assert_eq!(twist0.twist_rejection_threshold, 2.0);
    assert_eq!(twist0.config[Var::Vx.index()..=Var::Vz.index()], [T, T, T]);
    let imu0 = &l.sensors[4];
    assert!(imu0.relative && imu0.remove_gravitational_acceleration);
    assert_eq!(imu0.config, [F, F, F, T, T, T, F, F, F, T, T, T, T, T, T]);
    assert_eq!(imu0.linear_acceleration_rejection_threshold, 0.8);
}

#[test]
fn dual_ekf_navsat_port_has_the_yaml_values() {
    let c = bundled("robot_localization_dual_ekf_navsat.toml");
    let names: Vec<&str> = c.filters.iter().map(|f| f.config.name.as_str()).collect();
    assert_eq!(names, ["ekf_filter_node_odom", "ekf_filter_node_map"]);
    let (odom, map) = (&c.filters[0].config, &c.filters[1].config);
    assert_eq!((odom.world_frame.as_str(), map.world_frame.as_str()), ("odom", "map"));
    // the map filter reads the navsat output as odom1, x and y only
    let gps = map.sensor("odometry/gps").unwrap();
    assert_eq!(gps.name, "odom1");
    assert_eq!(gps.config, [T, T, F, F, F, F, F, F, F, F, F, F, F, F, F]);
    // process noise diagonals of the yaml
    assert_eq!(odom.process_noise_covariance[(0, 0)], 1e-3);
    assert_eq!(map.process_noise_covariance[(0, 0)], 1.0);
    assert_eq!(map.initial_estimate_covariance[(5, 5)], 1e-9);
    let n = c.navsat.unwrap();
    assert_eq!((n.frequency, n.delay), (30.0, 3.0));
    // the yaml's own digits (yaw_offset is pi/2 to 10 figures)
    #[allow(clippy::approx_constant)]
    let yaml = (0.0429351, 1.570796327);
    assert_eq!((n.magnetic_declination_radians, n.yaw_offset), yaml);
    assert!(!n.zero_altitude && !n.use_odometry_yaw && n.datum.is_none());
}

/// The key and line of a parse error.
fn refused(text: &str) -> (String, Option<usize>, String) {
    match FusionConfig::parse(text) {
        Err(FusionError::Config { key, line, message }) => (key, line, message),
        other => panic!("expected a configuration error, got {other:?}"),
    }
}

#[test]
fn a_bad_file_names_the_key_and_the_line() {
    let (key, line, message) = refused("[ekf]\nfrequency = 30\nodom0 = \"odom\"\nodom0_confg = [true]\n");
    assert_eq!((key.as_str(), line), ("ekf.odom0_confg", Some(4)));
    assert!(message.contains("unknown"), "{message}");

    let (key, line, message) = refused("[ekf]\n\nodom0 = \"odom\"\nodom0_config = [true, false]\n");
    assert_eq!((key.as_str(), line), ("ekf.odom0_config", Some(4)));
    assert!(message.contains("15 booleans") && message.contains("found 2"), "{message}");

    // sensors are numbered without gaps: robot_localization would stop at odom0
    let (key, line, _) = refused("[ekf]\nodom0 = \"a\"\nodom2 = \"b\"\n");
    assert_eq!((key.as_str(), line), ("ekf.odom2", Some(3)));

    // the TOML syntax itself
    let (_, line, _) = refused("[ekf]\nfrequency = 30\nodom0 = \n");
    assert_eq!(line, Some(3));

    // a covariance of the wrong size (robot_localization's loader takes any
    // length that is not 15 as the full matrix)
    let (key, _, message) = refused("[ekf]\nprocess_noise_covariance = [1, 2, 3]\n");
    assert_eq!(key, "ekf.process_noise_covariance");
    assert!(message.contains("225"), "{message}");

    // an indefinite full matrix
    let mut m = vec![0.0; 225];
    for i in 0..15 {
        m[i * 15 + i] = 1.0;
    }
    m[1] = 5.0;
    m[15] = 5.0;
    let text = format!("[ekf]\ninitial_estimate_covariance = {m:?}\n");
    assert_eq!(refused(&text).0, "ekf.initial_estimate_covariance");

    // what would change the estimate and is not implemented is refused
    assert_eq!(refused("[ekf]\nuse_control = true\n").0, "ekf.use_control");
    assert_eq!(refused("[ekf]\npose0 = \"p\"\npose0_rejection_threshold = -1\n").0, "ekf.pose0_rejection_threshold");
    assert_eq!(refused("[ekf]\nfrequency = \"fast\"\n").0, "ekf.frequency");
    assert_eq!(
        refused("[ekf]\nodom0 = \"o\"\nodom0_differential = true\nodom0_relative = true\n").0,
        "ekf.odom0_relative"
    );
    assert_eq!(refused("[navsat_transform]\nwait_for_datum = true\n").0, "navsat_transform.wait_for_datum");
    assert_eq!(refused("[e]\ntype = \"kalman\"\n").0, "e.type");
    assert_eq!(refused("[e]\nconsider_config = [true, false, false, false, false, false, false, false, false, false, false, false, false, false, false]\n").0, "e.consider_config");
}

#[test]
fn ros_only_parameters_are_accepted() {
    // tf, diagnostics and debugging keys change nothing outside ROS
    let c = FusionConfig::parse(
        "[ekf]\npublish_tf = true\nprint_diagnostics = true\ndebug = false\ntransform_timeout = 0.0\nodom0 = \"o\"\nodom0_nodelay = true\n",
    )
    .unwrap();
    assert_eq!(c.filters[0].config.sensors.len(), 1);
}
