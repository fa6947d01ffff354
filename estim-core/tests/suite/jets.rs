//! The fast path of the derived Jacobians checked against slower, independent
//! ones:
//!
//! - every elementary function of [`Jet`] against central differences of the
//!   `f64` function, and its real part against the `f64` function bit for
//!   bit;
//! - [`Space::seed`] and [`Space::tangent_jets`] against what they replace,
//!   `lift` + `oplus` and `lift` + `ominus` in jet arithmetic;
//! - whole derived Jacobians against full forward mode on num-dual's
//!   `DualSVec64` (a second autodiff implementation, with the generic
//!   `oplus` / `ominus`), which is what `derive_process` ran before `Jet`:
//!   equal to rounding.
#![deny(clippy::float_cmp)]

use crate::support::ins;
use crate::support::models;

use approx::assert_relative_eq;
use estim_core::jacobian::{derive_measurement, derive_process};
use estim_core::{Angle, Jet, Measurement, Process, Real, Slots, Space, State, Tracer};
use ins::{Gps, Imu, Nav, Strapdown};
use models::{Accelerometer, BobSensor, Gyro, Pendulum};
use nalgebra::{ComplexField, Const, RealField, SMatrix, SVector, UnitQuaternion, Vector3};
use num_dual::DualSVec64;
use proptest::array::uniform3;
use proptest::prelude::*;
use proptest::test_runner::{FileFailurePersistence, RngSeed};

fn config() -> ProptestConfig {
    ProptestConfig {
        failure_persistence: Some(Box::new(FileFailurePersistence::Direct("proptest-regressions/jets.txt"))),
        rng_seed: RngSeed::Fixed(0x7e7),
        ..ProptestConfig::with_cases(64)
    }
}

/// Central difference of an `f64` function, step `h`.
fn slope(f: impl Fn(f64) -> f64, x: f64) -> f64 {
    let h = 1e-6 * x.abs().max(1.0);
    (f(x + h) - f(x - h)) / (2.0 * h)
}

/// `f` on a jet seeded at `x` against `f` on `f64`: the value bit for bit,
/// the derivative to the central difference's truncation error.
fn check_unary(name: &str, x: f64, f: impl Fn(f64) -> f64, fj: impl Fn(Jet<2>) -> Jet<2>) {
    let j = fj(Jet::<2>::variable(x, 1));
    assert_eq!(j.re.to_bits(), f(x).to_bits(), "{name}({x}): value");
    let expected = slope(&f, x);
    assert!(
        (j.eps[1] - expected).abs() <= 1e-6 * expected.abs().max(1.0),
        "{name}'({x}) = {} not {expected}",
        j.eps[1]
    );
    assert_eq!(j.eps[0].abs().to_bits(), 0, "{name}: an unseeded direction moved");
}

