//! Every back-end on the robot beacon problem, scored by
//! `estim::evaluate::Scorecard` over Monte-Carlo runs: the "benchmark filter
//! variants" use of the framework in one table.

use crate::report::Report;
use crate::robot_beacons::{self, DT, P0_STD, Q, Sensors, World};
use crate::svg::{self, BLUE, BROWN, GRAY, GREEN, ORANGE, PURPLE, Plot};
use estim::evaluate::{MonteCarlo, Scorecard};
use estim::jacobian::Derived;
use estim::prelude::*;
use estim::robot::{Beacon, Pose, Unicycle};
use std::error::Error;
use std::time::{Duration, Instant};

/// The Monte-Carlo run's seed: run `i` simulates its world from
/// `MonteCarlo::generator(SEED, i)`.
const SEED: u64 = 31;

/// The filtered beliefs of one run, and the recording for its smoother.
struct Track {
    beliefs: Vec<Belief<Pose<f64>>>,
    smoothed: Smoothed<Pose<f64>>,
    nis: Vec<Innovation<estim::robot::RangeBearing<f64>, Pose<f64>>>,
    elapsed: Duration,
}

/// The loop every back-end runs, written once; with `fuse` false it only
/// predicts (dead reckoning). The smoother records every prediction.
fn drive<F, P, M>(mut f: F, robot: &P, beacons: &[M], world: &World, fuse: bool) -> Result<Track, estim::Error>
where
    F: PredictStep<P> + Update<M> + Estimator<State = Pose<f64>>,
    P: Process<State = Pose<f64>, Input = estim::robot::Twist>,
    M: Measurement<Pose<f64>, Output = estim::robot::RangeBearing<f64>>,
{
    let started = Instant::now();
    let mut rts = Rts::new();
    let mut beliefs = Vec::with_capacity(world.truth.len());
    let mut nis = Vec::new();
    for (k, (u, z)) in world.twists.iter().zip(&world.range_bearing).enumerate() {
        rts.predict(&mut f, robot, u, DT)?;
        if fuse {
            nis.push(f.update(&beacons[k % beacons.len()], z)?);
        }
        beliefs.push(f.belief().clone());
    }
    let elapsed = started.elapsed();
    let smoothed = rts.smooth(f.belief())?;
    Ok(Track { beliefs, smoothed, nis, elapsed })
}

/// Runs one method over a simulated world from `(x0, P0)`.
type Runner = fn(&World, &Unicycle, &Sensors, Pose<f64>, Matrix3<f64>) -> Result<Track, estim::Error>;

struct Method {
    name: &'static str,
    colour: svg::Rgb,
    run: Runner,
}

const METHODS: [Method; 6] = [
    Method {
        name: "dead reckoning",
        colour: GRAY,
        run: |w, r, s, x0, p0| drive(Ekf::new(x0, p0)?, r, &s.range_bearing, w, false),
    },
    Method {
        name: "EKF, analytic F, H",
        colour: BLUE,
        run: |w, r, s, x0, p0| drive(Ekf::new(x0, p0)?, r, &s.range_bearing, w, true),
    },
    Method {
        name: "EKF, derived F, H",
        colour: GREEN,
        run: |w, r, s, x0, p0| {
            let beacons: Vec<Derived<Beacon>> = s.range_bearing.iter().cloned().map(Derived).collect();
            drive(Ekf::new(x0, p0)?, &Derived(*r), &beacons, w, true)
        },
    },
    Method {
        name: "ESKF",
        colour: BROWN,
        run: |w, r, s, x0, p0| drive(Eskf::new(x0, p0)?, r, &s.range_bearing, w, true),
    },
    Method {
        name: "UKF, Merwe (α=0.5, β=2)",
        colour: ORANGE,
        run: |w, r, s, x0, p0| {
            drive(Ukf::new(x0, p0, SigmaPoints::merwe(0.5, 2.0, 0.0))?, r, &s.range_bearing, w, true)
        },
    },
    Method {
        name: "UKF, Julier (κ = 3 - n)",
        colour: PURPLE,
        run: |w, r, s, x0, p0| drive(Ukf::new(x0, p0, SigmaPoints::julier(0.0))?, r, &s.range_bearing, w, true),
    },
];

