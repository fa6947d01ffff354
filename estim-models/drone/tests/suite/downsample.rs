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
    value["samples"][0][0]["delta_angle"] = serde_json::json!([1e9, 0.0, 0.0]);
    assert!(serde_json::from_value::<DownSampler>(value.clone()).is_err(), "a sample beyond an IMU's range");
    value["samples"][0][0]["delta_angle"] = serde_json::json!([0.0, 0.0, 0.0]);
    value["samples"][0][1] = serde_json::json!(-1.0);
    assert!(serde_json::from_value::<DownSampler>(value).is_err(), "a negative interval");
}

const RUNS: usize = 40;

/// Prints the card and checks every method's mean NEES lies in its 95 %
/// chi-square band (the closed form: N × mean NEES ~ χ²(23 N)).
fn consistent(card: &Scorecard<NavState<f64>>) {
    println!("{}", card.table(0.95).unwrap());
    for summary in card.summary(0.95).unwrap() {
        let nees = summary.nees.unwrap();
        let (name, v, low, high) = (&summary.name, nees.value, nees.low, nees.high);
        assert!(nees.inside(), "{name}: mean NEES {v:.2} outside [{low:.2}, {high:.2}]");
    }
}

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
    consistent(&card);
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
/// split the samples not yet predicted at their time: every reading is
/// fused or rejected, none fails, and the counts and the output at the end
/// match the filter run at every sample closely.
#[test]
fn at_a_horizon_readings_between_the_filter_steps_split_them() {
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

/// With biases, the combined step removes `b T` in the interval's middle
/// frame where the samples' own steps remove `b dt` each in its own: the
/// two differ by about half the interval's rotation relative to `b T`
/// (the first-order term of rotating a constant vector through the
/// interval). On a 31.5 rad/s spin with a 0.1 s period the rotation would
/// pass π within one step; the down-sampler emits once the samples have
/// turned by `MAX_ANGLE`, so every step stays within that bound.
#[test]
fn fast_turns_end_a_step_early_so_the_bias_stays_right() {
    let dt = 1.0 / 400.0;
    let process = Strapdown::px4();
    let x0 = NavState {
        gyro_bias: Vector3::new(0.02, 0.0, 0.0),
        accel_bias: Vector3::new(0.3, 0.0, 0.0),
        ..NavState::at_rest(UnitQuaternion::identity(), Vector3::new(0.2, 0.0, 0.4))
    };
    let sample = Imu::from_rates(Vector3::new(0.0, 0.0, 31.5), Vector3::new(0.5, 0.0, -9.8), dt);
    let mut down = DownSampler::new(0.1).unwrap();
    let (mut each, mut start, mut steps) = (x0, x0, 0);
    let sample_angle = sample.delta_angle.norm();
    for _ in 0..400 {
        each = process.predict::<f64>(&each, &sample, dt);
        let Some((combined, step)) = down.push(&sample, dt).unwrap() else { continue };
        steps += 1;
        let once = process.predict::<f64>(&start, &combined, step);
        let turn = combined.delta_angle.norm();
        assert!(turn <= estim_drone::downsample::MAX_ANGLE + sample_angle + 1e-12, "a step turned {turn} rad");
        // the first-order bound, half the step's rotation times b T, with
        // a margin of 1.5
        let bound = |b: f64| 1.5 * 0.5 * turn * b * step + 1e-12;
        let (attitude, velocity) = (each.attitude.angle_to(&once.attitude), (each.velocity - once.velocity).norm());
        assert!(attitude <= bound(0.02), "step {steps}: attitude {attitude:e} > {:e}", bound(0.02));
        assert!(velocity <= bound(0.3), "step {steps}: velocity {velocity:e} > {:e}", bound(0.3));
        start = each;
    }
    // 31.5 rad/s turns 0.079 rad a sample: two samples a step, not 40
    assert_eq!(steps, 200);
}

/// A sample beyond any IMU's range is refused at once when it would be
/// combined with others (taken into the sum, it made every later step
/// fail); the INS goes on with the next good sample.
#[test]
fn an_absurd_sample_is_refused_before_it_poisons_the_sum() {
    let x0 = NavState::at_rest(UnitQuaternion::identity(), Vector3::new(0.2, 0.0, 0.4));
    let p0 = estim_core::cov_from_std::<NavState<f64>>(&support::prior_std());
    let mut ins = Ins::new(Eskf::new(x0, p0).unwrap(), Strapdown::px4(), 0.0, 0.3).unwrap();
    ins.set_filter_period(0.01).unwrap();
    let still = Imu::from_rates(Vector3::zeros(), Vector3::new(0.0, 0.0, -9.80665), 0.0025);
    ins.imu(&still, 0.0025).unwrap();
    let before = serde_json::to_string(&ins).unwrap();
    let absurd = Imu { delta_velocity: Vector3::new(1e160, 0.0, 0.0), ..still };
    assert!(matches!(ins.imu(&absurd, 0.0025), Err(estim_core::Error::InvalidParameter { .. })));
    assert_eq!(serde_json::to_string(&ins).unwrap(), before);
    for _ in 0..20 {
        ins.imu(&still, 0.0025).unwrap();
    }
    assert!(ins.output().position.norm() < 1e-3);
}

/// At Unix-epoch times (1.7e9 s, where an `f64` resolves 2.4e-7 s) a
/// reading at the present is taken on every sample, down-sampled or not.
#[test]
fn readings_at_the_present_are_taken_at_epoch_times() {
    let start = 1.7e9;
    let x0 = NavState::at_rest(UnitQuaternion::identity(), Vector3::new(0.2, 0.0, 0.4));
    let p0 = estim_core::cov_from_std::<NavState<f64>>(&support::prior_std());
    let still = Imu::from_rates(Vector3::zeros(), Vector3::new(0.0, 0.0, -9.80665), 0.0025);
    for period in [0.0, 0.01] {
        let mut ins = Ins::delayed(Eskf::new(x0, p0).unwrap(), Strapdown::px4(), start, 0.12).unwrap();
        ins.set_filter_period(period).unwrap();
        for k in 1..=400 {
            ins.imu(&still, 0.0025).unwrap();
            ins.baro(&Baro::px4(), start + k as f64 * 0.0025, 0.0).unwrap_or_else(|e| panic!("{period}, {k}: {e}"));
        }
        assert_eq!(ins.counts().failed, [0; 8]);
        assert!(ins.counts().fused(Sensor::Baro) > 300);
    }
}

/// Lanes step their filters together: lanes at different periods, or at
/// one period but different points of it, are refused.
#[test]
fn lanes_must_share_the_filter_period_and_its_phase() {
    let x0 = NavState::at_rest(UnitQuaternion::identity(), Vector3::new(0.2, 0.0, 0.4));
    let p0 = estim_core::cov_from_std::<NavState<f64>>(&support::prior_std());
    let lane = |period: f64, samples: usize| {
        let mut ins = Ins::delayed(Eskf::new(x0, p0).unwrap(), Strapdown::px4(), 0.0, 0.12).unwrap();
        ins.set_filter_period(period).unwrap();
        let still = Imu::from_rates(Vector3::zeros(), Vector3::new(0.0, 0.0, -9.80665), 0.0025);
        for _ in 0..samples {
            ins.imu(&still, 0.0025).unwrap();
        }
        ins
    };
    assert!(Lanes::new(vec![lane(0.01, 6), lane(0.01, 6)], LaneConfig::default()).is_ok());
    assert!(Lanes::new(vec![lane(0.01, 6), lane(0.0, 6)], LaneConfig::default()).is_err());
    let mut late = lane(0.0, 1);
    late.set_filter_period(0.01).unwrap();
    for _ in 0..5 {
        late.imu(&Imu::from_rates(Vector3::zeros(), Vector3::new(0.0, 0.0, -9.80665), 0.0025), 0.0025).unwrap();
    }
    assert!((late.now() - 0.015).abs() < 1e-12);
    assert!(Lanes::new(vec![lane(0.01, 6), late], LaneConfig::default()).is_err(), "out of phase");
}

/// A snapshot edited by hand: a period the engine cannot take, a pending
/// sample that is not finite or beyond an IMU's range are refused; pending
/// samples that span more than the period (a period shortened while they
/// were pending) are taken, and the next sample completes the step.
#[test]
fn edited_snapshots_are_checked() {
    let x0 = NavState::at_rest(UnitQuaternion::identity(), Vector3::new(0.2, 0.0, 0.4));
    let p0 = estim_core::cov_from_std::<NavState<f64>>(&support::prior_std());
    let still = Imu::from_rates(Vector3::zeros(), Vector3::new(0.0, 0.0, -9.80665), 0.0025);
    let mut horizon = Ins::delayed(Eskf::new(x0, p0).unwrap(), Strapdown::px4(), 0.0, 0.12).unwrap();
    horizon.set_filter_period(0.01).unwrap();
    for _ in 0..6 {
        horizon.imu(&still, 0.0025).unwrap();
    }
    let good: serde_json::Value = serde_json::to_value(&horizon).unwrap();
    assert_eq!(good["down"]["samples"].as_array().map(Vec::len), Some(2), "{}", good["down"]);
    type Delayed = DelayedIns<Eskf<NavState<f64>>>;
    let back: Delayed = serde_json::from_value(good.clone()).unwrap();
    assert_eq!(serde_json::to_value(&back).unwrap(), good);
    let edited = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut v = good.clone();
        f(&mut v);
        serde_json::from_value::<Delayed>(v)
    };
    assert!(edited(&|v| v["down"]["period"] = serde_json::json!(1e9)).is_err(), "a period longer than the lag");
    assert!(edited(&|v| v["down"]["period"] = serde_json::json!(-1.0)).is_err(), "a negative period");
    assert!(edited(&|v| v["down"]["samples"][0][1] = serde_json::json!(-0.1)).is_err(), "a negative interval");
    assert!(edited(&|v| v["down"]["phase"] = serde_json::json!(0.001)).is_err(), "a phase shorter than the samples");
    let absurd = serde_json::json!({"delta_angle": [0.0, 0.0, 0.0], "delta_velocity": [1e300, 0.0, 0.0]});
    assert!(edited(&|v| v["down"]["samples"][0][0] = absurd.clone()).is_err(), "a sample beyond an IMU's range");
    // six pending samples at 10 ms: the next completes the step
    let mut long = edited(&|v| {
        let sample = v["down"]["samples"][0].clone();
        v["down"]["samples"] = serde_json::json!([sample, sample, sample, sample, sample, sample]);
        v["down"]["phase"] = serde_json::json!(0.015);
    })
    .unwrap();
    assert_eq!(long.pending_samples(), 6);
    long.imu(&still, 0.0025).unwrap();
    assert_eq!(long.pending_samples(), 0);
}

