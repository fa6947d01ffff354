//! Integration tests of `estim_robot::fusion`, the robot_localization (r_l)
//! port: localizers fed by messages, and a `System` with a navsat transform.
//!
//! Every test checks a number that comes from outside the code under test:
//! a closed form (inverse-variance weighted means, `1/(1/P + 1/R)`, r_l's
//! initialisation and `two_d_mode` rules), a second method (a lagged
//! measurement replayed through the history against in-order fusion), or an
//! invariance (a rotated IMU with its mount configured against an unrotated
//! one). Each says where its expected number comes from. Times are small
//! (a few seconds of data), so the whole file runs in well under a second
//! in a debug build.
//!
//! Notation: r_l's variable order `x y z roll pitch yaw vx vy vz vroll
//! vpitch vyaw ax ay az`, indices 0 to 14 ([`Var`]).

use estim_core::jacobian::check_measurement_jacobian;
use estim_core::{Ekf, Error};
use estim_robot::fusion::{
    Body, Estimate, FixMsg, FusionConfig, FusionError, ImuMsg, Localizer, LocalizerConfig, Matrix15, Message,
    OdometryMsg, PoseMsg, Selected, SensorConfig, SensorKind, System, TwistMsg, Var, euler, from_euler,
};
use geo3d::{Enu, Geodetic, LocalFrame};
use nalgebra::{Matrix3, Matrix6, Quaternion, SMatrix, UnitQuaternion, Vector3};

type Filter = Ekf<Body<f64>>;

/// A localizer running the EKF from its configuration's initial state.
fn localizer(c: LocalizerConfig) -> Localizer<Filter> {
    let f = Ekf::new(c.initial_body(), c.initial_estimate_covariance).unwrap();
    Localizer::new(c, f).unwrap()
}

/// A configuration whose process noise (per second) and initial covariance
/// are both `1e-15` per variable: a robot standing still whose filter adds
/// (almost) nothing of its own, so that the closed forms of static
/// estimation hold.
fn quiet(name: &str) -> LocalizerConfig {
    let mut c = LocalizerConfig::new(name);
    c.process_noise_covariance = Matrix15::identity() * 1e-15;
    c.initial_estimate_covariance = Matrix15::identity() * 1e-15;
    c
}

fn cov6(diag: [f64; 6]) -> Matrix6<f64> {
    Matrix6::from_diagonal(&diag.into())
}

/// A pose at `(x, y, 0)`, level, with x and y variances `rx`, `ry` (1 on
/// the rest).
fn pose_xy(x: f64, y: f64, rx: f64, ry: f64) -> Message {
    Message::Pose(PoseMsg {
        position: Vector3::new(x, y, 0.0),
        orientation: UnitQuaternion::identity(),
        covariance: cov6([rx, ry, 1.0, 1.0, 1.0, 1.0]),
    })
}

fn twist(vx: f64, vyaw: f64, var: f64) -> Message {
    Message::Twist(TwistMsg {
        linear: Vector3::new(vx, 0.0, 0.0),
        angular: Vector3::new(0.0, 0.0, vyaw),
        covariance: cov6([var; 6]),
    })
}

fn estimate(l: &Localizer<Filter>) -> Estimate {
    l.estimate().expect("the localizer has started")
}

fn stats<'a>(l: &'a Localizer<Filter>, name: &str) -> &'a estim_robot::fusion::SensorStats {
    l.stats().find(|(n, _)| *n == name).map(|(_, s)| s).expect("a sensor of that name")
}

/// The largest difference between two estimates: every state component
/// (the orientation by the angle between the two), and every covariance
/// entry.
fn max_diff(a: &Estimate, b: &Estimate) -> f64 {
    let (x, y) = (&a.state, &b.state);
    let mut d = (x.orientation.inverse() * y.orientation).angle();
    for (u, v) in [(x.position, y.position), (x.velocity, y.velocity), (x.rate, y.rate), (x.accel, y.accel)] {
        d = d.max((u - v).amax());
    }
    d.max((a.covariance - b.covariance).amax())
}

/// Bit-for-bit equality of two estimates (quaternion coordinates included).
fn identical(a: &Estimate, b: &Estimate) -> bool {
    a.time.to_bits() == b.time.to_bits()
        && a.state.position == b.state.position
        && a.state.orientation.coords == b.state.orientation.coords
        && a.state.velocity == b.state.velocity
        && a.state.rate == b.state.rate
        && a.state.accel == b.state.accel
        && a.covariance == b.covariance
}

// ---------------------------------------------------------------------------
// 1. Two absolute sources of one variable, and the differential mode.

