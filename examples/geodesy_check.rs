//! The navsat transform's geodesy against reference values: UTM zone,
//! easting, northing, meridian convergence and scale, and east-north-up
//! offsets, for every point of a file in the format of
//! `../shared/fixtures/geodesy/navsat.json` (values from PROJ and pymap3d).
//!
//! ```text
//! cargo run --release --example geodesy_check -- [FILE.json]
//! ```
//!
//! Prints the largest difference of each quantity and the point where it
//! is, and exits with status 1 when a zone or hemisphere differs, an
//! easting, northing or ENU offset is more than 1 mm off, or a convergence
//! more than 1e-6 degrees (the bounds of estim's navsat transform). With no
//! argument it reads the fixture in `../shared` if that folder exists.
//! Either section (`utm`, `enu`) may be missing; a point that cannot be
//! read is an error naming its section and index.

use clap::Parser;
use estim::robot::fusion::navsat::{enu, utm, utm_in_zone};
use serde::Deserialize;
use std::path::PathBuf;
use std::process::ExitCode;

/// Checks the navsat geodesy against a reference file.
#[derive(Parser)]
struct Args {
    /// The reference file (JSON: `utm` and `enu` arrays).
    file: Option<PathBuf>,
}

#[derive(Deserialize)]
struct UtmPoint {
    lat: f64,
    lon: f64,
    zone: u8,
    north: bool,
    easting: f64,
    northing: f64,
    convergence_deg: f64,
    scale: f64,
}

#[derive(Deserialize)]
struct EnuPoint {
    datum: [f64; 3],
    lat: f64,
    lon: f64,
    alt: f64,
    east: f64,
    north: f64,
    up: f64,
}

#[derive(Deserialize)]
struct Reference {
    #[serde(default)]
    utm: Vec<UtmPoint>,
    #[serde(default)]
    enu: Vec<EnuPoint>,
}

/// The largest of one quantity's differences, and where.
struct Worst {
    what: &'static str,
    bound: f64,
    value: f64,
    at: String,
}

impl Worst {
    fn new(what: &'static str, bound: f64) -> Self {
        Self { what, bound, value: 0.0, at: String::new() }
    }
    fn see(&mut self, d: f64, at: impl FnOnce() -> String) {
        // a NaN difference counts as the worst
        if d.is_nan() || d > self.value {
            self.value = if d.is_nan() { f64::INFINITY } else { d };
            self.at = at();
        }
    }
}

fn main() -> ExitCode {
    let args = Args::parse();
    let path = args.file.unwrap_or_else(|| PathBuf::from("../shared/fixtures/geodesy/navsat.json"));
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("{}: {e}", path.display());
            return ExitCode::from(2);
        }
    };
    let reference: Reference = match serde_json::from_str(&text) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("{}: line {}: {e}", path.display(), e.line());
            return ExitCode::from(2);
        }
    };
    let mut zones_wrong = 0;
    let mut east = Worst::new("UTM easting (m)", 1e-3);
    let mut north = Worst::new("UTM northing (m)", 1e-3);
    let mut conv = Worst::new("convergence (deg)", 1e-6);
    let mut scale = Worst::new("scale factor", f64::INFINITY);
    let mut offset = Worst::new("ENU offset (m)", 1e-3);
    for (i, p) in reference.utm.iter().enumerate() {
        let at = || format!("utm[{i}] ({}, {})", p.lat, p.lon);
        match utm(p.lat, p.lon) {
            Ok(u) if u.zone == p.zone && u.north == p.north => {}
            Ok(u) => {
                zones_wrong += 1;
                eprintln!("{}: zone {}{} instead of {}{}", at(), u.zone, hemi(u.north), p.zone, hemi(p.north));
            }
            Err(e) => {
                zones_wrong += 1;
                eprintln!("{}: {e}", at());
            }
        }
        // the coordinates in the reference's own zone, so that a zone
        // disagreement is counted once, above
        match utm_in_zone(p.lat, p.lon, p.zone, p.north) {
            Ok(u) => {
                east.see((u.easting - p.easting).abs(), at);
                north.see((u.northing - p.northing).abs(), at);
                conv.see((u.convergence_deg - p.convergence_deg).abs(), at);
                scale.see((u.scale - p.scale).abs(), at);
            }
            Err(e) => {
                eprintln!("{}: {e}", at());
                east.see(f64::NAN, at);
            }
        }
    }
    for (i, p) in reference.enu.iter().enumerate() {
        let at = || format!("enu[{i}] ({}, {}) from ({}, {})", p.lat, p.lon, p.datum[0], p.datum[1]);
        match enu((p.datum[0], p.datum[1], p.datum[2]), p.lat, p.lon, p.alt) {
            Ok(v) => {
                let d = (v - nalgebra::Vector3::new(p.east, p.north, p.up)).amax();
                offset.see(d, at);
            }
            Err(e) => {
                eprintln!("{}: {e}", at());
                offset.see(f64::NAN, at);
            }
        }
    }
    println!("{}: {} UTM points, {} ENU points", path.display(), reference.utm.len(), reference.enu.len());
    println!("{:<20} {:>12} {:>10}  worst at", "quantity", "largest", "bound");
    let mut failed = zones_wrong > 0;
    for w in [&east, &north, &conv, &scale, &offset] {
        let bound = if w.bound.is_finite() { format!("{:.0e}", w.bound) } else { "-".into() };
        println!("{:<20} {:>12.3e} {:>10}  {}", w.what, w.value, bound, w.at);
        failed |= w.value > w.bound;
    }
    println!("zones or hemispheres that differ: {zones_wrong}");
    if failed {
        println!("FAILED: past the bounds");
        ExitCode::FAILURE
    } else {
        println!("all within bounds");
        ExitCode::SUCCESS
    }
}

fn hemi(north: bool) -> &'static str {
    if north { "N" } else { "S" }
}
