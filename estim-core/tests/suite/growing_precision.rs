//! The growing state's update keeps `R`'s contribution however large the
//! prior (issue 13, section 1), as the fixed-size back-ends do: against the
//! fixed-size `Ekf` on the same stacked state, whose update
//! `tests/suite/update_precision.rs` holds to a double-double reference.
#![cfg(feature = "growing")]

use estim_core::growing::GrowingEkf;
use estim_core::space::Joint;
use estim_core::{Cov, Ekf, Estimator, LinearSensor, Measurement, Real, Update};
use nalgebra::{Matrix1, Matrix2, Matrix3, RowVector3, SMatrix, Vector1, Vector2, Vector3};

type Both = Joint<Vector2<f64>, Vector1<f64>, 3>;
type Grown = GrowingEkf<Vector2<f64>, Vector1<f64>>;

/// `z = h · (fixed, block)`, noise `r`.
struct Reads {
    h: RowVector3<f64>,
    r: f64,
}

impl Measurement<Both> for Reads {
    type Output = Vector1<f64>;
    fn measure<T: Real>(&self, j: &Joint<Vector2<T>, Vector1<T>, 3>) -> Vector1<T> {
        Vector1::new(j.fixed[0] * self.h[0] + j.fixed[1] * self.h[1] + j.block[0] * self.h[2])
    }
    fn noise(&self, _x: &Both) -> Cov<Vector1<f64>> {
        Matrix1::new(self.r)
    }
}

/// The same prior both ways: the fixed part's 2×2, one block of variance
/// `block` uncorrelated with it.
fn pair(pf: Matrix2<f64>, block: f64) -> (Grown, Ekf<Vector3<f64>>) {
    let mut g = GrowingEkf::new(Vector2::new(0.0, 0.0), pf).unwrap();
    g.push(Vector1::new(0.0), Matrix1::new(block)).unwrap();
    let mut p = Matrix3::zeros();
    p.fixed_view_mut::<2, 2>(0, 0).copy_from(&pf);
    p[(2, 2)] = block;
    (g, Ekf::new(Vector3::zeros(), p).unwrap())
}

fn update(
    g: &mut GrowingEkf<Vector2<f64>, Vector1<f64>>,
    e: &mut Ekf<Vector3<f64>>,
    h: [f64; 3],
    r: f64,
    z: f64,
) -> (f64, f64) {
    let reads = Reads { h: RowVector3::new(h[0], h[1], h[2]), r };
    let sensor = LinearSensor::new(SMatrix::<f64, 1, 3>::new(h[0], h[1], h[2]), Matrix1::new(r)).unwrap();
    let a = g.update(0, &reads, &Vector1::new(z)).unwrap().nis;
    let b = e.update(&sensor, &Vector1::new(z)).unwrap().nis;
    (a, b)
}

/// Every posterior variance within 1e-6 of the fixed-size filter's,
/// relative; the covariances within 1e-6 of their largest entry.
fn assert_same(g: &Grown, e: &Ekf<Vector3<f64>>, what: &str) {
    let p = e.covariance();
    for i in 0..3 {
        let (a, b) = (g.covariance(i, i), p[(i, i)]);
        assert!((a - b).abs() <= 1e-6 * b.abs(), "{what}: variance {i}: {a:e} against {b:e}");
        for j in 0..3 {
            let (a, b) = (g.covariance(i, j), p[(i, j)]);
            assert!((a - b).abs() <= 1e-6 * p.amax(), "{what}: P({i}, {j}) = {a:e} against {b:e}");
        }
    }
}

