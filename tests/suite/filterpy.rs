//! Every filterpy fixture in `../shared/fixtures/filterpy/` through the
//! matching back-end, at the README's bar: relative error at most 1e-9 on the
//! prior and posterior x and P at every step, K, NIS and log-likelihood
//! (filterpy 2.0.0 produced the expected numbers; an independent numpy
//! implementation reproduces them to 1e-14).

use estim_lab::fixture as runner;

use std::path::PathBuf;

fn fixture(name: &str) -> String {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/fixtures/filterpy").join(name);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn check(name: &str, quantities: &[&str]) {
    let a = runner::run(&fixture(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
    for q in quantities {
        let e = a.errors.get(*q).unwrap_or_else(|| panic!("{name}: {q} was not compared"));
        assert!(*e <= runner::TOLERANCE, "{name}: {q} differs from filterpy by {e:e} (bar 1e-9)");
    }
    assert!(a.worst() <= runner::TOLERANCE, "{name}: worst {:e}", a.worst());
}

const LINEAR: &[&str] = &["x_prior", "P_prior", "x_post", "P_post", "K", "nis", "log_likelihood"];
/// filterpy's `rts_smoother` over the whole run, in the linear fixtures.
const SMOOTHED: &[&str] = &["x_smooth", "P_smooth"];

#[test]
fn kf_battery() {
    check("kf_battery.json", LINEAR);
}

#[test]
fn kf_sonar() {
    check("kf_sonar.json", &[LINEAR, SMOOTHED].concat());
}

#[test]
fn kf_cv2d_control() {
    check("kf_cv2d_control.json", &[LINEAR, SMOOTHED].concat());
}

#[test]
fn ekf_robot_beacons() {
    check("ekf_robot_beacons.json", LINEAR);
}

#[test]
fn ukf_merwe_robot_beacons() {
    check("ukf_merwe_robot_beacons.json", &[LINEAR, &["weights"]].concat());
}

#[test]
fn ukf_julier_robot_beacons() {
    check("ukf_julier_robot_beacons.json", &[LINEAR, &["weights"]].concat());
}

/// The runner refuses malformed files with a reason instead of panicking.
#[test]
fn malformed_fixtures_are_refused() {
    assert!(runner::run("{").is_err());
    assert!(runner::run(r#"{"kind": "particle", "expected": {}}"#).is_err());
    let mut v: serde_json::Value = serde_json::from_str(&fixture("kf_sonar.json")).unwrap();
    v["H"] = serde_json::json!([[1.0, 0.0, 0.0]]);
    let e = runner::run(&v.to_string()).unwrap_err();
    assert!(e.contains("H"), "{e}");
    v["H"] = serde_json::json!([[1.0, f64::NAN]]);
    assert!(runner::run(&v.to_string()).is_err());
}
