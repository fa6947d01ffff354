//! Runs a filterpy reference fixture through the matching estim back-end and
//! prints, for each quantity, the largest relative error against the file.
//! Exits non-zero when any error is above 1e-9 (the fixtures README's bar).
//!
//! ```text
//! cargo run --release --example fixture -- ../shared/fixtures/filterpy/kf_sonar.json
//! ```
//!
//! It reads any file of the fixtures' format: linear problems of any size up
//! to 9 states and 6 measurements, and the unicycle range-bearing robot under
//! the EKF or the UKF (Merwe or Julier points).

use estim_lab::fixture as runner;

use clap::Parser;
use std::process::ExitCode;

/// Runs filterpy fixture files through estim and prints the largest
/// differences.
#[derive(Parser)]
struct Args {
    /// The fixture files (JSON, in the format of ../shared/fixtures/filterpy/).
    #[arg(required = true)]
    paths: Vec<String>,
}

fn main() -> ExitCode {
    let Args { paths } = Args::parse();
    let mut failed = false;
    for path in &paths {
        let text = match std::fs::read_to_string(path) {
            Ok(t) => t,
            Err(e) => {
                eprintln!("{path}: cannot read: {e}");
                failed = true;
                continue;
            }
        };
        match runner::run(&text) {
            Ok(a) => {
                println!("{path}: {}", a.title);
                println!("  {:<16} {:>12}  verdict", "quantity", "max rel err");
                for (q, e) in &a.errors {
                    let ok = *e <= runner::TOLERANCE;
                    println!("  {q:<16} {e:>12.3e}  {}", if ok { "ok" } else { "FAIL" });
                    failed |= !ok;
                }
                for (q, why) in &a.skipped {
                    println!("  {q:<16} {:>12}  not compared: {why}", "-");
                }
                println!("  worst {:.3e} (bar {:.0e})", a.worst(), runner::TOLERANCE);
            }
            Err(e) => {
                eprintln!("{path}: {e}");
                failed = true;
            }
        }
    }
    if failed { ExitCode::FAILURE } else { ExitCode::SUCCESS }
}
