//! Bad input is a typed error and leaves the filter exactly as it was.
//!
//! Each check is written once, generically over the back-end, and run for
//! `Kf`, `Ekf`, `UdEkf` and `Ukf` on a linear model, and for `Ekf`, `UdEkf` and `Ukf` on the
//! nonlinear pendulum as well. "Exactly as before" is the filter's own
//! `PartialEq` against a clone taken before the call. The expected error
//! variants and fields come from the contract in `error.rs` and the docs of
//! `Predict::predict` / `Update::update`.
#![deny(clippy::float_cmp)]

use crate::support::models;

use approx::assert_relative_eq;
use estim_core::sigma_points::SigmaPoints;
use estim_core::{
    Cov, Ekf, Error, Estimator, Gate, Innovation, Kf, LinearMeasurement, LinearModel, LinearProcess, LinearSensor,
    Measurement, NO_INPUT, Predict, Process, Real, Space, UdEkf, Ukf, Update, check_covariance, matrix_from_rows,
    state_from_slice, vector_from_slice,
};
use models::{BobSensor, Pendulum};
use nalgebra::{Matrix1, Matrix1x2, Matrix2, SMatrix, SVector, Vector1, Vector2};
use std::fmt::Debug;

type State = Vector2<f64>;

fn x0() -> State {
    Vector2::new(0.4, -0.2)
}

fn p0() -> Matrix2<f64> {
    Matrix2::new(0.5, 0.1, 0.1, 0.3)
}

fn merwe() -> SigmaPoints {
    SigmaPoints::merwe(0.5, 2.0, 0.0)
}

fn kf() -> Kf<State> {
    Kf::new(x0(), p0()).unwrap()
}
fn ekf() -> Ekf<State> {
    Ekf::new(x0(), p0()).unwrap()
}
fn ud() -> UdEkf<State> {
    UdEkf::new(x0(), p0()).unwrap()
}
fn ukf() -> Ukf<State> {
    Ukf::new(x0(), p0(), merwe()).unwrap()
}

/// Constant velocity with a little process noise.
fn constant_velocity() -> LinearModel<2, 0> {
    LinearModel::without_control(Matrix2::new(1.0, 0.1, 0.0, 1.0), Matrix2::new(1e-4, 5e-4, 5e-4, 1e-2)).unwrap()
}

/// Position read directly.
fn position_sensor() -> LinearSensor<2, 1> {
    LinearSensor::new(Matrix1x2::new(1.0, 0.0), Matrix1::new(0.25)).unwrap()
}

/// A linear sensor whose `R` is whatever it is given, unchecked: a model
/// returning bad noise.
#[derive(Clone, Debug)]
struct RawSensor<const M: usize> {
    h: SMatrix<f64, M, 2>,
    r: SMatrix<f64, M, M>,
}

impl<const M: usize> Measurement<State> for RawSensor<M> {
    type Output = SVector<f64, M>;
    fn measure<T: Real>(&self, x: &Vector2<T>) -> SVector<T, M> {
        SVector::<T, M>::from_fn(|i, _| x[0] * self.h[(i, 0)] + x[1] * self.h[(i, 1)])
    }
    fn noise(&self, _x: &State) -> Cov<SVector<f64, M>> {
        self.r
    }
}

impl<const M: usize> LinearMeasurement<State> for RawSensor<M> {
    fn observation(&self) -> SMatrix<f64, M, 2> {
        self.h
    }
}

/// A 1-D position sensor with raw noise `r`.
fn raw_position(r: f64) -> RawSensor<1> {
    RawSensor { h: Matrix1x2::new(1.0, 0.0), r: Matrix1::new(r) }
}

/// A linear process whose `F` and `Q` are whatever they are given,
/// unchecked: a model that produces NaN or bad noise.
#[derive(Clone, Debug)]
struct RawProcess {
    f: Matrix2<f64>,
    q: Matrix2<f64>,
}

impl Process for RawProcess {
    type State = State;
    type Input = ();
    fn predict<T: Real>(&self, x: &Vector2<T>, _u: &(), _dt: f64) -> Vector2<T> {
        Vector2::new(x[0] * self.f[(0, 0)] + x[1] * self.f[(0, 1)], x[0] * self.f[(1, 0)] + x[1] * self.f[(1, 1)])
    }
    fn noise(&self, _x: &State, _u: &(), _dt: f64) -> Matrix2<f64> {
        self.q
    }
}

impl LinearProcess for RawProcess {
    fn transition(&self, _u: &(), _dt: f64) -> Matrix2<f64> {
        self.f
    }
    fn control(&self, _u: &(), _dt: f64) -> Vector2<f64> {
        Vector2::zeros()
    }
}

/// Runs `call`, which must fail, and checks that the filter did not change.
fn rejected<F, T>(filter: &mut F, call: impl FnOnce(&mut F) -> Result<T, Error>) -> Error
where
    F: Clone + PartialEq + Debug,
    T: Debug,
{
    let before = filter.clone();
    let error = call(filter).expect_err("bad input must be an error");
    assert_eq!(*filter, before, "a failed call changed the filter ({error})");
    error
}

/// A filter that is not fresh: one predict and one update behind it, so
/// that "unchanged" is checked on a belief with correlations.
fn warmed<F>(mut f: F) -> F
where
    F: Predict<LinearModel<2, 0>> + Update<LinearSensor<2, 1>>,
{
    f.predict(&constant_velocity(), &NO_INPUT, 0.1).unwrap();
    f.update(&position_sensor(), &Vector1::new(0.5)).unwrap();
    f
}

