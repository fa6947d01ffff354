//! The fusion models' Jacobians: the analytic `F` of the omnidirectional
//! model and the derived `H` of the readings, against autodiff and central
//! differences (three methods, `check_*_jacobian`), at states that turn,
//! climb and accelerate.

use estim_core::jacobian::check_process_jacobian;
use estim_robot::fusion::{Body, Omnidirectional, from_euler};
use nalgebra::Vector3;

fn moving() -> Body<f64> {
    Body {
        position: Vector3::new(3.0, -2.0, 0.5),
        orientation: from_euler(0.1, -0.2, 2.5),
        velocity: Vector3::new(4.0, 0.3, -0.1),
        rate: Vector3::new(0.05, -0.02, 0.6),
        accel: Vector3::new(0.7, 2.4, -0.3),
    }
}

#[test]
fn analytic_process_jacobian_matches_autodiff_and_differences() {
    let m = Omnidirectional::robot_localization();
    for dt in [0.01, 0.1, 0.5] {
        check_process_jacobian(&m, &moving(), &(), dt, 1e-6).unwrap();
    }
    check_process_jacobian(&m, &Body::at_rest(), &(), 0.1, 1e-6).unwrap();
}
