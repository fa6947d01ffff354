//! The drone INS on simulated flights: consistency and errors per
//! trajectory, the delayed GPS fused at its time or on arrival, a GPS
//! glitch, and a failing IMU among three.

use crate::report::{Report, Table, rms};
use crate::svg::{self, BLACK, BLUE, GRAY, GREEN, ORANGE, Plot, RED};
use estim::drone::sim::{
    Fault, Flight, GpsHandling, ImuErrors, Sensors, Trajectory, aligned_prior, another_imu, feed, monte_carlo_flight,
};
use estim::drone::{Fix, Ins, LaneConfig, Lanes, NavState, Sensor, Strapdown};
use estim::evaluate::Scorecard;
use estim::prelude::*;
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};
use std::error::Error;
use std::time::{Duration, Instant};

/// Run `i` of a trajectory's Monte-Carlo set draws from `SEED + i`.
const SEED: u64 = 4000;

type DroneIns = Ins<Eskf<NavState<f64>>>;

fn new_ins(process: Strapdown, start: NavState<f64>) -> Result<DroneIns, estim::Error> {
    let p0 = cov_from_std::<NavState<f64>>(&aligned_prior());
    Ins::new(Eskf::new(start, p0)?, process, 0.0, 0.3)
}

fn flight(seed: u64, t: &Trajectory, imu: &ImuErrors, sensors: &Sensors, seconds: f64) -> (NavState<f64>, Flight) {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut normal = || -> f64 { StandardNormal.sample(&mut rng) };
    monte_carlo_flight(t, imu, sensors, &aligned_prior(), seconds, &mut normal)
}

