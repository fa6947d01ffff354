//! What goes wrong in flight, simulated: a GPS fix 110 ms late, a GPS
//! glitch, a failing IMU among three. The expected outcomes are the issue's
//! requirements and physical bounds, stated in each test.

use crate::support;

use estim_core::{Estimator, Space};
use estim_drone::sim::GpsHandling;
use estim_drone::sim::{Fault, ImuErrors, Sensors, Trajectory, another_imu};
use estim_drone::*;
use nalgebra::Vector3;
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};
use support::{drive, flight};

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|e| e * e).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

/// On the aggressive figure-eight (16 m/s, 8 m/s²), fusing the 110 ms late
/// GPS at the time it was valid against fusing it as if valid on arrival:
/// in 110 ms at 16 m/s the vehicle moves 1.8 m, so on-arrival fusion pulls
/// the estimate back by up to that much. The issue expects at least 2x.
#[test]
fn delayed_gps_fused_at_its_time_is_twice_as_good() {
    let imu = ImuErrors::mems();
    let sensors = Sensors::default();
    let m = sensors.models();
    let (mut at_time, mut on_arrival) = (Vec::new(), Vec::new());
    for run in 0..4 {
        let (start, f) = flight(300 + run, &Trajectory::aggressive(), &imu, &sensors, 30.0);
        for (errors, handling) in [
            (&mut at_time, GpsHandling::default()),
            (&mut on_arrival, GpsHandling { on_arrival: true, ..Default::default() }),
        ] {
            let mut ins = support::ins(imu.noise, start);
            drive(&mut ins, &f.imu, &f, &m, handling, |k, ins| {
                // after the first 5 s of convergence
                if k >= 1250 && k % 25 == 0 {
                    errors.push((ins.filter().state().position - f.truth[k].position).norm());
                }
            });
        }
    }
    let (good, bad) = (rms(&at_time), rms(&on_arrival));
    println!("position RMSE: fused at valid time {good:.3} m, on arrival {bad:.3} m ({:.1}x)", bad / good);
    assert!(bad >= 2.0 * good, "at valid time {good:.3} m, on arrival {bad:.3} m");
}

/// A 50 m GPS jump lasting 2 s: the 5 σ gate rejects every glitched fix and
/// the estimate stays where the IMU and the good data put it (in 2 s of
/// IMU-only flight with a converged filter it drifts centimetres, so 1 m is
/// generous); the counts say what happened.
#[test]
fn a_gps_glitch_is_rejected_without_disturbing_the_estimate() {
    let imu = ImuErrors::mems();
    let sensors = Sensors::default();
    let m = sensors.models();
    let (start, f) = flight(41, &Trajectory::Circle { radius: 15.0, speed: 5.0 }, &imu, &sensors, 30.0);
    let glitch = GpsHandling { glitch: Some((15.0, 17.0, Vector3::new(50.0, 0.0, 0.0))), ..Default::default() };
    let mut worst_during: f64 = 0.0;
    let mut ins = support::ins(imu.noise, start);
    drive(&mut ins, &f.imu, &f, &m, glitch, |k, ins| {
        let t = f.imu[k].time;
        if (14.0..20.0).contains(&t) {
            worst_during = worst_during.max((ins.output().position - f.truth[k].position).norm());
        }
    });
    let c = ins.counts();
    println!(
        "GPS position fused {}, rejected {}; worst output position error 14-20 s: {worst_during:.3} m",
        c.fused(Sensor::GpsPosition),
        c.rejected(Sensor::GpsPosition)
    );
    // 2 s at 10 Hz: 20 glitched fixes, all rejected
    assert!(c.rejected(Sensor::GpsPosition) >= 20, "rejected only {}", c.rejected(Sensor::GpsPosition));
    assert!(worst_during < 1.0, "the glitch moved the estimate by {worst_during:.2} m");
}

/// Three IMUs on one vehicle; at 15 s the primary's gyro bias steps by
/// 5 °/s about body z. The lanes switch away from it once (no chatter
/// before or after) and the output's attitude error stays bounded: the
/// faulty lane drifts at up to 5 °/s until its innovations give it away (a
/// yaw drift the magnetometer partly blames on the field, so its scores rise
/// by about half, not by multiples), so the bound is what a few seconds of
/// that drift allow, 6°, and once switched the output is back with the
/// healthy lanes (within 3°; the healthy lanes themselves are 1-2° off in
/// yaw, slowly converging from an aligned start).
#[test]
fn a_failing_imu_is_switched_out() {
    failing_imu(support::ins);
}