/// The elementary functions a model may call, each where it is smooth.
fn check_all_unary(x: f64) {
    let pos = x.abs() + 0.1;
    let unit = x.tanh() * 0.9;
    check_unary("sin", x, f64::sin, ComplexField::sin);
    check_unary("cos", x, f64::cos, ComplexField::cos);
    check_unary("sin_cos.0", x, |x| x.sin_cos().0, |j| j.sin_cos().0);
    check_unary("sin_cos.1", x, |x| x.sin_cos().1, |j| j.sin_cos().1);
    check_unary("tan", unit, f64::tan, ComplexField::tan);
    check_unary("asin", unit, f64::asin, ComplexField::asin);
    check_unary("acos", unit, f64::acos, ComplexField::acos);
    check_unary("atan", x, f64::atan, ComplexField::atan);
    check_unary("sinh", unit, f64::sinh, ComplexField::sinh);
    check_unary("cosh", unit, f64::cosh, ComplexField::cosh);
    check_unary("tanh", x, f64::tanh, ComplexField::tanh);
    check_unary("asinh", x, f64::asinh, ComplexField::asinh);
    check_unary("acosh", pos + 1.0, f64::acosh, ComplexField::acosh);
    check_unary("atanh", unit, f64::atanh, ComplexField::atanh);
    check_unary("ln", pos, f64::ln, ComplexField::ln);
    check_unary("log2", pos, f64::log2, ComplexField::log2);
    check_unary("log10", pos, f64::log10, ComplexField::log10);
    check_unary("ln_1p", pos, f64::ln_1p, ComplexField::ln_1p);
    check_unary("sqrt", pos, f64::sqrt, ComplexField::sqrt);
    check_unary("cbrt", pos, f64::cbrt, ComplexField::cbrt);
    check_unary("exp", unit, f64::exp, ComplexField::exp);
    check_unary("exp2", unit, f64::exp2, ComplexField::exp2);
    check_unary("exp_m1", unit, f64::exp_m1, ComplexField::exp_m1);
    check_unary("recip", pos, f64::recip, ComplexField::recip);
    check_unary("abs", x, f64::abs, ComplexField::abs);
    check_unary("powi 3", x, |x| x.powi(3), |j| j.powi(3));
    check_unary("powi -2", pos, |x| x.powi(-2), |j| j.powi(-2));
    check_unary("powf 1.7", pos, |x| x.powf(1.7), |j| j.powf(Jet::constant(1.7)));
    check_unary("2^x", unit, |x| 2f64.powf(x), |j| Jet::constant(2.0).powf(j));
    check_unary("neg", x, |x| -x, |j| -j);
    check_unary("x * 2.5", x, |x| x * 2.5, |j| j * 2.5);
    check_unary("x / 3", x, |x| x / 3.0, |j| j / 3.0);
    check_unary("x + 1", x, |x| x + 1.0, |j| j + 1.0);
    check_unary("x * x", x, |x| x * x, |j| j * j);
    check_unary("1.5 / x", pos, |x| 1.5 / x, |j| Jet::constant(1.5) / j);
    check_unary("x / x²", pos, |x| x / (x * x + 1.0), |j| j / (j * j + 1.0));
    check_unary("atan2(x, 0.7)", x, |x| x.atan2(0.7), |j| j.atan2(Jet::constant(0.7)));
    check_unary("atan2(-0.4, x)", x, |x| (-0.4f64).atan2(x), |j| Jet::constant(-0.4).atan2(j));
    check_unary("hypot", x, |x| x.hypot(0.3), |j| j.hypot(Jet::constant(0.3)));
    check_unary("mul_add", x, |x| x.mul_add(x, 0.5), |j| j.mul_add(j, Jet::constant(0.5)));
    check_unary("x % 0.75", x, |x| x % 0.75, |j| j % Jet::constant(0.75));
}

