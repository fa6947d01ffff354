//! The navsat transform's geodesy against the reference values of
//! `../shared/fixtures/geodesy/navsat.json` (PROJ through pyproj, and
//! pymap3d): UTM zones with the Norway and Svalbard exceptions, easting
//! and northing within 1 mm, convergence within 1e-6°, ENU offsets within
//! 1 mm. `cargo run --example geodesy_check -- FILE` runs the same check on
//! any file in this format.

use estim_robot::fusion::navsat::{enu, utm, utm_in_zone};
use serde_json::Value;
use std::path::PathBuf;

fn fixture() -> Option<Value> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/fixtures/geodesy/navsat.json");
    let text = std::fs::read_to_string(&path).ok()?;
    Some(serde_json::from_str(&text).unwrap())
}

#[test]
fn utm_and_enu_match_proj_and_pymap3d() {
    let Some(f) = fixture() else {
        println!("skipped: no geodesy fixture (see ../shared/fixtures/geodesy/README.md)");
        return;
    };
    let num = |v: &Value, k: &str| v[k].as_f64().unwrap();
    let utm_points = f["utm"].as_array().unwrap();
    assert!(utm_points.len() > 300);
    for p in utm_points {
        let (lat, lon) = (num(p, "lat"), num(p, "lon"));
        let zone = p["zone"].as_u64().unwrap() as u8;
        let north = p["north"].as_bool().unwrap();
        let u = utm(lat, lon).unwrap();
        assert_eq!((u.zone, u.north), (zone, north), "zone at ({lat}, {lon})");
        let u = utm_in_zone(lat, lon, zone, north).unwrap();
        assert!((u.easting - num(p, "easting")).abs() < 1e-3, "easting at ({lat}, {lon})");
        assert!((u.northing - num(p, "northing")).abs() < 1e-3, "northing at ({lat}, {lon})");
        assert!((u.convergence_deg - num(p, "convergence_deg")).abs() < 1e-6, "convergence at ({lat}, {lon})");
        assert!((u.scale - num(p, "scale")).abs() < 1e-9, "scale at ({lat}, {lon})");
    }
    for p in f["enu"].as_array().unwrap() {
        let d: Vec<f64> = p["datum"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        let e = enu((d[0], d[1], d[2]), num(p, "lat"), num(p, "lon"), num(p, "alt")).unwrap();
        let want = nalgebra::Vector3::new(num(p, "east"), num(p, "north"), num(p, "up"));
        assert!((e - want).amax() < 1e-3, "ENU of {p}");
    }
}

#[test]
fn bad_positions_are_typed_errors() {
    assert!(utm(f64::NAN, 0.0).is_err());
    assert!(utm(91.0, 0.0).is_err());
    // UTM stops at 84° N and 80° S (UPS beyond)
    assert!(utm(85.0, 10.0).is_err());
    assert!(utm(-81.0, 10.0).is_err());
    assert!(utm_in_zone(45.0, 10.0, 0, true).is_err());
    assert!(utm_in_zone(45.0, 10.0, 61, true).is_err());
    // more than 60° of longitude from the zone's centre
    assert!(utm_in_zone(45.0, 100.0, 31, true).is_err());
    assert!(enu((0.0, 0.0, 0.0), f64::INFINITY, 0.0, 0.0).is_err());
}