/// Runs the example; `quick` flies fewer and shorter flights.
pub fn run(quick: bool) -> Result<Report, Box<dyn Error>> {
    let (runs, seconds) = if quick { (3, 20.0) } else { (20, 30.0) };
    let imu = ImuErrors::mems();
    let sensors = Sensors::default();
    let models = sensors.models();
    let mut out = Report::new("drone_ins");
    out.line(format!(
        "The 23-DOF error-state INS (estim::drone) on simulated flights: MEMS IMU at {:.0} Hz, GPS at {:.0} Hz \
         arriving {:.0} ms late (fused at its time through the history), baro and magnetometer at 50 Hz. {runs} \
         flights of {seconds:.0} s per trajectory, each from an aligned start drawn from the filter's prior.",
        sensors.imu_rate,
        sensors.gps_rate,
        sensors.gps_delay * 1e3
    ));
    out.line("");

    // ---- consistency and errors per trajectory
    let trajectories = [
        ("hover", Trajectory::Hover),
        ("climb", Trajectory::Climb),
        ("circle r=15 m, 5 m/s", Trajectory::Circle { radius: 15.0, speed: 5.0 }),
        ("figure-eight 16 m/s, 8 m/s²", Trajectory::aggressive()),
    ];
    let mut table = Table::new(&[
        "trajectory",
        "NEES [95 % band]",
        "steps in band",
        "position [m]",
        "velocity [m/s]",
        "attitude [deg]",
        "gyro bias [deg/s]",
        "accel bias [m/s²]",
        "rejected",
        "time per IMU step",
    ]);
    let mut aggressive_track = None;
    for (name, trajectory) in &trajectories {
        let mut card = Scorecard::<NavState<f64>>::new(&[name]);
        let mut rejected = 0;
        let mut elapsed = Duration::ZERO;
        let mut steps = 0;
        for r in 0..runs {
            let (start, f) = flight(SEED + r as u64, trajectory, &imu, &sensors, seconds);
            let mut ins = new_ins(imu.noise, start)?;
            let mut scored = Vec::new();
            let mut track = Vec::new();
            let started = Instant::now();
            feed(&mut ins, &f.imu, &f, &models, GpsHandling::default(), |k, ins| {
                if k % 25 == 24 {
                    scored.push((k, ins.filter().belief().clone()));
                    track.push((ins.output().position, f.truth[k].position));
                }
            })?;
            elapsed += started.elapsed();
            steps += f.imu.len();
            for (j, (k, b)) in scored.iter().enumerate() {
                card.estimate(0, j, &f.truth[*k], b)?;
            }
            rejected += Sensor::ALL.iter().map(|s| ins.counts().rejected(*s)).sum::<usize>();
            if r == 0 && matches!(trajectory, Trajectory::FigureEight { .. }) {
                aggressive_track = Some(track);
            }
        }
        let s = &card.summary(0.95)?[0];
        let rmse = |field: &str| s.rmse.iter().find(|(n, _)| *n == field).map_or(f64::NAN, |(_, v)| *v);
        let nees = s.nees.map_or("-".into(), |b| {
            format!("{:.2} [{:.2}, {:.2}]{}", b.value, b.low, b.high, if b.inside() { "" } else { " !" })
        });
        table.row([
            name.to_string(),
            nees,
            format!("{}/{}", s.steps_in_band.0, s.steps_in_band.1),
            format!("{:.3}", rmse("position")),
            format!("{:.3}", rmse("velocity")),
            format!("{:.3}", rmse("attitude").to_degrees()),
            format!("{:.3}", rmse("gyro_bias").to_degrees()),
            format!("{:.3}", rmse("accel_bias")),
            rejected.to_string(),
            format!("{:.1} µs", elapsed.as_secs_f64() * 1e6 / steps.max(1) as f64),
        ]);
    }
    out.line("Consistency and RMSE per trajectory (errors are norms of each field's tangent block):");
    out.table(&table);

    // ---- the delayed GPS: at its time (rewinding a history, or at PX4's
    // delayed horizon) or on arrival
    let (mut at_time, mut on_arrival, mut horizon) = (Vec::new(), Vec::new(), Vec::new());
    let (mut history_time, mut horizon_time, mut samples) = (Duration::ZERO, Duration::ZERO, 0);
    for r in 0..runs.min(4) {
        let (start, f) = flight(SEED + 100 + r as u64, &Trajectory::aggressive(), &imu, &sensors, seconds);
        for (errors, handling) in [
            (&mut at_time, GpsHandling::default()),
            (&mut on_arrival, GpsHandling { on_arrival: true, ..Default::default() }),
        ] {
            let mut ins = new_ins(imu.noise, start)?;
            let started = Instant::now();
            feed(&mut ins, &f.imu, &f, &models, handling, |k, ins| {
                if k >= 1250 && k % 25 == 0 {
                    errors.push((ins.filter().state().position - f.truth[k].position).norm());
                }
            })?;
            if !handling.on_arrival {
                history_time += started.elapsed();
            }
        }
        let p0 = cov_from_std::<NavState<f64>>(&aligned_prior());
        let mut ins = Ins::delayed(Eskf::new(start, p0)?, imu.noise, 0.0, 0.12)?;
        let started = Instant::now();
        feed(&mut ins, &f.imu, &f, &models, GpsHandling::default(), |k, ins| {
            if k >= 1250 && k % 25 == 0 {
                horizon.push((ins.output().position - f.truth[k].position).norm());
            }
        })?;
        horizon_time += started.elapsed();
        samples += f.imu.len();
    }
    let (good, bad, px4) =
        (rms(at_time.iter().copied()), rms(on_arrival.iter().copied()), rms(horizon.iter().copied()));
    let per_sample = |d: Duration| d.as_secs_f64() * 1e6 / samples.max(1) as f64;
    out.line(format!(
        "Delayed GPS on the figure-eight: position RMSE {good:.3} m fused at the time it was valid (history, \
         {:.1} µs per IMU sample with its replays), {px4:.3} m at PX4's delayed horizon (filter 120 ms behind, \
         output predicted to the present, {:.1} µs per IMU sample), {bad:.3} m fused on arrival as if current \
         ({:.0}x worse: 110 ms at 16 m/s is 1.8 m, and the stale velocity is rejected by its gate while the \
         filter drifts).",
        per_sample(history_time),
        per_sample(horizon_time),
        bad / good
    ));

    // ---- a GPS glitch
    let (start, f) = flight(SEED + 200, &Trajectory::Circle { radius: 15.0, speed: 5.0 }, &imu, &sensors, 30.0);
    let glitch = GpsHandling { glitch: Some((15.0, 17.0, Vector3::new(50.0, 0.0, 0.0))), ..Default::default() };
    let mut ins = new_ins(imu.noise, start)?;
    let mut glitch_error = Vec::new();
    feed(&mut ins, &f.imu, &f, &models, glitch, |k, ins| {
        if k % 5 == 0 {
            glitch_error.push((f.imu[k].time, (ins.output().position - f.truth[k].position).norm()));
        }
    })?;
    let worst = glitch_error.iter().filter(|(t, _)| (14.0..20.0).contains(t)).map(|p| p.1).fold(0.0, f64::max);
    out.line(format!(
        "GPS glitch (50 m north for 2 s from 15 s): {} position fixes rejected by the 5σ gate, {} fused; the \
         output's position error stayed under {worst:.2} m.",
        ins.counts().rejected(Sensor::GpsPosition),
        ins.counts().fused(Sensor::GpsPosition)
    ));

    // ---- three IMUs, one fails
    let mut rng = StdRng::seed_from_u64(SEED + 301);
    let mut normal = || -> f64 { StandardNormal.sample(&mut rng) };
    let (start, f) = flight(SEED + 300, &Trajectory::Circle { radius: 15.0, speed: 5.0 }, &imu, &sensors, 40.0);
    let fault = Fault { time: 15.0, gyro_step: Vector3::new(0.0, 0.0, 5f64.to_radians()) };
    let biases = (f.start.gyro_bias, f.start.accel_bias);
    let units: Vec<_> =
        (0..3).map(|i| another_imu(&f, &imu, biases, (i == 0).then_some(fault), &mut normal).0).collect();
    let mut lanes =
        Lanes::new((0..3).map(|_| new_ins(imu.noise, start)).collect::<Result<_, _>>()?, LaneConfig::default())?;
    let (mut g, mut b, mut mg) = (0, 0, 0);
    let mut lane_errors: Vec<Vec<(f64, f64)>> = vec![Vec::new(); 4];
    for k in 0..f.imu.len() {
        let samples: Vec<_> = units.iter().map(|u| u[k].imu).collect();
        lanes.imu(&samples, f.imu[k].dt)?;
        let t = f.imu[k].time;
        while g < f.gps.len() && f.gps[g].arrives <= t + 1e-9 {
            lanes.fuse(f.gps[g].valid, Fix::GpsPosition(models.gps_position, f.gps[g].value.0))?;
            lanes.fuse(f.gps[g].valid, Fix::GpsVelocity(models.gps_velocity, f.gps[g].value.1))?;
            g += 1;
        }
        while b < f.baro.len() && f.baro[b].arrives <= t + 1e-9 {
            lanes.fuse(f.baro[b].valid, Fix::Baro(models.baro, f.baro[b].value))?;
            b += 1;
        }
        while mg < f.mag.len() && f.mag[mg].arrives <= t + 1e-9 {
            lanes.fuse(f.mag[mg].valid, Fix::Mag(models.mag, f.mag[mg].value))?;
            mg += 1;
        }
        if k % 25 == 0 {
            let truth = &f.truth[k].attitude;
            for (i, lane) in lanes.lanes().iter().enumerate() {
                lane_errors[i].push((t, lane.output().attitude.ominus(truth).norm().to_degrees()));
            }
            lane_errors[3].push((t, lanes.output().attitude.ominus(truth).norm().to_degrees()));
        }
    }
    let worst_output = lane_errors[3].iter().filter(|(t, _)| *t > 5.0).map(|p| p.1).fold(0.0, f64::max);
    match lanes.switches().first() {
        Some(s) => {
            let d = NavState::<f64>::name(&s.delta);
            out.line(format!(
                "Three IMUs, the primary's gyro bias stepping by 5 °/s at 15 s: switched from lane {} to lane {} at \
                 {:.2} s ({} switch{} in all), reset deltas attitude {:.2}°, velocity {:.2} m/s, position {:.2} m; \
                 the output's attitude error peaked at {worst_output:.2}°.",
                s.from,
                s.to,
                s.time,
                lanes.switches().len(),
                if lanes.switches().len() == 1 { "" } else { "es" },
                d.attitude.norm().to_degrees(),
                d.velocity.norm(),
                d.position.norm()
            ));
        }
        None => out.line(format!("Three IMUs, one failing: no switch (output error peaked at {worst_output:.2}°).")),
    }

    // ---- one aggressive flight in detail: attitude error against the
    // filter's own 3σ, the bias estimates, and every GPS and magnetometer
    // innovation's test ratio against its gate (1 is the gate's edge)
    let (start, f) = flight(SEED, &Trajectory::aggressive(), &imu, &sensors, seconds);
    let mut ins = new_ins(imu.noise, start)?;
    let (mut attitude, mut bias, mut ratios) = (Vec::new(), Vec::new(), (Vec::new(), Vec::new()));
    let (mut g, mut mg, mut b) = (0, 0, 0);
    for (k, s) in f.imu.iter().enumerate() {
        ins.imu(&s.imu, s.dt)?;
        while g < f.gps.len() && f.gps[g].arrives <= s.time + 1e-9 {
            let fix = &f.gps[g];
            let (p, _) = ins.gps(&models.gps_position, &models.gps_velocity, fix.valid, fix.value.0, fix.value.1)?;
            ratios.0.push((fix.valid, p.test_ratio));
            g += 1;
        }
        while b < f.baro.len() && f.baro[b].arrives <= s.time + 1e-9 {
            ins.baro(&models.baro, f.baro[b].valid, f.baro[b].value)?;
            b += 1;
        }
        while mg < f.mag.len() && f.mag[mg].arrives <= s.time + 1e-9 {
            let r = ins.mag(&models.mag, f.mag[mg].valid, f.mag[mg].value)?;
            ratios.1.push((f.mag[mg].valid, r.test_ratio));
            mg += 1;
        }
        if k % 10 == 0 {
            let e = f.truth[k].attitude.ominus(&ins.filter().state().attitude);
            let p = ins.filter().covariance();
            let sigma = [0, 1, 2].map(|i| p[(i, i)].sqrt().to_degrees());
            attitude.push((s.time, [0, 1, 2].map(|i| e[i].to_degrees()), sigma));
            bias.push((s.time, ins.filter().state().gyro_bias, f.truth[k].gyro_bias));
        }
    }
    let mut detail = Vec::new();
    for (axis, name) in ["x (roll)", "y (pitch)", "z (yaw)"].iter().enumerate() {
        detail.push(
            Plot::new(&format!("Figure-eight: attitude error about body {name}, with the filter's ±3σ"))
                .x_label("time [s]")
                .y_label("error [deg]")
                .sigma_band("±3σ", GRAY, 3.0, attitude.iter().map(|(t, _, s)| (*t, 0.0, s[axis])))
                .line("error", BLUE, attitude.iter().map(|(t, e, _)| (*t, e[axis]))),
        );
    }
    let mut bias_plot =
        Plot::new("Figure-eight: gyro bias, estimate (dashed) and truth").x_label("time [s]").y_label("bias [deg/s]");
    for (axis, colour) in [(0, RED), (1, GREEN), (2, BLUE)] {
        let name = ["x", "y", "z"][axis];
        bias_plot = bias_plot
            .line(&format!("truth {name}"), colour, bias.iter().map(|(t, _, b)| (*t, b[axis].to_degrees())))
            .dashed(&format!("estimate {name}"), colour, bias.iter().map(|(t, e, _)| (*t, e[axis].to_degrees())));
    }
    detail.push(bias_plot);
    detail.push(
        Plot::new("Figure-eight: innovation test ratios (above 1 the gate rejects)")
            .x_label("time [s]")
            .y_label("test ratio")
            .log_y()
            .points("GPS position (5σ gate)", BLUE, ratios.0.iter().copied())
            .points("magnetometer (3σ gate)", ORANGE, ratios.1.iter().copied())
            .dashed("gate", RED, [(0.0, 1.0), (seconds, 1.0)]),
    );
    out.plots.push(svg::save_panels("drone_ins_detail", detail)?);

    // ---- plots
    if let Some(track) = aggressive_track {
        let plot = Plot::new("Figure-eight, first flight: output position over the truth (north-east)")
            .x_label("east [m]")
            .y_label("north [m]")
            .equal_axes()
            .line("truth", BLACK, track.iter().map(|(_, t)| (t.y, t.x)))
            .dashed("INS output", BLUE, track.iter().map(|(o, _)| (o.y, o.x)));
        out.plots.push(plot.save("drone_ins_track")?);
    }
    let mut lanes_plot = Plot::new("Three IMUs, lane 0's gyro bias steps by 5 °/s at 15 s: attitude error")
        .x_label("time [s]")
        .y_label("attitude error [deg]");
    for (i, colour) in [(0usize, RED), (1, GREEN), (2, ORANGE)] {
        lanes_plot = lanes_plot.dashed(&format!("lane {i}"), colour, lane_errors[i].iter().copied());
    }
    lanes_plot = lanes_plot.line("vehicle output (best lane)", BLACK, lane_errors[3].iter().copied());
    let glitch_plot = Plot::new("GPS glitch of 50 m from 15 to 17 s: output position error")
        .x_label("time [s]")
        .y_label("position error [m]")
        .line("output", GRAY, glitch_error.iter().copied());
    out.plots.push(svg::save_panels("drone_ins_faults", vec![lanes_plot, glitch_plot])?);

    out.headline = format!(
        "delayed GPS at its time {good:.2} m (history), {px4:.2} m (PX4's horizon) vs on arrival {bad:.1} m; glitch \
         rejected (≤ {worst:.2} m); IMU fault switched at {} s",
        lanes.switches().first().map_or("-".into(), |s| format!("{:.1}", s.time))
    );
    Ok(out)
}
