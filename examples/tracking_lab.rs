//! Two people cross behind a pillar: the trackers coast through the
//! occlusion on their filters' predictions and pick both up again.
//!
//! ```text
//! cargo run --release --example tracking_lab
//! ```
//!
//! The scene is `estim::tracking::synthetic::crossing_behind_occluder` (seed
//! 3): two 40 x 100 px boxes walking towards each other at 4 px/frame, both
//! undetected for 29 frames while they pass behind a 120 px occluder, with
//! 1 px detection noise. SORT (max_age 1) drops both tracks at the pillar
//! and starts new ones after it; OC-SORT and ByteTrack coast, their gates
//! (the 95 % ellipse of the centre's innovation covariance `H P Hᵀ + R`)
//! growing every unseen frame, and keep both ids.
//!
//! Plot: `target/plots/tracking_lab.svg` (truth dashed, each track's
//! estimated centre, its predictions while coasting as markers, gates every
//! fourth coasting frame, the occluder outline).

use estim_lab::tracking_lab;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    tracking_lab::run(false)?.print();
    Ok(())
}
