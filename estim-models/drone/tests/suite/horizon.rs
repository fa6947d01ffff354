//! PX4's delayed horizon (`Ins::delayed`): the filter 120 ms behind the IMU,
//! each reading fused at its own time when the filter gets there, and the
//! output predictor bringing the estimate to the present. The expected
//! outcomes are the requirements (fusing at the valid time at
//! least twice as good as on arrival; an output without jumps) and the
//! history's results on the same flights, a second method.

use crate::support;

use estim_core::{Eskf, Estimator};
use estim_drone::sim::{Flight, GpsHandling, ImuErrors, Sensors, Trajectory, feed};
use estim_drone::*;
use support::{flight, prior_std};

const LAG: f64 = 0.12;

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|e| e * e).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

fn horizon(process: Strapdown, start: NavState<f64>) -> DelayedIns<Eskf<NavState<f64>>> {
    let p0 = estim_core::cov_from_std::<NavState<f64>>(&prior_std());
    Ins::delayed(Eskf::new(start, p0).unwrap(), process, 0.0, LAG).unwrap()
}

/// The sample whose end is `t`.
fn sample_at(f: &Flight, t: f64) -> usize {
    f.imu.partition_point(|s| s.time < t - 1e-9).min(f.imu.len() - 1)
}

/// On the aggressive figure-eight (16 m/s), the horizon's output at the
/// present against the history (filter at the present, fixes fused at their
/// time) and against fusing on arrival: the output must be at least twice
/// as good as on arrival (the bar for delayed fusion) and close to
/// the history, and the horizon's own filter, at its time, as good as the
/// history's at the present (the same information).
#[test]
fn the_horizon_fuses_late_gps_at_its_time() {
    let imu = ImuErrors::mems();
    let sensors = Sensors::default();
    let m = sensors.models();
    let (mut output, mut filter, mut history, mut on_arrival) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for run in 0..4 {
        let (start, f) = flight(300 + run, &Trajectory::aggressive(), &imu, &sensors, 30.0);
        let mut ins = horizon(imu.noise, start);
        feed(&mut ins, &f.imu, &f, &m, GpsHandling::default(), |k, ins| {
            if k >= 1250 && k % 25 == 0 {
                output.push((ins.output().position - f.truth[k].position).norm());
                let then = sample_at(&f, ins.filter_time());
                filter.push((ins.filter().state().position - f.truth[then].position).norm());
            }
        })
        .unwrap();
        assert_eq!(ins.counts().failed, [0; 8]);
        for (errors, handling) in [
            (&mut history, GpsHandling::default()),
            (&mut on_arrival, GpsHandling { on_arrival: true, ..Default::default() }),
        ] {
            let mut ins = support::ins(imu.noise, start);
            support::drive(&mut ins, &f.imu, &f, &m, handling, |k, ins| {
                if k >= 1250 && k % 25 == 0 {
                    errors.push((ins.filter().state().position - f.truth[k].position).norm());
                }
            });
        }
    }
    let (output, filter, history, on_arrival) = (rms(&output), rms(&filter), rms(&history), rms(&on_arrival));
    println!(
        "position RMSE: horizon output {output:.3} m, horizon filter {filter:.3} m, history {history:.3} m, on arrival {on_arrival:.3} m"
    );
    assert!(on_arrival >= 2.0 * output, "output {output:.3} m, on arrival {on_arrival:.3} m");
    assert!(filter <= 1.2 * history, "horizon filter {filter:.3} m, history {history:.3} m");
    assert!(output <= 2.0 * history, "horizon output {output:.3} m, history {history:.3} m");
}

/// The output has no jumps: from one IMU sample to the next it moves as
/// the truth does, to within what the predictor's pull allows, while the
/// filter it follows jumps when a fix lands (a history's filter at the
/// present takes each correction at once). Measured as the largest
/// `|Δ estimate - Δ truth|` between samples after the first 5 s.
#[test]
fn the_output_does_not_jump_when_a_fix_lands() {
    let imu = ImuErrors::mems();
    let sensors = Sensors::default();
    let m = sensors.models();
    let (start, f) = flight(77, &Trajectory::aggressive(), &imu, &sensors, 20.0);
    let steps = |estimate: &[nalgebra::Vector3<f64>]| {
        (1251..f.imu.len())
            .map(|k| ((estimate[k] - estimate[k - 1]) - (f.truth[k].position - f.truth[k - 1].position)).norm())
            .fold(0.0, f64::max)
    };
    let (mut filter, mut output) = (Vec::new(), Vec::new());
    let mut ins = support::ins(imu.noise, start);
    support::drive(&mut ins, &f.imu, &f, &m, GpsHandling::default(), |_, ins| {
        filter.push(ins.filter().state().position);
        output.push(ins.output().position);
    });
    let mut delayed = Vec::new();
    let mut ins = horizon(imu.noise, start);
    feed(&mut ins, &f.imu, &f, &m, GpsHandling::default(), |_, ins| delayed.push(ins.output().position)).unwrap();
    let (filter, output, delayed) = (steps(&filter), steps(&output), steps(&delayed));
    println!(
        "largest step off the truth's: history filter {filter:.4} m, its output {output:.4} m, horizon output {delayed:.4} m"
    );
    assert!(output < 0.2 * filter && delayed < 0.2 * filter, "filter {filter}, outputs {output}, {delayed}");
}

/// Readings later than the lag, bad readings and bad IMU samples are
/// refused when they arrive, with nothing changed; the delays the horizon
/// cannot take are refused too.
#[test]
fn the_horizon_refuses_what_it_cannot_take() {
    let imu = ImuErrors::mems();
    let sensors = Sensors::default();
    let m = sensors.models();
    let (start, f) = flight(5, &Trajectory::Hover, &imu, &sensors, 2.0);
    let mut ins = horizon(imu.noise, start);
    for s in &f.imu {
        ins.imu(&s.imu, s.dt).unwrap();
    }
    let before = serde_json::to_string(&ins).unwrap();
    let late = ins.now() - LAG - 0.05;
    let e = ins.baro(&m.baro, late, 0.0).unwrap_err();
    assert!(matches!(e, estim_core::Error::OutOfWindow { .. }), "{e}");
    let e = ins.gps(&m.gps_position, &m.gps_velocity, ins.now() + 1.0, start.position, start.velocity).unwrap_err();
    assert!(matches!(e, estim_core::Error::OutOfWindow { .. }), "{e}");
    // a NaN reading, and a NaN IMU sample whose prediction would come 120
    // ms later: refused when they arrive
    let e = ins.baro(&m.baro, ins.now(), f64::NAN).unwrap_err();
    assert!(matches!(e, estim_core::Error::NonFinite { .. }), "{e}");
    let bad = Imu { delta_angle: nalgebra::Vector3::new(f64::NAN, 0.0, 0.0), ..f.imu[0].imu };
    let e = ins.imu(&bad, 0.0025).unwrap_err();
    assert!(matches!(e, estim_core::Error::NonFinite { .. }), "{e}");
    assert_eq!(serde_json::to_string(&ins).unwrap(), before);
    // and it goes on
    ins.imu(&f.imu[0].imu, 0.0025).unwrap();
    let too_long = Delays { gps: 0.2, ..Delays::default() };
    assert!(matches!(ins.set_delays(too_long), Err(estim_core::Error::InvalidParameter { .. })));
    assert!(ins.set_delays(Delays::default()).is_ok());
}
