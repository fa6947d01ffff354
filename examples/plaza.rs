//! Plaza: a real robot localised by wheel odometry and radio ranges to four
//! beacons, against its ground truth.
//!
//! ```text
//! cargo run --release --example plaza -- DIR Plaza1
//! ```
//!
//! STORY

#[path = "lab/plaza.rs"]
mod plaza;
#[path = "lab/report.rs"]
mod report;
#[path = "plot/svg.rs"]
mod svg;

use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (dir, name) = match args.as_slice() {
        [dir, name] => (PathBuf::from(dir), name.clone()),
        [] if std::path::Path::new(plaza::DEFAULT_DIR).is_dir() => {
            (PathBuf::from(plaza::DEFAULT_DIR), plaza::DEFAULT_RUN.to_string())
        }
        _ => {
            eprintln!("usage: cargo run --release --example plaza -- DIR NAME   (reads DIR/NAME_{{DR,TD,TL,GT}}.csv)");
            return ExitCode::from(2);
        }
    };
    match plaza::run_on(&dir, &name) {
        Ok(report) => {
            report.print();
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("plaza: {e}");
            ExitCode::FAILURE
        }
    }
}
