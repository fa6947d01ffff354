//! The simulated 3-D attitude + gyro-bias problem over 100 Monte-Carlo
//! runs: the error-state filter's average NEES lies in its 95 % chi-square
//! band (the band is the closed form: 100 × mean NEES ~ χ²(600) for a
//! consistent filter), the UKF on the same quaternion state is consistent
//! too and agrees with it, and a filter told a gyro 10 times quieter than
//! the simulated one fails the same test (so the test can fail).

use estim_attitude::{Attitude, GyroDriven, Simulator};
use estim_core::evaluate::Scorecard;
use estim_core::sigma_points::SigmaPoints;
use estim_core::{Eskf, Estimator, Predict, Rts, Space, Ukf, Update};
use nalgebra::{Matrix6, SVector, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};

const RUNS: usize = 100;
const STEPS: usize = 1000; // 10 s at 100 Hz, vector sensors at 10 Hz

fn p0() -> Matrix6<f64> {
    let mut p = Matrix6::zeros();
    // an attitude from a coarse alignment (about 2°), a bias known to 0.5°/s
    p.fixed_view_mut::<3, 3>(0, 0).fill_diagonal(0.04f64.powi(2));
    p.fixed_view_mut::<3, 3>(3, 3).fill_diagonal(0.01f64.powi(2));
    p
}

/// Runs every method over the same simulated runs; `told` is the gyro model
/// the filters are given (the simulation always uses the consumer IMU).
/// With `all`, the UKF and the EKF (no reset) run beside the ESKF; the
/// returned gap is the RMS and the largest UKF-ESKF difference in units of the
/// ESKF's standard deviations.
fn score(told: GyroDriven, all: bool) -> (Scorecard<Attitude<f64>>, (f64, f64)) {
    let mut card = Scorecard::new(&["eskf", "ukf", "ekf"]);
    let (mut worst_gap, mut gap_squares, mut gaps): (f64, f64, usize) = (0.0, 0.0, 0);
    for run in 0..RUNS {
        let mut rng = StdRng::seed_from_u64(500 + run as u64);
        let mut normal = || -> f64 { StandardNormal.sample(&mut rng) };
        let x0 = Attitude { orientation: UnitQuaternion::identity(), gyro_bias: Vector3::zeros() };
        // the truth starts at x0 ⊞ δ, δ ~ N(0, P0): the filters' prior is right
        let chol = p0().cholesky().unwrap().l();
        let delta = chol * SVector::<f64, 6>::from_fn(|_, _| normal());
        let mut sim = Simulator::consumer(x0.oplus(&delta));
        let mut eskf = Eskf::new(x0, p0()).unwrap();
        let mut ukf = Ukf::new(x0, p0(), SigmaPoints::merwe(1.0, 2.0, 0.0)).unwrap();
        let mut ekf = estim_core::Ekf::new(x0, p0()).unwrap();
        for k in 0..STEPS {
            let r = sim.step(&mut normal);
            eskf.predict(&told, &r.gyro, sim.dt).unwrap();
            if all {
                ukf.predict(&told, &r.gyro, sim.dt).unwrap();
                ekf.predict(&told, &r.gyro, sim.dt).unwrap();
            }
            if let (Some(a), Some(m)) = (r.accel, r.mag) {
                card.innovation(0, &eskf.update(&sim.accel, &a).unwrap());
                card.innovation(0, &eskf.update(&sim.mag, &m).unwrap());
                let step = k / sim.vector_every;
                card.estimate(0, step, &r.truth, eskf.belief()).unwrap();
                if !all {
                    continue;
                }
                card.innovation(1, &ukf.update(&sim.accel, &a).unwrap());
                card.innovation(1, &ukf.update(&sim.mag, &m).unwrap());
                card.innovation(2, &ekf.update(&sim.accel, &a).unwrap());
                card.innovation(2, &ekf.update(&sim.mag, &m).unwrap());
                card.estimate(2, step, &r.truth, ekf.belief()).unwrap();
                card.estimate(1, step, &r.truth, ukf.belief()).unwrap();
                // the two estimates, in units of the ESKF's own spread
                let gap = ukf.state().ominus(eskf.state());
                let sigma = eskf.covariance().diagonal().map(f64::sqrt);
                let normalized = gap.component_div(&sigma);
                worst_gap = worst_gap.max(normalized.amax());
                gap_squares += normalized.norm_squared();
                gaps += 6;
            }
        }
    }
    (card, ((gap_squares / gaps.max(1) as f64).sqrt(), worst_gap))
}

