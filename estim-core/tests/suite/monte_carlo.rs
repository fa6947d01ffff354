//! Drawing from a belief and the Monte-Carlo runner (issue 12): the draws'
//! spread against the belief's covariance (the sampling distribution of a
//! sample covariance gives the bounds), the runner's scores the same on one
//! thread or several, and a consistent filter's NEES inside its chi-square
//! band.

use estim_core::evaluate::{MonteCarlo, Scorecard};
use estim_core::random::SplitMix64;
use estim_core::{Belief, Error, Estimator, Kf, LinearModel, LinearSensor, NO_INPUT, Predict, Space, State, Update};
use nalgebra::{Matrix2, Matrix3, Matrix6, UnitQuaternion, Vector1, Vector2, Vector3, Vector6};

/// Attitude and gyro bias: a curved state.
#[derive(State, Clone, Debug)]
struct Attitude<T> {
    q: UnitQuaternion<T>,
    bias: Vector3<T>,
}

/// The sample covariance of `n` tangent vectors against `p`: entry by
/// entry within 5 standard errors, `√((p_ii p_jj + p_ij²) / n)` for a
/// Gaussian sample (the variance of a sample covariance).
fn within_sampling_error<const D: usize>(tangents: &[nalgebra::SVector<f64, D>], p: &nalgebra::SMatrix<f64, D, D>) {
    let n = tangents.len() as f64;
    let mean = tangents.iter().sum::<nalgebra::SVector<f64, D>>() / n;
    let cov = tangents.iter().map(|t| (t - mean) * (t - mean).transpose()).sum::<nalgebra::SMatrix<f64, D, D>>() / n;
    for i in 0..D {
        assert!(mean[i].abs() < 5.0 * (p[(i, i)] / n).sqrt() + 1e-12, "mean {i}: {}", mean[i]);
        for j in 0..D {
            let se = ((p[(i, i)] * p[(j, j)] + p[(i, j)] * p[(i, j)]) / n).sqrt();
            assert!(
                (cov[(i, j)] - p[(i, j)]).abs() < 5.0 * se + 1e-12,
                "({i}, {j}): {} against {}",
                cov[(i, j)],
                p[(i, j)]
            );
        }
    }
}

#[test]
fn draws_on_a_flat_space_have_the_beliefs_covariance() {
    let p = Matrix3::new(4.0, 1.0, -0.5, 1.0, 2.0, 0.3, -0.5, 0.3, 1.0);
    let b = Belief::new(Vector3::new(1.0, -2.0, 0.5), p).unwrap();
    let sampler = b.sampler().unwrap();
    let mut rng = SplitMix64::new(11);
    let tangents: Vec<Vector3<f64>> = (0..40_000).map(|_| sampler.draw(&mut rng).ominus(b.state())).collect();
    within_sampling_error(&tangents, &p);
    // the factor is P's Cholesky factor
    let l = sampler.factor();
    assert!((l * l.transpose() - p).amax() < 1e-12);
}

/// On a rotation, `(x ⊞ δ) ⊟ x = δ` for `|δ| < π`, so the draws' tangents
/// have `P` itself as covariance.
#[test]
fn draws_on_a_rotation_have_the_beliefs_covariance_on_its_tangent() {
    let x = Attitude { q: UnitQuaternion::from_euler_angles(0.3, -0.2, 1.0), bias: Vector3::new(0.01, 0.0, -0.02) };
    let mut p = Matrix6::from_diagonal(&Vector6::new(0.04, 0.02, 0.09, 1e-4, 1e-4, 4e-4));
    p[(0, 2)] = 0.01;
    p[(2, 0)] = 0.01;
    let b = Belief::new(x, p).unwrap();
    let sampler = b.sampler().unwrap();
    let mut rng = SplitMix64::new(5);
    let tangents: Vec<Vector6<f64>> = (0..40_000).map(|_| sampler.draw(&mut rng).ominus(b.state())).collect();
    within_sampling_error(&tangents, &p);
}

/// A state held exactly (variance 0, as a step can leave it; a snapshot
/// of one reads back) is drawn at its value, to the factor's jitter.
#[test]
fn a_zero_variance_is_drawn_at_its_value() {
    let b = Belief::from_snapshot(Vector2::new(3.0, 1.0), Matrix2::new(1.0, 0.0, 0.0, 0.0)).unwrap();
    let mut rng = SplitMix64::new(2);
    for _ in 0..100 {
        let d = b.sample(&mut rng).unwrap();
        assert!((d[1] - 1.0).abs() < 1e-5, "{}", d[1]);
    }
}

