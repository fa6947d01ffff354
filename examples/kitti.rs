//! KITTI: a real car's IMU and GPS fused by the error-state INS, with every
//! other GPS fix held out and scored.
//!
//! ```text
//! cargo run --release --example kitti -- DIR
//! ```
//!
//! reads `DIR/KittiEquivBiasedImu.txt`, `DIR/KittiEquivBiasedImu_metadata.txt`
//! and `DIR/KittiGps_converted.txt` (a KITTI drive as GTSAM ships it); with
//! no argument, `../shared/data/kitti` if that folder exists. The logic is
//! in `examples/lab/kitti.rs`.

#[path = "lab/kitti.rs"]
mod kitti;
#[path = "lab/report.rs"]
mod report;
#[path = "plot/svg.rs"]
mod svg;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.as_slice() {
        [dir] => kitti::run_on(&PathBuf::from(dir)).map(|(report, _)| report),
        [] if Path::new(kitti::DEFAULT_DIR).is_dir() => kitti::run(false),
        _ => {
            eprintln!("usage: cargo run --release --example kitti -- DIR   (reads DIR/KittiEquivBiasedImu.txt, ...)");
            return ExitCode::from(2);
        }
    };
    match result {
        Ok(report) => {
            report.print();
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("kitti: {e}");
            ExitCode::FAILURE
        }
    }
}
