//! The drone INS (estim::drone) on simulated flights.
//!
//! ```text
//! cargo run --release --example drone_ins
//! ```
//!
//! A multicopter flies four trajectories (hover, climb, a circle, an
//! aggressive figure-eight at 16 m/s and 8 m/s²) with a consumer MEMS IMU at
//! 250 Hz, GPS at 10 Hz arriving 110 ms late, baro and magnetometer at 50 Hz
//! (`estim::drone::sim`). The 23-DOF error-state INS fuses them through its
//! history, so each fix corrects the moment it describes. The table gives
//! each trajectory's average NEES against its 95 % band and the RMSE of each
//! field. Then three experiments: the late GPS fused at its time against on
//! arrival, a 50 m GPS glitch for 2 s, and three IMUs of which one's gyro
//! bias steps by 5 °/s (the lanes switch to a healthy one). Seeds 4000 + run,
//! so the same numbers every time.
//!
//! Plots, under `target/plots/`: `drone_ins_track.svg` (the figure-eight,
//! output position over the truth), `drone_ins_detail.svg` (one figure-eight:
//! attitude error per axis inside the filter's ±3σ, gyro bias estimates over
//! the truth, GPS and magnetometer innovation test ratios against their
//! gates) and `drone_ins_faults.svg` (lane attitude errors around the IMU
//! fault and the switch; position error through the GPS glitch).

use estim_lab::drone_ins;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    drone_ins::run(false)?.print();
    Ok(())
}
