//! The attitude models' Jacobians three ways (derived by autodiff, the
//! models' analytic ones, central finite differences) under proptest, and
//! the ESKF reset Jacobian against its closed form.

use approx::assert_relative_eq;
use estim_attitude::{Attitude, GyroDriven, VectorSensor, right_jacobian};
use estim_core::Space;
use estim_core::jacobian::{central_difference, three_way_measurement, three_way_process};
use estim_core::jacobian::{derived_reset_jacobian, reset_jacobian};
use nalgebra::{Matrix3, Matrix6, UnitQuaternion, Vector3};
use proptest::prelude::*;

fn vec3(r: f64) -> impl Strategy<Value = Vector3<f64>> {
    (-r..r, -r..r, -r..r).prop_map(|(a, b, c)| Vector3::new(a, b, c))
}

fn attitude() -> impl Strategy<Value = Attitude<f64>> {
    (vec3(3.0), vec3(0.1))
        .prop_map(|(r, b)| Attitude { orientation: UnitQuaternion::from_scaled_axis(r), gyro_bias: b })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn gyro_driven(x in attitude(), w in vec3(4.0), dt in 0.0..0.2f64) {
        let j = three_way_process(&GyroDriven::new(0.01, 1e-3), &x, &w, dt, 1e-6);
        let (derived, analytic, numeric) = (j.derived, j.analytic.unwrap(), j.numeric);
        assert_relative_eq!(derived, analytic, epsilon = 1e-11);
        assert_relative_eq!(derived, numeric, epsilon = 1e-6);
    }

    #[test]
    fn vector_sensor(x in attitude(), v in vec3(50.0)) {
        let j = three_way_measurement(&VectorSensor::new(v, 0.1), &x, 1e-6);
        let (derived, analytic, numeric) = (j.derived, j.analytic.unwrap(), j.numeric);
        assert_relative_eq!(derived, analytic, epsilon = 1e-10, max_relative = 1e-10);
        assert_relative_eq!(derived, numeric, epsilon = 1e-5, max_relative = 1e-5);
    }

    /// The reset Jacobian of an attitude state is `blockdiag(J_r(δθ), I)`
/// (derived through ⊞ and ⊟ by autodiff, and field by field as the filter
/// computes it):
    /// `(q Exp(δθ̂ + ε))⊟(q Exp(δθ̂)) = Log(Exp(δθ̂)⁻¹ Exp(δθ̂ + ε)) ≈ J_r(δθ̂) ε`
    /// (the closed form of `right_jacobian`, Solà 2017 eq. 183), and finite
    /// differences agree.
    #[test]
    fn reset(x in attitude(), dtheta in vec3(0.5), db in vec3(0.05)) {
        let mut delta = nalgebra::SVector::<f64, 6>::zeros();
        delta.fixed_rows_mut::<3>(0).copy_from(&dtheta);
        delta.fixed_rows_mut::<3>(3).copy_from(&db);
        // the field-by-field closed form the filter uses, and the dual pass
        // through ⊞ and ⊟ it replaces
        let g = derived_reset_jacobian(&x, &delta);
        let mut closed = Matrix6::identity();
        closed.fixed_view_mut::<3, 3>(0, 0).copy_from(&right_jacobian(&dtheta));
        assert_relative_eq!(g, closed, epsilon = 1e-12);
        assert_relative_eq!(reset_jacobian(&x, &delta), closed, epsilon = 1e-15);
        let moved = x.oplus(&delta);
        let numeric = central_difference(&Vector3::zeros(), 1e-6, |e: &Vector3<f64>| {
            let mut d = delta;
            d.fixed_rows_mut::<3>(0).copy_from(&(dtheta + e));
            x.oplus(&d).ominus(&moved).fixed_rows::<3>(0).into_owned()
        });
        assert_relative_eq!(g.fixed_view::<3, 3>(0, 0).into_owned(), numeric, epsilon = 1e-7);
    }
}

/// Near zero the series branch of `right_jacobian` meets the closed form.
#[test]
fn right_jacobian_branches_meet() {
    let phi = Vector3::new(1e-4, -0.5e-4, 0.7e-4) * 0.99;
    let t = phi.norm();
    let k = estim_attitude::skew(&phi);
    let closed = Matrix3::identity() - k * ((1.0 - t.cos()) / (t * t)) + k * k * ((t - t.sin()) / (t * t * t));
    assert_relative_eq!(right_jacobian(&phi), closed, epsilon = 1e-9);
}
