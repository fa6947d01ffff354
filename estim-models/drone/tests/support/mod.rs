//! What the drone's flight tests share: the prior, a flight whose truth
//! starts where the prior says, the filter's sensor models matching the
//! simulated ones, and the loop that feeds an INS as readings arrive.
#![allow(dead_code)] // each test file uses the part it needs

use estim_core::{Eskf, Space};
use estim_drone::sim::{Conditions, Flight, ImuErrors, ImuSample, Sensors, Trajectory, fly};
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

/// The filter's sensor models, matching the simulated sensors.
pub struct Models {
    pub gps_position: GpsPosition,
    pub gps_velocity: GpsVelocity,
    pub baro: Baro,
    pub mag: Magnetometer,
}

pub fn models(s: &Sensors) -> Models {
    Models {
        gps_position: GpsPosition {
            horizontal_std: s.gps_position_std.0,
            vertical_std: s.gps_position_std.1,
            ..GpsPosition::px4()
        },
        gps_velocity: GpsVelocity {
            horizontal_std: s.gps_velocity_std.0,
            vertical_std: s.gps_velocity_std.1,
            ..GpsVelocity::px4()
        },
        baro: Baro { std: s.baro.2, ..Baro::px4() },
        mag: Magnetometer { std: s.mag.2, ..Magnetometer::px4() },
    }
}

/// How the loop treats GPS fixes.
#[derive(Clone, Copy, Default)]
pub struct GpsHandling {
    /// Fuse each fix as if valid when it arrives (what a filter without a
    /// history has to do).
    pub on_arrival: bool,
    /// Add this offset (NED m) to the fixes valid in `[from, to)` s: a glitch.
    pub glitch: Option<(f64, f64, Vector3<f64>)>,
}

/// A new INS at `start` with the prior's covariance.
pub fn ins(process: Strapdown, start: NavState<f64>) -> Ins<Eskf<NavState<f64>>> {
    let p0 = estim_core::cov_from_std::<NavState<f64>>(&prior_std());
    Ins::new(Eskf::new(start, p0).unwrap(), process, 0.0, 0.3).unwrap()
}

/// Feeds `ins` the IMU samples `imu` and the flight's aiding readings as
/// they arrive; calls `each` after every IMU sample.
pub fn drive(
    ins: &mut Ins<Eskf<NavState<f64>>>,
    imu: &[ImuSample],
    f: &Flight,
    m: &Models,
    gps: GpsHandling,
    mut each: impl FnMut(usize, &Ins<Eskf<NavState<f64>>>),
) {
    let (mut g, mut b, mut mg) = (0, 0, 0);
    for (k, s) in imu.iter().enumerate() {
        ins.imu(&s.imu, s.dt).unwrap();
        while g < f.gps.len() && f.gps[g].arrives <= s.time + 1e-9 {
            let fix = &f.gps[g];
            let offset = match gps.glitch {
                Some((from, to, d)) if fix.valid >= from && fix.valid < to => d,
                _ => Vector3::zeros(),
            };
            let at = if gps.on_arrival { ins.now() } else { fix.valid };
            ins.gps(&m.gps_position, &m.gps_velocity, at, fix.value.0 + offset, fix.value.1).unwrap();
            g += 1;
        }
        while b < f.baro.len() && f.baro[b].arrives <= s.time + 1e-9 {
            ins.baro(&m.baro, f.baro[b].valid, f.baro[b].value).unwrap();
            b += 1;
        }
        while mg < f.mag.len() && f.mag[mg].arrives <= s.time + 1e-9 {
            ins.mag(&m.mag, f.mag[mg].valid, f.mag[mg].value).unwrap();
            mg += 1;
        }
        each(k, ins);
    }
}
