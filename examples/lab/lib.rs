//! The bundled examples' shared code, one module per example (its run,
//! returning a [`report::Report`] the example prints and the tour tabulates)
//! plus the pieces they share: [`report`] (the run's text and tables) and
//! [`svg`] (the plots). Each `examples/NAME.rs` is the command line around
//! `estim_lab::NAME`; the real-data tests under `tests/` call the same
//! functions. Not published: it is the examples' code, not estim's API.
// The modules' docs walk through each example's steps, private functions
// included (read with `cargo doc -p estim-lab --document-private-items`).
#![allow(rustdoc::private_intra_doc_links)]

pub mod attitude_eskf;
pub mod attitude_quaternion_kf;
pub mod battery;
pub mod compare;
pub mod custom_model;
pub mod drone_ins;
pub mod filters_compare;
pub mod fixture;
pub mod gyro_accel_fusion;
pub mod kitti_ins;
pub mod plaza;
pub mod px4_flight;
pub mod report;
pub mod robot_beacons;
pub mod robot_fusion;
pub mod slam_lab;
pub mod sonar_velocity;
pub mod svg;
pub mod table;
pub mod tracking_lab;
pub mod victoria_park;

/// The workspace's root (this crate lives in its `examples/lab/`): where
/// `target/plots/` and the bundled configurations are.
pub fn workspace_root() -> &'static std::path::Path {
    let lab = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    lab.ancestors().nth(2).unwrap_or(lab)
}