/// A one-dimensional hidden constant read with unit noise; trial `k`'s
/// filters see the same truth and readings. Variant 0 is the Kalman
/// filter; variant 1 forgets (process noise 1e6 a step, so each estimate
/// is about the last reading, consistent but noisy); variant 2 is
/// overconfident (it takes the noise for 0.01).
fn trial(
    prior: &Belief<Vector1<f64>>,
    _: usize,
    rng: &mut SplitMix64,
    card: &mut Scorecard<Vector1<f64>>,
) -> Result<(), Error> {
    let truth = prior.sample(rng)?;
    let readings: Vec<Vector1<f64>> = (0..20).map(|_| truth + Vector1::new(rng.normal())).collect();
    for (v, (q, r)) in [(0.0, 1.0), (1e6, 1.0), (0.0, 0.01)].into_iter().enumerate() {
        let model = LinearModel::without_control(nalgebra::Matrix1::new(1.0), nalgebra::Matrix1::new(q))?;
        let sensor = LinearSensor::new(nalgebra::Matrix1::new(1.0), nalgebra::Matrix1::new(r))?;
        let mut f = Kf::new(*prior.state(), *prior.covariance())?;
        for (k, z) in readings.iter().enumerate() {
            f.predict(&model, &NO_INPUT, 1.0)?;
            let report = f.update(&sensor, z)?;
            card.innovation(v, &report);
            card.estimate(v, k, &truth, f.belief())?;
        }
    }
    Ok(())
}

const NAMES: [&str; 3] = ["kf", "forgetful", "overconfident"];

#[test]
fn the_scores_are_the_same_on_one_thread_or_three() {
    let prior = Belief::new(Vector1::new(0.0), nalgebra::Matrix1::new(4.0)).unwrap();
    let names = NAMES;
    let run = |threads| {
        MonteCarlo::new(300, 42)
            .threads(threads)
            .progress(false)
            .run(&names, |i, rng, card| trial(&prior, i, rng, card))
            .unwrap()
            .summary(0.95)
            .unwrap()
    };
    let one = run(1);
    assert_eq!(run(3), one);
    assert_eq!(run(0), one);
    assert_eq!(one[0].trials, 300);
    // another seed, other numbers
    let other =
        MonteCarlo::new(300, 43).progress(false).run(&names, |i, rng, card| trial(&prior, i, rng, card)).unwrap();
    assert_ne!(other.summary(0.95).unwrap(), one);
}

/// The Kalman filter on its own model is consistent: its average NEES and
/// NIS lie in their chi-square bands (the bands are the closed form this
/// checks against), and so are the forgetful filter's; the overconfident
/// one's are not.
#[test]
fn a_consistent_filter_scores_inside_its_bands() {
    let prior = Belief::new(Vector1::new(0.0), nalgebra::Matrix1::new(4.0)).unwrap();
    let card = MonteCarlo::new(400, 9).progress(false).run(&NAMES, |i, rng, card| trial(&prior, i, rng, card)).unwrap();
    let s = card.summary(0.99).unwrap();
    assert!(s[0].nees.unwrap().inside(), "{:?}", s[0].nees);
    assert!(s[0].nis.unwrap().inside(), "{:?}", s[0].nis);
    assert!(s[1].nees.unwrap().inside(), "{:?}", s[1].nees);
    assert!(!s[2].nees.unwrap().inside(), "{:?}", s[2].nees);
    // RMSE over the 20 steps, in closed form: after n unit-noise readings
    // of a constant with prior variance 4 the error variance is
    // 1 / (1/4 + n), so the filter's mean square error is their mean over
    // n = 1..20; the forgetful filter about the noise's, 1. Within 10 %
    // (about three standard errors of 400 trials)
    let expected = ((1..=20).map(|n| 1.0 / (0.25 + n as f64)).sum::<f64>() / 20.0).sqrt();
    assert!((s[0].rmse[0].1 / expected - 1.0).abs() < 0.1, "{} against {expected}", s[0].rmse[0].1);
    assert!((s[1].rmse[0].1 - 1.0).abs() < 0.1, "{}", s[1].rmse[0].1);
}

#[test]
fn cards_of_other_methods_do_not_merge() {
    let mut a = Scorecard::<Vector1<f64>>::new(&["kf"]);
    let b = Scorecard::<Vector1<f64>>::new(&["ukf"]);
    assert!(matches!(a.merge(&b), Err(Error::InvalidParameter { .. })));
    assert!(a.merge(&Scorecard::new(&["kf"])).is_ok());
}

/// The first failing trial's error, by index, whichever thread ran it.
#[test]
fn the_first_failing_trial_is_the_runs_error() {
    for threads in [1, 3] {
        let r = MonteCarlo::new(30, 1)
            .threads(threads)
            .progress(false)
            .run::<Vector1<f64>, _, _>(&["kf"], |i, _, _| if i % 10 == 7 { Err(i) } else { Ok(()) });
        assert_eq!(r.err(), Some(7));
    }
}

#[test]
#[should_panic(expected = "a trial failed")]
fn a_panicking_trial_panics_the_run() {
    let _ = MonteCarlo::new(20, 1).threads(2).progress(true).run::<Vector1<f64>, (), _>(&["kf"], |i, _, _| {
        assert!(i != 7, "a trial failed");
        Ok(())
    });
}