/// The nonlinear pendulum warmed the same way.
fn warmed_pendulum<F>(mut f: F) -> F
where
    F: Predict<Pendulum> + Update<BobSensor>,
{
    f.predict(&Pendulum::new(), &0.0, 0.05).unwrap();
    f.update(&BobSensor::new(), &Vector2::new(0.55, -0.3)).unwrap();
    f
}

// ---------------------------------------------------------------------------
// generic checks, one per bad input

fn check_non_finite_measurement<F, M>(mut f: F, m: &M, bad: M::Output)
where
    F: Update<M> + Clone + PartialEq + Debug,
    M: Measurement<F::State>,
{
    let e = rejected(&mut f, |f| f.update(m, &bad));
    assert_eq!(e, Error::NonFinite { what: "measurement z" });
}

fn check_bad_noise<F, M>(mut f: F, m: &M, z: &M::Output, expected: impl Fn(&Error) -> bool)
where
    F: Update<M> + Clone + PartialEq + Debug,
    M: Measurement<F::State>,
{
    let e = rejected(&mut f, |f| f.update(m, z));
    assert!(expected(&e), "unexpected error {e:?}");
}

fn check_bad_dt<F, P>(mut f: F, p: &P, u: &P::Input)
where
    F: Predict<P> + Clone + PartialEq + Debug,
    P: Process,
{
    let e = rejected(&mut f, |f| f.predict(p, u, -0.1));
    assert_eq!(e, Error::InvalidTimeStep { dt: -0.1 });
    let e = rejected(&mut f, |f| f.predict(p, u, f64::NAN));
    assert!(matches!(e, Error::InvalidTimeStep { dt } if dt.is_nan()), "{e:?}");
    let e = rejected(&mut f, |f| f.predict(p, u, f64::INFINITY));
    assert!(matches!(e, Error::InvalidTimeStep { dt } if dt.is_infinite() && dt > 0.0), "{e:?}");
    let e = rejected(&mut f, |f| f.predict(p, u, f64::NEG_INFINITY));
    assert!(matches!(e, Error::InvalidTimeStep { .. }), "{e:?}");
}

fn check_predict_error<F, P>(mut f: F, p: &P, u: &P::Input, expected: Error)
where
    F: Predict<P> + Clone + PartialEq + Debug,
    P: Process,
{
    let e = rejected(&mut f, |f| f.predict(p, u, 0.1));
    assert_eq!(e, expected);
}

fn check_update_error<F, M>(mut f: F, m: &M, z: &M::Output, expected: Error)
where
    F: Update<M> + Clone + PartialEq + Debug,
    M: Measurement<F::State>,
{
    let e = rejected(&mut f, |f| f.update(m, z));
    assert_eq!(e, expected);
}

fn check_bad_reset<F>(mut f: F)
where
    F: Estimator<State = State> + Clone + PartialEq + Debug,
{
    let e = rejected(&mut f, |f| f.reset(x0(), Matrix2::new(1.0, 2.0, 2.0, 1.0)));
    assert_eq!(e, Error::NotPositiveDefinite { what: "covariance P" });
    let e = rejected(&mut f, |f| f.reset(Vector2::new(f64::NAN, 0.0), Matrix2::identity()));
    assert_eq!(e, Error::NonFinite { what: "state" });
    let e = rejected(&mut f, |f| f.reset(x0(), Matrix2::new(1.0, f64::NAN, f64::NAN, 1.0)));
    assert_eq!(e, Error::NonFinite { what: "covariance P" });
}

// ---------------------------------------------------------------------------
// measurements

#[test]
fn nan_or_infinite_measurement() {
    let s = position_sensor();
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let z = Vector1::new(bad);
        check_non_finite_measurement(warmed(kf()), &s, z);
        check_non_finite_measurement(warmed(ekf()), &s, z);
        check_non_finite_measurement(warmed(ud()), &s, z);
        check_non_finite_measurement(warmed(ukf()), &s, z);
        let zz = Vector2::new(0.1, bad);
        check_non_finite_measurement(warmed_pendulum(ekf()), &BobSensor::new(), zz);
        check_non_finite_measurement(warmed_pendulum(ud()), &BobSensor::new(), zz);
        check_non_finite_measurement(warmed_pendulum(ukf()), &BobSensor::new(), zz);
    }
}

#[test]
fn nan_in_measurement_noise() {
    let s = raw_position(f64::NAN);
    let z = Vector1::new(0.3);
    let nan_r = |e: &Error| *e == Error::NonFinite { what: "measurement noise R" };
    check_bad_noise(warmed(kf()), &s, &z, nan_r);
    check_bad_noise(warmed(ekf()), &s, &z, nan_r);
    check_bad_noise(warmed(ud()), &s, &z, nan_r);
    check_bad_noise(warmed(ukf()), &s, &z, nan_r);
    let inf = raw_position(f64::INFINITY);
    check_bad_noise(warmed(ekf()), &inf, &z, nan_r);
    check_bad_noise(warmed(ud()), &inf, &z, nan_r);
}

