//! Issue 4's speed target for a whole flight: an hour of 400 Hz IMU with
//! GPS (10 Hz, 110 ms late), baro and magnetometer (50 Hz, 10 and 5 ms late)
//! fused through the 23-DOF error-state INS, timed.
//!
//! ```text
//! cargo run --release --example drone_hour                    # 3600 s, PX4's delayed horizon
//! cargo run --release --example drone_hour -- 600 history     # 600 s, rewind and replay
//! cargo run --release --example drone_hour -- --period-ms 10    # PX4's 100 Hz filter
//! ```
//!
//! `--period-ms` runs the filter at that period instead of at every IMU
//! sample (PX4's `EKF2_PREDICT_US`, 10 ms by default), the samples in
//! between combined with coning and sculling corrections
//! (`Ins::set_filter_period`); the output predictor stays at 400 Hz.
//!
//! Two ways with the late readings: `horizon` (the default, PX4 EKF2's) runs
//! the filter 120 ms behind the IMU, so each reading is fused at its own
//! time when the filter gets there and each IMU sample is predicted once,
//! and the output predictor brings the estimate to the present; `history`
//! keeps the filter at the present and replays it from each late reading's
//! time (about 2.8 predictions per IMU sample here).
//!
//! The flight (the aggressive figure-eight, a MEMS IMU, seed 7) is
//! simulated first and not timed; the wall time printed is that of
//! `sim::feed` alone: every IMU prediction, every fix fused at its own time,
//! and the output predictor. It also prints the counts and the final
//! errors (the filter's at its own time, the output's at the present), so a
//! fast run that went wrong shows.

use clap::{Parser, ValueEnum};
use estim::drone::sim::{GpsHandling, ImuErrors, Sensors, Trajectory, aligned_prior, feed, monte_carlo_flight};
use estim::drone::{Ins, Sensor, Strapdown};
use estim::prelude::*;
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};
use std::time::Instant;

/// An hour (or SECONDS) of simulated 400 Hz flight through the 23-DOF INS,
/// timed.
#[derive(Parser)]
struct Args {
    /// The flight's length in seconds.
    #[arg(default_value_t = 3600.0)]
    seconds: f64,
    /// How late readings are fused.
    #[arg(value_enum, default_value_t = Engine::Horizon)]
    engine: Engine,
    /// The filter's period in ms (0: every IMU sample).
    #[arg(long, default_value_t = 0.0)]
    period_ms: f64,
}

/// The two ways with late readings.
#[derive(Clone, Copy, ValueEnum)]
enum Engine {
    /// PX4 EKF2's delayed horizon: each reading fused at its own time.
    Horizon,
    /// Rewind and replay from the reading's time.
    History,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let Args { seconds, engine, period_ms } = Args::parse();
    let engine = match engine {
        Engine::Horizon => "horizon",
        Engine::History => "history",
    };
    let sensors = Sensors { imu_rate: 400.0, ..Sensors::default() };
    let mut rng = StdRng::seed_from_u64(7);
    let mut normal = || -> f64 { StandardNormal.sample(&mut rng) };
    let simulated = Instant::now();
    let (start, flight) = monte_carlo_flight(
        &Trajectory::aggressive(),
        &ImuErrors::mems(),
        &sensors,
        &aligned_prior(),
        seconds,
        &mut normal,
    );
    let simulated = simulated.elapsed().as_secs_f64();
    let p0 = estim::cov_from_std::<estim::drone::NavState<f64>>(&aligned_prior());
    let filter = Eskf::new(start, p0)?;
    let models = sensors.models();
    let samples = flight.imu.len();
    println!("flight: {seconds} s at 400 Hz, {samples} IMU samples (simulated in {simulated:.1} s, not timed)");
    // the run, timed, and what it ended with
    macro_rules! run {
        ($ins:expr) => {{
            let mut ins = $ins;
            ins.set_filter_period(period_ms * 1e-3)?;
            let run = Instant::now();
            feed(&mut ins, &flight.imu, &flight, &models, GpsHandling::default(), |_, _| {})?;
            let wall = run.elapsed().as_secs_f64();
            (wall, *ins.counts(), *ins.filter().state(), ins.filter_time(), *ins.output())
        }};
    }
    let (wall, counts, filter, at, output) = match engine {
        "horizon" => run!(Ins::delayed(filter, Strapdown::px4(), 0.0, 0.12)?),
        _ => run!(Ins::new(filter, Strapdown::px4(), 0.0, 0.3)?),
    };
    for s in [Sensor::GpsPosition, Sensor::GpsVelocity, Sensor::Baro, Sensor::Mag] {
        println!("  {s:?}: {} fused, {} rejected", counts.fused(s), counts.rejected(s));
    }
    // the truth at the filter's time: the sample that ended then
    let then = flight.imu.partition_point(|s| s.time < at - 1e-9).min(samples - 1);
    let filter_error = (filter.position - flight.truth[then].position).norm();
    let output_error = (output.position - flight.truth.last().ok_or("empty flight")?.position).norm();
    println!("final position error: filter {filter_error:.2} m (at {at:.3} s), output {output_error:.2} m (now)");
    println!(
        "{engine}, filter period {period_ms} ms: fused in {wall:.2} s wall ({:.2} us per IMU sample; target: an hour under 5 s)",
        wall / samples as f64 * 1e6
    );
    Ok(())
}