proptest! {
    #![proptest_config(config())]

    /// Each function's derivative against central differences of the `f64`
    /// function (the second method), its value against the `f64` function.
    #[test]
    fn elementary_functions(x in -3.0..3.0f64) {
        // away from the kinks of abs and the jumps of %
        prop_assume!(x.abs() > 1e-3 && ((x / 0.75).fract().abs() - 0.5).abs() < 0.49);
        check_all_unary(x);
    }

    /// `Space::seed` equals `lift` + `oplus` of the seeded `δ = 0`, in value
    /// and derivatives, for every kind of space; `Space::tangent_jets` equals
    /// `lift` + `ominus` on the INS output a model produced.
    #[test]
    fn seed_and_tangent_jets_are_the_jet_arithmetic(
        attitude in uniform3(-3.0..3.0f64),
        rest in proptest::array::uniform12(-5.0..5.0f64),
        angle in -10.0..10.0f64,
        first in 0usize..4,
    ) {
        let x = Nav {
            attitude: UnitQuaternion::from_scaled_axis(Vector3::from(attitude)),
            velocity: Vector3::new(rest[0], rest[1], rest[2]),
            position: Vector3::new(rest[3], rest[4], rest[5]),
            gyro_bias: Vector3::new(rest[6], rest[7], rest[8]) * 0.01,
            accel_bias: Vector3::new(rest[9], rest[10], rest[11]) * 0.1,
        };
        check_seed::<Nav<f64>, 15, 18>(&x, first);
        check_seed::<UnitQuaternion<f64>, 3, 4>(&x.attitude, first);
        check_seed::<Vector3<f64>, 3, 4>(&x.velocity, first);
        check_seed::<f64, 1, 4>(&angle, first);
        check_seed::<Angle<f64>, 1, 4>(&Angle(angle), first);

        // a model's output: the value is the real part of the jets
        let u = Imu { gyro: Vector3::new(rest[0], rest[1], rest[2]) * 0.3, accel: Vector3::new(rest[3], 0.0, -9.8) };
        let y = Strapdown::new().predict::<Jet<15>>(&x.seed::<Jet<15>>(Slots::Identity, 0), &u, 0.01);
        let at: Nav<f64> = y.lift::<f64>();
        let fast = Nav::tangent_jets::<Jet<15>>(&y, &at);
        let slow = y.ominus(&at.lift::<Jet<15>>());
        assert_jets_close(fast.as_slice(), slow.as_slice());
    }

    /// Away from the value, the rotation's `tangent_jets` is the jet `⊟`
    /// itself (its shortcut holds only at the value).
    #[test]
    fn rotation_tangent_jets_elsewhere(a in uniform3(-3.0..3.0f64), b in uniform3(-0.5..0.5f64)) {
        let q = UnitQuaternion::from_scaled_axis(Vector3::from(a));
        let y = q.seed::<Jet<3>>(Slots::Identity, 0);
        let at = q * UnitQuaternion::from_scaled_axis(Vector3::from(b));
        let fast = UnitQuaternion::tangent_jets::<Jet<3>>(&y, &at);
        let slow = y.ominus(&at.lift::<Jet<3>>());
        assert_jets_close(fast.as_slice(), slow.as_slice());
    }

    /// The INS process Jacobian on `Jet` against full forward mode on
    /// num-dual.
    #[test]
    fn strapdown_against_num_dual(
        attitude in uniform3(-3.0..3.0f64),
        gyro in uniform3(-3.0..3.0f64),
        accel in uniform3(-30.0..30.0f64),
        bias in uniform3(-0.05..0.05f64),
        dt in 1e-3..0.1f64,
    ) {
        let x = Nav { attitude: UnitQuaternion::from_scaled_axis(Vector3::from(attitude)), gyro_bias: Vector3::from(bias), ..ins::cruising() };
        let u = Imu { gyro: Vector3::from(gyro), accel: Vector3::from(accel) };
        let model = Strapdown::new();
        let (fx, fast) = derive_process(&model, &x, &u, dt);
        let slow = num_dual_jacobian::<_, Nav<f64>, 15, 15>(&x, |x| model.predict(x, &u, dt));
        assert_relative_eq!(fast, slow, epsilon = 1e-12, max_relative = 1e-10);
        // the value is the f64 evaluation's, bit for bit
        let f64_fx = model.predict::<f64>(&x, &u, dt);
        prop_assert!(fx.ominus(&f64_fx).iter().all(|e| e.to_bits() == 0.0f64.to_bits() || e.abs() < 1e-15));
    }

    /// The GPS Jacobian the same way.
    #[test]
    fn gps_against_num_dual(attitude in uniform3(-3.0..3.0f64), gyro in uniform3(-3.0..3.0f64)) {
        let x = Nav { attitude: UnitQuaternion::from_scaled_axis(Vector3::from(attitude)), ..ins::cruising() };
        let gps = Gps::new(Vector3::from(gyro));
        let (_, fast) = derive_measurement(&gps, &x);
        let slow = num_dual_jacobian::<_, ins::Fix<f64>, 15, 6>(&x, |x| gps.measure(x));
        assert_relative_eq!(fast, slow, epsilon = 1e-12, max_relative = 1e-10);
    }

    /// And the small models of the other tests.
    #[test]
    fn small_models_against_num_dual(theta in -3.0..3.0f64, omega in -5.0..5.0f64, attitude in uniform3(-3.0..3.0f64)) {
        let x = nalgebra::Vector2::new(theta, omega);
        let pendulum = Pendulum::new();
        let (_, fast) = derive_process(&pendulum, &x, &0.3, 0.05);
        let slow = num_dual_jacobian::<_, nalgebra::Vector2<f64>, 2, 2>(&x, |x| pendulum.predict(x, &0.3, 0.05));
        assert_relative_eq!(fast, slow, epsilon = 1e-12, max_relative = 1e-10);

        let bob = BobSensor::new();
        let (_, fast) = derive_measurement(&bob, &x);
        let slow = num_dual_jacobian::<_, nalgebra::Vector2<f64>, 2, 2>(&x, |x| bob.measure(x));
        assert_relative_eq!(fast, slow, epsilon = 1e-12, max_relative = 1e-10);

        let q = UnitQuaternion::from_scaled_axis(Vector3::from(attitude));
        let w = Vector3::new(omega, theta, 0.5);
        let gyro = Gyro { rate_psd: 1e-4 };
        let (_, fast) = derive_process(&gyro, &q, &w, 0.1);
        let slow = num_dual_jacobian::<_, UnitQuaternion<f64>, 3, 3>(&q, |q| gyro.predict(q, &w, 0.1));
        assert_relative_eq!(fast, slow, epsilon = 1e-12, max_relative = 1e-10);

        let acc = Accelerometer::new();
        let (_, fast) = derive_measurement(&acc, &q);
        let slow = num_dual_jacobian::<_, Vector3<f64>, 3, 3>(&q, |q| acc.measure(q));
        assert_relative_eq!(fast, slow, epsilon = 1e-12, max_relative = 1e-10);
    }
}

