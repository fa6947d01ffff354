//! The robot models' Jacobians three ways: derived by autodiff, the models'
//! analytic ones, and central finite differences, under proptest.

use approx::assert_relative_eq;
use estim_core::jacobian::{derive_measurement, three_way_measurement, three_way_process};
use estim_core::{Measurement, Process, Space};
use estim_robot::{
    Beacon, Bicycle, CalibratedRangeBeacon, Compounding, Increment, Odometry, OdometryMotion, OdometryNoise, Pose,
    RangeBeacon, RangingOdometry, RangingPose, Steer, Twist, Unicycle,
};
use nalgebra::{Matrix2, Matrix3, Vector2};
use proptest::prelude::*;

fn pose() -> impl Strategy<Value = Pose<f64>> {
    (-20.0..20.0f64, -20.0..20.0f64, -std::f64::consts::PI..std::f64::consts::PI)
        .prop_map(|(x, y, h)| Pose::new(x, y, h))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn unicycle(x in pose(), v in -3.0..3.0f64, w in -2.0..2.0f64, dt in 0.0..0.5f64) {
        let m = Unicycle::with_step_noise(Matrix3::identity() * 0.01).unwrap();
        let u = Twist { v, w };
        let j = three_way_process(&m, &x, &u, dt, 1e-6);
        let (derived, analytic, numeric) = (j.derived, j.analytic.unwrap(), j.numeric);
        assert_relative_eq!(derived, analytic, epsilon = 1e-12);
        assert_relative_eq!(derived, numeric, epsilon = 1e-6);
    }

    #[test]
    fn bicycle(x in pose(), v in 0.0..5.0f64, g in -0.5..0.5f64, dt in 0.0..0.2f64) {
        let m = Bicycle::new(4.0, 0.3, 0.05).unwrap();
        let u = Steer { speed: v, steering: g };
        let j = three_way_process(&m, &x, &u, dt, 1e-6);
        let (derived, analytic, numeric) = (j.derived, j.analytic.unwrap(), j.numeric);
        assert_relative_eq!(derived, analytic, epsilon = 1e-12);
        assert_relative_eq!(derived, numeric, epsilon = 1e-6);
        // Q = G_u Σ_u G_uᵀ with G_u = ∂f/∂(V, G) by central differences in the controls
        let step = |dv: f64, dg: f64| m.predict::<f64>(&x, &Steer { speed: v + dv, steering: g + dg }, dt);
        let h = 1e-6;
        let mut gu = nalgebra::Matrix3x2::zeros();
        gu.set_column(0, &((step(h, 0.0).ominus(&step(0.0, 0.0)) - step(-h, 0.0).ominus(&step(0.0, 0.0))) / (2.0 * h)));
        gu.set_column(1, &((step(0.0, h).ominus(&step(0.0, 0.0)) - step(0.0, -h).ominus(&step(0.0, 0.0))) / (2.0 * h)));
        assert_relative_eq!(m.noise(&x, &u, dt), gu * m.control_covariance() * gu.transpose(), epsilon = 1e-10);
    }

    #[test]
    fn compounding(x in pose(), dx in -2.0..2.0f64, dy in -1.0..1.0f64, dtheta in -0.5..0.5f64) {
        let u = Increment { dx, dy, dtheta, covariance: Matrix3::identity() * 1e-4 };
        let j = three_way_process(&Compounding, &x, &u, 0.1, 1e-6);
        let (derived, analytic, numeric) = (j.derived, j.analytic.unwrap(), j.numeric);
        assert_relative_eq!(derived, analytic, epsilon = 1e-12);
        assert_relative_eq!(derived, numeric, epsilon = 1e-6);
        // Q = J Σ Jᵀ with J = ∂(x ⊕ u)/∂u by central differences of the step in u
        let cov = Matrix3::new(2e-4, 1e-5, 0.0, 1e-5, 1e-4, 2e-6, 0.0, 2e-6, 5e-5);
        let u = Increment { covariance: cov, ..u };
        let step = |du: [f64; 3]| Compounding.predict::<f64>(&x, &Increment { dx: dx + du[0], dy: dy + du[1], dtheta: dtheta + du[2], ..u }, 0.1);
        let mut ju = Matrix3::zeros();
        for k in 0..3 {
            let mut e = [0.0; 3];
            e[k] = 1e-6;
            let plus = step(e).ominus(&step([0.0; 3]));
            let minus = step([-e[0], -e[1], -e[2]]).ominus(&step([0.0; 3]));
            ju.set_column(k, &((plus - minus) / 2e-6));
        }
        // central differences of step 1e-6 at positions up to 20 m carry a
        // rounding error of about |x| ε / h = 4e-9 of J (seen: 1e-12 on a Q
        // entry of 1.6e-4, past the absolute 1e-12 this had): bounded by
        // 1e-6 of Q's largest entry (2e-4), the F check's relative bound
        assert_relative_eq!(Compounding.noise(&x, &u, 0.1), ju * cov * ju.transpose(), epsilon = 2e-10);
    }

    #[test]
    fn range_bearing(x in pose(), bx in -30.0..30.0f64, by in -30.0..30.0f64) {
        prop_assume!((bx - x.x).hypot(by - x.y) > 0.5);
        let b = Beacon::new(Vector2::new(bx, by), Matrix2::identity() * 0.01).unwrap();
        let j = three_way_measurement(&b, &x, 1e-6);
        let (derived, analytic, numeric) = (j.derived, j.analytic.unwrap(), j.numeric);
        assert_relative_eq!(derived, analytic, epsilon = 1e-10, max_relative = 1e-10);
        assert_relative_eq!(derived, numeric, epsilon = 1e-5, max_relative = 1e-5);
    }

    #[test]
    fn range_only(x in pose(), bx in -30.0..30.0f64, by in -30.0..30.0f64) {
        prop_assume!((bx - x.x).hypot(by - x.y) > 0.5);
        let b = RangeBeacon::new(Vector2::new(bx, by), 0.1).unwrap();
        let j = three_way_measurement(&b, &x, 1e-6);
        let (derived, analytic, numeric) = (j.derived, j.analytic.unwrap(), j.numeric);
        assert_relative_eq!(derived, analytic, epsilon = 1e-10, max_relative = 1e-10);
        assert_relative_eq!(derived, numeric, epsilon = 1e-6, max_relative = 1e-6);
    }
}