/// PX4's configuration: the delayed horizon (120 ms) with the filter at
/// 10 ms, and a magnetometer at 70 Hz 1 ms late, so that most of its
/// readings fall inside the samples not yet predicted and split them
/// (mostly keeping some pending).
/// Over Monte-Carlo flights the filter (scored at its own time, every
/// 0.2 s) is consistent at either rate and as accurate within 5 %.
#[test]
fn at_a_horizon_readings_between_steps_keep_the_filter_consistent() {
    let imu = ImuErrors::mems();
    let sensors = Sensors { imu_rate: 400.0, mag: (70.0, 0.001, 0.005), ..Sensors::default() };
    let m = sensors.models();
    let trajectory = Trajectory::aggressive();
    const HORIZON_RUNS: usize = 24;
    let rms = std::sync::Mutex::new(vec![[0.0; 2]; HORIZON_RUNS]);
    let splits = std::sync::atomic::AtomicUsize::new(0);
    let card = MonteCarlo::new(HORIZON_RUNS, 0)
        .progress(false)
        .run(&["horizon, every sample", "horizon, 10 ms filter period"], |r, _, card| {
            let (start, f) = support::flight(12_000 + r as u64, &trajectory, &imu, &sensors, 20.0);
            let p0 = estim_core::cov_from_std::<NavState<f64>>(&support::prior_std());
            for (method, period) in [(0, 0.0), (1, 0.01)] {
                let mut ins = Ins::delayed(Eskf::new(start, p0).unwrap(), imu.noise, 0.0, 0.12).unwrap();
                ins.set_filter_period(period).unwrap();
                let (mut sum, mut n) = (0.0, 0);
                feed(&mut ins, &f.imu, &f, &m, GpsHandling::default(), |k, ins| {
                    // a step ended off the 10 ms grid: a reading split it
                    let end = ins.horizon().now();
                    if method == 1 && ((end / 0.01).round() * 0.01 - end).abs() > 1e-9 {
                        splits.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    }
                    if k % 80 == 79 {
                        let then = f.imu.partition_point(|s| s.time < ins.filter_time() - 1e-9);
                        assert!((f.imu[then].time - ins.filter_time()).abs() < 1e-9, "filter between samples");
                        card.estimate(method, k / 80, &f.truth[then], ins.filter().belief()).unwrap();
                        let e = f.truth[then].ominus(ins.filter().state());
                        sum += NavState::<f64>::POSITION.map(|i| e[i] * e[i]).sum::<f64>();
                        n += 1;
                    }
                })
                .unwrap();
                assert_eq!(ins.counts().failed, [0; 8]);
                rms.lock().unwrap()[r][method] = (sum / n as f64).sqrt();
            }
            Ok::<(), ()>(())
        })
        .unwrap();
    consistent(&card);
    let rms = rms.into_inner().unwrap();
    let (a, b) = rms.iter().fold((0.0, 0.0), |(a, b), r| (a + r[0], b + r[1]));
    println!("position RMS {:.4} / {:.4} m", a / HORIZON_RUNS as f64, b / HORIZON_RUNS as f64);
    assert!((b - a).abs() < 0.05 * a, "position RMS {a} against {b}");
    assert!(splits.into_inner() > 0, "no reading ever split the pending samples");
}