#[test]
fn two_absolute_sources_fight_unless_one_is_differential() {
    // A reads x = 0 with variance ra; B is biased, x + 1 m, with variance rb
    let (za, zb, ra, rb) = (0.0, 1.0, 0.04, 0.16);
    let run = |differential: bool| {
        let mut c = quiet("still");
        // the first reading replaces it (r_l's initialisation): it must not
        // enter the mean
        c.initial_state[0] = 3.0;
        c.sensors.push(SensorConfig::new("pose0", SensorKind::Pose, "a").fusing(&[Var::X]));
        let mut b = SensorConfig::new("pose1", SensorKind::Pose, "b").fusing(&[Var::X]);
        b.differential = differential;
        c.sensors.push(b);
        let mut l = localizer(c);
        let mut out = Vec::new();
        for k in 1..=100 {
            let t = 0.1 * k as f64;
            l.push("a", t, pose_xy(za, 0.0, ra, 1.0)).unwrap();
            l.advance(t).unwrap();
            out.push(estimate(&l));
            l.push("b", t + 0.05, pose_xy(zb, 0.0, rb, 1.0)).unwrap();
            l.advance(t + 0.05).unwrap();
            out.push(estimate(&l));
        }
        (l, out)
    };

    // (a) both absolute. With no process noise a Kalman filter of a constant
    // is the recursive least-squares estimate: after nA readings of A and nB
    // of B, x = (nA za/ra + nB zb/rb) / (nA/ra + nB/rb), variance
    // 1 / (nA/ra + nB/rb). What the filter adds besides is Q = 1e-15/s on
    // every variable and the drift through vx and ax (variances 1e-15 at
    // the start, ≤ 1.1e-14 after 10 s): without any measurement to reduce
    // them they would add at most 1e-14 + 1.1e-14·10² + 1.1e-14·10⁴/4 ≈
    // 3e-11 to P_x ≥ 3e-4, a relative 1e-7 of the weights, so at most
    // 1e-7·|zb - za| to the mean: tolerances of 1e-6 (relative on P_x,
    // absolute on x) hold with margin, and a fight that did not follow the
    // closed form (the mean 0.2 at the end, steps of 1.6e-3) would be far
    // outside.
    let mean = |na: f64, nb: f64| (na * za / ra + nb * zb / rb) / (na / ra + nb / rb);
    let (_, absolute) = run(false);
    for (i, e) in absolute.iter().enumerate() {
        let (na, nb) = ((i / 2 + 1) as f64, i.div_ceil(2) as f64);
        let x = e.state.position.x;
        assert!((x - mean(na, nb)).abs() < 1e-6, "output {i}: x {x}, weighted mean {}", mean(na, nb));
        let p = 1.0 / (na / ra + nb / rb);
        assert!((e.covariance[(0, 0)] - p).abs() < 1e-6 * p, "output {i}: P_x {} vs {p}", e.covariance[(0, 0)]);
    }
    // after 100 of each: (100/0.16)/(100/0.04 + 100/0.16) = 0.2
    assert!((absolute.last().unwrap().state.position.x - 0.2).abs() < 1e-6);

    // (b) B differential: its constant bias cancels in its differences (a
    // velocity of 0), so x is A's alone: the mean of A's readings, za,
    // with variance ra / nA (the same tolerances). x moves only through
    // innovations, and every innovation of A and of B's differences is 0.
    let (l, differential) = run(true);
    for (i, e) in differential.iter().enumerate() {
        let na = (i / 2 + 1) as f64;
        assert!((e.state.position.x - za).abs() < 1e-9, "output {i}: x {}", e.state.position.x);
        let p = ra / na;
        assert!((e.covariance[(0, 0)] - p).abs() < 1e-6 * p, "output {i}: P_x {} vs {p}", e.covariance[(0, 0)]);
    }
    // B's first pose primes its differences; the other 99 are fused (as vx)
    let sb = stats(&l, "pose1");
    assert_eq!((sb.fused, sb.failed, sb.rejected), (99, 0, 0));

    // (c) how much each output moves the estimate: in (a) the two sources
    // pull it back and forth by the closed-form step between consecutive
    // weighted means; in (b) it does not move at all
    let step = |e: &[Estimate]| (e[e.len() - 1].state.position.x - e[e.len() - 2].state.position.x).abs();
    let expected_step = (mean(100.0, 100.0) - mean(100.0, 99.0)).abs();
    assert!(expected_step > 1e-3);
    assert!((step(&absolute) - expected_step).abs() < 2e-6, "{} vs {expected_step}", step(&absolute));
    let still = differential.windows(2).map(|w| (w[1].state.position.x - w[0].state.position.x).abs());
    assert!(still.fold(0.0, f64::max) < 1e-9);
}

// ---------------------------------------------------------------------------
// 2. The covariance of a differentiated pose.