/// NaN off the diagonal of a 2-D `R` (where the diagonal checks cannot see
/// it), in either triangle.
#[test]
fn nan_off_the_diagonal_of_measurement_noise() {
    let z = Vector2::new(0.3, -0.1);
    for (i, j) in [(0, 1), (1, 0)] {
        let mut r = Matrix2::identity() * 0.1;
        r[(i, j)] = f64::NAN;
        let s = RawSensor { h: Matrix2::identity(), r };
        let nan_r = |e: &Error| *e == Error::NonFinite { what: "measurement noise R" };
        check_bad_noise(warmed(kf()), &s, &z, nan_r);
        check_bad_noise(warmed(ekf()), &s, &z, nan_r);
        check_bad_noise(warmed(ud()), &s, &z, nan_r);
        check_bad_noise(warmed(ukf()), &s, &z, nan_r);
    }
}

#[test]
fn negative_variance_in_measurement_noise() {
    let s = raw_position(-0.5);
    let z = Vector1::new(0.3);
    let expected = Error::NegativeVariance { what: "measurement noise R", index: 0, value: -0.5 };
    check_update_error(warmed(kf()), &s, &z, expected.clone());
    check_update_error(warmed(ekf()), &s, &z, expected.clone());
    check_update_error(warmed(ud()), &s, &z, expected.clone());
    check_update_error(warmed(ukf()), &s, &z, expected);
}

/// `R = [[1, 2], [2, 1]]` has eigenvalues 3 and -1 but a positive diagonal,
/// so only the Cholesky factorisation of `S = H P Hᵀ + R ≈ R` (P tiny) can
/// tell: the error names the innovation covariance.
#[test]
fn innovation_covariance_not_positive_definite() {
    // an indefinite R (eigenvalues 3 and -1) is refused as R itself (issue
    // 13: it used to pass its diagonal check and make S indefinite)
    let s = RawSensor { h: Matrix2::identity(), r: Matrix2::new(1.0, 2.0, 2.0, 1.0) };
    let z = Vector2::new(0.4, -0.2);
    let tiny = Matrix2::identity() * 1e-6;
    let expected = Error::NotPositiveDefinite { what: "measurement noise R" };
    check_update_error(Kf::new(x0(), tiny).unwrap(), &s, &z, expected.clone());
    check_update_error(Ekf::new(x0(), tiny).unwrap(), &s, &z, expected.clone());
    check_update_error(UdEkf::new(x0(), tiny).unwrap(), &s, &z, expected.clone());
    check_update_error(Ukf::new(x0(), tiny, merwe()).unwrap(), &s, &z, expected);
    // a reading that sees nothing, without noise: S = 0
    let blind = RawSensor { h: Matrix2::zeros(), r: Matrix2::zeros() };
    let expected = Error::NotPositiveDefinite { what: "innovation covariance S" };
    check_update_error(Kf::new(x0(), tiny).unwrap(), &blind, &z, expected.clone());
    check_update_error(Ekf::new(x0(), tiny).unwrap(), &blind, &z, expected.clone());
    check_update_error(UdEkf::new(x0(), tiny).unwrap(), &blind, &z, expected.clone());
    check_update_error(Ukf::new(x0(), tiny, merwe()).unwrap(), &blind, &z, expected);
}

/// A chi-square gate built for 3 degrees of freedom on a 1-D measurement.
#[test]
fn gate_of_the_wrong_dimension() {
    let s = position_sensor().with_gate(Gate::chi_square(0.99, 3).unwrap());
    let z = Vector1::new(0.45);
    let expected = Error::GateDimension { gate: 3, measurement: 1 };
    check_update_error(warmed(kf()), &s, &z, expected.clone());
    check_update_error(warmed(ekf()), &s, &z, expected.clone());
    check_update_error(warmed(ud()), &s, &z, expected.clone());
    check_update_error(warmed(ukf()), &s, &z, expected);
}

// ---------------------------------------------------------------------------
// prediction

#[test]
fn negative_or_non_finite_time_step() {
    let m = constant_velocity();
    check_bad_dt(warmed(kf()), &m, &NO_INPUT);
    check_bad_dt(warmed(ekf()), &m, &NO_INPUT);
    check_bad_dt(warmed(ud()), &m, &NO_INPUT);
    check_bad_dt(warmed(ukf()), &m, &NO_INPUT);
    check_bad_dt(warmed_pendulum(ekf()), &Pendulum::new(), &0.0);
    check_bad_dt(warmed_pendulum(ud()), &Pendulum::new(), &0.0);
    check_bad_dt(warmed_pendulum(ukf()), &Pendulum::new(), &0.0);
}

/// A process model whose prediction is NaN.
#[test]
fn process_model_returning_nan() {
    let nan = RawProcess { f: Matrix2::new(1.0, f64::NAN, 0.0, 1.0), q: Matrix2::identity() * 1e-3 };
    let predicted = Error::NonFinite { what: "predicted state" };
    check_predict_error(warmed(kf()), &nan, &(), predicted.clone());
    check_predict_error(warmed(ekf()), &nan, &(), predicted.clone());
    check_predict_error(warmed(ud()), &nan, &(), predicted.clone());
    let sigma = Error::NonFinite { what: "predicted sigma points" };
    check_predict_error(warmed(ukf()), &nan, &(), sigma.clone());

    // the nonlinear pendulum with a NaN parameter
    let broken = Pendulum { g_over_l: f64::NAN, ..Pendulum::new() };
    check_predict_error(warmed_pendulum(ekf()), &broken, &0.0, predicted.clone());
    check_predict_error(warmed_pendulum(ud()), &broken, &0.0, predicted);
    check_predict_error(warmed_pendulum(ukf()), &broken, &0.0, sigma);
}

