//! Consistency of EKF-SLAM on the Bailey-style simulator, by Monte-Carlo:
//! the pose's NEES averaged over 20 runs of two laps, held to the 95 %
//! band of a 20-run average of `χ²(3)` (`runs · mean ~ χ²(3 runs)`,
//! Bar-Shalom, Li and Kirubarajan 2001, 5.4.2).
//!
//! What the literature says it should show, and it does: the standard EKF
//! grows over-confident as the map is revisited (Bailey et al., IROS 2006;
//! Huang, Mourikis and Roumeliotis, IJRR 29(5), 2010: its linearisation
//! gains information in the unobservable heading), while first-estimates
//! Jacobians keep the NEES in the band.

use estim_core::chi_square::average_band;
use estim_slam::{Association, SimConfig, SimFilter, World, run_simulation, simulate};

const RUNS: u64 = 20;

/// The mean NEES per scan over the runs.
fn mean_nees(world: &World, cfg: &SimConfig, first_estimates: bool) -> Vec<f64> {
    let mut mean: Vec<f64> = Vec::new();
    for seed in 0..RUNS {
        let steps = simulate(world, cfg, 100 + seed).unwrap();
        let run =
            run_simulation(&steps, world.start().unwrap(), cfg, &SimFilter { first_estimates, ..SimFilter::default() })
                .unwrap();
        mean.resize(run.nees.len(), 0.0);
        for (m, (_, n)) in mean.iter_mut().zip(&run.nees) {
            *m += n / RUNS as f64;
        }
    }
    mean
}

#[test]
fn first_estimates_keep_the_nees_in_band_where_the_standard_ekf_leaves_it() {
    let cfg = SimConfig { laps: 2, ..SimConfig::default() };
    let world = World::course(35, 1);
    let (low, high) = average_band(0.95, 3, RUNS as usize).unwrap();
    let standard = mean_nees(&world, &cfg, false);
    let fej = mean_nees(&world, &cfg, true);
    let inside = |v: &[f64]| v.iter().filter(|n| (low..=high).contains(*n)).count() as f64 / v.len() as f64;
    let second_lap = |v: &[f64]| v[v.len() / 2..].iter().sum::<f64>() / (v.len() - v.len() / 2) as f64;
    println!(
        "band [{low:.2}, {high:.2}]; in band: standard {:.0} %, FEJ {:.0} %; second-lap mean: standard {:.2}, FEJ {:.2}",
        100.0 * inside(&standard),
        100.0 * inside(&fej),
        second_lap(&standard),
        second_lap(&fej)
    );
    // FEJ: in the band most of the time, its second lap's mean inside it
    assert!(inside(&fej) > 0.8, "FEJ in band {:.2}", inside(&fej));
    assert!((low..=high).contains(&second_lap(&fej)));
    // standard: over-confident, its second lap's mean above the band
    assert!(second_lap(&standard) > high, "standard second lap {:.2}", second_lap(&standard));
    assert!(inside(&standard) < inside(&fej));
}

#[test]
fn known_and_jcbb_association_agree_on_the_simulator() {
    // Bailey's noise (1°, 0.1 m): the landmarks are far apart against it,
    // so JCBB pairs every reading as the true ids do
    let cfg = SimConfig::default();
    let world = World::course(35, 1);
    let steps = simulate(&world, &cfg, 7).unwrap();
    let known = run_simulation(&steps, world.start().unwrap(), &cfg, &SimFilter::default()).unwrap();
    let jcbb = run_simulation(
        &steps,
        world.start().unwrap(),
        &cfg,
        &SimFilter { association: Some(Association::Jcbb), ..SimFilter::default() },
    )
    .unwrap();
    assert_eq!(known.wrong, 0);
    assert!(jcbb.wrong as f64 <= 0.01 * jcbb.used as f64, "{} wrong of {}", jcbb.wrong, jcbb.used);
    assert!(jcbb.map.len() <= known.map.len() + 1, "{} landmarks for {}", jcbb.map.len(), known.map.len());
}

#[test]
fn a_bad_simulation_is_an_error_not_a_panic() {
    let world = World::course(5, 1);
    for cfg in [
        SimConfig { observe_every: 0, ..SimConfig::default() },
        SimConfig { dt: f64::NAN, ..SimConfig::default() },
        SimConfig { wheelbase: 0.0, ..SimConfig::default() },
        SimConfig { bearing_std: -1.0, ..SimConfig::default() },
    ] {
        assert!(matches!(simulate(&world, &cfg, 1), Err(estim_core::Error::InvalidParameter { .. })));
    }
    let lonely = World { waypoints: world.waypoints[..1].to_vec(), ..world.clone() };
    assert!(simulate(&lonely, &SimConfig::default(), 1).is_err());
    let nowhere = World { waypoints: vec![], ..world };
    assert!(simulate(&nowhere, &SimConfig::default(), 1).is_err());
}
