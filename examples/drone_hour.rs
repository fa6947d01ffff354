//! Issue 4's speed target for a whole flight: an hour of 400 Hz IMU with
//! GPS (10 Hz, 110 ms late), baro and magnetometer (50 Hz, 10 and 5 ms late)
//! fused through the 23-DOF error-state INS and its history, timed.
//!
//! ```text
//! cargo run --release --example drone_hour            # 3600 s
//! cargo run --release --example drone_hour -- 600     # another length, s
//! ```
//!
//! The flight (the aggressive figure-eight, a MEMS IMU, seed 7) is
//! simulated first and not timed; the wall time printed is that of
//! `sim::feed` alone: every IMU prediction, every fix fused at its own time
//! and the replays that bring the estimate back to the present, and the
//! output predictor. It also prints the replays' share (predictions per IMU
//! sample) and the final position error, so a fast run that went wrong
//! shows.

use estim::drone::sim::{GpsHandling, ImuErrors, Sensors, Trajectory, aligned_prior, feed, monte_carlo_flight};
use estim::drone::{Ins, Sensor, Strapdown};
use estim::prelude::*;
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let seconds: f64 = std::env::args().nth(1).map(|s| s.parse()).transpose()?.unwrap_or(3600.0);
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
    let mut ins = Ins::new(Eskf::new(start, p0)?, Strapdown::px4(), 0.0, 0.3)?;
    let models = sensors.models();
    let run = Instant::now();
    feed(&mut ins, &flight.imu, &flight, &models, GpsHandling::default(), |_, _| {})?;
    let wall = run.elapsed().as_secs_f64();
    let samples = flight.imu.len();
    let counts = ins.counts();
    let truth = flight.truth.last().ok_or("empty flight")?;
    let error = (ins.filter().state().position - truth.position).norm();
    println!("flight: {seconds} s at 400 Hz, {samples} IMU samples (simulated in {simulated:.1} s, not timed)");
    for s in [Sensor::GpsPosition, Sensor::GpsVelocity, Sensor::Baro, Sensor::Mag] {
        println!("  {s:?}: {} fused, {} rejected", counts.fused(s), counts.rejected(s));
    }
    println!("final position error {error:.2} m");
    println!(
        "fused in {wall:.2} s wall ({:.2} us per IMU sample; target: an hour under 5 s)",
        wall / samples as f64 * 1e6
    );
    Ok(())
}
