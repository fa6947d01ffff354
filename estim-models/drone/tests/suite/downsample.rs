//! IMU down-sampling to a filter rate (`DownSampler`, `Ins::set_filter_period`).
//!
//! References: for coning, a closed-form attitude trajectory (the classic
//! coning motion, `q(t) = Exp(β (cos Ωt, sin Ωt, 0))`), whose samples'
//! rotations compose exactly to `q(t₀)⁻¹ q(t₁)`; for sculling, the
//! per-sample strapdown steps themselves (a second method), which the
//! combined step must reproduce; the position's difference is bounded by
//! the trapezoid rule's error `T³ |v''| / 12`. On the flights, the filter
//! at every sample is the reference, and "no change beyond noise" is a
//! paired difference within two Monte-Carlo standard errors.

use crate::support;

use estim_core::evaluate::{MonteCarlo, Scorecard};
use estim_core::space::{exp_rotation, log_rotation};
use estim_core::{Eskf, Estimator, Process, Space};
use estim_drone::sim::{Flight, GpsHandling, ImuErrors, SensorModels, Sensors, Trajectory, feed};
use estim_drone::*;
use nalgebra::{UnitQuaternion, Vector3};

/// The coning motion's attitude at `t`: the body axis sweeps a cone of
/// half-angle `β` at `Ω` rad/s.
fn coning(t: f64) -> UnitQuaternion<f64> {
    let (beta, omega) = (0.1, 2.0 * std::f64::consts::PI * 5.0);
    exp_rotation(&Vector3::new(beta * (omega * t).cos(), beta * (omega * t).sin(), 0.0))
}

#[test]
fn coning_composes_the_samples_rotations_exactly() {
    let dt = 1.0 / 400.0;
    let mut down = DownSampler::new(0.01).unwrap();
    let (mut worst, mut naive_worst) = (0.0_f64, 0.0_f64);
    let mut naive = Vector3::zeros();
    let mut start = 0.0;
    for k in 1..=400 {
        let (t0, t1) = ((k - 1) as f64 * dt, k as f64 * dt);
        // the constant-rate rotation that takes one sample to the next
        let delta_angle = log_rotation(&(coning(t0).inverse() * coning(t1)));
        naive += delta_angle;
        let sample = Imu { delta_angle, delta_velocity: Vector3::zeros() };
        if let Some((combined, step)) = down.push(&sample, dt).unwrap() {
            assert!((step - 0.01).abs() < 1e-12, "400 Hz into 10 ms: {step}");
            let truth = coning(start).inverse() * coning(t1);
            worst = worst.max(truth.angle_to(&exp_rotation(&combined.delta_angle)));
            naive_worst = naive_worst.max(truth.angle_to(&exp_rotation(&naive)));
            naive = Vector3::zeros();
            start = t1;
        }
    }
    println!("combined attitude error {worst:.2e} rad; summed delta angles {naive_worst:.2e} rad");
    assert!(worst < 1e-13, "coning: {worst:e}");
    // the correction matters here: the plain sum is off by the coning term
    assert!(naive_worst > 1e-6, "the motion has no coning to correct: {naive_worst:e}");
}

/// A rotating, accelerating sample stream: the rate and the specific force
/// both turn, so that the sculling term is not zero.
fn samples(dt: f64, n: usize) -> Vec<Imu> {
    (0..n)
        .map(|k| {
            let t = k as f64 * dt;
            let rate = Vector3::new(3.0 * (7.0 * t).sin(), 2.0, -1.5 * (5.0 * t).cos());
            let accel = Vector3::new(4.0 * (9.0 * t).cos(), 3.0 * (6.0 * t).sin(), -9.8 + (4.0 * t).sin());
            Imu::from_rates(rate, accel, dt)
        })
        .collect()
}

