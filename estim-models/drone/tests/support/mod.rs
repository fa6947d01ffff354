//! What the drone's flight tests share: the prior, a flight whose truth
//! starts where the prior says, the filter's sensor models matching the
//! simulated ones, and the loop that feeds an INS as readings arrive.
#![allow(dead_code)] // each test file uses the part it needs

use estim_core::{Eskf, Space};
use estim_drone::sim::{
    Conditions, Flight, GpsHandling, ImuErrors, ImuSample, SensorModels, Sensors, Trajectory, feed, fly,
};
use estim_drone::*;
use nalgebra::{SVector, Vector2, Vector3};
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};

/// The prior's standard deviations, by field: an aligned start (PX4 levels
/// from the accelerometer and takes the heading from the magnetometer on the
/// ground), about 1° of attitude and 0.01 gauss of field. (From a 3° and
/// 0.02 gauss start the EKF linearisation of the magnetometer, a product of
/// attitude and field, makes the magnetic states overconfident: their NEES
/// was about 3 times their dimension in a trial.)
pub fn prior_std() -> NavStateTangent {
    let v3 = |s: f64| Vector3::new(s, s, s);
    NavStateTangent {
        attitude: v3(0.02),
        velocity: v3(0.5),
        position: v3(1.0),
        gyro_bias: v3(0.01),
        accel_bias: v3(0.1),
        mag_earth: v3(0.01),
        mag_bias: v3(0.01),
        wind: Vector2::new(1.0, 1.0),
    }
}

/// A flight, and the filter's start: the truth's start moved by a draw
/// from the prior, so that the initial error is distributed as the filter
/// believes. The slow states' truth (biases, field, wind) is the calm
/// nominal moved by another draw, so the filter's nominal values are off
/// by exactly what its prior says.
pub fn flight(
    seed: u64,
    trajectory: &Trajectory,
    imu: &ImuErrors,
    sensors: &Sensors,
    seconds: f64,
) -> (NavState<f64>, Flight) {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut normal = || -> f64 { StandardNormal.sample(&mut rng) };
    let sigma = NavState::<f64>::unname(&prior_std());
    let mut draw = || SVector::<f64, 23>::from_fn(|i, _| sigma[i] * normal());
    let nominal = NavState::at_rest(trajectory.attitude(0.0), Conditions::calm().mag_earth);
    let slow = nominal.oplus(&draw());
    let conditions = Conditions {
        mag_earth: slow.mag_earth,
        mag_bias: slow.mag_bias,
        wind: slow.wind,
        gyro_bias: slow.gyro_bias,
        accel_bias: slow.accel_bias,
    };
    let error = draw();
    let mut normal = || -> f64 { StandardNormal.sample(&mut rng) };
    let f = fly(trajectory, imu, sensors, &conditions, seconds, &mut normal);
    (f.start.oplus(&error), f)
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