/// The same at PX4's delayed horizon (`Ins::delayed`, 120 ms): the lanes
/// are scored when their filters reach each reading, and the same bounds
/// hold.
#[test]
fn a_failing_imu_is_switched_out_at_the_delayed_horizon() {
    failing_imu(|imu, start| {
        let p0 = estim_core::cov_from_std::<NavState<f64>>(&support::prior_std());
        Ins::delayed(estim_core::Eskf::new(start, p0).unwrap(), imu, 0.0, 0.12).unwrap()
    });
}

fn failing_imu<E: Fusion<estim_core::Eskf<NavState<f64>>>>(
    new_ins: impl Fn(Strapdown, NavState<f64>) -> Ins<estim_core::Eskf<NavState<f64>>, E>,
) {
    let imu = ImuErrors::mems();
    let sensors = Sensors::default();
    let m = sensors.models();
    let (start, f) = flight(77, &Trajectory::Circle { radius: 15.0, speed: 5.0 }, &imu, &sensors, 40.0);
    let mut rng = StdRng::seed_from_u64(78);
    let mut normal = || -> f64 { StandardNormal.sample(&mut rng) };
    let fault = Fault { time: 15.0, gyro_step: Vector3::new(0.0, 0.0, 5f64.to_radians()) };
    let truth_bias = (f.start.gyro_bias, f.start.accel_bias);
    let imus: Vec<_> =
        (0..3).map(|i| another_imu(&f, &imu, truth_bias, (i == 0).then_some(fault), &mut normal).0).collect();
    let lanes: Vec<_> = (0..3).map(|_| new_ins(imu.noise, start)).collect();
    let mut lanes = Lanes::new(lanes, LaneConfig::default()).unwrap();
    let (mut g, mut b, mut mg) = (0, 0, 0);
    let (mut worst, mut late): (f64, f64) = (0.0, 0.0);
    for k in 0..f.imu.len() {
        let samples: Vec<Imu> = imus.iter().map(|s| s[k].imu).collect();
        lanes.imu(&samples, f.imu[k].dt).unwrap();
        let t = f.imu[k].time;
        while g < f.gps.len() && f.gps[g].arrives <= t + 1e-9 {
            let (fix, valid) = (f.gps[g].value, f.gps[g].valid);
            lanes.fuse(valid, Fix::GpsPosition(m.gps_position, fix.0)).unwrap();
            lanes.fuse(valid, Fix::GpsVelocity(m.gps_velocity, fix.1)).unwrap();
            g += 1;
        }
        while b < f.baro.len() && f.baro[b].arrives <= t + 1e-9 {
            lanes.fuse(f.baro[b].valid, Fix::Baro(m.baro, f.baro[b].value)).unwrap();
            b += 1;
        }
        while mg < f.mag.len() && f.mag[mg].arrives <= t + 1e-9 {
            lanes.fuse(f.mag[mg].valid, Fix::Mag(m.mag, f.mag[mg].value)).unwrap();
            mg += 1;
        }
        if t > 5.0 {
            let e = f.truth[k].attitude.ominus(&lanes.output().attitude).norm().to_degrees();
            worst = worst.max(e);
            if t > 30.0 {
                late = late.max(e);
            }
        }
    }
    let switches = lanes.switches();
    println!("switches: {switches:?}");
    println!(
        "scores at the end: {:?}; output attitude error after 5 s: worst {worst:.2}°, after 30 s {late:.2}°",
        lanes.scores()
    );
    assert_eq!(switches.len(), 1, "expected one switch, got {switches:?}");
    let s = switches[0];
    assert_eq!(s.from, 0);
    assert!(s.time > 15.0 && s.time < 19.0, "switched at {:.2} s", s.time);
    assert!(worst < 6.0, "attitude error reached {worst:.2}°");
    assert!(late < 3.0, "attitude error after 30 s reached {late:.2}°");
    println!("reset deltas at the switch: {:?}", NavState::<f64>::name(&s.delta));
}