/// A reading inside the pending samples splits off only those that end by
/// its time: 400 Hz into 10 ms, seven samples (the filter at 0.01 s, three
/// pending, the present at 0.0175 s); a baro at 0.0151 s splits off the
/// two ending by 0.015 s and is fused there, the third stays pending, and
/// the present does not move. Through a history and at a horizon; and at
/// an epoch start (1.7e9 s) a reading at a sample's end is fused there,
/// not a sample early.
#[test]
fn a_reading_inside_the_pending_samples_splits_off_only_those_before_it() {
    let x0 = NavState::at_rest(UnitQuaternion::identity(), Vector3::new(0.2, 0.0, 0.4));
    let p0 = estim_core::cov_from_std::<NavState<f64>>(&support::prior_std());
    let still = Imu::from_rates(Vector3::zeros(), Vector3::new(0.0, 0.0, -9.80665), 0.0025);
    let mut history = Ins::new(Eskf::new(x0, p0).unwrap(), Strapdown::px4(), 0.0, 0.3).unwrap();
    let mut horizon = Ins::delayed(Eskf::new(x0, p0).unwrap(), Strapdown::px4(), 0.0, 0.12).unwrap();
    history.set_filter_period(0.01).unwrap();
    horizon.set_filter_period(0.01).unwrap();
    for _ in 0..7 {
        history.imu(&still, 0.0025).unwrap();
        horizon.imu(&still, 0.0025).unwrap();
    }
    let check = |now: f64, filter: f64, pending: usize, engine_now: f64| {
        assert!((now - 0.0175).abs() < 1e-12, "the present moved to {now}");
        assert!((engine_now - filter).abs() < 1e-12 && pending == 1, "split at {engine_now}, {pending} pending");
    };
    assert_eq!(history.pending_samples(), 3);
    history.baro(&Baro::px4(), 0.0151, 0.0).unwrap();
    check(history.now(), 0.015, history.pending_samples(), history.filter_time());
    horizon.baro(&Baro::px4(), 0.0151, 0.0).unwrap();
    check(horizon.now(), 0.015, horizon.pending_samples(), horizon.horizon().now());
    // at an epoch start, a reading at the present by the caller's clock
    let start = 1.7e9;
    for k in [7, 11, 15, 19, 23] {
        let mut ins = Ins::new(Eskf::new(x0, p0).unwrap(), Strapdown::px4(), start, 0.3).unwrap();
        ins.set_filter_period(0.01).unwrap();
        for _ in 0..k {
            ins.imu(&still, 0.0025).unwrap();
        }
        ins.baro(&Baro::px4(), start + k as f64 * 0.0025, 0.0).unwrap();
        assert_eq!(ins.pending_samples(), 0, "{k} samples: fused {} s early", ins.now() - ins.filter_time());
    }
}

