//! The drone models' Jacobians: the strapdown process three ways (derived by
//! autodiff, its analytic Jacobian, central finite differences) and every
//! sensor derived against finite differences, under proptest.

use approx::assert_relative_eq;
use estim_core::jacobian::{three_way_measurement, three_way_process};
use estim_core::{Measurement, Space};
use estim_drone::*;
use nalgebra::{UnitQuaternion, Vector2, Vector3};
use proptest::prelude::*;

fn vec3(r: f64) -> impl Strategy<Value = Vector3<f64>> {
    (-r..r, -r..r, -r..r).prop_map(|(a, b, c)| Vector3::new(a, b, c))
}

prop_compose! {
    fn nav()(att in vec3(3.0), v in vec3(20.0), p in vec3(100.0), bg in vec3(0.05), ba in vec3(0.3),
             me in vec3(0.5), mb in vec3(0.1), w in (-10.0..10.0f64, -10.0..10.0f64)) -> NavState<f64> {
        NavState {
            attitude: UnitQuaternion::from_scaled_axis(att),
            velocity: v, position: p, gyro_bias: bg, accel_bias: ba, mag_earth: me, mag_bias: mb,
            wind: Vector2::new(w.0, w.1),
        }
    }
}

fn check<M: Measurement<NavState<f64>>, const MD: usize>(m: &M, x: &NavState<f64>)
where
    M::Output: estim_core::State<Dim = nalgebra::Const<MD>>,
{
    let j = three_way_measurement::<_, _, 23, MD>(m, x, 1e-6);
    assert_relative_eq!(j.derived, j.numeric, epsilon = 1e-5, max_relative = 1e-5);
    if let Some(a) = j.analytic {
        assert_relative_eq!(j.derived, a, epsilon = 1e-10);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn strapdown(x in nav(), rate in vec3(3.0), accel in vec3(30.0), dt in 0.0..0.02f64) {
        let imu = Imu::from_rates(rate, accel, dt);
        let j = three_way_process(&Strapdown::px4(), &x, &imu, dt, 1e-6);
        let analytic = j.analytic.unwrap();
        assert_relative_eq!(j.derived, analytic, epsilon = 1e-11);
        assert_relative_eq!(j.derived, j.numeric, epsilon = 1e-6);
    }

    #[test]
    fn sensors(x in nav(), arm in vec3(0.5)) {
        check::<_, 3>(&GpsPosition { lever_arm: arm, ..GpsPosition::px4() }, &x);
        check::<_, 3>(&GpsVelocity::px4(), &x);
        check::<_, 1>(&Baro::px4(), &x);
        check::<_, 3>(&Magnetometer::px4(), &x);
        check::<_, 2>(&FakePosition { std: 10.0 }, &x);
        check::<_, 3>(&ZeroVelocity { std: 0.1 }, &x);
        check::<_, 3>(&ZeroRotation::px4(), &x);
        check::<_, 2>(&NonHolonomic::fused_every(0.2, 0.1, 1.0, 0.1), &x);
        let air = Vector3::new(x.velocity.x - x.wind.x, x.velocity.y - x.wind.y, x.velocity.z);
        if air.norm() > 0.5 {
            check::<_, 1>(&Airspeed::px4(), &x);
        }
        let (_, pitch, _) = x.attitude.euler_angles();
        if pitch.abs() < 1.4 {
            check::<_, 1>(&MagHeading::px4(), &x);
        }
    }
}

/// The heading measurement is the yaw of nalgebra's own Euler angles (an
/// independent formula), and a level magnetometer reading of a field
/// pointing north gives the vehicle's heading back.
#[test]
fn heading_is_yaw() {
    for yaw in [-3.0, -1.0, 0.0, 0.5, 2.9] {
        let q = UnitQuaternion::from_euler_angles(0.1, -0.2, yaw);
        let x = NavState::at_rest(q, Vector3::new(0.2, 0.0, 0.4));
        let h = MagHeading::px4().measure::<f64>(&x).0;
        assert!((estim_core::wrap_angle(h - q.euler_angles().2)).abs() < 1e-12, "{h} vs {yaw}");
        let mag = q.inverse_transform_vector(&x.mag_earth);
        let seen = MagHeading::heading_of(&q, &mag, 0.0);
        assert!((estim_core::wrap_angle(seen - yaw)).abs() < 1e-9, "{seen} vs {yaw}");
    }
    assert!(x_is_finite());
}

fn x_is_finite() -> bool {
    NavState::at_rest(UnitQuaternion::identity(), Vector3::zeros()).is_finite()
}

/// `Strapdown::px4_per_step(dt)` adds what PX4 EKF2's covariance prediction
/// adds per IMU step (`covariance.cpp`: `d_ang_var = (dt σ_gyro)²`, the
/// same for the delta velocity), expressed on our rate-based states: the
/// attitude gets `(σ_gyro dt)²`, the velocity `(σ_accel dt)²`.
#[test]
fn px4_per_step_matches_ekf2s_step_variance() {
    use estim_core::Process;
    let dt = 0.004;
    let x = NavState::at_rest(UnitQuaternion::identity(), Vector3::new(0.2, 0.0, 0.4));
    let q = Strapdown::px4_per_step(dt).noise(&x, &Imu::default(), dt);
    let px4 = Strapdown::px4();
    assert_relative_eq!(q[(0, 0)], (px4.gyro_noise * dt).powi(2), max_relative = 1e-12);
    assert_relative_eq!(q[(3, 3)], (px4.accel_noise * dt).powi(2), max_relative = 1e-12);
    assert_relative_eq!(q[(9, 9)], (px4.gyro_bias_walk * dt).powi(2), max_relative = 1e-12);
    // a bad interval falls back to the density reading, never NaN
    assert_eq!(Strapdown::px4_per_step(f64::NAN), px4);
}
