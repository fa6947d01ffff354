//! A million steps (2.8 hours at 100 Hz) of the error-state filter and the
//! UKF on the attitude problem: the covariance stays exactly symmetric,
//! positive definite and finite throughout, the quaternion stays unit, and
//! the estimate stays with the truth. Run in release by `.ci/run`
//! (`cargo test --release --workspace -- --ignored`).

use estim_attitude::{Attitude, Simulator};
use estim_core::sigma_points::SigmaPoints;
use estim_core::{Eskf, Estimator, Predict, Space, Ukf, Update};
use nalgebra::{Matrix6, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};

const STEPS: usize = 1_000_000;

fn long_run<F>(mut f: F, seed: u64)
where
    F: Predict<estim_attitude::GyroDriven> + Update<estim_attitude::VectorSensor> + Estimator<State = Attitude<f64>>,
{
    let mut rng = StdRng::seed_from_u64(seed);
    let mut normal = || -> f64 { StandardNormal.sample(&mut rng) };
    let mut sim = Simulator::consumer(Attitude::origin());
    let mut worst_sigmas: f64 = 0.0;
    for k in 0..STEPS {
        let r = sim.step(&mut normal);
        f.predict(&sim.gyro, &r.gyro, sim.dt).unwrap();
        if let (Some(a), Some(m)) = (r.accel, r.mag) {
            f.update(&sim.accel, &a).unwrap();
            f.update(&sim.mag, &m).unwrap();
        }
        if k % 1000 == 999 {
            let p = f.covariance();
            assert!(p.iter().all(|v| v.is_finite()), "step {k}: P not finite");
            assert_eq!(*p, p.transpose(), "step {k}: P not exactly symmetric");
            let eigen = p.symmetric_eigenvalues();
            assert!(eigen.min() > 0.0, "step {k}: P not positive definite, eigenvalues {eigen}");
            let q = f.state().orientation;
            assert!((q.into_inner().norm() - 1.0).abs() < 1e-12, "step {k}: |q| = {}", q.into_inner().norm());
            let e = r.truth.ominus(f.state());
            let sigmas = e.component_div(&p.diagonal().map(f64::sqrt)).amax();
            worst_sigmas = worst_sigmas.max(sigmas);
        }
    }
    // 1000 checks of 6 normalised errors: a Gaussian's largest of 6000 is
    // about 3.8σ; 6σ would mean the filter had lost the truth
    assert!(worst_sigmas < 6.0, "error reached {worst_sigmas:.2} σ");
}

fn p0() -> Matrix6<f64> {
    Matrix6::from_diagonal(&nalgebra::Vector6::new(1e-3, 1e-3, 1e-3, 1e-4, 1e-4, 1e-4))
}

fn start() -> Attitude<f64> {
    Attitude { orientation: UnitQuaternion::identity(), gyro_bias: Vector3::zeros() }
}

#[test]
#[ignore = "a million steps: run in release by .ci/run"]
fn eskf_million_steps() {
    long_run(Eskf::new(start(), p0()).unwrap(), 11);
}

#[test]
#[ignore = "a million steps: run in release by .ci/run"]
fn ukf_million_steps() {
    long_run(Ukf::new(start(), p0(), SigmaPoints::merwe(1.0, 2.0, 0.0)).unwrap(), 12);
}