#[test]
fn process_noise_with_a_negative_variance() {
    let bad = RawProcess { f: Matrix2::new(1.0, 0.1, 0.0, 1.0), q: Matrix2::new(1e-3, 0.0, 0.0, -2e-3) };
    let expected = Error::NegativeVariance { what: "process noise Q", index: 1, value: -2e-3 };
    check_predict_error(warmed(kf()), &bad, &(), expected.clone());
    check_predict_error(warmed(ekf()), &bad, &(), expected.clone());
    check_predict_error(warmed(ud()), &bad, &(), expected.clone());
    check_predict_error(warmed(ukf()), &bad, &(), expected);
}

#[test]
fn process_noise_with_nan() {
    let expected = Error::NonFinite { what: "process noise Q" };
    for q in [Matrix2::new(f64::NAN, 0.0, 0.0, 1e-3), Matrix2::new(1e-3, f64::NAN, f64::NAN, 1e-3)] {
        let bad = RawProcess { f: Matrix2::identity(), q };
        check_predict_error(warmed(kf()), &bad, &(), expected.clone());
        check_predict_error(warmed(ekf()), &bad, &(), expected.clone());
        check_predict_error(warmed(ud()), &bad, &(), expected.clone());
        check_predict_error(warmed(ukf()), &bad, &(), expected.clone());
    }
}

// ---------------------------------------------------------------------------
// construction

/// `[[1, 2], [2, 1]]`: symmetric with a positive diagonal, eigenvalues 3 and
/// -1.
#[test]
fn initial_covariance_not_positive_definite() {
    let p = Matrix2::new(1.0, 2.0, 2.0, 1.0);
    let expected = Error::NotPositiveDefinite { what: "covariance P" };
    assert_eq!(Kf::new(x0(), p).unwrap_err(), expected);
    assert_eq!(Ekf::new(x0(), p).unwrap_err(), expected);
    assert_eq!(UdEkf::new(x0(), p).unwrap_err(), expected);
    assert_eq!(Ukf::new(x0(), p, merwe()).unwrap_err(), expected);
    // positive semi-definite is not enough for P0
    let singular = Matrix2::new(1.0, 1.0, 1.0, 1.0);
    assert_eq!(Ekf::new(x0(), singular).unwrap_err(), expected);
    assert_eq!(UdEkf::new(x0(), singular).unwrap_err(), expected);
}

/// Entry (1, 0) is 0.25, entry (0, 1) is 0.5: the worst asymmetry is 0.25
/// at row 1, column 0 (the lower triangle is scanned against the upper).
#[test]
fn initial_covariance_not_symmetric() {
    let p = Matrix2::new(1.0, 0.5, 0.25, 1.0);
    let check = |e: Error| match e {
        Error::NotSymmetric { what, row, col, difference } => {
            assert_eq!((what, row, col), ("covariance P", 1, 0));
            assert_relative_eq!(difference, 0.25);
        }
        other => panic!("expected NotSymmetric, got {other:?}"),
    };
    check(Kf::new(x0(), p).unwrap_err());
    check(Ekf::new(x0(), p).unwrap_err());
    check(UdEkf::new(x0(), p).unwrap_err());
    check(Ukf::new(x0(), p, merwe()).unwrap_err());
}

#[test]
fn initial_covariance_or_state_with_nan() {
    let p = Matrix2::new(1.0, 0.0, 0.0, f64::NAN);
    let expected = Error::NonFinite { what: "covariance P" };
    assert_eq!(Kf::new(x0(), p).unwrap_err(), expected);
    assert_eq!(Ekf::new(x0(), p).unwrap_err(), expected);
    assert_eq!(UdEkf::new(x0(), p).unwrap_err(), expected);
    assert_eq!(Ukf::new(x0(), p, merwe()).unwrap_err(), expected);
    let x = Vector2::new(0.0, f64::INFINITY);
    let expected = Error::NonFinite { what: "state" };
    assert_eq!(Kf::new(x, p0()).unwrap_err(), expected);
    assert_eq!(Ekf::new(x, p0()).unwrap_err(), expected);
    assert_eq!(UdEkf::new(x, p0()).unwrap_err(), expected);
    assert_eq!(Ukf::new(x, p0(), merwe()).unwrap_err(), expected);
}

#[test]
fn negative_initial_variance() {
    let p = Matrix2::new(1.0, 0.0, 0.0, -1.0);
    let expected = Error::NegativeVariance { what: "covariance P", index: 1, value: -1.0 };
    assert_eq!(Kf::new(x0(), p).unwrap_err(), expected);
    assert_eq!(Ekf::new(x0(), p).unwrap_err(), expected);
    assert_eq!(UdEkf::new(x0(), p).unwrap_err(), expected);
    assert_eq!(Ukf::new(x0(), p, merwe()).unwrap_err(), expected);
}

/// `reset` with a bad belief leaves the old one in place.
#[test]
fn bad_reset_leaves_the_filter() {
    check_bad_reset(warmed(kf()));
    check_bad_reset(warmed(ekf()));
    check_bad_reset(warmed(ud()));
    check_bad_reset(warmed(ukf()));
}

// ---------------------------------------------------------------------------
// parameters

#[test]
fn invalid_chi_square_gate() {
    for p in [0.0, 1.0, -0.5, 1.5, f64::NAN] {
        match Gate::chi_square(p, 1).unwrap_err() {
            Error::InvalidParameter { what, value, .. } => {
                assert_eq!(what, "probability");
                assert!(value.is_nan() == p.is_nan());
                if !p.is_nan() {
                    assert_relative_eq!(value, p);
                }
            }
            other => panic!("expected InvalidParameter, got {other:?}"),
        }
    }
    assert!(matches!(Gate::chi_square(0.99, 0).unwrap_err(), Error::InvalidParameter { what: "gate dof", .. }));
}