/// Every fusion the horizon makes reaches `imu_with`'s callback once: over
/// a flight with a 70 Hz magnetometer 1 ms late (half the readings split
/// the pending samples), the callbacks equal the counts of fused, rejected
/// and failed readings, and those the readings taken less the ones still
/// queued at the end. (A split's own step brings fusions only when it
/// becomes due a lag later, at another split: rare here, and passed on
/// at the next sample.)
#[test]
fn fusions_a_split_brings_reach_the_callback() {
    let imu = ImuErrors::mems();
    let sensors = Sensors { imu_rate: 400.0, mag: (70.0, 0.001, 0.005), ..Sensors::default() };
    let m = sensors.models();
    let (start, f) = support::flight(777, &Trajectory::aggressive(), &imu, &sensors, 10.0);
    let p0 = estim_core::cov_from_std::<NavState<f64>>(&support::prior_std());
    let mut ins = Ins::delayed(Eskf::new(start, p0).unwrap(), imu.noise, 0.0, 0.12).unwrap();
    ins.set_filter_period(0.01).unwrap();
    let (mut callbacks, mut taken, mut next, mut splits) = (0, 0, 0, 0);
    for s in &f.imu {
        ins.imu_with(&s.imu, s.dt, |_, _| callbacks += 1).unwrap();
        while next < f.mag.len() && f.mag[next].arrives <= s.time + 1e-9 {
            let before = ins.pending_samples();
            ins.mag(&m.mag, f.mag[next].valid, f.mag[next].value).unwrap();
            splits += usize::from(ins.pending_samples() < before);
            (next, taken) = (next + 1, taken + 1);
        }
    }
    let c = ins.counts();
    let outcomes: usize = Sensor::ALL.iter().map(|&s| c.fused(s) + c.rejected(s) + c.failed(s)).sum();
    let queued = ins.horizon().pending();
    println!(
        "{taken} readings taken, {outcomes} outcomes counted, {callbacks} callbacks, {queued} queued; {splits} splits"
    );
    assert_eq!(outcomes + queued, taken);
    assert_eq!(callbacks, outcomes);
    assert!(splits > taken / 4, "{splits} splits");
}