#[test]
fn differential_covariance_is_the_sum_over_dt_squared() {
    let (r0, r1, dt, q) = (0.01, 0.03, 0.1, 1e-12);
    let mut c = LocalizerConfig::new("diff");
    c.process_noise_covariance = Matrix15::identity() * q;
    let mut p0 = Matrix15::identity() * 1e-9;
    p0[(6, 6)] = 1e6;
    c.initial_estimate_covariance = p0;
    // a y sensor only starts the filter, so that the velocity reading is
    // an update of the 1e6 prior, not the initialisation
    c.sensors.push(SensorConfig::new("pose0", SensorKind::Pose, "start").fusing(&[Var::Y]));
    let mut d = SensorConfig::new("pose1", SensorKind::Pose, "diff").fusing(&[Var::X]);
    d.differential = true;
    c.sensors.push(d);
    let mut l = localizer(c);
    l.push("start", 0.0, pose_xy(0.0, 0.0, 1.0, 0.01)).unwrap();
    l.push("diff", 0.0, pose_xy(0.0, 0.0, r0, 1.0)).unwrap();
    l.advance(0.0).unwrap();
    // started by y alone: vx's prior untouched
    assert_eq!(estimate(&l).covariance[(6, 6)], 1e6);
    let dx = 0.05;
    l.push("diff", dt, pose_xy(dx, 0.0, r1, 1.0)).unwrap();
    l.advance(dt).unwrap();
    let e = estimate(&l);

    // the prior of vx at dt: v' = v + a dt (ω = 0, v = 0 so no transport
    // term), so P_vv = 1e6 + P_aa dt² + Q dt
    let prior = 1e6 + 1e-9 * dt * dt + q * dt;
    // the level body's vx is the world x rate: v = (x1 - x0)/dt, with
    // independent errors Var(v) = (R0 + R1)/dt²
    let rv = (r0 + r1) / (dt * dt);
    let expected = 1.0 / (1.0 / prior + 1.0 / rv);
    let pvv = e.covariance[(6, 6)];
    assert!((pvv - expected).abs() < 1e-9 * expected, "P_vx {pvv}, closed form {expected}");
    // and the mean: the scalar update's gain times the measured velocity
    let vx = prior / (prior + rv) * (dx / dt);
    assert!((e.state.velocity.x - vx).abs() < 1e-9, "vx {} vs {vx}", e.state.velocity.x);
    // r_l's (R0 + R1)·dt gives 0.004 m²s instead of 4 m²/s²: a posterior
    // a thousand times smaller
    let rl = (r0 + r1) * dt;
    let rl_posterior = 1.0 / (1.0 / prior + 1.0 / rl);
    assert!(pvv > 100.0 * rl_posterior, "{pvv} vs r_l's {rl_posterior}");
}

// ---------------------------------------------------------------------------
// 3. ROS's "ignore me" covariances.

#[test]
fn ignore_me_covariances() {
    // pose covariance: x 0.1, y NaN, yaw the largest double (the
    // 1.8e308-style "huge"; 1.8e308 itself is not a finite f64)
    let mut cov = cov6([0.1, f64::NAN, 1.0, 1.0, 1.0, f64::MAX]);
    cov[(0, 1)] = f64::NAN;
    cov[(1, 0)] = f64::NAN;
    let msg = |x: f64| {
        Message::Odometry(OdometryMsg {
            pose: PoseMsg {
                position: Vector3::new(x, 2.0, 0.0),
                orientation: from_euler(0.0, 0.0, 0.4),
                covariance: cov,
            },
            twist: TwistMsg { linear: Vector3::zeros(), angular: Vector3::zeros(), covariance: cov6([f64::NAN; 6]) },
        })
    };
    let run = |vars: &[Var]| {
        let mut c = LocalizerConfig::new("odom");
        c.sensors.push(SensorConfig::new("odom0", SensorKind::Odometry, "odom").fusing(vars));
        let mut l = localizer(c);
        l.push("odom", 0.1, msg(1.0)).unwrap();
        l.advance(0.1).unwrap();
        l.push("odom", 0.2, msg(1.2)).unwrap();
        l.advance(0.2).unwrap();
        l
    };
    let a = run(&[Var::X, Var::Y, Var::Yaw]);
    // the reference: the same messages with only x selected
    let b = run(&[Var::X]);
    let (ea, eb) = (estimate(&a), estimate(&b));
    assert!(identical(&ea, &eb), "x, y, yaw with y and yaw 'ignore me' must equal x alone: {}", max_diff(&ea, &eb));
    assert!(ea.state.position.iter().chain(ea.covariance.iter()).all(|v| v.is_finite()));
    assert!(euler(&ea.state.orientation)[2].abs() < 1e-15, "yaw 0.4 must not be fused");
    assert_eq!(ea.state.position.y, 0.0, "y 2.0 must not be fused");
    // x fused: initialised to 1.0 with P = 0.1, predicted 0.1 s (Q_x = 0.05/s
    // by default, plus P_vv dt² = 1e-11), updated with 1.2 at R = 0.1
    let prior = 0.1 + 0.05 * 0.1 + 1e-9 * 0.01;
    let post = 1.0 / (1.0 / prior + 1.0 / 0.1);
    assert!((ea.covariance[(0, 0)] - post).abs() < 1e-9, "P_x {} vs {post}", ea.covariance[(0, 0)]);
    let x = 1.0 + prior / (prior + 0.1) * 0.2;
    assert!((ea.state.position.x - x).abs() < 1e-9, "x {} vs {x}", ea.state.position.x);
    // y and yaw only predicted over 0.1 s: the initial 1e-9, plus Q dt
    // (0.05 and 0.06 per second, r_l's defaults), plus their rates' 1e-9
    // times dt² (y' = y + vy dt at yaw 0, yaw' = yaw + vyaw dt); the
    // acceleration's 1e-9 (dt²/2)² = 2.5e-14 is below the tolerance
    let dt: f64 = 0.1;
    assert!((ea.covariance[(1, 1)] - (1e-9 + 0.05 * dt + 1e-9 * dt * dt)).abs() < 1e-13);
    assert!((ea.covariance[(5, 5)] - (1e-9 + 0.06 * dt + 1e-9 * dt * dt)).abs() < 1e-13);
    let s = stats(&a, "odom0");
    assert_eq!((s.fused, s.failed, s.rejected, s.dropped_late), (2, 0, 0, 0));
}

// ---------------------------------------------------------------------------
// 4. smooth_lagged_data: a late fix replayed equals it fused in order.