#[test]
fn invalid_sigma_gate() {
    for s in [0.0, -3.0, f64::NAN, f64::INFINITY] {
        assert!(
            matches!(Gate::sigma(s).unwrap_err(), Error::InvalidParameter { what: "gate sigmas", .. }),
            "sigma gate {s}"
        );
    }
}

#[test]
fn invalid_merwe_parameters() {
    for alpha in [0.0, -0.5, f64::NAN, f64::INFINITY] {
        let e = Ukf::new(x0(), p0(), SigmaPoints::merwe(alpha, 2.0, 0.0)).unwrap_err();
        assert!(matches!(e, Error::InvalidParameter { what: "alpha", .. }), "alpha {alpha}: {e:?}");
    }
    let e = Ukf::new(x0(), p0(), SigmaPoints::merwe(0.5, f64::NAN, 0.0)).unwrap_err();
    assert!(matches!(e, Error::InvalidParameter { what: "beta", .. }));
    // λ = α²(n + κ) - n, so n + λ = α²(n + κ) = 0 at κ = -n = -2
    let e = Ukf::new(x0(), p0(), SigmaPoints::merwe(0.5, 2.0, -2.0)).unwrap_err();
    match e {
        Error::InvalidParameter { what, value, .. } => {
            assert_eq!(what, "n + lambda");
            assert_relative_eq!(value, 0.0, epsilon = 1e-15);
        }
        other => panic!("{other:?}"),
    }
}

/// Julier's set spans `(n + κ) P`; with n = 2 it needs κ > -2.
#[test]
fn invalid_julier_parameters() {
    for (kappa, scale) in [(-2.0, 0.0), (-2.5, -0.5), (-10.0, -8.0)] {
        match Ukf::new(x0(), p0(), SigmaPoints::julier(kappa)).unwrap_err() {
            Error::InvalidParameter { what, value, .. } => {
                assert_eq!(what, "n + lambda");
                assert_relative_eq!(value, scale, epsilon = 1e-15);
            }
            other => panic!("{other:?}"),
        }
    }
    assert!(Ukf::new(x0(), p0(), SigmaPoints::julier(f64::NAN)).is_err());
    // just inside the bound it is accepted
    assert!(Ukf::new(x0(), p0(), SigmaPoints::julier(-1.5)).is_ok());
}

// ---------------------------------------------------------------------------
// input parsing

#[test]
fn slices_of_the_wrong_length() {
    assert_eq!(
        state_from_slice::<State, 2>("x0", &[1.0]).unwrap_err(),
        Error::Dimension { what: "x0", expected: 2, found: 1 }
    );
    assert_eq!(
        vector_from_slice::<3>("v", &[1.0, 2.0, 3.0, 4.0]).unwrap_err(),
        Error::Dimension { what: "v", expected: 3, found: 4 }
    );
    // two rows expected, three given
    assert_eq!(
        matrix_from_rows::<2, 2>("P0", &[vec![1.0, 0.0], vec![0.0, 1.0], vec![0.0, 0.0]]).unwrap_err(),
        Error::Dimension { what: "P0", expected: 2, found: 3 }
    );
    // a row of three numbers where two are expected
    assert_eq!(
        matrix_from_rows::<2, 2>("P0", &[vec![1.0, 0.0], vec![0.0, 1.0, 5.0]]).unwrap_err(),
        Error::Dimension { what: "P0", expected: 2, found: 3 }
    );
}

#[test]
fn slices_with_nan() {
    assert_eq!(state_from_slice::<State, 2>("x0", &[1.0, f64::NAN]).unwrap_err(), Error::NonFinite { what: "x0" });
    assert_eq!(vector_from_slice::<2>("v", &[f64::INFINITY, 0.0]).unwrap_err(), Error::NonFinite { what: "v" });
    assert_eq!(
        matrix_from_rows::<2, 2>("P0", &[vec![1.0, 0.0], vec![f64::NAN, 1.0]]).unwrap_err(),
        Error::NonFinite { what: "P0" }
    );
    // and the good ones read what they were given, row by row
    let m = matrix_from_rows::<2, 2>("P0", &[vec![1.0, 2.0], vec![3.0, 4.0]]).unwrap();
    assert_relative_eq!(m, Matrix2::new(1.0, 2.0, 3.0, 4.0));
    let x: State = state_from_slice("x0", &[1.5, -2.0]).unwrap();
    assert_relative_eq!(x, Vector2::new(1.5, -2.0));
}

/// Model constructors validate too: NaN in F, H, and a Q or R that is not a
/// covariance.
#[test]
fn linear_model_constructors() {
    assert_eq!(
        LinearModel::without_control(Matrix1::new(f64::NAN), Matrix1::new(1.0)).unwrap_err(),
        Error::NonFinite { what: "transition matrix F" }
    );
    assert_eq!(
        LinearModel::without_control(Matrix1::new(1.0), Matrix1::new(-1.0)).unwrap_err(),
        Error::NegativeVariance { what: "process noise Q", index: 0, value: -1.0 }
    );
    assert_eq!(
        LinearSensor::new(Matrix1x2::new(1.0, f64::NAN), Matrix1::new(1.0)).unwrap_err(),
        Error::NonFinite { what: "observation matrix H" }
    );
    assert_eq!(
        LinearSensor::<2, 2>::new(Matrix2::identity(), Matrix2::new(1.0, 2.0, 2.0, 1.0)).unwrap_err(),
        Error::NotPositiveDefinite { what: "measurement noise R" }
    );
    // a setter that fails leaves the sensor as it was
    let mut s = position_sensor();
    let before = s.clone();
    assert!(s.set_r(Matrix1::new(f64::NAN)).is_err());
    assert_eq!(s, before);
    assert!(check_covariance("R", &Matrix1::new(0.25), false).is_ok());
}

