//! Every tracker on MOT15 TUD-Campus with its public detections, scored at
//! IoU 0.5 against the ground truth (rows with conf 0 ignored).
//!
//! Reference figures (`../shared/data/README.md`): the original SORT
//! (`max_age 1, min_hits 3, iou 0.3`) scored with py-motmetrics gives MOTA
//! 62.7 %, IDF1 60.6 %, MOTP 0.273; ours must be within 1 point.

use estim_tracking::metrics::{Scores, evaluate};
use estim_tracking::mot::{detections_by_frame, read_detections, read_ground_truth};
use estim_tracking::tracker::{Sort, Tracker, run};
use std::path::PathBuf;

fn sequence() -> Option<PathBuf> {
    // tests run in the crate's directory; the data sit beside the repository
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/mot15/TUD-Campus");
    if dir.join("det.txt").exists() && dir.join("gt.txt").exists() {
        Some(dir)
    } else {
        println!(
            "skipped: {} not found (the MOT15 data live in ../shared/data relative to the repository)",
            dir.display()
        );
        None
    }
}

fn score(tracker: &mut dyn Tracker, dir: &std::path::Path) -> Scores {
    let det = read_detections(dir.join("det.txt")).unwrap();
    let gt = read_ground_truth(dir.join("gt.txt")).unwrap();
    let rows = run(tracker, &detections_by_frame(&det).unwrap()).unwrap();
    evaluate(&gt, &rows).unwrap()
}

#[test]
fn sort_reproduces_the_original() {
    let Some(dir) = sequence() else { return };
    let s = score(&mut Sort::original(), &dir);
    println!(
        "SORT: MOTA {:.1} % IDF1 {:.1} % HOTA {:.1} % MOTP {:.3} (FP {} FN {} IDSW {})",
        100.0 * s.clear.mota,
        100.0 * s.identity.idf1,
        100.0 * s.hota.hota,
        s.clear.motp,
        s.clear.false_positives,
        s.clear.false_negatives,
        s.clear.id_switches
    );
    assert!((100.0 * s.clear.mota - 62.7).abs() <= 1.0, "MOTA {}", s.clear.mota);
    assert!((100.0 * s.identity.idf1 - 60.6).abs() <= 1.0, "IDF1 {}", s.identity.idf1);
    assert!((s.clear.motp - 0.273).abs() <= 0.01, "MOTP {}", s.clear.motp);
}

#[test]
fn every_tracker_is_scored() {
    use estim_tracking::tracker::{ByteTrack, OcSort};
    let Some(dir) = sequence() else { return };
    for (name, mut t) in [
        ("SORT", Box::new(Sort::original()) as Box<dyn Tracker>),
        ("ByteTrack", Box::new(ByteTrack::original())),
        ("OC-SORT", Box::new(OcSort::original())),
    ] {
        let s = score(t.as_mut(), &dir);
        println!(
            "{name:10} MOTA {:5.1} %  IDF1 {:5.1} %  HOTA {:5.1} %  MOTP {:.3}  FP {:3} FN {:3} IDSW {:2}",
            100.0 * s.clear.mota,
            100.0 * s.identity.idf1,
            100.0 * s.hota.hota,
            s.clear.motp,
            s.clear.false_positives,
            s.clear.false_negatives,
            s.clear.id_switches
        );
        // a floor, not a target: any of them far below SORT is broken
        assert!(s.clear.mota > 0.5 && s.identity.idf1 > 0.5, "{name}");
    }
}

/// The goal: one of ours above the best reference on both MOTA
/// (SORT's 62.7 %) and IDF1 (OC-SORT's 68.7 %). OC-SORT with the authors'
/// defaults plus the linear interpolation of gaps up to 20 frames that the
/// OC-SORT and ByteTrack papers apply to their own results; nothing tuned
/// on this sequence. (Tried and not kept: `use_byte`, `det_thresh 0.5`,
/// `min_hits 1`; none did better.)
#[test]
fn ocsort_with_the_papers_interpolation_beats_both_references() {
    use estim_tracking::interpolation::{PAPER_MAX_GAP, interpolate};
    use estim_tracking::tracker::OcSort;
    let Some(dir) = sequence() else { return };
    let det = read_detections(dir.join("det.txt")).unwrap();
    let gt = read_ground_truth(dir.join("gt.txt")).unwrap();
    let rows = run(&mut OcSort::original(), &detections_by_frame(&det).unwrap()).unwrap();
    let s = evaluate(&gt, &interpolate(&rows, PAPER_MAX_GAP)).unwrap();
    println!(
        "OC-SORT + interpolation: MOTA {:.1} % IDF1 {:.1} % HOTA {:.1} % MOTP {:.3}",
        100.0 * s.clear.mota,
        100.0 * s.identity.idf1,
        100.0 * s.hota.hota,
        s.clear.motp
    );
    assert!(100.0 * s.clear.mota > 62.7 && 100.0 * s.identity.idf1 > 68.7);
}