#[test]
fn sculling_reproduces_the_per_sample_steps() {
    let dt = 1.0 / 400.0;
    let process = Strapdown::px4();
    let x0 = NavState {
        velocity: Vector3::new(3.0, -1.0, 0.5),
        ..NavState::at_rest(UnitQuaternion::from_euler_angles(0.2, -0.1, 1.0), Vector3::new(0.2, 0.0, 0.4))
    };
    let stream = samples(dt, 4);
    let mut each = x0;
    let mut velocities = vec![each.velocity];
    for s in &stream {
        each = process.predict::<f64>(&each, s, dt);
        velocities.push(each.velocity);
    }
    let mut down = DownSampler::new(0.01).unwrap();
    let emitted: Vec<_> = stream.iter().filter_map(|s| down.push(s, dt).unwrap()).collect();
    assert_eq!(emitted.len(), 1);
    let (combined, step) = emitted[0];
    let once = process.predict::<f64>(&x0, &combined, step);
    let attitude = each.attitude.angle_to(&once.attitude);
    let velocity = (each.velocity - once.velocity).norm();
    // the plain sums, rotated at the combined interval's middle
    let plain = Imu {
        delta_angle: stream.iter().map(|s| s.delta_angle).sum(),
        delta_velocity: stream.iter().map(|s| s.delta_velocity).sum(),
    };
    let naive = process.predict::<f64>(&x0, &plain, step);
    let naive_velocity = (each.velocity - naive.velocity).norm();
    println!("attitude {attitude:.2e} rad, velocity {velocity:.2e} m/s; plain sums: velocity {naive_velocity:.2e} m/s");
    assert!(attitude < 1e-14 && velocity < 1e-13, "{attitude:e} {velocity:e}");
    assert!(naive_velocity > 1e-7, "no sculling in the stream: {naive_velocity:e}");
    // position: one trapezoid over T against four; the trapezoid rule's
    // error bound T³ max|v''| / 12, v'' from the per-sample velocities'
    // second differences
    let curvature = velocities.windows(3).map(|w| ((w[2] - 2.0 * w[1] + w[0]) / (dt * dt)).norm()).fold(0.0, f64::max);
    let bound = step.powi(3) * curvature / 12.0;
    let position = (each.position - once.position).norm();
    println!("position {position:.2e} m, trapezoid bound {bound:.2e} m");
    assert!(position <= 1.5 * bound + 1e-15, "{position:e} > {bound:e}");
}

#[test]
fn the_step_is_the_nearest_whole_number_of_samples() {
    // PX4's rule: emit once the samples span the period less half a sample
    for (rate, expected) in [(400.0, 4), (250.0, 2), (1000.0, 10), (100.0, 1), (50.0, 1), (333.0, 3)] {
        let dt = 1.0 / rate;
        let mut down = DownSampler::new(0.01).unwrap();
        let sample = Imu::from_rates(Vector3::new(0.1, 0.0, 0.0), Vector3::new(0.0, 0.0, -9.8), dt);
        let counts: Vec<usize> = (0..40)
            .scan(0, |n, _| {
                *n += 1;
                Some(down.push(&sample, dt).unwrap().map(|_| std::mem::replace(n, 0)))
            })
            .flatten()
            .collect();
        assert!(counts.iter().all(|&n| n == expected), "{rate} Hz: steps of {counts:?} samples, not {expected}");
    }
}

#[test]
fn a_period_of_zero_passes_samples_through_and_bad_input_changes_nothing() {
    let sample = Imu::from_rates(Vector3::new(0.3, -0.2, 0.1), Vector3::new(0.5, 0.0, -9.8), 0.004);
    let mut every = DownSampler::default();
    assert_eq!(every.push(&sample, 0.004).unwrap(), Some((sample, 0.004)));
    let mut down = DownSampler::new(0.01).unwrap();
    assert_eq!(down.push(&sample, 0.004).unwrap(), None);
    let before = down.clone();
    let bad = Imu { delta_angle: Vector3::new(f64::NAN, 0.0, 0.0), ..sample };
    assert!(matches!(down.push(&bad, 0.004), Err(estim_core::Error::NonFinite { .. })));
    for dt in [-0.004, f64::NAN, f64::INFINITY] {
        assert!(matches!(down.push(&sample, dt), Err(estim_core::Error::InvalidTimeStep { .. })));
    }
    assert_eq!(down, before);
    for period in [-0.01, f64::NAN, f64::INFINITY] {
        assert!(matches!(DownSampler::new(period), Err(estim_core::Error::InvalidParameter { .. })));
    }
    // a snapshot mid-period round-trips bit for bit; a damaged one is refused
    let text = serde_json::to_string(&down).unwrap();
    let back: DownSampler = serde_json::from_str(&text).unwrap();
    assert_eq!(back, down);
    assert_eq!(serde_json::to_string(&back).unwrap(), text);
    let mut value: serde_json::Value = serde_json::from_str(&text).unwrap();
    value["rotation"] = serde_json::json!([0.5, 0.0, 0.0, 0.5]);
    assert!(serde_json::from_value::<DownSampler>(value.clone()).is_err(), "a rotation off the unit sphere");
    value["rotation"] = serde_json::json!([0.0, 0.0, 0.0, 1.0]);
    value["samples"] = serde_json::json!(0);
    assert!(serde_json::from_value::<DownSampler>(value).is_err(), "a sum with no samples");
}