#[test]
fn lagged_fix_replayed_through_history_equals_in_order_fusion() {
    let config = || {
        let mut c = LocalizerConfig::new("lagged");
        c.smooth_lagged_data = true;
        c.history_length = 2.0;
        c.sensors.push(SensorConfig::new("twist0", SensorKind::Twist, "wheel").fusing(&[Var::Vx, Var::Vyaw]));
        c.sensors.push(SensorConfig::new("pose0", SensorKind::Pose, "gps").fusing(&[Var::X, Var::Y]));
        c
    };
    // a turning, speeding-up drive; the fix disagrees with dead reckoning
    // (≈ (1, 0.15) at t = 1) by about half a metre
    let wheel = |t: f64| twist(1.0 + 0.2 * t, 0.3 * (2.0 * t).sin(), 1e-3);
    let t_g = 1.0;
    let fix = || pose_xy(1.4, 0.5, 0.2, 0.2);
    let mut a = localizer(config());
    let mut b = localizer(config());
    for k in 1..=40 {
        let t = k as f64 * 0.1;
        for l in [&mut a, &mut b] {
            l.push("wheel", t, wheel(t)).unwrap();
        }
        if k == 10 {
            a.push("gps", t_g, fix()).unwrap();
        }
        a.advance(t).unwrap();
        b.advance(t).unwrap();
        if k == 15 {
            // B is 0.5 s past the fix's time when it arrives
            let (ea, eb) = (estimate(&a), estimate(&b));
            assert!((ea.state.position - eb.state.position).norm() > 0.1, "the fix must matter");
            b.push("gps", t_g, fix()).unwrap();
            b.advance(t).unwrap();
            let eb = estimate(&b);
            assert!(max_diff(&ea, &eb) < 1e-9, "at 1.5 s: {}", max_diff(&ea, &eb));
        }
    }
    let (ea, eb) = (estimate(&a), estimate(&b));
    assert!(max_diff(&ea, &eb) < 1e-9, "at 4 s: {}", max_diff(&ea, &eb));
    assert_eq!(stats(&b, "pose0").fused, 1);

    // a fix newer than the sensor's last (1 s) but older than the history
    // (it keeps 2 s of 0.1 s steps: nothing before 1.9 s at 4 s) is dropped
    // late, and the estimate does not change by a bit
    a.push("gps", 1.5, fix()).unwrap();
    a.advance(4.0).unwrap();
    assert!(identical(&ea, &estimate(&a)));
    let s = stats(&a, "pose0");
    assert_eq!((s.fused, s.dropped_late, s.failed), (1, 1, 0));
    // dropped by the history's window (its error recorded), not by the
    // sensor's time order (1.5 s is after its last message, 1 s)
    assert!(s.last_error.is_some());
}

// ---------------------------------------------------------------------------
// 5. An IMU mounted rotated, its mount configured, equals one aligned with
// base_link.

#[test]
fn imu_mounted_rotated() {
    let g = 9.80665;
    // the IMU frame's orientation in base_link
    let m = from_euler(0.3, -0.5, 1.2);
    let mm = m.to_rotation_matrix().into_inner();
    let config = |mount: UnitQuaternion<f64>| {
        let mut c = LocalizerConfig::new("imu");
        let mut s = SensorConfig::new("imu0", SensorKind::Imu, "imu").fusing(&[
            Var::Roll,
            Var::Pitch,
            Var::Yaw,
            Var::Vroll,
            Var::Vpitch,
            Var::Vyaw,
            Var::Ax,
            Var::Ay,
            Var::Az,
        ]);
        s.remove_gravitational_acceleration = true;
        s.mount = mount;
        c.sensors.push(s);
        c
    };
    let mut a = localizer(config(UnitQuaternion::identity()));
    let mut b = localizer(config(m));
    // B's mount ignored: the same data must then give another estimate
    let mut wrong = localizer(config(UnitQuaternion::identity()));

    // base_link covariances: an isotropic orientation (Euler-angle
    // covariances rotate exactly only then), anisotropic correlated rates
    // and accelerations
    let c_att = Matrix3::identity() * 1e-3;
    let c_gyro = Matrix3::new(1e-4, 2e-5, 0.0, 2e-5, 4e-4, -1e-5, 0.0, -1e-5, 9e-4);
    let c_acc = Matrix3::new(0.01, 0.002, -0.001, 0.002, 0.04, 0.0, -0.001, 0.0, 0.09);
    // the truth: constant body rate, growing body acceleration
    let q0 = from_euler(0.05, -0.1, 0.4);
    let w = Vector3::new(0.1, -0.05, 0.5);
    for k in 0..50 {
        let t = k as f64 * 0.02;
        let q = q0 * UnitQuaternion::from_scaled_axis(w * t);
        let acc = Vector3::new(0.5 + 0.5 * t, 0.3, -0.1);
        // specific force: what an accelerometer reads (gravity up)
        let f = acc + q.inverse() * Vector3::new(0.0, 0.0, g);
        let base = ImuMsg {
            orientation: q,
            orientation_covariance: c_att,
            angular_velocity: w,
            angular_velocity_covariance: c_gyro,
            linear_acceleration: f,
            linear_acceleration_covariance: c_acc,
        };
        // the same motion in the IMU's frame: q_imu = q_base ⊗ M, vectors
        // Mᵀ v, covariances Mᵀ C M
        let rotated = ImuMsg {
            orientation: q * m,
            orientation_covariance: mm.transpose() * c_att * mm,
            angular_velocity: mm.transpose() * w,
            angular_velocity_covariance: mm.transpose() * c_gyro * mm,
            linear_acceleration: mm.transpose() * f,
            linear_acceleration_covariance: mm.transpose() * c_acc * mm,
        };
        a.push("imu", t, Message::Imu(base)).unwrap();
        b.push("imu", t, Message::Imu(rotated.clone())).unwrap();
        wrong.push("imu", t, Message::Imu(rotated)).unwrap();
        for l in [&mut a, &mut b, &mut wrong] {
            l.advance(t).unwrap();
        }
        let (ea, eb) = (estimate(&a), estimate(&b));
        assert!(max_diff(&ea, &eb) < 1e-9, "step {k}: {}", max_diff(&ea, &eb));
    }
    assert!(max_diff(&estimate(&a), &estimate(&wrong)) > 0.1);
    // 50 samples, each one update: its three parts are ungated, so they
    // are fused together (`Reading::merged`)
    for l in [&a, &b] {
        let s = stats(l, "imu0");
        assert_eq!((s.fused, s.failed, s.rejected), (50, 0, 0));
    }
}