// ---------------------------------------------------------------------------
// gates

/// Checks that `z` is rejected by the gated sensor (Ok, not accepted,
/// filter unchanged) and fused by the same sensor with `Gate::Off`.
fn check_gated_out<F>(mut f: F, gate: Gate, z: f64)
where
    F: Estimator<State = State> + Update<LinearSensor<2, 1>> + Clone + PartialEq + Debug,
{
    let gated = position_sensor().with_gate(gate);
    let before = f.clone();
    let report = f.update(&gated, &Vector1::new(z)).unwrap();
    assert!(!report.accepted);
    assert!(report.test_ratio > 1.0);
    assert_eq!(f, before, "a rejected measurement changed the filter");

    let open = position_sensor();
    let x_before = f.state()[0];
    let report = f.update(&open, &Vector1::new(z)).unwrap();
    assert!(report.accepted);
    assert_relative_eq!(report.test_ratio, 0.0);
    // the state moved towards z by the gain times the residual
    assert_relative_eq!(f.state()[0] - x_before, report.gain[(0, 0)] * report.residual[0], max_relative = 1e-12);
    assert!(f.state()[0] - x_before > 1.0);
}

/// A 1000 σ outlier behind a 99 % chi-square gate.
#[test]
fn outlier_behind_a_chi_square_gate() {
    let gate = Gate::chi_square(0.99, 1).unwrap();
    check_gated_out(warmed(kf()), gate, 500.0);
    check_gated_out(warmed(ekf()), gate, 500.0);
    check_gated_out(warmed(ud()), gate, 500.0);
    check_gated_out(warmed(ukf()), gate, 500.0);
}

/// `Gate::sigma(3)` on a 1-D KF with `P = 4`, `R = 5`: `S = P + R = 9`, so
/// the innovation's standard deviation is 3 and a residual of 2.9 σ = 8.7 is
/// accepted while 3.1 σ = 9.3 is rejected, with test ratio `(y / 3σ)²`.
fn check_sigma_gate<F>(f: F)
where
    F: Estimator<State = Vector1<f64>> + Update<LinearSensor<1, 1>> + Clone + PartialEq + Debug,
{
    let (p, r): (f64, f64) = (4.0, 5.0);
    assert_relative_eq!(f.covariance()[(0, 0)], p);
    assert_relative_eq!(f.state()[0], 0.0);
    let sensor = LinearSensor::new(Matrix1::new(1.0), Matrix1::new(r)).unwrap().with_gate(Gate::sigma(3.0).unwrap());
    let sd: f64 = (p + r).sqrt();

    let mut inside = f.clone();
    let report = inside.update(&sensor, &Vector1::new(2.9 * sd)).unwrap();
    assert_relative_eq!(report.covariance[(0, 0)], p + r, max_relative = 1e-12);
    assert_relative_eq!(report.test_ratio, (2.9_f64 / 3.0).powi(2), max_relative = 1e-12);
    assert!(report.accepted);
    assert!(inside != f);

    let mut outside = f.clone();
    let report = outside.update(&sensor, &Vector1::new(-3.1 * sd)).unwrap();
    assert_relative_eq!(report.test_ratio, (3.1_f64 / 3.0).powi(2), max_relative = 1e-12);
    assert!(!report.accepted);
    assert_eq!(outside, f);
}

#[test]
fn sigma_gate_at_three_sigma() {
    let (x, p) = (Vector1::new(0.0), Matrix1::new(4.0));
    check_sigma_gate(Kf::new(x, p).unwrap());
    check_sigma_gate(Ekf::new(x, p).unwrap());
    check_sigma_gate(UdEkf::new(x, p).unwrap());
    check_sigma_gate(Ukf::new(x, p, SigmaPoints::merwe(0.5, 2.0, 0.0)).unwrap());
}

/// The sigma gate tests every axis: 2.9 σ on one axis and 0 on the other
/// passes, 3.1 σ on the second axis alone fails. `P = diag(1, 3)`, `H = I`,
/// `R = diag(3, 1)`: `S = diag(4, 4)`, σ = 2 on both axes.
#[test]
fn sigma_gate_per_axis() {
    let sensor = LinearSensor::new(Matrix2::identity(), Matrix2::new(3.0, 0.0, 0.0, 1.0))
        .unwrap()
        .with_gate(Gate::sigma(3.0).unwrap());
    let f = Kf::new(Vector2::zeros(), Matrix2::new(1.0, 0.0, 0.0, 3.0)).unwrap();

    let mut a = f.clone();
    let report: Innovation<Vector2<f64>, State> = a.update(&sensor, &Vector2::new(2.9 * 2.0, 0.0)).unwrap();
    assert!(report.accepted);

    let mut b = f.clone();
    let report = b.update(&sensor, &Vector2::new(0.0, 3.1 * 2.0)).unwrap();
    assert!(!report.accepted);
    assert_relative_eq!(report.test_ratio, (3.1_f64 / 3.0).powi(2), max_relative = 1e-12);
    assert_eq!(b, f);
}

/// The pendulum's bob sensor behind a gate.
struct GatedBob(BobSensor, Gate);