#[test]
fn eskf_and_ukf_are_consistent_and_agree() {
    let truth_gyro = Simulator::consumer(Attitude::origin()).gyro;
    let (card, (rms_gap, worst_gap)) = score(truth_gyro, true);
    let summary = card.summary(0.95).unwrap();
    println!("{}", card.table(0.95).unwrap());
    for s in &summary {
        let every: Vec<String> = s.nees_by_step.iter().step_by(5).map(|v| format!("{v:.1}")).collect();
        println!("{} NEES every 5th: {}", s.name, every.join(" "));
    }
    for s in &summary {
        let nees = s.nees.unwrap();
        assert!(nees.inside(), "{}: mean NEES {:.3} outside [{:.3}, {:.3}]", s.name, nees.value, nees.low, nees.high);
        // 95 % of the steps' averages fall in their band when consistent;
        // allow sampling spread down to 85 %
        let (inside, steps) = s.steps_in_band;
        assert!(inside * 100 >= steps * 85, "{}: only {inside}/{steps} steps in band", s.name);
        assert!(s.nis.unwrap().inside(), "{}: NIS {:?}", s.name, s.nis);
    }
    // same models, same data: the two filters differ by a small fraction of
    // the uncertainty they both report
    println!("UKF - ESKF: RMS {rms_gap:.4} σ, largest {worst_gap:.3} σ");
    assert!(rms_gap < 0.05 && worst_gap < 0.5, "UKF and ESKF differ by {rms_gap:.4} σ RMS, {worst_gap:.3} σ at most");
}

#[test]
fn an_overconfident_gyro_model_is_caught() {
    let real = Simulator::consumer(Attitude::origin()).gyro;
    let (card, _) = score(GyroDriven::new(real.rate_noise / 10.0, real.bias_walk / 10.0), false);
    let eskf = &card.summary(0.95).unwrap()[0];
    let nees = eskf.nees.unwrap();
    assert!(
        nees.value > nees.high,
        "overconfident filter passed: NEES {:.3} in [{:.3}, {:.3}]",
        nees.value,
        nees.low,
        nees.high
    );
}

/// The RTS smoother on the quaternion state (corrections by `⊞`, covariances
/// carried between tangent spaces): as consistent as the filter, and more
/// accurate on both fields.
#[test]
fn smoothing_the_attitude_stays_consistent_and_helps() {
    let gyro = Simulator::consumer(Attitude::origin()).gyro;
    let mut card = Scorecard::new(&["eskf", "eskf + rts"]);
    for run in 0..RUNS {
        let mut rng = StdRng::seed_from_u64(900 + run as u64);
        let mut normal = || -> f64 { StandardNormal.sample(&mut rng) };
        let x0 = Attitude { orientation: UnitQuaternion::identity(), gyro_bias: Vector3::zeros() };
        let delta = p0().cholesky().unwrap().l() * SVector::<f64, 6>::from_fn(|_, _| normal());
        let mut sim = Simulator::consumer(x0.oplus(&delta));
        let mut eskf = Eskf::new(x0, p0()).unwrap();
        let mut rts = Rts::new();
        let mut truths = Vec::new();
        for k in 0..STEPS {
            let r = sim.step(&mut normal);
            rts.predict(&mut eskf, &gyro, &r.gyro, sim.dt).unwrap();
            if let (Some(a), Some(m)) = (r.accel, r.mag) {
                eskf.update(&sim.accel, &a).unwrap();
                eskf.update(&sim.mag, &m).unwrap();
                card.estimate(0, k / sim.vector_every, &r.truth, eskf.belief()).unwrap();
            }
            truths.push(r.truth);
        }
        let smoothed = rts.smooth(eskf.belief()).unwrap();
        // score the same steps as the filter
        for k in (sim.vector_every - 1..STEPS).step_by(sim.vector_every) {
            card.estimate(1, k / sim.vector_every, &truths[k], &smoothed.after_steps()[k]).unwrap();
        }
    }
    println!("{}", card.table(0.95).unwrap());
    let s = card.summary(0.95).unwrap();
    let nees = s[1].nees.unwrap();
    assert!(nees.inside(), "smoother NEES {:.3} outside [{:.3}, {:.3}]", nees.value, nees.low, nees.high);
    // (no per-step count here: a smoothed run's errors are correlated over the
    // whole run, the bias's nearly constant, so the per-step averages of
    // one set of runs move together and the count says little)
    for (f, sm) in s[0].rmse.iter().zip(&s[1].rmse) {
        assert!(sm.1 < f.1, "smoothed {} RMSE {:.5} not below the filter's {:.5}", f.0, sm.1, f.1);
    }
}
