//! An hour of flight (100 Hz IMU, GPS at 5 Hz 110 ms late, baro and
//! magnetometer at 10 Hz) through the INS with PX4-like variance limits
//! (`Limits::px4` in `estim_core::Bounded`): the covariance stays exactly
//! symmetric, positive definite and within its limits at every check, no
//! variance is ever negative, and the estimate stays with the truth.
//! Release only (`.ci/run` runs the ignored tests in release).

use crate::support;

use estim_core::{Bounded, Eskf, Estimator, Space};
use estim_drone::sim::{GpsHandling, ImuErrors, Sensors, Trajectory, feed, monte_carlo_flight};
use estim_drone::*;
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};

#[test]
#[ignore = "an hour of flight: run in release by .ci/run"]
fn an_hour_keeps_the_covariance_healthy() {
    let imu = ImuErrors::mems();
    let sensors = Sensors {
        imu_rate: 100.0,
        gps_rate: 5.0,
        baro: (10.0, 0.01, 0.5),
        mag: (10.0, 0.005, 0.005),
        ..Sensors::default()
    };
    let models = sensors.models();
    let mut rng = StdRng::seed_from_u64(3600);
    let mut normal = || -> f64 { StandardNormal.sample(&mut rng) };
    let trajectory = Trajectory::Circle { radius: 30.0, speed: 4.0 };
    let (start, flight) = monte_carlo_flight(&trajectory, &imu, &sensors, &support::prior_std(), 3600.0, &mut normal);
    let p0 = estim_core::cov_from_std::<NavState<f64>>(&support::prior_std());
    let (floor, ceiling) = Limits::px4().variances();
    let filter = Bounded::new(Eskf::new(start, p0).unwrap(), floor, ceiling).unwrap();
    let mut ins = Ins::new(filter, imu.noise, 0.0, 0.3).unwrap();
    let (mut checks, mut worst_sigmas): (usize, f64) = (0, 0.0);
    feed(&mut ins, &flight.imu, &flight, &models, GpsHandling::default(), |k, ins| {
        if k % 1000 != 999 {
            return;
        }
        checks += 1;
        let p = ins.filter().covariance();
        assert_eq!(*p, p.transpose(), "step {k}: P not exactly symmetric");
        assert!(p.cholesky().is_some(), "step {k}: P not positive definite");
        for i in 0..23 {
            let v = p[(i, i)];
            assert!(v >= floor[i] * (1.0 - 1e-12) && v <= ceiling[i] * (1.0 + 1e-12), "step {k}: variance {i} = {v:e}");
        }
        let e = flight.truth[k].ominus(ins.filter().state());
        // navigation states only: the unobserved wind has no truth to keep
        for i in 0..15 {
            worst_sigmas = worst_sigmas.max(e[i].abs() / p[(i, i)].sqrt());
        }
    })
    .unwrap();
    println!("{checks} checks over an hour; largest navigation error {worst_sigmas:.2} σ");
    assert!(checks >= 359);
    // 360 checks × 15 errors: a Gaussian's largest of 5400 is about 3.9 σ
    assert!(worst_sigmas < 6.0, "an error reached {worst_sigmas:.2} σ");
}
