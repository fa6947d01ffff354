//! EKF-SLAM on a simulator in the style of Tim Bailey's (2004): a car
//! steered round a course among 35 landmarks, its pose's NEES by
//! Monte-Carlo under the standard EKF and under first-estimates Jacobians,
//! and association by nearest neighbour and by JCBB.
//!
//! ```text
//! cargo run --release --example slam_lab
//! ```
//!
//! What it shows, as the literature says it should: the standard EKF grows
//! over-confident (its mean NEES leaves the 95 % band as the map is
//! revisited: Bailey et al., IROS 2006; Huang, Mourikis and Roumeliotis,
//! IJRR 2010), first-estimates Jacobians keep it in the band; on this
//! course, with Bailey's sensor (1°, 0.1 m), both associations pair almost
//! every reading right. Prints the tables; the plot (the map with 95 %
//! ellipses above the NEES over time) goes to `target/plots/slam_lab.svg`.

use estim_lab::slam_lab;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    slam_lab::run(false)?.print();
    Ok(())
}