/// Runs the example; `quick` uses 20 Monte-Carlo runs instead of 100.
pub fn run(quick: bool) -> Result<Report, Box<dyn Error>> {
    let runs = if quick { 20 } else { 100 };
    let robot = Unicycle::with_step_noise(Matrix3::from_diagonal(&Vector3::new(Q[0], Q[1], Q[2])))?;
    let sensors = Sensors::new()?;
    let p0 = Matrix3::from_diagonal(&Vector3::new(P0_STD[0], P0_STD[1], P0_STD[2]).map(|s| s * s));
    let methods = &METHODS;
    let mut names: Vec<String> = methods.iter().map(|m| m.name.to_string()).collect();
    names.extend(methods.iter().skip(1).map(|m| format!("{} + RTS", m.name)));
    let name_refs: Vec<&str> = names.iter().map(String::as_str).collect();
    // the runs spread over the cores by estim's Monte-Carlo runner, each
    // with its own generator: the table is the same on any number of threads
    let text = |e: estim::Error| e.to_string();
    let card = MonteCarlo::new(runs, SEED).run(&name_refs, |_, rng, card: &mut Scorecard<Pose<f64>>| {
        let world = robot_beacons::simulate(rng.next_u64(), &robot, &sensors).map_err(|e| e.to_string())?;
        for (i, m) in methods.iter().enumerate() {
            let Ok(track) = (m.run)(&world, &robot, &sensors, world.x0, p0) else {
                card.failure(i);
                continue;
            };
            for (k, (b, truth)) in track.beliefs.iter().zip(&world.truth).enumerate() {
                card.estimate(i, k, truth, b).map_err(text)?;
            }
            for r in &track.nis {
                card.innovation(i, r);
            }
            card.time(i, track.elapsed, world.truth.len());
            if i > 0 {
                for (k, (b, truth)) in track.smoothed.after_steps().iter().zip(&world.truth).enumerate() {
                    card.estimate(methods.len() + i - 1, k, truth, b).map_err(text)?;
                }
            }
        }
        Ok::<(), String>(())
    })?;
    let mut out = Report::new("compare");
    out.line(format!(
        "The robot beacon problem ({} steps of {DT} s, one range+bearing beacon a step), {runs} Monte-Carlo \
         runs, every back-end on the same models and data. NEES: 95 % band for the average of {runs} runs \
         of a 3-DOF state; NIS: all innovations pooled.",
        robot_beacons::STEPS
    ));
    out.line("");
    out.line(card.table(0.95)?);
    out.line(
        "Time per step is the filter's own loop (predict, update, recording for the smoother), from wall \
         time in this run: `cargo bench` gives steadier figures.",
    );
    out.line("");

    // NEES over time, averaged over the runs, against its band
    let summary = card.summary(0.95)?;
    let band = summary[1].nees.map_or((f64::NAN, f64::NAN), |b| (b.low, b.high));
    let t = |k: usize| (k + 1) as f64 * DT;
    let mut plot = Plot::new(&format!("NEES averaged over {runs} runs, with its 95 % band"))
        .x_label("time [s]")
        .y_label("average NEES")
        .y_range(0.0, 8.0)
        .band("95 % band", GRAY, (0..robot_beacons::STEPS).map(|k| (t(k), band.0, band.1)));
    for (m, s) in methods.iter().zip(&summary).skip(1) {
        plot = plot.line(m.name, m.colour, s.nees_by_step.iter().enumerate().map(|(k, v)| (t(k), *v)));
    }
    let smoother = &summary[methods.len()];
    plot = plot.dashed("EKF + RTS", BLUE, smoother.nees_by_step.iter().enumerate().map(|(k, v)| (t(k), *v)));
    out.plots.push(plot.save("compare_nees")?);

    let best = summary.iter().skip(1).min_by(|a, b| a.rmse[0].1.total_cmp(&b.rmse[0].1)).map(|s| s.name.clone());
    out.headline = format!(
        "{} variants × {runs} runs; x RMSE: EKF {:.3} m, UKF {:.3} m, EKF + RTS {:.3} m; best {}",
        summary.len(),
        summary[1].rmse[0].1,
        summary[4].rmse[0].1,
        smoother.rmse[0].1,
        best.unwrap_or_default()
    );
    Ok(out)
}