impl Measurement<State> for GatedBob {
    type Output = Vector2<f64>;
    fn measure<T: Real>(&self, x: &Vector2<T>) -> Vector2<T> {
        self.0.measure(x)
    }
    fn noise(&self, x: &State) -> Matrix2<f64> {
        self.0.noise(x)
    }
    fn gate(&self) -> Gate {
        self.1
    }
}

/// A far outlier on the nonlinear model: rejected by a 99 % gate with the
/// filter unchanged, fused (and the estimate moved) without it.
fn check_gated_out_pendulum<F>(mut f: F)
where
    F: Estimator<State = State> + Update<GatedBob> + Clone + PartialEq + Debug,
{
    let z = Vector2::new(40.0, -60.0);
    let before = f.clone();
    let gated = GatedBob(BobSensor::new(), Gate::chi_square(0.99, 2).unwrap());
    let report = Update::<GatedBob>::update(&mut f, &gated, &z).unwrap();
    assert!(!report.accepted && report.test_ratio > 1.0);
    assert_eq!(f, before);

    let open = GatedBob(BobSensor::new(), Gate::Off);
    let report = Update::<GatedBob>::update(&mut f, &open, &z).unwrap();
    assert!(report.accepted);
    assert!(f.state().ominus(before.state()).norm() > 0.1);
}

#[test]
fn outlier_behind_a_gate_on_the_pendulum() {
    check_gated_out_pendulum(warmed_pendulum(ekf()));
    check_gated_out_pendulum(warmed_pendulum(ud()));
    check_gated_out_pendulum(warmed_pendulum(ukf()));
}

// ---------------------------------------------------------------------------
// outliers and hand-built parameters (issue 13, section 5)

/// A finite reading so far out that its NIS overflows (`z = 1e200` against
/// `S = 0.25`: NIS 4e400): a gated sensor rejects it as the outlier it is
/// (the report's NIS is infinite, nothing moves), an ungated one is an
/// [`Error::Overflow`], not a "non-finite innovation" (the innovation is
/// finite).
#[test]
fn a_finite_outlier_is_rejected_by_a_gate_and_an_overflow_without_one() {
    let gated = position_sensor().with_gate(Gate::chi_square(0.99, 1).unwrap());
    let z = Vector1::new(1e200);
    fn check<F>(mut f: F, gated: &LinearSensor<2, 1>, z: &Vector1<f64>)
    where
        F: Update<LinearSensor<2, 1>> + Estimator<State = State> + Clone + PartialEq + Debug,
    {
        let before = f.clone();
        let report = f.update(gated, z).expect("a gated outlier is a rejection, not an error");
        assert!(!report.accepted && report.nis.is_infinite(), "{:?}", report.nis);
        assert_eq!(f, before);
        let e = rejected(&mut f, |f| f.update(&position_sensor(), z));
        assert!(matches!(e, Error::Overflow { .. }), "{e}");
    }
    check(warmed(kf()), &gated, &z);
    check(warmed(ekf()), &gated, &z);
    check(warmed(ukf()), &gated, &z);
}

/// Gates built by hand from the public variants with a NaN or zero size
/// are refused when used (before, `Sigma { sigmas: NaN }` passed every
/// reading: `x.max(NaN)` is `x`).
#[test]
fn hand_built_gates_with_bad_sizes_are_refused() {
    for gate in [
        Gate::Sigma { sigmas: f64::NAN },
        Gate::Sigma { sigmas: 0.0 },
        Gate::Sigma { sigmas: -3.0 },
        Gate::ChiSquare { probability: 0.99, dof: 1, threshold: f64::NAN },
        Gate::ChiSquare { probability: 0.99, dof: 1, threshold: 0.0 },
    ] {
        let s = position_sensor().with_gate(gate);
        let z = Vector1::new(0.45);
        for e in [
            rejected(&mut warmed(kf()), |f| f.update(&s, &z)),
            rejected(&mut warmed(ekf()), |f| f.update(&s, &z)),
            rejected(&mut warmed(ukf()), |f| f.update(&s, &z)),
        ] {
            assert!(matches!(e, Error::InvalidParameter { .. }), "{gate:?}: {e}");
        }
    }
}

/// A negative β (van der Merwe's sigma points want β ≥ 0: it adds the
/// prior's kurtosis to the centre's covariance weight) is refused at
/// construction; β = -1e300 used to make `P` zero.
#[test]
fn a_negative_beta_is_refused() {
    for beta in [-1e300, -0.5, f64::NAN, f64::INFINITY] {
        let e = Ukf::new(x0(), p0(), SigmaPoints::merwe(0.5, beta, 0.0)).expect_err("a bad beta");
        assert!(matches!(e, Error::InvalidParameter { what: "beta", .. }), "{beta}: {e}");
    }
    assert!(Ukf::new(x0(), p0(), SigmaPoints::merwe(0.5, 0.0, 0.0)).is_ok());
}

/// `average_band(0.95, usize::MAX, 2)` multiplied `dof · runs` out of range
/// (a panic in a debug build, a wrong band in release): a typed error now.
#[test]
fn the_average_band_refuses_an_overflowing_product() {
    let e = estim_core::chi_square::average_band(0.95, usize::MAX, 2).expect_err("dof · runs overflows");
    assert!(matches!(e, Error::InvalidParameter { .. }), "{e}");
    // and still agrees with the table where it is defined: 3 dof, 1 run, 95 %
    // two-sided is χ²₃(0.025) and χ²₃(0.975) (NIST table 1.3.6.7.4: 0.216, 9.348)
    let (lo, hi) = estim_core::chi_square::average_band(0.95, 3, 1).unwrap();
    assert_relative_eq!(lo, 0.216, max_relative = 2e-3);
    assert_relative_eq!(hi, 9.348, max_relative = 1e-3);
}