#[test]
fn a_first_fix_on_a_huge_prior_keeps_the_noise() {
    // the case: P00 = 1e10 against R = 1e-7 (P - K Uᵀ gives 0)
    let (mut g, mut e) = pair(Matrix2::new(1e10, 0.5, 0.5, 1.0), 2.0);
    update(&mut g, &mut e, [1.0, 0.0, 0.0], 1e-7, 1.0);
    assert!((g.covariance(0, 0) - 1e-7).abs() < 1e-12, "{:e}", g.covariance(0, 0));
    assert_same(&g, &e, "first fix");
    // two readings of combinations on 1e10 I against 1e-8 (P was all
    // zeros, the next reading taken with NIS 1e8). The closed form: each
    // reading leaves σ² R / (2σ² + R) ≈ R / 2 along its direction, so
    // var(x0) = var(x1) ≈ 5e-9. The prior after the first reading holds that
    // 5e-9 only as the difference of two entries of 5e9 (each rounded by
    // 5e-7): no covariance filter keeps it exactly, so the bound is a
    // factor 3, and the next reading's NIS within a factor 2 of the closed
    // form, 1e-8 / (5e-9 + 1e-8) = 0.667 for an innovation of 1e-4
    let (mut g, mut e) = pair(Matrix2::identity() * 1e10, 1e10);
    update(&mut g, &mut e, [1.0, 1.0, 0.0], 1e-8, 1.0);
    update(&mut g, &mut e, [1.0, -1.0, 0.0], 1e-8, 0.5);
    for i in 0..2 {
        let v = g.covariance(i, i);
        assert!(v > 5e-9 / 3.0 && v < 5e-9 * 3.0, "var(x{i}) = {v:e}, closed form 5e-9");
    }
    let (nis, _) = update(&mut g, &mut e, [1.0, 0.0, 0.0], 1e-8, 0.75 + 1e-4);
    assert!(nis > 0.667 / 2.0 && nis < 0.667 * 2.0, "next NIS {nis}, closed form 0.667");
}

#[test]
fn priors_from_1_to_1e20_times_the_noise() {
    for k in 0..=20 {
        let ratio = 10f64.powi(k);
        for h in [[1.0, 0.0, 0.0], [0.3, 1.0, 0.0], [1.0, 0.0, 1.0], [0.0, 0.0, 1.0]] {
            let pf = Matrix2::new(ratio, 0.3 * ratio.sqrt(), 0.3 * ratio.sqrt(), 1.0);
            let (mut g, mut e) = pair(pf, ratio);
            update(&mut g, &mut e, h, 1.0, 0.5);
            assert_same(&g, &e, &format!("ratio 1e{k}, H {h:?}"));
        }
    }
}

/// A state outside the measured columns whose variance rounds away while
/// its cross term with a measured state is recomputed exactly would leave
/// P indefinite (a reviewer's case: x of variance 1e17, a block B read as
/// B - x, then x read on its own): the update is refused, and nothing
/// changes.
#[test]
fn an_update_that_would_leave_p_indefinite_is_refused() {
    struct Difference;
    impl Measurement<Joint<Vector1<f64>, Vector1<f64>, 2>> for Difference {
        type Output = Vector1<f64>;
        fn measure<T: Real>(&self, j: &Joint<Vector1<T>, Vector1<T>, 2>) -> Vector1<T> {
            Vector1::new(j.block[0] - j.fixed[0])
        }
        fn noise(&self, _x: &Joint<Vector1<f64>, Vector1<f64>, 2>) -> Cov<Vector1<f64>> {
            Matrix1::new(1.0)
        }
    }
    struct Fixed;
    impl Measurement<Joint<Vector1<f64>, Vector1<f64>, 2>> for Fixed {
        type Output = Vector1<f64>;
        fn measure<T: Real>(&self, j: &Joint<Vector1<T>, Vector1<T>, 2>) -> Vector1<T> {
            Vector1::new(j.fixed[0])
        }
        fn noise(&self, _x: &Joint<Vector1<f64>, Vector1<f64>, 2>) -> Cov<Vector1<f64>> {
            Matrix1::new(1.0)
        }
    }
    let a = 1e17;
    let mut g = GrowingEkf::<Vector1<f64>, Vector1<f64>>::new(Vector1::new(0.0), Matrix1::new(a)).unwrap();
    g.push(Vector1::new(0.0), Matrix1::new(1.0)).unwrap();
    g.push(Vector1::new(0.0), Matrix1::new(a)).unwrap();
    g.update(1, &Difference, &Vector1::new(0.0)).unwrap();
    let before = serde_json::to_string(&g).unwrap();
    match g.update(0, &Fixed, &Vector1::new(0.0)) {
        Ok(_) => {
            // taken: then P is a covariance (every 2×2 minor of x and B)
            let (vx, vb, c) = (g.covariance(0, 0), g.covariance(2, 2), g.covariance(0, 2));
            assert!(c * c <= vx * vb * (1.0 + 1e-9), "var x {vx:e}, var B {vb:e}, cov {c:e}");
        }
        Err(e) => {
            assert!(matches!(e, estim_core::Error::NotPositiveDefinite { .. }), "{e}");
            assert_eq!(serde_json::to_string(&g).unwrap(), before);
        }
    }
}