/// Fusing each reading when it arrives with the sensors' delays configured
/// (`Ins::arrived`) is fusing it at the time it was valid: every reading
/// lands on the same IMU epoch either way. Only the order of readings that
/// share an epoch can differ (the arrival-based times are off by the part of
/// an IMU interval the arrival waited), and EKF updates commute only to
/// first order, so the two runs agree to 1e-3 (m, m/s, rad) where fusing on
/// arrival without the delays is off by metres (see the test above). A delay
/// the window cannot hold is refused.
#[test]
fn configured_delays_fuse_at_the_valid_time() {
    let imu = ImuErrors::mems();
    let sensors = Sensors::default();
    let m = sensors.models();
    let (start, f) = flight(55, &Trajectory::aggressive(), &imu, &sensors, 10.0);
    let mut reference = support::ins(imu.noise, start);
    drive(&mut reference, &f.imu, &f, &m, GpsHandling::default(), |_, _| {});
    let mut ins = support::ins(imu.noise, start);
    let delays = Delays { gps: sensors.gps_delay, baro: sensors.baro.1, mag: sensors.mag.1, ..Delays::default() };
    ins.set_delays(delays).unwrap();
    let (mut g, mut b, mut mg) = (0, 0, 0);
    for s in &f.imu {
        ins.imu(&s.imu, s.dt).unwrap();
        while g < f.gps.len() && f.gps[g].arrives <= s.time + 1e-9 {
            ins.arrived(Fix::GpsPosition(m.gps_position, f.gps[g].value.0)).unwrap();
            ins.arrived(Fix::GpsVelocity(m.gps_velocity, f.gps[g].value.1)).unwrap();
            g += 1;
        }
        while b < f.baro.len() && f.baro[b].arrives <= s.time + 1e-9 {
            ins.arrived(Fix::Baro(m.baro, f.baro[b].value)).unwrap();
            b += 1;
        }
        while mg < f.mag.len() && f.mag[mg].arrives <= s.time + 1e-9 {
            ins.arrived(Fix::Mag(m.mag, f.mag[mg].value)).unwrap();
            mg += 1;
        }
    }
    let gap = reference.filter().state().ominus(ins.filter().state()).amax();
    assert!(gap < 1e-3, "fused on arrival with delays differs by {gap:e}");
    let too_long = Delays { gps: 1.0, ..Delays::default() };
    assert!(matches!(ins.set_delays(too_long), Err(estim_core::Error::InvalidParameter { .. })));
}

/// Lanes restored from a snapshot go on exactly as the original, and a
/// snapshot that breaks their invariants (a primary that is not a lane,
/// scores for the wrong number of lanes, lanes at different times) is
/// refused with an error instead of a panic later.
#[test]
fn lane_snapshots_are_checked() {
    let imu = ImuErrors::mems();
    let sensors = Sensors::default();
    let m = sensors.models();
    let (start, f) = flight(9, &Trajectory::Hover, &imu, &sensors, 2.0);
    let mut lanes = Lanes::new(vec![support::ins(imu.noise, start); 2], LaneConfig::default()).unwrap();
    let step = |lanes: &mut Lanes<estim_core::Eskf<NavState<f64>>>, k: usize| {
        lanes.imu(&[f.imu[k].imu, f.imu[k].imu], f.imu[k].dt).unwrap();
        if k.is_multiple_of(10) {
            lanes.fuse(f.imu[k].time, Fix::Baro(m.baro, -f.truth[k].position.z)).unwrap();
        }
    };
    for k in 0..200 {
        step(&mut lanes, k);
    }
    let json = serde_json::to_string(&lanes).unwrap();
    let mut restored: Lanes<estim_core::Eskf<NavState<f64>>> = serde_json::from_str(&json).unwrap();
    for k in 200..400 {
        step(&mut lanes, k);
        step(&mut restored, k);
    }
    assert_eq!(serde_json::to_string(&lanes).unwrap(), serde_json::to_string(&restored).unwrap());

    let mut value: serde_json::Value = serde_json::from_str(&json).unwrap();
    value["primary"] = 7.into();
    assert!(serde_json::from_value::<Lanes<estim_core::Eskf<NavState<f64>>>>(value).is_err());
    let mut value: serde_json::Value = serde_json::from_str(&json).unwrap();
    value["scores"] = serde_json::json!([0.1]);
    assert!(serde_json::from_value::<Lanes<estim_core::Eskf<NavState<f64>>>>(value).is_err());
    // scores are running averages of test ratios: a negative or a
    // non-finite one (JSON writes NaN and infinities as null) is refused
    for bad in [serde_json::json!([-0.5, 0.1]), serde_json::json!([null, 0.1])] {
        let mut value: serde_json::Value = serde_json::from_str(&json).unwrap();
        value["scores"] = bad.clone();
        assert!(serde_json::from_value::<Lanes<estim_core::Eskf<NavState<f64>>>>(value).is_err(), "{bad}");
    }
    let mut later = lanes.lanes()[1].clone();
    later.imu(&f.imu[0].imu, f.imu[0].dt).unwrap();
    let mut value: serde_json::Value = serde_json::from_str(&json).unwrap();
    value["lanes"][1] = serde_json::to_value(&later).unwrap();
    assert!(serde_json::from_value::<Lanes<estim_core::Eskf<NavState<f64>>>>(value).is_err());
}
