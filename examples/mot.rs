//! Runs a tracker over a MOTChallenge detection file and writes its results.
//!
//! ```text
//! cargo run --release --example mot -- --tracker sort|bytetrack|ocsort \
//!     --det DET.txt --out RESULT.txt [--gt GT.txt]
//! ```
//!
//! Works on any MOT15-format sequence (`frame,id,x,y,w,h,conf,...`, frames in
//! order). The results are written in MOTChallenge format
//! (`frame,id,x,y,w,h,1,-1,-1,-1`); with `--gt` the run is scored at IoU 0.5
//! (ground-truth rows with conf 0 ignored) and MOTA, MOTP, IDF1 and HOTA
//! are printed. `--interpolate 20` fills track gaps of up to 20 frames
//! linearly afterwards (offline; what the OC-SORT and ByteTrack papers do
//! to their results). For example, on the data beside the repository:
//!
//! ```text
//! cargo run --release --example mot -- --tracker sort \
//!     --det ../shared/data/mot15/TUD-Campus/det.txt --out target/sort.txt \
//!     --gt ../shared/data/mot15/TUD-Campus/gt.txt
//! ```

use clap::{Parser, ValueEnum};
use estim::tracking::TrackingError;
use estim::tracking::interpolation::interpolate;
use estim::tracking::metrics::evaluate;
use estim::tracking::mot::{detections_by_frame, read_detections, read_ground_truth, write_results};
use estim::tracking::track::Detection;
use estim::tracking::tracker::{ByteTrack, OcSort, Sort, Tracker, run};
use std::error::Error;
use std::time::Instant;

/// Runs a tracker over a MOTChallenge detection file and writes its results.
#[derive(Parser)]
struct Args {
    /// The tracker, each with its authors' parameters.
    #[arg(long, value_enum)]
    tracker: Which,
    /// The detections (MOT15 format: frame,id,x,y,w,h,conf,..., frames in order).
    #[arg(long)]
    det: String,
    /// Where the results go (MOTChallenge format).
    #[arg(long)]
    out: String,
    /// Ground truth to score the run against (IoU 0.5).
    #[arg(long)]
    gt: Option<String>,
    /// Fill track gaps of up to this many frames linearly afterwards.
    #[arg(long, value_name = "MAX_GAP")]
    interpolate: Option<u32>,
}

/// The trackers `--tracker` names.
#[derive(Clone, Copy, ValueEnum)]
enum Which {
    Sort,
    Bytetrack,
    Ocsort,
}

impl Which {
    fn name(self) -> &'static str {
        match self {
            Which::Sort => "sort",
            Which::Bytetrack => "bytetrack",
            Which::Ocsort => "ocsort",
        }
    }
}

fn main() {
    if let Err(e) = run_cli() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn run_cli() -> Result<(), Box<dyn Error>> {
    let args = Args::parse();
    let make = |which: Which| -> Box<dyn Tracker> {
        match which {
            Which::Sort => Box::new(Sort::original()),
            Which::Bytetrack => Box::new(ByteTrack::original()),
            Which::Ocsort => Box::new(OcSort::original()),
        }
    };
    let mut tracker = make(args.tracker);
    let det = read_detections(&args.det)?;
    let frames = detections_by_frame(&det)?;
    let started = Instant::now();
    let mut rows = match run(tracker.as_mut(), &frames) {
        Ok(rows) => rows,
        Err(TrackingError::Frame { frame, source }) => {
            // name the line: the detection of that frame a fresh tracker
            // refuses on its own (rows are the file's non-blank lines, in order)
            let text = std::fs::read_to_string(&args.det)?;
            let lines: Vec<usize> =
                text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()).map(|(k, _)| k + 1).collect();
            let culprit = det
                .iter()
                .zip(&lines)
                .filter(|(r, _)| r.frame == frame)
                .find(|(r, _)| make(args.tracker).update(&[Detection::new(r.bbox, r.conf)]).is_err());
            return Err(match culprit {
                Some((_, line)) => format!("{}: line {line} (frame {frame}): {source}", args.det),
                None => format!("{}: frame {frame}: {source}", args.det),
            }
            .into());
        }
        Err(e) => return Err(e.into()),
    };
    let seconds = started.elapsed().as_secs_f64();
    if let Some(gap) = args.interpolate {
        // offline: gaps of up to `gap` frames filled linearly (the OC-SORT and
        // ByteTrack papers use 20)
        rows = interpolate(&rows, gap);
    }
    write_results(&args.out, &rows)?;
    let ids = rows.iter().map(|r| r.id).collect::<std::collections::BTreeSet<_>>().len();
    println!("{} on {}", args.tracker.name(), args.det);
    println!(
        "  frames {:>6}   detections {:>7}   result rows {:>7}   ids {:>5}",
        frames.len(),
        det.len(),
        rows.len(),
        ids
    );
    println!(
        "  time {:.2} ms ({:.0} frames/s); results written to {}",
        seconds * 1e3,
        frames.len() as f64 / seconds,
        args.out
    );
    if let Some(gt) = &args.gt {
        let s = evaluate(&read_ground_truth(gt)?, &rows)?;
        println!();
        println!(
            "  {:>6}  {:>6}  {:>6}  {:>6}  {:>6}  {:>6}  {:>5}  {:>5}  {:>5}",
            "MOTA", "IDF1", "HOTA", "DetA", "AssA", "MOTP", "FP", "FN", "IDSW"
        );
        println!(
            "  {:>6.1}  {:>6.1}  {:>6.1}  {:>6.1}  {:>6.1}  {:>6.3}  {:>5}  {:>5}  {:>5}",
            100.0 * s.clear.mota,
            100.0 * s.identity.idf1,
            100.0 * s.hota.hota,
            100.0 * s.hota.deta,
            100.0 * s.hota.assa,
            s.clear.motp,
            s.clear.false_positives,
            s.clear.false_negatives,
            s.clear.id_switches
        );
        println!("  (MOTA, IDF1, HOTA, DetA, AssA in %; MOTP is the mean 1 - IoU of matches, lower is better)");
    }
    Ok(())
}