/// `x.seed::<Jet<N>>(Slots::Identity, first)` against `x.lift().oplus(δ)` with `δ_i` seeded as
/// derivative `first + i`.
fn check_seed<S: State<Dim = Const<D>>, const D: usize, const N: usize>(x: &S, first: usize) {
    let fast = x.seed::<Jet<N>>(Slots::Identity, first);
    let delta = SVector::<Jet<N>, D>::from_fn(|i, _| Jet::seeded(0.0, first + i));
    let slow = x.lift::<Jet<N>>().oplus(&delta);
    // compare through ⊟ at the common value: the derivatives of both
    let at: S = slow.lift::<f64>();
    assert_jets_close(fast.ominus(&at.lift::<Jet<N>>()).as_slice(), slow.ominus(&at.lift::<Jet<N>>()).as_slice());
    assert!(fast.lift::<f64>().ominus(&at).norm() < 1e-15, "seed moved the value");
}

fn assert_jets_close<const N: usize>(a: &[Jet<N>], b: &[Jet<N>]) {
    for (x, y) in a.iter().zip(b) {
        assert_relative_eq!(x.re, y.re, epsilon = 1e-14);
        for (p, q) in x.eps.iter().zip(&y.eps) {
            assert_relative_eq!(*p, *q, epsilon = 1e-13, max_relative = 1e-12);
        }
    }
}

/// Full forward mode on num-dual: `∂[g(x ⊞ δ) ⊟ g(x)]/∂δ` with `D`
/// derivatives, through the spaces' generic `oplus` / `ominus`.
fn num_dual_jacobian<S, O, const D: usize, const MD: usize>(
    x: &S,
    g: impl Fn(&S::With<DualSVec64<D>>) -> O::With<DualSVec64<D>>,
) -> SMatrix<f64, MD, D>
where
    S: State<Dim = Const<D>>,
    O: State<Dim = Const<MD>>,
{
    let delta = SVector::<DualSVec64<D>, D>::from_fn(|i, _| DualSVec64::<D>::from(0.0).derivative(i));
    let y = g(&x.lift::<DualSVec64<D>>().oplus(&delta));
    let gx: O = y.lift::<f64>();
    let r = y.ominus(&gx.lift::<DualSVec64<D>>());
    SMatrix::<f64, MD, D>::from_fn(|i, k| r[i].eps.0.map_or(0.0, |e| e[k]))
}

/// Piecewise-constant functions have zero derivative (num-dual panics on
/// them), and comparisons look at the real part.
#[test]
fn steps_and_comparisons() {
    let x = Jet::<1>::variable(2.7, 0);
    for j in [x.floor(), x.ceil(), x.round(), x.trunc(), x.signum()] {
        assert_relative_eq!(j.eps[0], 0.0);
    }
    assert_relative_eq!(x.floor().re(), 2.0);
    assert_relative_eq!(x.fract().eps[0], 1.0);
    let y = Jet::<1>::constant(2.7);
    assert!(x == y && x >= y && x.max(Jet::constant(3.0)).re() > 2.9);
    assert_relative_eq!(RealField::max(x, Jet::constant(1.0)).eps[0], 1.0);
    assert!(nalgebra::ComplexField::try_sqrt(Jet::<1>::constant(-1.0)).is_none());
}

