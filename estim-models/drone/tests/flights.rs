//! Simulated flights through the whole INS (error-state filter, history for
//! the 110 ms late GPS, gates, output predictor) over Monte-Carlo runs: the
//! average NEES of the 23-DOF state lies in its 95 % chi-square band (the
//! closed form: N × mean NEES ~ χ²(23 N) for a consistent filter), and a
//! filter told an IMU ten times quieter than the simulated one fails it.

use estim_core::evaluate::Scorecard;
use estim_core::{Eskf, Estimator, Space};
use estim_drone::sim::{Conditions, Flight, ImuErrors, Sensors, Trajectory, fly};
use estim_drone::*;
use nalgebra::{SVector, Vector2, Vector3};
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};

const RUNS: usize = 40;
const SECONDS: f64 = 30.0;

/// The prior's standard deviations, by field: an aligned start (PX4 levels
/// from the accelerometer and takes the heading from the magnetometer on the
/// ground), about 1° of attitude and 0.01 gauss of field. (From a 3° and
/// 0.02 gauss start the EKF linearisation of the magnetometer, a product of
/// attitude and field, makes the magnetic states overconfident: their NEES
/// was about 3 times their dimension in a trial.)
fn prior_std() -> NavStateTangent {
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
fn flight(seed: u64, trajectory: &Trajectory, imu: &ImuErrors, sensors: &Sensors) -> (NavState<f64>, Flight) {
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
    let f = fly(trajectory, imu, sensors, &conditions, SECONDS, &mut normal);
    (f.start.oplus(&error), f)
}

/// The filter's sensor models, matching the simulated sensors.
struct Models {
    gps_position: GpsPosition,
    gps_velocity: GpsVelocity,
    baro: Baro,
    mag: Magnetometer,
}

fn models(s: &Sensors) -> Models {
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

/// Runs the INS over a flight, every reading fused when it arrives at the
/// time it was valid; scores every `score_every` IMU samples into `card`
/// as method `method`. Returns the INS at the end.
fn run(
    card: &mut Scorecard<NavState<f64>>,
    method: usize,
    process: Strapdown,
    start: NavState<f64>,
    f: &Flight,
    m: &Models,
) -> Ins<Eskf<NavState<f64>>> {
    let p0 = estim_core::cov_from_std::<NavState<f64>>(&prior_std());
    let mut ins = Ins::new(Eskf::new(start, p0).unwrap(), process, 0.0, 0.3).unwrap();
    let (mut g, mut b, mut mg) = (0, 0, 0);
    for (k, s) in f.imu.iter().enumerate() {
        ins.imu(&s.imu, s.dt).unwrap();
        while g < f.gps.len() && f.gps[g].arrives <= s.time + 1e-9 {
            let fix = &f.gps[g];
            ins.gps(&m.gps_position, &m.gps_velocity, fix.valid, fix.value.0, fix.value.1).unwrap();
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
        if k % 25 == 24 {
            card.estimate(method, k / 25, &f.truth[k], ins.filter().belief()).unwrap();
        }
    }
    ins
}

#[test]
fn circle_flights_are_consistent() {
    let imu = ImuErrors::mems();
    let sensors = Sensors::default();
    let m = models(&sensors);
    let trajectory = Trajectory::Circle { radius: 15.0, speed: 5.0 };
    let mut card = Scorecard::new(&["eskf", "eskf, IMU noise told 10x too small"]);
    let quiet =
        Strapdown { gyro_noise: imu.noise.gyro_noise / 10.0, accel_noise: imu.noise.accel_noise / 10.0, ..imu.noise };
    let mut rejected = 0;
    for r in 0..RUNS {
        let (start, f) = flight(7000 + r as u64, &trajectory, &imu, &sensors);
        let ins = run(&mut card, 0, imu.noise, start, &f, &m);
        rejected += Sensor::ALL.iter().map(|s| ins.counts().rejected(*s)).sum::<usize>();
        run(&mut card, 1, quiet, start, &f, &m);
    }
    println!("{}", card.table(0.95).unwrap());
    println!("rejected by the gates over all runs: {rejected}");
    let s = card.summary(0.95).unwrap();
    let every: Vec<String> = s[0].nees_by_step.iter().step_by(15).map(|v| format!("{v:.1}")).collect();
    println!("NEES every 1.5 s: {}", every.join(" "));
    let nees = s[0].nees.unwrap();
    assert!(nees.inside(), "mean NEES {:.2} outside [{:.2}, {:.2}]", nees.value, nees.low, nees.high);
    let (inside, steps) = s[0].steps_in_band;
    assert!(inside * 100 >= steps * 80, "only {inside}/{steps} steps in band");
    let over = s[1].nees.unwrap();
    assert!(over.value > over.high, "the overconfident filter passed: {:.2}", over.value);
}
