//! The update keeps `R`'s contribution however large the prior (issue 13,
//! section 1), against a reference computed in double-double arithmetic
//! (about 106 bits: Dekker's and Knuth's error-free sums and products,
//! written here), from the same `f64` inputs.
//!
//! With a prior `10^k` times the noise the textbook `P - U S⁻¹ Uᵀ` cancels
//! `k` digits; double-double has 32, so the reference keeps 12 at `k = 20`.
//! The filter's posterior variances must agree with it to 1e-6 relative
//! for priors from 1 to 1e20 times the noise, `H` of rank 1 to full, dense
//! or selecting states.
#![deny(clippy::float_cmp)]
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)] // matrices by index, as in the math; NaN must fail the checks

use estim_core::{Estimator, Kf, LinearSensor, UdEkf, Update};
use nalgebra::{Matrix1, Matrix1x2, Matrix2, SMatrix, SVector, Vector1};
use proptest::prelude::*;

/// A double-double number `hi + lo`, `|lo| ≤ ulp(hi) / 2`.
#[derive(Clone, Copy, Debug)]
struct Dd {
    hi: f64,
    lo: f64,
}

/// `a + b` exactly as `s + e` (Knuth's two-sum).
fn two_sum(a: f64, b: f64) -> Dd {
    let s = a + b;
    let bb = s - a;
    Dd { hi: s, lo: (a - (s - bb)) + (b - bb) }
}

/// `a b` exactly as `p + e` (the fused multiply-add gives `e`).
fn two_prod(a: f64, b: f64) -> Dd {
    let p = a * b;
    Dd { hi: p, lo: a.mul_add(b, -p) }
}

impl Dd {
    fn from(x: f64) -> Self {
        Dd { hi: x, lo: 0.0 }
    }
    fn renormalise(hi: f64, lo: f64) -> Self {
        let s = hi + lo;
        Dd { hi: s, lo: lo - (s - hi) }
    }
    fn add(self, o: Dd) -> Dd {
        let s = two_sum(self.hi, o.hi);
        let t = two_sum(self.lo, o.lo);
        let d = Dd::renormalise(s.hi, s.lo + t.hi);
        Dd::renormalise(d.hi, d.lo + t.lo)
    }
    fn neg(self) -> Dd {
        Dd { hi: -self.hi, lo: -self.lo }
    }
    fn sub(self, o: Dd) -> Dd {
        self.add(o.neg())
    }
    fn mul(self, o: Dd) -> Dd {
        let p = two_prod(self.hi, o.hi);
        Dd::renormalise(p.hi, p.lo + (self.hi * o.lo + self.lo * o.hi))
    }
    fn div(self, o: Dd) -> Dd {
        // long division: q1 = a / b, then the remainder's quotient
        let q1 = self.hi / o.hi;
        let r = self.sub(o.mul(Dd::from(q1)));
        let q2 = r.hi / o.hi;
        let r = r.sub(o.mul(Dd::from(q2)));
        let q3 = r.hi / o.hi;
        Dd::renormalise(q1, q2).add(Dd::from(q3))
    }
}

/// `P⁺ = P - U S⁻¹ Uᵀ`, `U = P Hᵀ`, `S = H U + R`, in double-double; `S⁻¹ Uᵀ`
/// by Gauss-Jordan elimination on `[S | Uᵀ]`.
fn reference<const D: usize, const M: usize>(
    p: &SMatrix<f64, D, D>,
    h: &SMatrix<f64, M, D>,
    r: &SMatrix<f64, M, M>,
) -> [[Dd; D]; D] {
    let zero = Dd::from(0.0);
    let mut u = [[zero; M]; D];
    for i in 0..D {
        for m in 0..M {
            for l in 0..D {
                u[i][m] = u[i][m].add(Dd::from(p[(i, l)]).mul(Dd::from(h[(m, l)])));
            }
        }
    }
    // [S | Uᵀ], M × (M + D)
    let mut a = vec![vec![zero; M + D]; M];
    for m in 0..M {
        for n in 0..M {
            let mut v = Dd::from(r[(m, n)]);
            for l in 0..D {
                v = v.add(Dd::from(h[(m, l)]).mul(u[l][n]));
            }
            a[m][n] = v;
        }
        for i in 0..D {
            a[m][M + i] = u[i][m];
        }
    }
    for c in 0..M {
        let pivot = a[c][c];
        for v in a[c].iter_mut() {
            *v = v.div(pivot);
        }
        for row in 0..M {
            if row != c {
                let f = a[row][c];
                for col in 0..M + D {
                    let x = a[c][col];
                    a[row][col] = a[row][col].sub(f.mul(x));
                }
            }
        }
    }
    let mut out = [[zero; D]; D];
    for i in 0..D {
        for j in 0..D {
            let mut v = Dd::from(p[(i, j)]);
            for m in 0..M {
                v = v.sub(u[i][m].mul(a[m][M + j]));
            }
            out[i][j] = v;
        }
    }
    out
}