// ---------------------------------------------------------------------------
// 6. The navsat transform's heading, and bad IMU samples before it.

#[test]
fn bad_imu_sample_at_navsat_initialisation() {
    let (decl, offset) = (0.0429351, std::f64::consts::FRAC_PI_2);
    let toml = format!(
        r#"
[ekf_map]
frequency = 10.0
two_d_mode = true
world_frame = "map"
odom0 = "odometry/wheel"
odom0_config = [false, false, false,  false, false, false,  true, true, false,  false, false, true,  false, false, false]
odom1 = "odometry/gps"
odom1_config = [true, true, false,  false, false, false,  false, false, false,  false, false, false,  false, false, false]

[navsat_transform]
magnetic_declination_radians = {decl}
yaw_offset = {offset}
imu = "imu/data"
gps = "gps/fix"
"#
    );
    let cfg = FusionConfig::parse(&toml).unwrap();
    let mut sys = System::new(&cfg).unwrap();

    // the truth: a straight drive at 2 m/s, ENU heading psi0, from the datum
    let datum = LocalFrame::new(Geodetic::new(55.944831, -3.186998, 80.0));
    let psi0: f64 = 0.7;
    let truth = |t: f64| Vector3::new(2.0 * t * psi0.cos(), 2.0 * t * psi0.sin(), 0.0);
    let fix = |t: f64| {
        let p = truth(t);
        let g = datum.geodetic_of(Enu::new(p.x, p.y, p.z));
        // noise-free, declared with 0.5 m standard deviation
        Message::Fix(FixMsg {
            latitude: g.lat_deg,
            longitude: g.lon_deg,
            altitude: g.height_m,
            covariance: Matrix3::identity() * 0.25,
        })
    };
    // the IMU reads 0 facing magnetic north: ENU yaw minus declination and
    // offset (the transform adds them back)
    let imu = |yaw_enu: f64| {
        Message::Imu(ImuMsg {
            orientation: UnitQuaternion::from_euler_angles(0.0, 0.0, yaw_enu - decl - offset),
            orientation_covariance: Matrix3::identity() * 1e-4,
            angular_velocity: Vector3::zeros(),
            angular_velocity_covariance: ImuMsg::absent(),
            linear_acceleration: Vector3::zeros(),
            linear_acceleration_covariance: ImuMsg::absent(),
        })
    };
    let wheel = || {
        Message::Odometry(OdometryMsg {
            pose: PoseMsg {
                position: Vector3::zeros(),
                orientation: UnitQuaternion::identity(),
                covariance: Matrix6::identity(),
            },
            twist: TwistMsg {
                linear: Vector3::new(2.0, 0.0, 0.0),
                angular: Vector3::zeros(),
                covariance: Matrix6::identity() * 1e-4,
            },
        })
    };
    let mut first_fix = None;
    for k in 0..=150 {
        let t = k as f64 * 0.1;
        sys.push("odometry/wheel", t, wheel()).unwrap();
        match k {
            1 => {
                let mut bad = imu(psi0);
                if let Message::Imu(m) = &mut bad {
                    m.orientation = UnitQuaternion::new_unchecked(Quaternion::new(f64::NAN, 0.0, 0.0, 0.0));
                }
                let e = sys.push("imu/data", t, bad).unwrap_err();
                assert!(
                    matches!(&e, FusionError::Message { topic, source: Error::NonFinite { .. } } if topic == "imu/data"),
                    "{e:?}"
                );
            }
            // wildly wrong but finite, then right from 0.7 s on (the
            // transform takes the latest heading pushed before the fix is
            // converted; a wild sample there moves its yaw by 2.5 rad, a
            // 3 mrad one already fails the yaw check below)
            6 => sys.push("imu/data", t, imu(psi0 + 2.5)).unwrap(),
            k if k >= 7 => sys.push("imu/data", t, imu(psi0)).unwrap(),
            _ => {}
        }
        if k == 5 || (k >= 10 && k % 5 == 0) {
            sys.push("gps/fix", t, fix(t)).unwrap();
        }
        if k == 10 {
            let Message::Fix(f) = fix(t) else { unreachable!() };
            first_fix = Some(f);
        }
        sys.advance(t).unwrap();
        if k == 5 {
            // the NaN sample was refused, so there is no heading at 0.5 s:
            // that fix cannot be converted and computes no transform
            assert!(sys.navsat().unwrap().world_from_cartesian().is_none());
            assert_eq!(sys.fixes_unused, 1);
        }
        if k == 10 {
            // computed at this fix with the latest heading (0.8 s, right):
            // world ← UTM rotates by the robot's map yaw (0) minus the UTM
            // heading, ENU yaw psi0 plus the meridian convergence γ. γ in
            // closed form (sphere): tan γ = tan(λ - λ0) sin φ, λ0 = -3° for
            // zone 30; the ellipsoid changes it by ~(Δλ)³ ≈ 3e-8 rad.
            let f = first_fix.as_ref().unwrap();
            let dlon = (f.longitude + 3.0).to_radians();
            let gamma = (dlon.tan() * f.latitude.to_radians().sin()).atan();
            let rot = sys.navsat().unwrap().world_from_cartesian().unwrap().rotation;
            let yaw = euler(&rot)[2];
            let err =
                (yaw + psi0 + gamma + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
            assert!(err.abs() < 1e-6, "transform yaw {yaw}, expected {}", -(psi0 + gamma));
        }
        if k >= 30 {
            // the map frame is the robot's start (map yaw 0): the truth
            // relative to it is (2t, 0). Dead reckoning is exact on a
            // straight line, the fixes noise-free; what is left is UTM's
            // point scale (0.9996 near the central meridian: 4e-4 of at most
            // 30 m, 0.012 m). A heading off by the wild sample's 2.5 rad
            // would be metres off; a convergence of the wrong sign 0.15 m.
            let map = sys.estimate("ekf_map").unwrap();
            let err = (map.state.position.xy() - Vector3::new(2.0 * t, 0.0, 0.0).xy()).norm();
            assert!(err < 0.05, "t {t}: map position error {err} m");
        }
    }
    assert_eq!(sys.fixes_unused, 1);
    let gps = sys.stats("ekf_map").into_iter().find(|(n, _)| n == "odom1").unwrap().1;
    assert_eq!((gps.fused, gps.failed), (29, 0));
}

// ---------------------------------------------------------------------------
// 7. r_l's initialisation from the first reading.

#[test]
fn first_reading_initialises_measured_variables() {
    let mut c = LocalizerConfig::new("init");
    c.initial_state = [5.0, -2.0, 0.5, 0.1, -0.05, 0.3, 1.0, 0.2, 0.0, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0];
    // a correlated prior (diagonally dominant, so positive definite)
    let mut p0 = Matrix15::from_diagonal(&nalgebra::SVector::<f64, 15>::from_fn(|i, _| 1.0 + 0.1 * i as f64));
    for (i, j, v) in [(0, 6, 0.3), (1, 5, 0.2), (5, 11, 0.1), (2, 3, 0.1), (0, 1, 0.15), (7, 12, 0.05)] {
        p0[(i, j)] = v;
        p0[(j, i)] = v;
    }
    c.initial_estimate_covariance = p0;
    let measured = [Var::X, Var::Y, Var::Yaw];
    c.sensors.push(SensorConfig::new("pose0", SensorKind::Pose, "pose").fusing(&measured));
    let initial = c.initial_body().variables();
    let mut l = localizer(c);
    // the message's roll, pitch and z are not selected; its covariance
    // correlates x with z (unselected too)
    let mut r = cov6([0.04, 0.09, 0.5, 0.3, 0.3, 0.01]);
    for (i, j, v) in [(0, 1, 0.01), (0, 5, 0.005), (0, 2, 0.02)] {
        r[(i, j)] = v;
        r[(j, i)] = v;
    }
    let msg = PoseMsg { position: Vector3::new(3.0, -1.0, 7.0), orientation: from_euler(0.2, 0.1, 0.7), covariance: r };
    l.push("pose", 0.25, Message::Pose(msg)).unwrap();
    l.advance(0.25).unwrap();
    let e = estimate(&l);
    assert_eq!(e.time, 0.25);
    // r_l: measured variables take the measured values, the rest keep theirs
    let mut expected = initial;
    expected[0] = 3.0;
    expected[1] = -1.0;
    expected[5] = 0.7;
    let got = e.state.variables();
    for i in 0..15 {
        assert!((got[i] - expected[i]).abs() < 1e-12, "{}: {} vs {}", Var::ALL[i].name(), got[i], expected[i]);
    }
    // covariance: R on the measured block, nothing between measured and
    // unmeasured, the prior on the rest
    let is_measured = |i: usize| measured.iter().any(|v| v.index() == i);
    for i in 0..15 {
        for j in 0..15 {
            let want = match (is_measured(i), is_measured(j)) {
                (true, true) => r[(i, j)],
                (false, false) => p0[(i, j)],
                _ => 0.0,
            };
            assert_eq!(e.covariance[(i, j)], want, "P[{i}][{j}]");
        }
    }
    assert_eq!(stats(&l, "pose0").fused, 1);
}

// ---------------------------------------------------------------------------
// 8. two_d_mode.

/// A localizer in two_d_mode fed 20 IMU samples with out-of-plane parts
/// (roll, pitch, their rates, vertical acceleration); after each it checks
/// the seven out-of-plane variables. `gravity`: the accelerometer reads
/// specific force (gravity included) and the sensor removes it.
fn two_d_run(gravity: bool) {
    let g = 9.80665;
    let mut c = LocalizerConfig::new("flat");
    c.two_d_mode = true;
    let mut s = SensorConfig::new("imu0", SensorKind::Imu, "imu").fusing(&[
        Var::Roll,
        Var::Pitch,
        Var::Yaw,
        Var::Vroll,
        Var::Vpitch,
        Var::Vyaw,
        Var::Ax,
        Var::Ay,
        Var::Az,
    ]);
    s.remove_gravitational_acceleration = gravity;
    c.sensors.push(s);
    let mut l = localizer(c);
    for k in 0..20 {
        let t = k as f64 * 0.05;
        let q = from_euler(0.2, -0.1, 0.5 + 0.4 * t);
        let mut a = Vector3::new(0.5, 0.4, 1.2);
        if gravity {
            a += q.inverse() * Vector3::new(0.0, 0.0, g);
        }
        let imu = ImuMsg {
            orientation: q,
            orientation_covariance: Matrix3::identity() * 1e-3,
            angular_velocity: Vector3::new(0.3, -0.2, 0.4),
            angular_velocity_covariance: Matrix3::identity() * 1e-4,
            linear_acceleration: a,
            linear_acceleration_covariance: Matrix3::identity() * 1e-2,
        };
        l.push("imu", t, Message::Imu(imu)).unwrap();
        l.advance(t).unwrap();
        let e = estimate(&l);
        let x = e.state.variables();
        for v in Var::OUT_OF_PLANE {
            // r_l (forceTwoD) fuses each as 0 with variance 1e-6 in every
            // reading. The linearisation at a planar state separates the
            // in-plane from the out-of-plane variables, so these stay at 0
            // up to rounding; 1e-3 (one posterior sigma) would already be a
            // leak of the sample's out-of-plane parts (0.1 to 1.2, or -g).
            assert!(x[v.index()].abs() < 1e-3, "t {t}: {} = {}", v.name(), x[v.index()]);
            // a direct measurement of variance 1e-6 among others leaves a
            // posterior variance 1/(1/P + 1/1e-6) < 1e-6, or exactly 1e-6
            // when it is the first reading (r_l initialises P's block to R)
            let p = e.covariance[(v.index(), v.index())];
            assert!(p <= 1e-6, "t {t}: variance of {} = {p}", v.name());
        }
        // the in-plane part of the sample is fused: yaw
        assert!((x[Var::Yaw.index()] - (0.5 + 0.4 * t)).abs() < 0.05);
    }
    // one update per sample: its three parts are ungated and fused together
    let s = stats(&l, "imu0");
    assert_eq!((s.fused, s.failed), (20, 0));
}

#[test]
fn two_d_mode_keeps_the_plane() {
    two_d_run(false);
}

// The same with `remove_gravitational_acceleration`: r_l removes gravity
// from the sample first and then forces az = 0 (forceTwoD), so the inertial
// az is held at 0. Here the reading keeps gravity in its model (h_az = az +
// g cos(roll) cos(pitch)), so the plane's az = 0 is the value g in it; a
// flattened az of 0 would claim az = -g with variance 1e-6 and pull the
// estimate to about -g/3 (what this test caught before `flatten` fused g).
#[test]
fn two_d_mode_keeps_the_plane_with_gravity_removal() {
    two_d_run(true);
}

// ---------------------------------------------------------------------------
// 9. Bad input is refused and changes nothing.

#[test]
fn bad_input_is_refused_and_changes_nothing() {
    let config = || {
        let mut c = LocalizerConfig::new("guarded");
        c.sensors.push(SensorConfig::new("pose0", SensorKind::Pose, "pose").fusing(&[Var::X, Var::Y]));
        c.sensors.push(SensorConfig::new("twist0", SensorKind::Twist, "twist").fusing(&[Var::Vx, Var::Vyaw]));
        c
    };
    let mut subject = localizer(config());
    let mut reference = localizer(config());
    let nan_pose = pose_xy(f64::NAN, 0.0, 0.1, 0.1);
    let inf_twist = twist(1.0, f64::INFINITY, 0.01);
    // before the start, then after it
    let e = subject.push("nope", 0.05, pose_xy(0.0, 0.0, 0.1, 0.1)).unwrap_err();
    assert!(matches!(&e, FusionError::UnknownTopic(t) if t == "nope"), "{e:?}");
    type Bad = (&'static str, f64, Message, fn(&FusionError) -> bool);
    let bad: Vec<Bad> = vec![
        ("nope", 0.3, pose_xy(0.0, 0.0, 0.1, 0.1), |e| matches!(e, FusionError::UnknownTopic(t) if t == "nope")),
        (
            "pose",
            0.3,
            twist(1.0, 0.0, 0.1),
            |e| matches!(e, FusionError::WrongMessage { topic, expected: "pose", got: "twist" } if topic == "pose"),
        ),
        (
            "pose",
            0.3,
            nan_pose,
            |e| matches!(e, FusionError::Message { topic, source: Error::NonFinite { .. } } if topic == "pose"),
        ),
        ("twist", 0.3, inf_twist, |e| matches!(e, FusionError::Message { topic, .. } if topic == "twist")),
        ("pose", f64::NAN, pose_xy(0.0, 0.0, 0.1, 0.1), |e| matches!(e, FusionError::Message { .. })),
        ("twist", f64::INFINITY, twist(1.0, 0.0, 0.1), |e| matches!(e, FusionError::Message { .. })),
    ];
    let mut bad = bad.into_iter();
    for k in 1..=12 {
        let t = k as f64 * 0.1;
        for l in [&mut subject, &mut reference] {
            if k % 2 == 1 {
                l.push("pose", t, pose_xy(0.1 * t, 0.05, 0.1, 0.1)).unwrap();
            } else {
                l.push("twist", t, twist(0.5, 0.1, 0.01)).unwrap();
            }
        }
        if k % 2 == 1 {
            let (topic, tm, m, is) = bad.next().unwrap();
            let e = subject.push(topic, tm, m).unwrap_err();
            assert!(is(&e), "{topic} at {tm}: {e:?}");
        }
        subject.advance(t).unwrap();
        reference.advance(t).unwrap();
        let (es, er) = (estimate(&subject), estimate(&reference));
        assert!(identical(&es, &er), "t {t}: {}", max_diff(&es, &er));
        assert!(subject.stats().map(|(_, s)| s).eq(reference.stats().map(|(_, s)| s)));
    }
    assert!(bad.next().is_none(), "every bad message was tried");

    // configurations Localizer::new refuses, by key
    let refuse = |c: LocalizerConfig| {
        let f = Ekf::new(c.initial_body(), c.initial_estimate_covariance).unwrap();
        match Localizer::new(c, f) {
            Err(FusionError::Config { key, message, .. }) => (key, message),
            Err(e) => panic!("not a configuration error: {e:?}"),
            Ok(_) => panic!("accepted"),
        }
    };
    let mut c = config();
    c.sensors[0].queue_size = 0;
    assert_eq!(refuse(c).0, "pose0_queue_size");
    let mut c = config();
    c.sensors.push(SensorConfig::new("odom0", SensorKind::Odometry, "odom"));
    c.sensors[2].twist_rejection_threshold = -1.0;
    assert_eq!(refuse(c).0, "odom0_twist_rejection_threshold");
    let mut c = config();
    c.frequency = 0.0;
    assert_eq!(refuse(c).0, "frequency");
    let mut c = config();
    c.sensors.push(SensorConfig::new("twist1", SensorKind::Twist, "pose"));
    let (key, message) = refuse(c);
    assert_eq!(key, "twist1");
    assert!(message.contains("`pose`"), "{message}");
}

// ---------------------------------------------------------------------------
// 10. The subscriber queue.

#[test]
fn queue_size_drops_the_oldest() {
    let mut c = quiet("queue");
    let mut s = SensorConfig::new("pose0", SensorKind::Pose, "pose").fusing(&[Var::X]);
    s.queue_size = 2;
    c.sensors.push(s);
    let mut l = localizer(c);
    let r = 0.04;
    // message k reads x = k
    for k in 1..=5 {
        l.push("pose", k as f64 * 0.1, pose_xy(k as f64, 0.0, r, 1.0)).unwrap();
    }
    l.advance(0.5).unwrap();
    let s = stats(&l, "pose0");
    assert_eq!((s.fused, s.dropped_queue), (2, 3));
    // the two newest are left (r_l's queue drops the oldest): x = 4 starts
    // the filter (P = R), x = 5 updates it with the same R. Their mean is
    // 4.5, with variance R/2; what the filter adds (Q dt = 1e-16, P_vv dt²
    // = 1e-17 over 0.1 s) moves the weights by ~1e-14 relative. (The oldest
    // two would give 1.5.)
    let e = estimate(&l);
    assert!((e.state.position.x - 4.5).abs() < 1e-9, "x {}", e.state.position.x);
    assert!((e.covariance[(0, 0)] - r / 2.0).abs() < 1e-9);
}

// ---------------------------------------------------------------------------
// 11. The readings' derived H against central differences.

#[test]
fn reading_jacobian() {
    // tilted, turning, climbing, accelerating
    let x = Body {
        position: Vector3::new(3.0, -2.0, 0.5),
        orientation: from_euler(0.3, -0.4, 2.0),
        velocity: Vector3::new(3.0, 0.5, -0.2),
        rate: Vector3::new(0.1, -0.2, 0.6),
        accel: Vector3::new(0.4, -0.3, 0.2),
    };
    let all = Selected::<15>::new(Var::ALL, SMatrix::<f64, 15, 15>::identity() * 0.01, Some(9.80665));
    check_measurement_jacobian(&all, &x, 1e-6).unwrap();
    let angles = Selected::<3>::new([Var::Roll, Var::Pitch, Var::Yaw], Matrix3::identity() * 0.01, None);
    check_measurement_jacobian(&angles, &x, 1e-6).unwrap();
    // and the gravity term alone, where it depends on the orientation
    let accel = Selected::<3>::new([Var::Ax, Var::Ay, Var::Az], Matrix3::identity() * 0.01, Some(9.80665));
    check_measurement_jacobian(&accel, &x, 1e-6).unwrap();
    // a selection without angles or gravity, whose H the model may give
    // analytically (rows of the identity): checked as well when it does
    let plain = Selected::<7>::new(
        [Var::X, Var::Z, Var::Vy, Var::Vz, Var::Vroll, Var::Ax, Var::Az],
        SMatrix::<f64, 7, 7>::identity() * 0.01,
        None,
    );
    check_measurement_jacobian(&plain, &x, 1e-6).unwrap();
}