// ---- packed (coloured) Jacobians --------------------------------------------

/// The full forward pass through the public API, `D` derivatives in their
/// own slots (the pass `derive_process` falls back to), the reference the
/// packed Jacobians must equal.
fn full_pass<P: Process, const D: usize>(model: &P, x: &P::State, u: &P::Input, dt: f64) -> SMatrix<f64, D, D>
where
    P::State: State<Dim = Const<D>>,
{
    let y = model.predict::<Jet<D>>(&x.seed::<Jet<D>>(Slots::Identity, 0), u, dt);
    let at: P::State = y.lift::<f64>();
    let t = <P::State as Space>::tangent_jets::<Jet<D>>(&y, &at);
    SMatrix::<f64, D, D>::from_fn(|i, k| t[i].eps[k])
}

/// The same pass on `Tracer`s: bit `k` of row `i` when output `i` may
/// depend on input `k`.
fn traced<P: Process, const D: usize>(model: &P, x: &P::State, u: &P::Input, dt: f64) -> [u64; D]
where
    P::State: State<Dim = Const<D>>,
{
    let y = model.predict::<Tracer>(&x.seed::<Tracer>(Slots::Identity, 0), u, dt);
    let at: P::State = y.lift::<f64>();
    let t = <P::State as Space>::tangent_jets::<Tracer>(&y, &at);
    std::array::from_fn(|i| t[i].dependencies())
}

/// A 10-state model whose pattern changes with the state: output 1 reads
/// states 2 and 3 on one side of `x0 = 0` and states 4 and 5 on the other,
/// output 6 saturates (`min`) and then reads nothing, and the rest are
/// random walks or copies of neighbours.
#[derive(Clone, Debug)]
struct Switching;

impl Process for Switching {
    type State = SVector<f64, 10>;
    type Input = ();
    fn predict<T: Real>(&self, x: &SVector<T, 10>, _u: &(), dt: f64) -> SVector<T, 10> {
        let mut y = *x;
        y[1] = if x[0].re() > 0.0 { x[2] * x[3] } else { x[4].sin() + x[5] * dt };
        y[6] = RealField::min(x[6] * 2.0, T::from(1.0));
        y[7] = x[7] + x[8] * dt;
        y[9] = x[9] + x[0] * x[1];
        y
    }
    fn noise(&self, _x: &SVector<f64, 10>, _u: &(), _dt: f64) -> SMatrix<f64, 10, 10> {
        SMatrix::identity()
    }
}

/// A dense 20-state model: every output reads every input, so no two
/// columns share a colour and the full pass runs.
#[derive(Clone, Debug)]
struct Dense;

impl Process for Dense {
    type State = SVector<f64, 20>;
    type Input = ();
    fn predict<T: Real>(&self, x: &SVector<T, 20>, _u: &(), _dt: f64) -> SVector<T, 20> {
        let s = x.iter().fold(T::from(0.0), |s, v| s + *v * *v);
        SVector::<T, 20>::from_fn(|i, _| x[i] + s * (0.01 * (i + 1) as f64))
    }
    fn noise(&self, _x: &SVector<f64, 20>, _u: &(), _dt: f64) -> SMatrix<f64, 20, 20> {
        SMatrix::identity()
    }
}