/// The bearing wraps: a beacon straight behind the robot reads ±pi, and the
/// Jacobian stays smooth there (the wrap is a constant shift).
#[test]
fn bearing_behind_wraps() {
    let b = Beacon::new(Vector2::new(-10.0, 1e-9), Matrix2::identity()).unwrap();
    let x = Pose::new(0.0, 0.0, 0.0);
    let z = b.measure::<f64>(&x);
    assert_relative_eq!(z.bearing.abs(), std::f64::consts::PI, epsilon = 1e-9);
    let (_, derived) = derive_measurement::<_, _, 3, 2>(&b, &x);
    assert_relative_eq!(derived, b.jacobian(&x).unwrap(), epsilon = 1e-12);
    assert!(x.is_finite());
}

fn odometry() -> impl Strategy<Value = Odometry> {
    (-1.0..1.0f64, -0.5..0.5f64).prop_map(|(distance, dheading)| Odometry { distance, dheading })
}

fn noise() -> OdometryNoise {
    OdometryNoise { distance_per_sqrt_m: 0.05, heading_per_sqrt_m: 0.01, heading_per_sqrt_rad: 0.05 }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn odometry_motion(x in pose(), u in odometry()) {
        let m = OdometryMotion::new(noise()).unwrap();
        let j = three_way_process(&m, &x, &u, 0.2, 1e-6);
        let (derived, analytic, numeric) = (j.derived, j.analytic.unwrap(), j.numeric);
        assert_relative_eq!(derived, analytic, epsilon = 1e-12);
        assert_relative_eq!(derived, numeric, epsilon = 1e-6);
    }

    #[test]
    fn ranging_odometry(x in pose(), s in 0.8..1.2f64, o in -2.0..2.0f64, u in odometry()) {
        let m = RangingOdometry::new(noise(), 1e-4, 1e-3).unwrap();
        let x = RangingPose::new(x, s, o);
        let j = three_way_process(&m, &x, &u, 0.2, 1e-6);
        let (derived, analytic, numeric) = (j.derived, j.analytic.unwrap(), j.numeric);
        assert_relative_eq!(derived, analytic, epsilon = 1e-12);
        assert_relative_eq!(derived, numeric, epsilon = 1e-6);
    }

    #[test]
    fn calibrated_range(x in pose(), s in 0.8..1.2f64, o in -2.0..2.0f64, bx in -30.0..30.0f64, by in -30.0..30.0f64) {
        prop_assume!((bx - x.x).hypot(by - x.y) > 0.5);
        let b = CalibratedRangeBeacon::new(Vector2::new(bx, by), 0.5).unwrap();
        let x = RangingPose::new(x, s, o);
        let j = three_way_measurement(&b, &x, 1e-6);
        let (derived, analytic, numeric) = (j.derived, j.analytic.unwrap(), j.numeric);
        assert_relative_eq!(derived, analytic, epsilon = 1e-10, max_relative = 1e-10);
        assert_relative_eq!(derived, numeric, epsilon = 1e-6, max_relative = 1e-6);
    }
}

/// The odometry noise grows with the path: none standing still, and for a
/// straight metre along x it is `σ_d² = 0.05²` along the track and
/// `d² σ_θ² / 4 = 0.01² / 4` across it (the mid-step heading carries half
/// the turn error), `σ_θ² = 0.01²` in heading.
#[test]
fn odometry_noise_closed_form() {
    let m = OdometryMotion::new(noise()).unwrap();
    let still = Odometry { distance: 0.0, dheading: 0.0 };
    assert_relative_eq!(m.noise(&Pose::new(1.0, 2.0, 0.3), &still, 0.2), Matrix3::zeros());
    let q = m.noise(&Pose::new(0.0, 0.0, 0.0), &Odometry { distance: 1.0, dheading: 0.0 }, 0.2);
    assert_relative_eq!(q[(0, 0)], 0.05 * 0.05, epsilon = 1e-15);
    assert_relative_eq!(q[(1, 1)], 0.01 * 0.01 / 4.0, epsilon = 1e-15);
    assert_relative_eq!(q[(2, 2)], 0.01 * 0.01, epsilon = 1e-15);
    assert!(OdometryMotion::new(OdometryNoise { distance_per_sqrt_m: f64::NAN, ..noise() }).is_err());
    assert!(RangingOdometry::new(noise(), -1.0, 0.0).is_err());
    assert!(CalibratedRangeBeacon::new(Vector2::new(f64::INFINITY, 0.0), 0.5).is_err());
}
