//! One-call checks of a model's Jacobians against central differences at a
//! point, for a model's own tests.

use super::{ThreeWay, three_way_measurement, three_way_process};
use crate::error::Error;
use crate::model::{Measurement, Process};
use crate::space::State;
use nalgebra::{Const, SMatrix};

/// Central differences' step: about the cube root of `f64`'s epsilon, where
/// truncation and rounding error balance for a smooth model.
const STEP: f64 = 1e-5;

/// The first entry of `j` that differs from `numeric` by more than
/// `tolerance · max(1, |numeric|)`, as an error naming it.
fn first_mismatch<const R: usize, const C: usize>(
    which: &'static str,
    j: &SMatrix<f64, R, C>,
    numeric: &SMatrix<f64, R, C>,
    tolerance: f64,
) -> Result<(), Error> {
    for col in 0..C {
        for row in 0..R {
            let (value, numeric) = (j[(row, col)], numeric[(row, col)]);
            // a NaN on either side is a mismatch too
            let within = (value - numeric).abs() <= tolerance * numeric.abs().max(1.0);
            if !within {
                return Err(Error::JacobianMismatch { which, row, col, value, numeric });
            }
        }
    }
    Ok(())
}

fn check_three_way<const R: usize, const C: usize>(j: &ThreeWay<R, C>, tolerance: f64) -> Result<(), Error> {
    first_mismatch("derived", &j.derived, &j.numeric, tolerance)?;
    match &j.analytic {
        Some(analytic) => first_mismatch("analytic", analytic, &j.numeric, tolerance),
        None => Ok(()),
    }
}

/// Checks the Jacobians a filter would use for `process` at `x`, `u`, `dt`
/// (the derived one, and the model's analytic one when it has one) against
/// central differences of `f(x ⊞ δ) ⊟ f(x)`, entry by entry, to
/// `tolerance · max(1, |entry|)` (`1e-6` suits a smooth model in
/// double precision). Cost: one derived Jacobian and `2 D` evaluations of
/// the model.
///
/// For a model's tests: it catches a derived Jacobian that comes out wrong
/// because the model used a function that drops the dual parts. nalgebra's
/// `UnitQuaternion::from_scaled_axis` does at a zero rotation (it branches
/// on the angle), so a `q * UnitQuaternion::from_scaled_axis(phi)` in a
/// `predict` gives a zero gyro-bias block at zero rate; `q.oplus(&phi)`,
/// the space's own exponential, keeps them.
///
/// # Errors
///
/// [`Error::JacobianMismatch`] naming the first entry (by column) that
/// differs, and which Jacobian.
///
/// ```
/// use estim_core::jacobian::check_process_jacobian;
/// use estim_core::{Cov, Error, Process, Real};
/// use nalgebra::{Matrix2, Vector2};
///
/// /// A pendulum (angle, rate); with `wrong`, its analytic F has the gravity
/// /// term's sign wrong.
/// struct Pendulum { wrong: bool }
/// impl Process for Pendulum {
///     type State = Vector2<f64>;
///     type Input = ();
///     fn predict<T: Real>(&self, x: &Vector2<T>, _u: &(), dt: f64) -> Vector2<T> {
///         Vector2::new(x[0] + x[1] * dt, x[1] - x[0].sin() * (9.81 * dt))
///     }
///     fn noise(&self, _x: &Vector2<f64>, _u: &(), _dt: f64) -> Cov<Vector2<f64>> {
///         Matrix2::identity() * 1e-4
///     }
///     fn jacobian(&self, x: &Vector2<f64>, _u: &(), dt: f64) -> Option<Matrix2<f64>> {
///         let g = if self.wrong { 9.81 } else { -9.81 };
///         Some(Matrix2::new(1.0, dt, g * x[0].cos() * dt, 1.0))
///     }
/// }
/// let x = Vector2::new(0.3, -0.2);
/// assert!(check_process_jacobian(&Pendulum { wrong: false }, &x, &(), 0.01, 1e-6).is_ok());
/// let e = check_process_jacobian(&Pendulum { wrong: true }, &x, &(), 0.01, 1e-6);
/// assert!(matches!(e, Err(Error::JacobianMismatch { which: "analytic", row: 1, col: 0, .. })));
/// ```
pub fn check_process_jacobian<P, const D: usize>(
    process: &P,
    x: &P::State,
    u: &P::Input,
    dt: f64,
    tolerance: f64,
) -> Result<(), Error>
where
    P: Process,
    P::State: State<Dim = Const<D>>,
{
    check_three_way(&three_way_process(process, x, u, dt, STEP), tolerance)
}

/// [`check_process_jacobian`] for a measurement model at `x`: its derived
/// `H` (and its analytic one, when it has one) against central differences
/// of `h(x ⊞ δ) ⊟ h(x)`.
///
/// # Errors
///
/// [`Error::JacobianMismatch`] naming the first entry (by column) that
/// differs, and which Jacobian.
pub fn check_measurement_jacobian<S, M, const D: usize, const MD: usize>(
    sensor: &M,
    x: &S,
    tolerance: f64,
) -> Result<(), Error>
where
    S: State<Dim = Const<D>>,
    M: Measurement<S>,
    M::Output: State<Dim = Const<MD>>,
{
    check_three_way(&three_way_measurement(sensor, x, STEP), tolerance)
}
