//! `LinearProcess::transition_pattern`: a model that says where its `F`
//! differs from the identity has `F x` and `F P Fᵀ + Q` computed as row and
//! column additions. Checked against the textbook product written out here
//! with nalgebra (`F P Fᵀ + Q`, `F x`), the second method, on random `F = I + E`
//! with `E` at random off-diagonal positions (chains, several in a row or a
//! column, entries 0, ±1, tiny and large), and against the same filter without
//! the hint. A hint that does not hold (an entry outside it, a diagonal entry
//! other than 1, a position repeated or outside the state) must give the
//! unhinted answer, and a NaN outside the positions the same error.
#![deny(clippy::float_cmp)]

use estim_core::{Cov, Error, Estimator, Kf, LinearProcess, Predict, Process, Real};
use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;

const D: usize = 7;
type X = SVector<f64, D>;

/// A linear model with a given `F`, `Q` and hint.
#[derive(Clone, Debug)]
struct Hinted {
    f: SMatrix<f64, D, D>,
    q: SMatrix<f64, D, D>,
    hint: Option<&'static [(usize, usize)]>,
}

impl Process for Hinted {
    type State = X;
    type Input = ();
    fn predict<T: Real>(&self, x: &SVector<T, D>, _u: &(), _dt: f64) -> SVector<T, D> {
        SVector::<T, D>::from_fn(|i, _| (0..D).fold(T::zero(), |acc, k| acc + x[k] * self.f[(i, k)]))
    }
    fn noise(&self, _x: &X, _u: &(), _dt: f64) -> Cov<X> {
        self.q
    }
}

impl LinearProcess for Hinted {
    fn transition(&self, _u: &(), _dt: f64) -> SMatrix<f64, D, D> {
        self.f
    }
    fn control(&self, _u: &(), _dt: f64) -> X {
        X::zeros()
    }
    fn transition_pattern(&self) -> Option<&'static [(usize, usize)]> {
        self.hint
    }
}

fn leak(positions: Vec<(usize, usize)>) -> &'static [(usize, usize)] {
    Box::leak(positions.into_boxed_slice())
}

/// A random positive definite covariance with entries of mixed sizes.
fn covariance(entries: &[f64]) -> SMatrix<f64, D, D> {
    let b = SMatrix::<f64, D, D>::from_fn(|i, j| entries[i * D + j]);
    b * b.transpose() + SMatrix::<f64, D, D>::identity() * 0.1
}

fn start(entries: &[f64]) -> Kf<X> {
    Kf::new(X::from_fn(|i, _| i as f64 - 2.5), covariance(entries)).unwrap()
}

/// `|a - b| <= tol * max(1, max |b|)` entry by entry.
fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
    let scale = b.iter().fold(1.0f64, |m, v| m.max(v.abs()));
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol * scale)
}

fn predicted(model: &Hinted, entries: &[f64]) -> Result<Kf<X>, Error> {
    let mut f = start(entries);
    Predict::predict(&mut f, model, &(), 1.0)?;
    Ok(f)
}

/// Off-diagonal positions of `E`, distinct, with their values.
fn increments() -> impl Strategy<Value = Vec<((usize, usize), f64)>> {
    let value = prop_oneof![Just(0.0), Just(1.0), Just(-1.0), Just(1e-12), -50.0f64..50.0];
    proptest::collection::vec(((0..D, 0..D), value), 0..12).prop_map(|mut v| {
        v.retain(|((i, c), _)| i != c);
        v.sort_by_key(|(p, _)| *p);
        v.dedup_by_key(|(p, _)| *p);
        v
    })
}

proptest! {
    /// The hinted step is the textbook `F P Fᵀ + Q` and `F x`, and the
    /// unhinted filter's step, to rounding.
    #[test]
    fn hinted_steps_are_the_product(e in increments(), entries in proptest::collection::vec(-3.0f64..3.0, D * D)) {
        let mut f = SMatrix::<f64, D, D>::identity();
        for ((i, c), v) in &e {
            f[(*i, *c)] = *v;
        }
        let q = SMatrix::<f64, D, D>::from_diagonal(&X::from_fn(|i, _| 0.01 * (i + 1) as f64));
        let hinted = Hinted { f, q, hint: Some(leak(e.iter().map(|(p, _)| *p).collect())) };
        let plain = Hinted { hint: None, ..hinted.clone() };
        let (ours, reference) = (predicted(&hinted, &entries).unwrap(), predicted(&plain, &entries).unwrap());
        let p0 = covariance(&entries);
        let textbook = f * p0 * f.transpose() + q;
        let x0 = start(&entries).state().to_owned();
        prop_assert!(close(ours.covariance().as_slice(), textbook.as_slice(), 1e-12));
        prop_assert!(close(ours.covariance().as_slice(), reference.covariance().as_slice(), 1e-12));
        prop_assert!(close(ours.state().as_slice(), (f * x0).as_slice(), 1e-12));
        // exactly symmetric, as every step's result
        prop_assert_eq!(ours.covariance(), &ours.covariance().transpose());
    }
}

/// Hints that do not hold fall back to the product: the same numbers as the
/// unhinted filter, bit for bit.
#[test]
fn a_hint_that_does_not_hold_changes_nothing() {
    let entries: Vec<f64> = (0..D * D).map(|k| ((k * 7 % 11) as f64 - 5.0) / 3.0).collect();
    let mut f = SMatrix::<f64, D, D>::identity();
    f[(0, 4)] = 0.5;
    f[(2, 6)] = -2.0;
    f[(3, 3)] = 0.9;
    let q = SMatrix::<f64, D, D>::identity() * 0.01;
    let plain = predicted(&Hinted { f, q, hint: None }, &entries).unwrap();
    for hint in [
        vec![(0, 4), (2, 6)],         // misses the diagonal 0.9
        vec![(0, 4), (2, 6), (3, 3)], // a diagonal position
        vec![(0, 4), (0, 4), (2, 6)], // repeated
        vec![(0, 4), (2, 6), (9, 1)], // outside the state
        vec![(0, 4)],                 // misses (2, 6)
    ] {
        let ours = predicted(&Hinted { f, q, hint: Some(leak(hint.clone())) }, &entries).unwrap();
        assert_eq!(ours, plain, "hint {hint:?}");
    }
}

/// A NaN outside the hint reaches the result as without the hint: the same
/// typed error, and the filter unchanged.
#[test]
fn a_nan_outside_the_hint_is_refused_as_without_it() {
    let entries: Vec<f64> = (0..D * D).map(|k| (k % 5) as f64 - 2.0).collect();
    let mut f = SMatrix::<f64, D, D>::identity();
    f[(0, 4)] = 1.0;
    f[(5, 1)] = f64::NAN;
    let q = SMatrix::<f64, D, D>::identity() * 0.01;
    let before = start(&entries);
    for hint in [None, Some(leak(vec![(0, 4)]))] {
        let mut kf = before.clone();
        let e = Predict::predict(&mut kf, &Hinted { f, q, hint }, &(), 1.0).unwrap_err();
        assert!(matches!(e, Error::NonFinite { .. }), "{e:?}");
        assert_eq!(kf, before);
    }
}
