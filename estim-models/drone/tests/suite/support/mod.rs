//! What the drone's flight tests share: the prior, a flight whose truth
//! starts where the prior says, the filter's sensor models matching the
//! simulated ones, and the loop that feeds an INS as readings arrive.
#![allow(dead_code)] // each test file uses the part it needs

use estim_core::Eskf;
use estim_drone::sim::{
    Flight, GpsHandling, ImuErrors, ImuSample, SensorModels, Sensors, Trajectory, feed, monte_carlo_flight,
};
use estim_drone::*;
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};

pub use estim_drone::sim::aligned_prior as prior_std;

/// A flight and the filter's start (see `sim::monte_carlo_flight`), with its
/// own seed.
pub fn flight(
    seed: u64,
    trajectory: &Trajectory,
    imu: &ImuErrors,
    sensors: &Sensors,
    seconds: f64,
) -> (NavState<f64>, Flight) {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut normal = || -> f64 { StandardNormal.sample(&mut rng) };
    monte_carlo_flight(trajectory, imu, sensors, &prior_std(), seconds, &mut normal)
}

/// A new INS at `start` with the prior's covariance.
pub fn ins(process: Strapdown, start: NavState<f64>) -> Ins<Eskf<NavState<f64>>> {
    let p0 = estim_core::cov_from_std::<NavState<f64>>(&prior_std());
    Ins::new(Eskf::new(start, p0).unwrap(), process, 0.0, 0.3).unwrap()
}

/// Feeds `ins` a flight (see `sim::feed`), unwrapping: a simulated flight
/// is well-formed.
pub fn drive(
    ins: &mut Ins<Eskf<NavState<f64>>>,
    imu: &[ImuSample],
    f: &Flight,
    m: &SensorModels,
    gps: GpsHandling,
    each: impl FnMut(usize, &Ins<Eskf<NavState<f64>>>),
) {
    feed(ins, imu, f, m, gps, each).unwrap();
}