/// The filters' posterior variances against the reference's, each to 1e-6
/// relative (and the reference's own value positive): the `Kf` (its
/// factored Joseph form where `R` is lost in `S`) and the square-root
/// `UdEkf` (Bierman's update, on the same linear sensor).
fn check<const D: usize, const M: usize>(
    p: SMatrix<f64, D, D>,
    h: SMatrix<f64, M, D>,
    r: SMatrix<f64, M, M>,
) -> Result<(), String> {
    let sensor = LinearSensor::new(h, r).map_err(|e| format!("sensor: {e}"))?;
    let z = SVector::<f64, M>::from_element(1.0);
    let mut kf = Kf::new(SVector::<f64, D>::zeros(), p).map_err(|e| format!("prior: {e}"))?;
    kf.update(&sensor, &z).map_err(|e| format!("update: {e}"))?;
    let mut ud = UdEkf::new(SVector::<f64, D>::zeros(), p).map_err(|e| format!("prior: {e}"))?;
    ud.update(&sensor, &z).map_err(|e| format!("U-D update: {e}"))?;
    let exact = reference(&p, &h, &r);
    for (name, got) in [("Kf", kf.covariance()), ("UdEkf", ud.covariance())] {
        for i in 0..D {
            let (got, want) = (got[(i, i)], exact[i][i].hi);
            if !(want > 0.0) {
                return Err(format!("reference variance {i} is {want:e}"));
            }
            let rel = (got - want).abs() / want;
            if !(rel < 1e-6) {
                return Err(format!("{name} variance {i}: {got:e} against {want:e} (relative {rel:e})"));
            }
        }
    }
    Ok(())
}

/// The cases: `P = [[1e10, 0.5], [0.5, 1]]`, `R = 1e-7`, `H = [1, 0]`
/// collapsed `P₀₀` to 0 (Joseph: about 1e-7); `P₀₀ = 1e8`, `R = 1e-8` gave
/// 1.49e-8 (about 1e-8).
#[test]
fn a_huge_prior_keeps_the_noise() {
    let p = Matrix2::new(1e10, 0.5, 0.5, 1.0);
    let h = Matrix1x2::new(1.0, 0.0);
    check(p, h, Matrix1::new(1e-7)).unwrap();
    check(Matrix2::new(1e8, 0.0, 0.0, 1.0), h, Matrix1::new(1e-8)).unwrap();
    // the reference itself, by the closed form P R / (P + R) for the scalar
    let closed = 1e10 * 1e-7 / (1e10 + 1e-7);
    let mut f = Kf::new(Vector1::zeros(), Matrix1::new(1e10)).unwrap();
    f.update(&LinearSensor::new(Matrix1::new(1.0), Matrix1::new(1e-7)).unwrap(), &Vector1::new(1.0)).unwrap();
    assert!((f.covariance()[(0, 0)] - closed).abs() < 1e-12 * closed);
}

/// A random SPD prior of scale `10^k` over `R ~ 1`, with correlations:
/// `L Lᵀ 10^k + I` from a lower-triangular `L` with unit-ish diagonal.
fn prior<const D: usize>(entries: &[f64], k: f64) -> SMatrix<f64, D, D> {
    let mut l = SMatrix::<f64, D, D>::zeros();
    let mut at = 0;
    for j in 0..D {
        for i in j..D {
            l[(i, j)] = if i == j { 0.5 + entries[at].abs() } else { entries[at] };
            at += 1;
        }
    }
    l * l.transpose() * 10f64.powf(k) + SMatrix::<f64, D, D>::identity()
}

fn sensor<const D: usize, const M: usize>(
    entries: &[f64],
    select: bool,
    noise: &[f64],
) -> (SMatrix<f64, M, D>, SMatrix<f64, M, M>) {
    let h = if select {
        // states 0..M measured directly: the hardest case, the measured
        // variances are R's size
        SMatrix::<f64, M, D>::from_fn(|m, d| if m == d { 1.0 } else { 0.0 })
    } else {
        SMatrix::<f64, M, D>::from_fn(|m, d| entries[m * D + d] + if m == d { 2.0 } else { 0.0 })
    };
    (h, SMatrix::<f64, M, M>::from_fn(|m, n| if m == n { 0.5 + noise[m].abs() } else { 0.0 }))
}

macro_rules! ratios {
    ($name:ident, $m:literal) => {
        proptest! {
            #![proptest_config(ProptestConfig::with_cases(200))]
            /// Priors 1 to 1e20 times the noise, a 4-state filter, an
            /// `$m`-dimensional reading.
            #[test]
            fn $name(
                l in proptest::collection::vec(-1.0f64..1.0, 10),
                hs in proptest::collection::vec(-1.0f64..1.0, 16),
                noise in proptest::collection::vec(-1.0f64..1.0, 4),
                k in 0.0f64..20.0,
                select in any::<bool>(),
            ) {
                let (h, r) = sensor::<4, $m>(&hs, select, &noise);
                prop_assert_eq!(check(prior::<4>(&l, k), h, r), Ok(()));
            }
        }
    };
}

ratios!(rank_one_readings, 1);
ratios!(rank_two_readings, 2);
ratios!(rank_three_readings, 3);
ratios!(full_rank_readings, 4);