// ---------------------------------------------------------------------------
// process noise that is not a covariance (issue 13, section 2)

/// `Q = [[1, 5], [5, 1]]` has eigenvalues 6 and -4: it used to pass (only
/// its diagonal was checked) and leave `P = [[3, 5.3], [5.3, 2]]`
/// indefinite. A NaN in the lower triangle alone was not seen by the
/// linear back-ends, an asymmetric `Q` was mirrored from its upper half.
/// All are refused now, the filter unchanged.
#[test]
fn process_noise_that_is_indefinite_asymmetric_or_nan_below_the_diagonal() {
    let f = Matrix2::new(1.0, 0.1, 0.0, 1.0);
    let indefinite = RawProcess { f, q: Matrix2::new(1.0, 5.0, 5.0, 1.0) };
    let expected = Error::NotPositiveDefinite { what: "process noise Q" };
    check_predict_error(warmed(kf()), &indefinite, &(), expected.clone());
    check_predict_error(warmed(ekf()), &indefinite, &(), expected.clone());
    check_predict_error(warmed(ud()), &indefinite, &(), expected.clone());
    check_predict_error(warmed(ukf()), &indefinite, &(), expected);
    let lower_nan = RawProcess { f, q: Matrix2::new(1e-3, 0.0, f64::NAN, 1e-3) };
    let expected = Error::NonFinite { what: "process noise Q" };
    check_predict_error(warmed(kf()), &lower_nan, &(), expected.clone());
    check_predict_error(warmed(ekf()), &lower_nan, &(), expected.clone());
    check_predict_error(warmed(ud()), &lower_nan, &(), expected.clone());
    check_predict_error(warmed(ukf()), &lower_nan, &(), expected);
    let asymmetric = RawProcess { f, q: Matrix2::new(1e-3, 1e-4, -1e-4, 1e-3) };
    for e in [
        rejected(&mut warmed(kf()), |k| k.predict(&asymmetric, &(), 1.0)),
        rejected(&mut warmed(ekf()), |k| k.predict(&asymmetric, &(), 1.0)),
        rejected(&mut warmed(ukf()), |k| k.predict(&asymmetric, &(), 1.0)),
    ] {
        assert!(matches!(e, Error::NotSymmetric { what: "process noise Q", .. }), "{e}");
    }
}

/// Process noise with off-diagonal terms that is a covariance passes: the
/// white-acceleration `Q` of a constant-velocity model,
/// `q [[dt³/3, dt²/2], [dt²/2, dt]]` (positive definite, not diagonally
/// dominant: Gershgorin's test fails and the factorisation decides), and a
/// rank-one `Q = g gᵀ` (semi-definite: the discretised random-acceleration
/// model, `g = [dt²/2, dt]`).
#[test]
fn process_noise_with_correlations_that_is_a_covariance_passes() {
    let f = Matrix2::new(1.0, 1.0, 0.0, 1.0);
    let (dt, q) = (1.0_f64, 0.3);
    let white = RawProcess { f, q: Matrix2::new(dt.powi(3) / 3.0, dt * dt / 2.0, dt * dt / 2.0, dt) * q };
    let g = Vector2::new(dt * dt / 2.0, dt);
    let rank_one = RawProcess { f, q: g * g.transpose() * q };
    for model in [white, rank_one] {
        warmed(kf()).predict(&model, &(), dt).unwrap();
        warmed(ekf()).predict(&model, &(), dt).unwrap();
        warmed(ukf()).predict(&model, &(), dt).unwrap();
    }
}

/// Julier's sigma points with κ = -1.999 (for 2 states, a centre weight of
/// -1999): a nonlinear step used to leave `P` indefinite and the next call
/// failed. The result is now factorised: a step whose covariance is not
/// one is refused, naming the negative centre weight, and leaves the
/// filter as it was; every step taken leaves a covariance.
#[test]
fn a_negative_centre_weight_cannot_leave_an_indefinite_covariance() {
    let mut f =
        Ukf::new(Vector2::new(1.2, 0.4), Matrix2::new(0.5, 0.1, 0.1, 0.3), SigmaPoints::julier(-1.999)).unwrap();
    let (mut refused, mut taken, mut named) = (0, 0, 0);
    for k in 0..40 {
        let before = f.clone();
        let r = if k % 2 == 0 {
            f.predict(&Pendulum::new(), &0.0, 0.3).map(|_| ())
        } else {
            f.update(&BobSensor::new(), &Vector2::new(0.8, -0.5)).map(|_| ())
        };
        match r {
            Ok(()) => {
                taken += 1;
                check_covariance("P", f.covariance(), true).unwrap();
            }
            Err(e) => {
                refused += 1;
                assert_eq!(f, before, "{e}");
                // the result refused, or already the innovation covariance
                // (the same weighted spread, plus R) for an update
                assert!(
                    matches!(e, Error::NotPositiveDefinite { what }
                        if what.contains("negative centre weight") || what == "innovation covariance S"),
                    "{e}"
                );
                named += usize::from(e.to_string().contains("negative centre weight"));
            }
        }
    }
    assert!(refused > 0 && named > 0, "the scene must bring an indefinite result ({taken} steps taken)");
}
