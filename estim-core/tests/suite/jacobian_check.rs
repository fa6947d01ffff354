//! `check_process_jacobian` / `check_measurement_jacobian` against the
//! mistake a newcomer made: nalgebra's `UnitQuaternion::from_scaled_axis`
//! inside `predict` branches on the angle and drops the dual parts at zero
//! rate, so the derived `F`'s gyro-bias block comes out zero where central
//! differences (the second method) give `-dt I`. The check must refuse that
//! model and pass the same model written with the space's own `q ⊞ φ`.
#![deny(clippy::float_cmp)]

use estim_core::jacobian::{check_measurement_jacobian, check_process_jacobian};
use estim_core::{Cov, Error, Measurement, Process, Real, Space, State};
use nalgebra::{Matrix3, Matrix6, UnitQuaternion, Vector3};

/// Attitude and gyro bias.
#[derive(State, Clone, Debug)]
struct Attitude<T> {
    q: UnitQuaternion<T>,
    bias: Vector3<T>,
}

/// Gyro-driven attitude, the rotation of a step built one of two ways.
struct Gyro {
    through_nalgebra: bool,
}

impl Process for Gyro {
    type State = Attitude<f64>;
    type Input = Vector3<f64>;
    fn predict<T: Real>(&self, x: &Attitude<T>, w: &Vector3<f64>, dt: f64) -> Attitude<T> {
        let phi: Vector3<T> = (w.map(T::from) - x.bias) * T::from(dt);
        let q = if self.through_nalgebra { x.q * UnitQuaternion::from_scaled_axis(phi) } else { x.q.oplus(&phi) };
        Attitude { q, bias: x.bias }
    }
    fn noise(&self, _x: &Attitude<f64>, _w: &Vector3<f64>, dt: f64) -> Cov<Attitude<f64>> {
        Matrix6::identity() * (1e-4 * dt)
    }
}

/// A magnetometer: the field `m` seen in the body frame, `q⁻¹ m`.
struct Magnetometer;

impl Measurement<Attitude<f64>> for Magnetometer {
    type Output = Vector3<f64>;
    fn measure<T: Real>(&self, x: &Attitude<T>) -> Vector3<T> {
        x.q.inverse() * Vector3::new(T::from(0.2), T::from(0.0), T::from(0.45))
    }
    fn noise(&self, _x: &Attitude<f64>) -> Matrix3<f64> {
        Matrix3::identity() * 1e-4
    }
}

#[test]
fn a_dropped_dual_part_is_caught() {
    let x = Attitude { q: UnitQuaternion::from_euler_angles(0.2, -0.1, 0.7), bias: Vector3::zeros() };
    let dt = 0.01;
    // zero rate: nalgebra's branch at a zero angle returns the identity
    // without derivatives
    let e = check_process_jacobian(&Gyro { through_nalgebra: true }, &x, &Vector3::zeros(), dt, 1e-6).unwrap_err();
    let Error::JacobianMismatch { which, row, col, value, numeric } = e else { panic!("{e:?}") };
    // the first wrong entry: d(attitude)/d(bias), -dt on the diagonal by central differences
    assert_eq!((which, row, col), ("derived", 0, 3));
    assert!(value.abs() < 1e-15 && (numeric + dt).abs() < 1e-8, "{value} {numeric}");
    // the same model on the space's exponential passes, at zero rate and not
    check_process_jacobian(&Gyro { through_nalgebra: false }, &x, &Vector3::zeros(), dt, 1e-6).unwrap();
    check_process_jacobian(&Gyro { through_nalgebra: false }, &x, &Vector3::new(0.3, -1.0, 2.0), dt, 1e-6).unwrap();
    check_measurement_jacobian(&Magnetometer, &x, 1e-6).unwrap();
}
