//! Consistency of the EKF and the UKF on the robot beacon problem, over 100
//! Monte-Carlo runs: the average NEES at each step must lie in its 95 %
//! chi-square band (Bar-Shalom, Li and Kirubarajan, *Estimation with
//! Applications to Tracking and Navigation*, 2001, sec. 5.4.2: with N runs,
//! N times the average NEES of an n-state filter is χ²(n N)).
//!
//! The truth is simulated with exactly the noise the filters assume, so a
//! consistent filter has NEES ~ χ²(3); the band comes from the chi-square
//! quantiles, not from our runs.

use estim::chi_square::average_band;
use estim::prelude::*;
use estim::robot::{Beacon, Pose, Twist, Unicycle};
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};

const RUNS: usize = 100;
const STEPS: usize = 150;

fn gaussian<const N: usize>(rng: &mut StdRng, cov: &SMatrix<f64, N, N>) -> SVector<f64, N> {
    let l = cov.cholesky().expect("a covariance").unpack();
    l * SVector::<f64, N>::from_fn(|_, _| StandardNormal.sample(rng))
}

struct Problem {
    unicycle: Unicycle,
    q: Matrix3<f64>,
    r: Matrix2<f64>,
    beacons: Vec<Beacon>,
    p0: Matrix3<f64>,
}

fn problem() -> Problem {
    let q = Matrix3::from_diagonal(&Vector3::new(0.002, 0.002, 0.0005));
    let r = Matrix2::new(0.1 * 0.1, 0.0, 0.0, 0.02 * 0.02);
    let at = [(5.0, 5.0), (-5.0, 8.0), (0.0, -6.0), (10.0, -2.0)];
    Problem {
        unicycle: Unicycle::with_step_noise(q).unwrap(),
        q,
        r,
        beacons: at.iter().map(|&(x, y)| Beacon::new(Vector2::new(x, y), r).unwrap()).collect(),
        p0: Matrix3::from_diagonal(&Vector3::new(0.1, 0.1, 0.01)),
    }
}

/// Runs `make()`'s filter over RUNS simulated drives; returns the average
/// NEES at every step.
fn average_nees<F, M>(make: M) -> Vec<f64>
where
    F: Predict<Unicycle> + Update<Beacon> + Estimator<State = Pose<f64>>,
    M: Fn(Pose<f64>, Matrix3<f64>) -> F,
{
    let pb = problem();
    let mut sum = vec![0.0; STEPS];
    for run in 0..RUNS {
        let mut rng = StdRng::seed_from_u64(1000 + run as u64);
        let x0 = Pose::new(0.0, 0.0, 0.3);
        let mut truth = x0.oplus(&gaussian(&mut rng, &pb.p0));
        let mut f = make(x0, pb.p0);
        for (k, total) in sum.iter_mut().enumerate() {
            // a circle of radius 4 m that keeps at least 1.6 m from every
            // beacon: right next to a beacon the bearing's curvature (1/r²)
            // breaks any linearisation and the EKF's NEES spikes (it did, on
            // a path that grazed one)
            let u = Twist { v: 1.0, w: 0.25 };
            truth = pb.unicycle.predict::<f64>(&truth, &u, 0.1).oplus(&gaussian(&mut rng, &pb.q));
            truth.normalize();
            f.predict(&pb.unicycle, &u, 0.1).unwrap();
            let beacon = &pb.beacons[k % pb.beacons.len()];
            let z = beacon.measure::<f64>(&truth).oplus(&gaussian(&mut rng, &pb.r));
            assert!(f.update(beacon, &z).unwrap().accepted);
            let e = truth.ominus(f.state());
            let p: &Matrix3<f64> = f.covariance();
            *total += (e.transpose() * p.cholesky().unwrap().solve(&e))[0];
        }
    }
    sum.iter().map(|s| s / RUNS as f64).collect()
}

fn assert_consistent(name: &str, nees: &[f64]) {
    let (lo, hi) = average_band(0.95, 3, RUNS).unwrap();
    let inside = nees.iter().filter(|v| (lo..=hi).contains(*v)).count();
    let mean = nees.iter().sum::<f64>() / nees.len() as f64;
    println!("{name}: mean NEES {mean:.3}, band [{lo:.3}, {hi:.3}], {inside}/{} steps inside", nees.len());
    // 95 % of steps inside is what a consistent filter gives; allow for the
    // correlation of successive steps with a 90 % floor
    assert!(inside as f64 >= 0.9 * nees.len() as f64, "{name}: only {inside}/{} steps in band", nees.len());
    assert!((lo..=hi).contains(&mean), "{name}: mean NEES {mean} outside [{lo}, {hi}]");
}

#[test]
fn ekf_nees_in_band() {
    assert_consistent("EKF", &average_nees(|x, p| Ekf::new(x, p).unwrap()));
}