const RUNS: usize = 40;

/// The INS over a flight at every sample (method 0) and at a 10 ms filter
/// period (method 1), through a history, scored at each 0.2 s (a whole
/// number of filter steps at 400 Hz and at 250 Hz). Returns each method's
/// RMS position and attitude errors over the scored instants.
fn score(
    card: &mut Scorecard<NavState<f64>>,
    start: NavState<f64>,
    f: &Flight,
    m: &SensorModels,
    rate: f64,
) -> [[f64; 2]; 2] {
    let every = (0.2 * rate).round() as usize;
    let mut rms = [[0.0; 2]; 2];
    for (method, period) in [(0, 0.0), (1, 0.01)] {
        let mut ins = support::ins(ImuErrors::mems().noise, start);
        ins.set_filter_period(period).unwrap();
        let (mut sums, mut n) = ([0.0; 2], 0);
        support::drive(&mut ins, &f.imu, f, m, GpsHandling::default(), |k, ins| {
            if k % every == every - 1 {
                assert!((ins.filter_time() - f.imu[k].time).abs() < 1e-9, "the filter is not at the sample");
                card.estimate(method, k / every, &f.truth[k], ins.filter().belief()).unwrap();
                let e = f.truth[k].ominus(ins.filter().state());
                sums[0] += NavState::<f64>::POSITION.map(|i| e[i] * e[i]).sum::<f64>();
                sums[1] += NavState::<f64>::ATTITUDE.map(|i| e[i] * e[i]).sum::<f64>();
                n += 1;
            }
        });
        assert_eq!(ins.counts().failed, [0; 8]);
        rms[method] = sums.map(|s| (s / n as f64).sqrt());
    }
    rms
}

/// Over Monte-Carlo flights at 400 Hz, the filter at a 10 ms period is as
/// consistent (mean NEES in the 95 % chi-square band) and as accurate as
/// the filter at every sample: its position and attitude RMS differ from
/// the per-sample filter's by less than two standard errors of the paired
/// differences across runs (or 1 %), and by less than 5 %.
#[test]
fn a_filter_period_changes_neither_accuracy_nor_consistency() {
    let imu = ImuErrors::mems();
    let sensors = Sensors { imu_rate: 400.0, ..Sensors::default() };
    let m = sensors.models();
    let trajectory = Trajectory::aggressive();
    let per_run = std::sync::Mutex::new(vec![[[0.0; 2]; 2]; RUNS]);
    let card = MonteCarlo::new(RUNS, 0)
        .progress(false)
        .run(&["every sample", "10 ms filter period"], |r, _, card| {
            let (start, f) = support::flight(11_000 + r as u64, &trajectory, &imu, &sensors, 20.0);
            let rms = score(card, start, &f, &m, sensors.imu_rate);
            per_run.lock().unwrap()[r] = rms;
            Ok::<(), ()>(())
        })
        .unwrap();
    println!("{}", card.table(0.95).unwrap());
    let s = card.summary(0.95).unwrap();
    for summary in &s {
        let nees = summary.nees.unwrap();
        assert!(
            nees.inside(),
            "{}: mean NEES {:.2} outside [{:.2}, {:.2}]",
            summary.name,
            nees.value,
            nees.low,
            nees.high
        );
    }
    let per_run = per_run.into_inner().unwrap();
    for (q, what) in ["position", "attitude"].into_iter().enumerate() {
        let d: Vec<f64> = per_run.iter().map(|r| r[1][q] - r[0][q]).collect();
        let mean = d.iter().sum::<f64>() / RUNS as f64;
        let sd = (d.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (RUNS - 1) as f64).sqrt();
        let se = sd / (RUNS as f64).sqrt();
        let base = per_run.iter().map(|r| r[0][q]).sum::<f64>() / RUNS as f64;
        println!("{what}: RMS {base:.4} every sample, difference {mean:+.2e} ± {se:.2e} (standard error)");
        assert!(mean.abs() < 2.0 * se || mean.abs() < 0.01 * base, "{what}: {mean:e} against {se:e}");
        assert!(mean.abs() < 0.05 * base, "{what}: RMS changed by {:.1} %", 100.0 * mean / base);
    }
}

