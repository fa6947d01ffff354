//! The `robot_fusion` example's configurations on the real data of
//! `../shared/data/` (skipped when a folder is missing), in release by
//! `.ci/run` (`cargo test --release -- --ignored`): they replay minutes of
//! 100 Hz IMU through two 15-state filters.
//!
//! Where the expected numbers come from:
//!
//! - KITTI: linear interpolation between the kept GPS fixes, scored at the
//!   held-out ones (1.00 m horizontal RMSE, the data's reference figure
//!   that the `kitti_ins` test also reproduces); the map instance must beat
//!   it clearly, by a factor of two as there;
//! - the odom instance must not jump: its largest step not explained by its
//!   own velocity (the trapezoid of the two ends) under a fifth of what the
//!   car covers between outputs at its top speed (15 m/s at 30 Hz: 0.5 m);
//! - Plaza: the map instance (wheels and ranges) against the odom one
//!   (wheels alone) on the ground truth: ranges must at least halve the
//!   error of dead reckoning.

use estim_lab::{report, robot_fusion};

use estim::robot::fusion::FusionConfig;
use report::rms;
use robot_fusion::{errors, load, run};
use std::path::Path;

fn config(name: &str) -> FusionConfig {
    FusionConfig::read(&Path::new(env!("CARGO_MANIFEST_DIR")).join("estim-models/robot/configs").join(name)).unwrap()
}

#[test]
#[ignore = "release: real data (run by .ci/run)"]
fn kitti_map_beats_interpolation_and_odom_never_jumps() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/kitti");
    if !dir.is_dir() {
        println!("skipped: no KITTI data at {}", dir.display());
        return;
    }
    let cfg = config("kitti.toml");
    let data = load(&dir, &cfg).unwrap();
    let r = run(&cfg, &data).unwrap();
    let baseline = rms(errors(data.baseline.as_ref().unwrap(), &data.reference));
    assert!((baseline - 1.00).abs() < 0.005, "interpolation {baseline}");
    let map = &r.tracks["map"];
    let map_errors = errors(&map.at_reference, &data.reference);
    assert_eq!(map_errors.len(), data.reference.len());
    let map_rms = rms(map_errors);
    println!(
        "map {map_rms:.3} m against interpolation {baseline:.3} m; odom jump {:.3} m",
        r.tracks["odom"].largest_jump
    );
    assert!(map_rms < baseline / 2.0, "map {map_rms} m");
    assert!(r.tracks["odom"].largest_jump < 0.1, "odom jump {}", r.tracks["odom"].largest_jump);
    assert!(r.stats.iter().all(|(_, _, c)| c[3] == 0), "failures: {:?}", r.stats);
}

#[test]
#[ignore = "release: real data (run by .ci/run)"]
fn plaza_ranges_halve_dead_reckoning() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/plaza");
    if !dir.is_dir() {
        println!("skipped: no Plaza data at {}", dir.display());
        return;
    }
    let cfg = config("plaza.toml");
    let data = load(&dir, &cfg).unwrap();
    let r = run(&cfg, &data).unwrap();
    let score = |name: &str| rms(errors(&r.tracks[name].at_reference, &data.reference));
    let (odom, map) = (score("odom"), score("map"));
    println!("Plaza: odom {odom:.3} m, map {map:.3} m");
    assert!(map < odom / 2.0, "map {map} m, odom {odom} m");
    // a robot at walking speed, outputs at 10 Hz: a step of 0.15 m at most,
    // and nothing of it the velocity does not explain beyond a third
    assert!(r.tracks["odom"].largest_jump < 0.05, "odom jump {}", r.tracks["odom"].largest_jump);
}