proptest! {
    #![proptest_config(config())]

    /// The tracer's pattern covers every non-zero of the full jet pass:
    /// what the packing's correctness rests on.
    #[test]
    fn tracer_covers_the_jets(
        attitude in uniform3(-3.0..3.0f64),
        gyro in uniform3(-3.0..3.0f64),
        accel in uniform3(-30.0..30.0f64),
        switch in -1.0..1.0f64,
        rest in uniform3(-2.0..2.0f64),
    ) {
        let x = Nav { attitude: UnitQuaternion::from_scaled_axis(Vector3::from(attitude)), ..ins::cruising() };
        let u = Imu { gyro: Vector3::from(gyro), accel: Vector3::from(accel) };
        let full = full_pass::<_, 15>(&Strapdown::new(), &x, &u, 0.01);
        let rows = traced::<_, 15>(&Strapdown::new(), &x, &u, 0.01);
        for i in 0..15 {
            for k in 0..15 {
                prop_assert!(full[(i, k)] == 0.0 || rows[i] >> k & 1 == 1, "F[{i},{k}] = {} outside the pattern", full[(i, k)]);
            }
        }
        let s = SVector::<f64, 10>::from_fn(|i, _| if i == 0 { switch } else { rest[i % 3] + 0.1 * i as f64 });
        let full = full_pass::<_, 10>(&Switching, &s, &(), 0.1);
        let rows = traced::<_, 10>(&Switching, &s, &(), 0.1);
        for i in 0..10 {
            for k in 0..10 {
                prop_assert!(full[(i, k)] == 0.0 || rows[i] >> k & 1 == 1);
            }
        }
    }

    /// Packed Jacobians are the full pass's numbers, bit for bit (each
    /// packed entry is its slot's one structurally non-zero term), on the
    /// INS, on a model whose pattern switches between calls (the kept
    /// packings must follow it) and on a dense model (no packing).
    #[test]
    fn packed_is_the_full_pass(
        attitude in uniform3(-3.0..3.0f64),
        gyro in uniform3(-3.0..3.0f64),
        accel in uniform3(-30.0..30.0f64),
        rest in uniform3(-2.0..2.0f64),
    ) {
        let x = Nav { attitude: UnitQuaternion::from_scaled_axis(Vector3::from(attitude)), ..ins::cruising() };
        let u = Imu { gyro: Vector3::from(gyro), accel: Vector3::from(accel) };
        let (_, packed) = derive_process(&Strapdown::new(), &x, &u, 0.01);
        prop_assert_eq!(packed, full_pass::<_, 15>(&Strapdown::new(), &x, &u, 0.01));
        for switch in [0.5, -0.5, 0.25, -0.25] {
            let s = SVector::<f64, 10>::from_fn(|i, _| if i == 0 { switch } else { rest[i % 3] + 0.1 * i as f64 });
            let (_, packed) = derive_process(&Switching, &s, &(), 0.1);
            prop_assert_eq!(packed, full_pass::<_, 10>(&Switching, &s, &(), 0.1));
            // and against central differences, a method that shares nothing
            let numeric = estim_core::jacobian::central_difference(&s, 1e-6, |s| Switching.predict::<f64>(s, &(), 0.1));
            assert_relative_eq!(packed, numeric, epsilon = 1e-6, max_relative = 1e-6);
        }
        let d = SVector::<f64, 20>::from_fn(|i, _| rest[i % 3] * 0.3 + 0.01 * i as f64);
        let (_, dense) = derive_process(&Dense, &d, &(), 0.1);
        prop_assert_eq!(dense, full_pass::<_, 20>(&Dense, &d, &(), 0.1));
    }
}

/// A derivative that is not finite makes the packed pass hand over to the
/// full one, so such a model gives what it gave before packing: here
/// `sqrt` at 0 has an infinite slope.
#[test]
fn non_finite_derivatives_match_the_full_pass() {
    #[derive(Clone, Debug)]
    struct Root;
    impl Process for Root {
        type State = SVector<f64, 12>;
        type Input = ();
        fn predict<T: Real>(&self, x: &SVector<T, 12>, _u: &(), _dt: f64) -> SVector<T, 12> {
            let mut y = *x;
            y[0] = x[0].sqrt() + x[1];
            y
        }
        fn noise(&self, _x: &SVector<f64, 12>, _u: &(), _dt: f64) -> SMatrix<f64, 12, 12> {
            SMatrix::identity()
        }
    }
    let x = SVector::<f64, 12>::from_fn(|i, _| i as f64);
    let (_, derived) = derive_process(&Root, &x, &(), 0.1);
    let full = full_pass::<_, 12>(&Root, &x, &(), 0.1);
    assert!(derived[(0, 0)].is_infinite());
    for (a, b) in derived.iter().zip(full.iter()) {
        assert!(a.to_bits() == b.to_bits(), "{a} vs {b}");
    }
}