#[test]
fn ukf_nees_in_band() {
    assert_consistent("UKF", &average_nees(|x, p| Ukf::new(x, p, SigmaPoints::merwe(0.5, 2.0, 0.0)).unwrap()));
}

/// A filter that believes the noise is 10 times smaller than it is must fail
/// the same test: the test can fail.
#[test]
fn overconfident_filter_is_caught() {
    let pb = problem();
    let tiny = Unicycle::with_step_noise(pb.q * 0.01).unwrap();
    let mut sum = 0.0;
    let mut rng = StdRng::seed_from_u64(7);
    let x0 = Pose::new(0.0, 0.0, 0.3);
    let mut truth = x0;
    let mut f = Ekf::new(x0, pb.p0).unwrap();
    for k in 0..STEPS {
        let u = Twist { v: 1.0, w: 0.25 };
        truth = pb.unicycle.predict::<f64>(&truth, &u, 0.1).oplus(&gaussian(&mut rng, &pb.q));
        f.predict(&tiny, &u, 0.1).unwrap();
        let beacon = &pb.beacons[k % 4];
        let z = beacon.measure::<f64>(&truth).oplus(&gaussian(&mut rng, &pb.r));
        f.update(beacon, &z).unwrap();
        let e = truth.ominus(f.state());
        sum += (e.transpose() * f.covariance().cholesky().unwrap().solve(&e))[0];
    }
    let (_, hi) = average_band(0.95, 3, 1).unwrap();
    assert!(sum / STEPS as f64 > hi, "an overconfident filter should have NEES above {hi}");
}

/// The RTS smoother over the same drives: its NEES stays in the same band
/// (it is as consistent as the filter) and its RMSE falls below the
/// filter's, for the EKF's and the UKF's recordings alike.
fn smoother_scores<F, M>(make: M) -> estim::evaluate::Scorecard<Pose<f64>>
where
    F: PredictStep<Unicycle> + Update<Beacon> + Estimator<State = Pose<f64>>,
    M: Fn(Pose<f64>, Matrix3<f64>) -> F,
{
    let pb = problem();
    let mut card = estim::evaluate::Scorecard::new(&["filter", "smoother"]);
    for run in 0..RUNS {
        let mut rng = StdRng::seed_from_u64(1000 + run as u64);
        let x0 = Pose::new(0.0, 0.0, 0.3);
        let mut truth = x0.oplus(&gaussian(&mut rng, &pb.p0));
        let mut f = make(x0, pb.p0);
        let mut rts = Rts::new();
        let mut truths = Vec::new();
        for k in 0..STEPS {
            let u = Twist { v: 1.0, w: 0.25 };
            truth = pb.unicycle.predict::<f64>(&truth, &u, 0.1).oplus(&gaussian(&mut rng, &pb.q));
            truth.normalize();
            rts.predict(&mut f, &pb.unicycle, &u, 0.1).unwrap();
            let beacon = &pb.beacons[k % pb.beacons.len()];
            let z = beacon.measure::<f64>(&truth).oplus(&gaussian(&mut rng, &pb.r));
            f.update(beacon, &z).unwrap();
            card.estimate(0, k, &truth, f.belief()).unwrap();
            truths.push(truth);
        }
        for (k, b) in rts.smooth(f.belief()).unwrap().after_steps().iter().enumerate() {
            card.estimate(1, k, &truths[k], b).unwrap();
        }
    }
    card
}

fn assert_smoother_helps(name: &str, card: &estim::evaluate::Scorecard<Pose<f64>>) {
    println!("{name}\n{}", card.table(0.95).unwrap());
    let s = card.summary(0.95).unwrap();
    let (filter, smoother) = (&s[0], &s[1]);
    let nees = smoother.nees.unwrap();
    assert!(nees.inside(), "{name} smoother: mean NEES {:.3} outside [{:.3}, {:.3}]", nees.value, nees.low, nees.high);
    let (inside, steps) = smoother.steps_in_band;
    assert!(inside * 10 >= steps * 9, "{name} smoother: only {inside}/{steps} steps in band");
    for (f, sm) in filter.rmse.iter().zip(&smoother.rmse) {
        assert!(sm.1 < f.1, "{name}: smoothed {} RMSE {:.4} not below the filter's {:.4}", f.0, sm.1, f.1);
    }
}

#[test]
fn ekf_smoother_consistent_and_better() {
    assert_smoother_helps("EKF", &smoother_scores(|x, p| Ekf::new(x, p).unwrap()));
}

#[test]
fn ukf_smoother_consistent_and_better() {
    assert_smoother_helps("UKF", &smoother_scores(|x, p| Ukf::new(x, p, SigmaPoints::merwe(0.5, 2.0, 0.0)).unwrap()));
}
