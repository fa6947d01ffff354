//! `#[derive(State)]` against numbers computed by hand (offsets, dimensions,
//! the wrap through pi) and against nalgebra's own rotation maps, not
//! against estim-core's `Space` impls alone.
#![deny(missing_docs)]

use estim_core::{Dual, Field, FieldKind, Jet, Named, Real, Slots, Space, State, Tangent, cov_from_std};

use nalgebra::{Const, Quaternion, SVector, UnitQuaternion, Vector3};
use std::f64::consts::{PI, TAU};

const TOL: f64 = 1e-12;

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < TOL
}

fn close_q(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> bool {
    (a.as_ref().coords - b.as_ref().coords).norm() < TOL
}

/// Statically checks that `S` is a filter state of dimension `D`.
fn is_manifold<S: State<Dim = Const<D>>, const D: usize>() {}

#[derive(State, Clone, Debug, PartialEq)]
struct Pose<T> {
    x: T,
    y: T,
    #[angle]
    heading: T,
}

#[derive(State, Clone, Debug)]
struct Full<T> {
    a: T,
    #[angle]
    h: T,
    v: SVector<T, 3>,
    q: UnitQuaternion<T>,
}

#[derive(State, Clone, Debug)]
struct Attitude<T> {
    q: UnitQuaternion<T>,
    bias: SVector<T, 3>,
    #[angle]
    yaw: T,
    v: Vector3<T>,
}

#[derive(State, Clone, Debug)]
struct Outer<T> {
    pose: Pose<T>,
    z: T,
    att: Attitude<T>,
}

/// A flat struct with qualified vector paths, a bound, a where clause and a
/// scalar called `U`.
#[derive(State, Clone, Debug)]
#[allow(non_snake_case)]
struct Flat<U: Real>
where
    U: Copy,
{
    p: nalgebra::Vector2<U>,
    r#type: U,
    gyroBias: nalgebra::base::Vector1<U>,
}

/// A scalar called `J`, the name the generated `seed` gives its dual
/// number unless the struct has taken it.
#[derive(State, Clone, Debug)]
struct Jetted<J> {
    q: UnitQuaternion<J>,
    #[angle]
    psi: J,
    s: J,
}

/// Fields named like the generated code's locals.
#[derive(State, Clone, Debug)]
struct Locals<T> {
    d: T,
    other: SVector<T, 2>,
    out: UnitQuaternion<T>,
    #[angle]
    v: T,
    n: T,
}

/// Public items, with docs and visibilities, in a module: the generated
/// companion and constants must be documented and reachable.
pub mod public {
    use nalgebra::{UnitQuaternion, Vector3};

    /// A documented public state.
    #[derive(estim_derive::State, Clone, Debug)]
    pub struct Body<T> {
        /// Position.
        pub p: Vector3<T>,
        /// Orientation.
        pub q: UnitQuaternion<T>,
        /// Heading of something.
        #[angle]
        pub(crate) psi: T,
    }
}

fn full() -> Full<f64> {
    Full {
        a: 1.5,
        h: -2.0,
        v: SVector::<f64, 3>::new(0.1, -0.2, 0.3),
        q: UnitQuaternion::from_euler_angles(0.3, -0.5, 1.1),
    }
}

fn small() -> SVector<f64, 8> {
    SVector::<f64, 8>::from_column_slice(&[0.01, -0.02, 0.03, 0.04, -0.05, 0.02, -0.01, 0.03])
}

#[test]
fn dimension_and_fields() {
    // 1 + 1 + 3 + 3, by hand
    assert_eq!(Full::<f64>::DIM, 8);
    assert_eq!(<Full<f64> as Space>::FIELDS.len(), 4);
    let expected = [
        ("a", 0, 1, FieldKind::Scalar),
        ("h", 1, 1, FieldKind::Angle),
        ("v", 2, 3, FieldKind::Vector),
        ("q", 5, 3, FieldKind::Rotation),
    ];
    for (field, (name, offset, dim, kind)) in <Full<f64> as Space>::FIELDS.iter().zip(expected) {
        assert_eq!(*field, Field { name, offset, dim, kind });
    }
    assert_eq!(Full::<f64>::A, 0..1);
    assert_eq!(Full::<f64>::H, 1..2);
    assert_eq!(Full::<f64>::V, 2..5);
    assert_eq!(Full::<f64>::Q, 5..8);
    is_manifold::<Full<f64>, 8>();

    assert_eq!(Pose::<f64>::DIM, 3);
    assert_eq!(Pose::<f64>::X, 0..1);
    assert_eq!(Pose::<f64>::HEADING, 2..3);
    assert_eq!(Pose::<f64>::field("heading").map(|f| f.range()), Some(2..3));
    is_manifold::<Pose<f64>, 3>();

    // 3 + 3 + 1 + 3
    assert_eq!(Attitude::<f64>::DIM, 10);
    assert_eq!(Attitude::<f64>::BIAS, 3..6);
    assert_eq!(Attitude::<f64>::YAW, 6..7);
    assert_eq!(Attitude::<f64>::V, 7..10);
    is_manifold::<Attitude<f64>, 10>();

    // the range constants also work in const contexts
    const YAW_START: usize = Attitude::<f64>::YAW.start;
    assert_eq!(YAW_START, 6);
}

#[test]
fn oplus_then_ominus_is_identity() {
    let x = full();
    let d = small();
    let back = x.oplus(&d).ominus(&x);
    assert!((back - d).norm() < TOL, "{back} != {d}");
    // and through the default chart methods
    let t = x.to_tangent();
    let y = Full::<f64>::from_tangent(&t);
    assert!((y.ominus(&x)).norm() < TOL);
}

#[test]
fn flat_fields_add() {
    let x = full();
    let y = x.oplus(&small());
    assert!(close(y.a, 1.5 + 0.01));
    assert!(close(y.h, -2.0 - 0.02));
    assert!((y.v - SVector::<f64, 3>::new(0.13, -0.16, 0.25)).norm() < TOL);
}

#[test]
fn angle_wraps_through_pi() {
    let p = Pose { x: 1.0, y: 2.0, heading: 3.0 };
    let moved = p.oplus(&Vector3::new(0.0, 0.0, 0.5));
    assert!(close(moved.heading, 3.5 - TAU));
    assert!(close(moved.x, 1.0));
    // the short way round: from 3.0 to -3.0 is +(2 pi - 6)
    let q = Pose { x: 1.0, y: 2.0, heading: -3.0 };
    let d = q.ominus(&p);
    assert!(close(d[2], TAU - 6.0));
    assert!(d[2] > 0.0 && d[2] < PI);
}

#[test]
fn quaternion_block_is_the_quaternion_oplus() {
    let x = full();
    let d = small();
    let y = x.oplus(&d);
    let dq = Vector3::new(d[5], d[6], d[7]);
    // estim-core's own map on the field alone
    assert!(close_q(&y.q, &x.q.oplus(&dq)));
    // nalgebra's exponential, right perturbation
    assert!(close_q(&y.q, &(x.q * UnitQuaternion::from_scaled_axis(dq))));
    // and the difference is nalgebra's log of q0^-1 q1
    let r = y.ominus(&x);
    let log = (x.q.inverse() * y.q).scaled_axis();
    assert!((Vector3::new(r[5], r[6], r[7]) - log).norm() < TOL);
}

#[test]
fn lift_keeps_real_parts() {
    let x = full();
    let l: Full<Dual<3>> = x.lift::<Dual<3>>();
    assert!(close(l.a.re(), 1.5));
    assert!(close(l.h.re(), -2.0));
    for i in 0..3 {
        assert!(close(l.v[i].re(), x.v[i]));
    }
    let lq = l.q.as_ref();
    let q = x.q.as_ref();
    for (a, b) in [(lq.w, q.w), (lq.i, q.i), (lq.j, q.j), (lq.k, q.k)] {
        assert!(close(a.re(), b));
    }
    // and lifting back to f64 is the identity
    let back: Full<f64> = l.lift::<f64>();
    assert!(back.ominus(&x).norm() < TOL);
}

#[test]
fn flat_struct_is_its_own_named_tangent() {
    let v = Vector3::new(0.1, 0.2, 0.3);
    let named: Pose<f64> = <Pose<f64> as Space>::name(&v);
    assert_eq!(std::any::type_name::<Named<Pose<f64>>>(), std::any::type_name::<Pose<f64>>());
    assert!(close(named.x, 0.1) && close(named.y, 0.2) && close(named.heading, 0.3));
    assert!((Pose::<f64>::unname(&named) - v).norm() < TOL);

    let w = Vector4Like::new(1.0, 2.0, 3.0, 4.0);
    let flat: Flat<f64> = <Flat<f64> as Space>::name(&w);
    assert!(close(flat.p[1], 2.0) && close(flat.r#type, 3.0) && close(flat.gyroBias[0], 4.0));
    assert!((Flat::<f64>::unname(&flat) - w).norm() < TOL);
    assert_eq!(Flat::<f64>::TYPE, 2..3);
    assert_eq!(Flat::<f64>::GYRO_BIAS, 3..4);
    assert_eq!(<Flat<f64> as Space>::FIELDS[1].name, "type");
}

type Vector4Like = SVector<f64, 4>;

#[test]
fn quaternion_struct_gets_a_companion() {
    let sigma = AttitudeTangent {
        q: Vector3::new(0.01, 0.02, 0.03),
        bias: Vector3::new(1e-3, 2e-3, 3e-3),
        yaw: 0.05,
        v: Vector3::new(0.1, 0.2, 0.3),
    };
    let v = Attitude::<f64>::unname(&sigma);
    let expected = [0.01, 0.02, 0.03, 1e-3, 2e-3, 3e-3, 0.05, 0.1, 0.2, 0.3];
    for (i, e) in expected.iter().enumerate() {
        assert!(close(v[i], *e), "component {i}");
    }
    let again = Attitude::<f64>::name(&v);
    assert_eq!(again, sigma);
    let cov = cov_from_std::<Attitude<f64>>(&sigma);
    assert!(close(cov[(6, 6)], 0.05 * 0.05));
    assert!(close(cov[(2, 2)], 0.03 * 0.03));
}

#[test]
fn name_unname_round_trip() {
    let v = SVector::<f64, 8>::from_fn(|i, _| i as f64 * 0.5 - 1.0);
    let n: FullTangent = Full::<f64>::name(&v);
    assert!(close(n.a, -1.0) && close(n.h, -0.5));
    assert!((n.q - Vector3::new(1.5, 2.0, 2.5)).norm() < TOL);
    assert!((Full::<f64>::unname(&n) - v).norm() < TOL);
}

#[test]
fn nested_state() {
    // 3 (pose) + 1 + 10 (attitude)
    assert_eq!(Outer::<f64>::DIM, 14);
    assert_eq!(Outer::<f64>::POSE, 0..3);
    assert_eq!(Outer::<f64>::Z, 3..4);
    assert_eq!(Outer::<f64>::ATT, 4..14);
    assert_eq!(<Outer<f64> as Space>::FIELDS[0].kind, FieldKind::Nested);
    is_manifold::<Outer<f64>, 14>();

    let x = Outer {
        pose: Pose { x: 1.0, y: 2.0, heading: 3.0 },
        z: -1.0,
        att: Attitude {
            q: UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3),
            bias: SVector::<f64, 3>::zeros(),
            yaw: 0.0,
            v: Vector3::new(1.0, 0.0, 0.0),
        },
    };
    let mut d = SVector::<f64, 14>::zeros();
    d[2] = 0.5; // the nested heading, through pi
    d[3] = 0.25;
    d[4] = 0.01; // the nested quaternion
    d[10] = -0.1; // the nested yaw
    let y = x.oplus(&d);
    assert!(close(y.pose.heading, 3.5 - TAU));
    assert!(close(y.z, -0.75));
    assert!(close(y.att.yaw, -0.1));
    assert!(close_q(&y.att.q, &(x.att.q * UnitQuaternion::from_scaled_axis(Vector3::new(0.01, 0.0, 0.0)))));
    assert!((y.ominus(&x) - d).norm() < TOL);

    // the nested named tangents are the nested states' own
    let n: OuterTangent = Outer::<f64>::name(&d);
    let _: &Pose<f64> = &n.pose;
    let _: &AttitudeTangent = &n.att;
    assert!(close(n.pose.heading, 0.5) && close(n.att.yaw, -0.1));
    assert!((Outer::<f64>::unname(&n) - d).norm() < TOL);

    let lifted: Outer<Dual<2>> = x.lift();
    assert!(close(lifted.pose.heading.re(), 3.0));
}

#[test]
fn is_finite_sees_every_field() {
    let x = full();
    assert!(x.is_finite());
    let mut bad = x.clone();
    bad.v[1] = f64::NAN;
    assert!(!bad.is_finite());
    let mut bad = x.clone();
    bad.h = f64::INFINITY;
    assert!(!bad.is_finite());
    let mut bad = x;
    bad.q = UnitQuaternion::new_unchecked(Quaternion::new(f64::NAN, 0.0, 0.0, 0.0));
    assert!(!bad.is_finite());
}

#[test]
fn normalize_wraps_angles_and_renormalises_quaternions() {
    let mut x = full();
    x.h = 4.0;
    x.a = 4.0;
    x.q = UnitQuaternion::new_unchecked(Quaternion::new(2.0, 0.0, 0.0, 0.0));
    x.normalize();
    assert!(close(x.h, 4.0 - TAU));
    assert!(close(x.a, 4.0), "a plain scalar is not wrapped");
    assert!(close(x.q.as_ref().norm(), 1.0));
}

#[test]
fn origin_is_zero_and_identity() {
    let o = Full::<f64>::origin();
    assert!(close(o.a, 0.0) && close(o.h, 0.0) && o.v.norm() < TOL);
    assert!(close_q(&o.q, &UnitQuaternion::identity()));
}

#[test]
fn public_struct_with_docs_and_visibility() {
    use public::{Body, BodyTangent};
    assert_eq!(Body::<f64>::DIM, 7);
    assert_eq!(Body::<f64>::Q, 3..6);
    assert_eq!(Body::<f64>::PSI, 6..7);
    let n = BodyTangent { p: Vector3::new(1.0, 2.0, 3.0), q: Vector3::new(0.1, 0.2, 0.3), psi: 0.5 };
    let v = Body::<f64>::unname(&n);
    assert!(close(v[6], 0.5) && close(v[3], 0.1));
    let t: Tangent<Body<f64>> = v;
    assert_eq!(Body::<f64>::name(&t), n);
}

#[test]
fn fields_named_like_locals() {
    // d: 0, other: 1..3, out: 3..6, v: 6, n: 7
    assert_eq!(Locals::<f64>::DIM, 8);
    assert_eq!(Locals::<f64>::V, 6..7);
    let x = Locals {
        d: 1.0,
        other: SVector::<f64, 2>::new(2.0, 3.0),
        out: UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3),
        v: 3.1,
        n: 4.0,
    };
    let d = SVector::<f64, 8>::from_column_slice(&[0.1, 0.2, 0.3, 0.01, 0.02, 0.03, 0.1, 0.5]);
    let y = x.oplus(&d);
    assert!(close(y.d, 1.1) && close(y.other[1], 3.3) && close(y.n, 4.5));
    assert!(close(y.v, 3.2 - TAU));
    assert!((y.ominus(&x) - d).norm() < TOL);
    let n: LocalsTangent = Locals::<f64>::name(&d);
    assert!(close(n.n, 0.5) && close(n.out[2], 0.03) && close(n.v, 0.1));
    assert!((Locals::<f64>::unname(&n) - d).norm() < TOL);
}

/// The generated `seed` and `tangent_jets` (field by field, no jet
/// arithmetic) against the trait's defaults they override, `lift` + `oplus`
/// of a seeded `δ = 0` and `lift` + `ominus`: the same values and
/// derivatives, on a struct with every kind of field and on a nested one,
/// seeding from several first directions and into more jets than DOF.
#[test]
fn seed_and_tangent_jets_match_the_defaults() {
    fn check<S: State<Dim = Const<D>>, const D: usize>(x: &S) {
        for first in [0, 2, D - 1] {
            let fast = x.seed::<Jet<16>>(Slots::Identity, first);
            let delta = SVector::<Jet<16>, D>::from_fn(|i, _| Jet::seeded(0.0, first + i));
            let slow = x.lift::<Jet<16>>().oplus(&delta);
            let fast_t = S::tangent_jets::<Jet<16>>(&fast, x);
            let slow_t = slow.ominus(&x.lift::<Jet<16>>());
            for (a, b) in fast_t.iter().zip(slow_t.iter()) {
                assert!(close(a.re, b.re), "value {a} vs {b}");
                for (p, q) in a.eps.iter().zip(&b.eps) {
                    assert!(close(*p, *q), "derivative {a} vs {b}");
                }
            }
            // direction i of the tangent is derivative first + i, and only that
            for (i, t) in fast_t.iter().enumerate() {
                for (k, e) in t.eps.iter().enumerate() {
                    assert!(close(*e, if k == first + i { 1.0 } else { 0.0 }), "d{i}/d{k} = {e}");
                }
            }
        }
    }
    check::<Full<f64>, 8>(&full());
    check::<Outer<f64>, 14>(&Outer {
        pose: Pose { x: 1.0, y: 2.0, heading: 3.1 },
        z: -1.0,
        att: Attitude {
            q: UnitQuaternion::from_euler_angles(2.1, -0.2, 2.9),
            bias: SVector::<f64, 3>::new(0.1, 0.0, -0.1),
            yaw: -3.1,
            v: Vector3::new(1.0, 0.0, 0.0),
        },
    });
    check::<Jetted<f64>, 5>(&Jetted { q: UnitQuaternion::from_euler_angles(0.3, 0.2, -1.0), psi: 3.0, s: 2.0 });
}
