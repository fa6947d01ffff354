//! The seed's sonar altimeter: the KF infers a velocity it never measures.
//!
//! ```text
//! cargo run --release --example sonar_velocity
//! ```
//!
//! A sonar reads the altitude every `dt = 0.02 s` with noise `R = 10 m²`;
//! the state is `[altitude, velocity]` under constant velocity,
//! `F = [[1, dt], [0, 1]]`, `H = [1, 0]`, `Q = diag(1, 3)`, from
//! `x0 = [0, 20]`, `P0 = 5 I` — the seed's numbers. The true flight climbs,
//! slows, descends and climbs again (`ż = 20 cos(2π t / 8)`); the echoes come
//! from a seeded RNG (seed 2), so every run prints the same table.
//!
//! The story it tells: differencing two echoes gives a velocity whose noise is
//! `√2 · √10 / 0.02 ≈ 224 m/s` — useless — while the KF, which only ever sees
//! the altitude, recovers the velocity from the correlation its model puts
//! between the two states. The table holds both (and a KF whose `Q` comes
//! from the flight's acceleration) against the truth; the plot
//! (`target/plots/sonar_velocity.svg`) shows the altitude, the KF's velocity
//! with its ±2σ band over the finite differences and the truth, and the
//! finite differences at full scale.

use estim_lab::sonar_velocity;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    sonar_velocity::run(false)?.print();
    Ok(())
}