/// The textbook Joseph form `(I - K H) P (I - K H)ᵀ + K R Kᵀ` with
/// `K = P Hᵀ S⁻¹` (rows `frozen` zeroed), by nalgebra's dense products and
/// inverse: the second method the wide-state updates are held to.
fn textbook_joseph<const D: usize, const M: usize>(
    p: &SMatrix<f64, D, D>,
    h: &SMatrix<f64, M, D>,
    r: &SMatrix<f64, M, M>,
    frozen: std::ops::Range<usize>,
) -> SMatrix<f64, D, D> {
    let s = h * p * h.transpose() + r;
    let mut k = p * h.transpose() * s.try_inverse().unwrap();
    for i in frozen {
        k.row_mut(i).fill(0.0);
    }
    let a = SMatrix::<f64, D, D>::identity() - k * h;
    a * p * a.transpose() + k * r * k.transpose()
}

/// The largest entry of `a - b` over the largest of `b`.
fn relative_gap<const D: usize>(a: &SMatrix<f64, D, D>, b: &SMatrix<f64, D, D>) -> f64 {
    (a - b).amax() / b.amax()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    /// A 12-state update (the sparse products' size, `H` dense, selecting
    /// states, or a mix), posterior against the textbook Joseph form, to
    /// 1e-11 of the prior's scale; and exactly symmetric.
    #[test]
    fn a_wide_state_update_is_the_joseph_form(
        l in proptest::collection::vec(-1.0f64..1.0, 78),
        hs in proptest::collection::vec(-1.0f64..1.0, 36),
        noise in proptest::collection::vec(-1.0f64..1.0, 3),
        k in 0.0f64..2.0,
        kind in 0usize..3,
    ) {
        let p = prior::<12>(&l, k);
        let h = SMatrix::<f64, 3, 12>::from_fn(|m, d| match kind {
            0 => hs[m * 12 + d],
            1 => if d == 4 * m { 1.0 } else { 0.0 },
            // a unit row and two sparse ones
            _ => if m == 0 { if d == 7 { 1.0 } else { 0.0 } } else if d % 3 == m { hs[m * 12 + d] } else { 0.0 },
        });
        let r = SMatrix::<f64, 3, 3>::from_fn(|m, n| if m == n { 0.5 + noise[m].abs() } else { 0.0 });
        let mut f = Kf::new(SVector::<f64, 12>::zeros(), p).unwrap();
        f.update(&LinearSensor::new(h, r).unwrap(), &SVector::<f64, 3>::from_element(1.0)).unwrap();
        let want = textbook_joseph(&p, &h, &r, 0..0);
        prop_assert!(relative_gap(f.covariance(), &want) < 1e-11, "gap {:e}", relative_gap(f.covariance(), &want));
        prop_assert_eq!(f.covariance().transpose(), *f.covariance());
    }
}

/// The frozen states of an error-state filter (Schmidt's consider states):
/// the Joseph form of the gain with their rows zeroed, to 1e-11.
#[test]
fn frozen_rows_are_the_joseph_form_of_their_gain() {
    let l: Vec<f64> = (0..78).map(|i| ((i * 37 % 23) as f64 / 11.5) - 1.0).collect();
    let p = prior::<12>(&l, 1.0);
    let h = SMatrix::<f64, 2, 12>::from_fn(|m, d| if d == m || d == m + 8 { 1.0 } else { 0.0 });
    let r = SMatrix::<f64, 2, 2>::identity() * 0.3;
    let mut f = estim_core::Eskf::new(SVector::<f64, 12>::zeros(), p).unwrap();
    f.freeze(6..12);
    f.update(&LinearSensor::new(h, r).unwrap(), &SVector::<f64, 2>::new(1.0, -1.0)).unwrap();
    let want = textbook_joseph(&p, &h, &r, 6..12);
    assert!(relative_gap(f.covariance(), &want) < 1e-11, "gap {:e}", relative_gap(f.covariance(), &want));
    // and the frozen states did not move
    assert!(f.state().rows(6, 6).iter().all(|&v| v == 0.0));
}

/// A prior near the top of `f64` (variances 1e302, where the in-place
/// update's bounds do not hold and it is computed aside and checked) gives
/// the closed form of independent scalar states, `P R / (P + R)`.
#[test]
fn a_prior_near_overflow_takes_the_checked_path() {
    let p = SMatrix::<f64, 10, 10>::identity() * 1e302;
    let h = SMatrix::<f64, 1, 10>::from_fn(|_, d| if d == 3 { 1.0 } else { 0.0 });
    let r = SMatrix::<f64, 1, 1>::new(3e302);
    let mut f = Kf::new(SVector::<f64, 10>::zeros(), p).unwrap();
    f.update(&LinearSensor::new(h, r).unwrap(), &SVector::<f64, 1>::new(1.0)).unwrap();
    let closed = 1e302 * (3e302 / 4e302); // P R / (P + R), ordered so as not to overflow
    assert!((f.covariance()[(3, 3)] - closed).abs() < 1e-12 * closed);
    assert!((f.covariance()[(2, 2)] - 1e302).abs() < 1e-12 * 1e302);
}