/// At PX4's delayed horizon, readings newer than the filter's last step
/// wait for the next one: every reading is fused or rejected, none fails,
/// and the counts and the output at the end match the filter run at every
/// sample closely (the same readings, fused up to a period apart).
#[test]
fn at_a_horizon_readings_ahead_of_the_filter_wait_for_its_next_step() {
    let imu = ImuErrors::mems();
    let sensors = Sensors { imu_rate: 400.0, ..Sensors::default() };
    let m = sensors.models();
    let (start, f) = support::flight(4242, &Trajectory::aggressive(), &imu, &sensors, 30.0);
    let p0 = estim_core::cov_from_std::<NavState<f64>>(&support::prior_std());
    let mut runs = Vec::new();
    for period in [0.0, 0.01] {
        let mut ins = Ins::delayed(Eskf::new(start, p0).unwrap(), imu.noise, 0.0, 0.12).unwrap();
        ins.set_filter_period(period).unwrap();
        let mut output_moves = 0;
        let mut last = *ins.output();
        feed(&mut ins, &f.imu, &f, &m, GpsHandling::default(), |_, ins| {
            output_moves += usize::from(ins.output().position != last.position);
            last = *ins.output();
        })
        .unwrap();
        // the output predictor runs at the IMU rate either way
        assert_eq!(output_moves, f.imu.len());
        assert_eq!(ins.counts().failed, [0; 8]);
        let error = (ins.output().position - f.truth.last().unwrap().position).norm();
        runs.push((*ins.counts(), error));
    }
    let (every, down) = (runs[0], runs[1]);
    println!("fused {:?} / {:?}; final output error {:.3} / {:.3} m", every.0.fused, down.0.fused, every.1, down.1);
    for s in Sensor::ALL {
        let (a, b) = (every.0.fused(s) + every.0.rejected(s), down.0.fused(s) + down.0.rejected(s));
        // the readings of the last lag + period are still queued
        assert!(a.abs_diff(b) <= 2, "{s:?}: {a} against {b} readings taken");
    }
    assert!(down.1 < 2.0 * every.1 + 0.5, "{} m against {} m", down.1, every.1);
}

/// Through a history, a reading newer than the filter's last step brings
/// the filter to it first; a reading that fails leaves the INS exactly as
/// it was (its snapshot unchanged), and so does a bad sample.
#[test]
fn through_a_history_a_reading_ahead_brings_the_filter_to_it() {
    let x0 = NavState::at_rest(UnitQuaternion::identity(), Vector3::new(0.2, 0.0, 0.4));
    let p0 = estim_core::cov_from_std::<NavState<f64>>(&support::prior_std());
    let mut ins = Ins::new(Eskf::new(x0, p0).unwrap(), Strapdown::px4(), 0.0, 0.3).unwrap();
    ins.set_filter_period(0.01).unwrap();
    let still = Imu::from_rates(Vector3::zeros(), Vector3::new(0.0, 0.0, -9.80665), 0.0025);
    for _ in 0..6 {
        ins.imu(&still, 0.0025).unwrap();
    }
    assert!((ins.now() - 0.015).abs() < 1e-12 && (ins.filter_time() - 0.01).abs() < 1e-12);
    let before = serde_json::to_string(&ins).unwrap();
    assert!(ins.baro(&Baro::px4(), 0.015, f64::NAN).is_err());
    assert!(ins.baro(&Baro::px4(), 0.02, 0.0).is_err(), "a reading from the future");
    assert!(ins.imu(&Imu { delta_angle: Vector3::new(0.0, f64::INFINITY, 0.0), ..still }, 0.0025).is_err());
    assert!(ins.imu(&still, -1.0).is_err());
    assert_eq!(serde_json::to_string(&ins).unwrap(), before, "a failed call changed the INS");
    let report = ins.baro(&Baro::px4(), 0.015, 0.0).unwrap();
    assert!(report.accepted);
    assert!((ins.filter_time() - 0.015).abs() < 1e-12, "the filter was not brought to the reading");
    // a snapshot taken mid-period resumes to the same numbers
    for _ in 0..3 {
        ins.imu(&still, 0.0025).unwrap();
    }
    let text = serde_json::to_string(&ins).unwrap();
    let mut back: Ins<Eskf<NavState<f64>>> = serde_json::from_str(&text).unwrap();
    for _ in 0..5 {
        ins.imu(&still, 0.0025).unwrap();
        back.imu(&still, 0.0025).unwrap();
    }
    assert_eq!(serde_json::to_string(&back).unwrap(), serde_json::to_string(&ins).unwrap());
    assert!(ins.set_filter_period(0.3).is_err(), "a period not shorter than the window");
    assert!(ins.set_filter_period(f64::NAN).is_err());
    assert!((ins.filter_period() - 0.01).abs() < 1e-15);
}
