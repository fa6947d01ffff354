//! Hand-computed toy sequences; each test says which definition gives its
//! numbers.

use super::evaluate;
use crate::bbox::BBox;
use crate::mot::MotRow;
use approx::assert_relative_eq;

fn row(frame: u32, id: u64, x: f64, y: f64, w: f64, h: f64) -> MotRow {
    MotRow { frame, id: Some(id), bbox: BBox { x, y, w, h }, conf: 1.0 }
}

/// One object for four frames, tracked perfectly but under id 7 for two
/// frames and id 8 for the next two.
///
/// - MOTA: one mismatch over four ground-truth boxes, no misses or false
///   positives: `1 - 1/4 = 0.75` (Bernardin and Stiefelhagen 2008, eq. 3).
/// - IDF1: the best one-to-one id map pairs the object with 7 or 8 for two
///   frames: `IDTP = 2`, `IDF1 = 2·2 / (4 + 4) = 0.5` (Ristani et al. 2016,
///   eqs. 9-11).
/// - HOTA: every box is a TP at every threshold, `DetA = 1`; each TP's
///   association has `TPA = 2, FNA = 2, FPA = 0`, so `AssA = 0.5` and
///   `HOTA = sqrt(0.5)` (Luiten et al. 2021, eqs. 6-11; their Fig. 2 makes
///   the same point with this split track).
#[test]
fn split_track_from_the_definitions() {
    let gt: Vec<_> = (1..=4).map(|t| row(t, 1, 10.0 * t as f64, 0.0, 10.0, 20.0)).collect();
    let hyp: Vec<_> = (1..=4).map(|t| row(t, if t <= 2 { 7 } else { 8 }, 10.0 * t as f64, 0.0, 10.0, 20.0)).collect();
    let s = evaluate(&gt, &hyp).unwrap();
    assert_eq!(s.clear.id_switches, 1);
    assert_relative_eq!(s.clear.mota, 0.75, epsilon = 1e-12);
    assert_relative_eq!(s.clear.motp, 0.0, epsilon = 1e-12);
    assert_relative_eq!(s.identity.idf1, 0.5, epsilon = 1e-12);
    assert_relative_eq!(s.hota.deta, 1.0, epsilon = 1e-12);
    assert_relative_eq!(s.hota.assa, 0.5, epsilon = 1e-12);
    assert_relative_eq!(s.hota.hota, 0.5f64.sqrt(), epsilon = 1e-12);
}

/// One object for two frames, found with IoU 0.72 (a 10 x 10 box against
/// the 10 x 7.2 box on its top; 0.72 lies between the HOTA thresholds 0.70
/// and 0.75), plus a stray result in frame 2.
///
/// - CLEAR: 2 matches, 1 FP: `MOTA = 1 - 1/2`, `MOTP = 1 - 0.72 = 0.28`
///   (Bernardin and Stiefelhagen 2008, eqs. 1 and 3, distance 1 - IoU).
/// - IDF1: `IDTP = 2` over 2 + 3 boxes: `4/5` (Ristani et al. 2016).
/// - HOTA: at the 14 thresholds up to 0.70 both boxes are TPs, DetA is
///   `2 / (2 + 0 + 1)` and AssA 1; at the 5 from 0.75 there are no TPs and
///   both are 0. So `HOTA = 14/19 · sqrt(2/3)`, `DetA = 14/19 · 2/3`,
///   `AssA = 14/19` (Luiten et al. 2021, eqs. 6-11 averaged over alpha,
///   eq. 2), and LocA as TrackEval averages it (a threshold without TPs
///   counts 1e-10 / 1e-10 = 1).
#[test]
fn false_positive_and_localisation_from_the_definitions() {
    let gt = vec![row(1, 1, 0.0, 0.0, 10.0, 10.0), row(2, 1, 0.0, 0.0, 10.0, 10.0)];
    let hyp = vec![row(1, 5, 0.0, 0.0, 10.0, 7.2), row(2, 5, 0.0, 0.0, 10.0, 7.2), row(2, 6, 100.0, 100.0, 5.0, 5.0)];
    let s = evaluate(&gt, &hyp).unwrap();
    assert_eq!((s.clear.matches, s.clear.false_positives, s.clear.false_negatives), (2, 1, 0));
    assert_relative_eq!(s.clear.mota, 0.5, epsilon = 1e-12);
    assert_relative_eq!(s.clear.motp, 0.28, epsilon = 1e-12);
    assert_relative_eq!(s.identity.idf1, 0.8, epsilon = 1e-12);
    assert_relative_eq!(s.hota.hota, 14.0 / 19.0 * (2.0f64 / 3.0).sqrt(), epsilon = 1e-12);
    assert_relative_eq!(s.hota.deta, 14.0 / 19.0 * 2.0 / 3.0, epsilon = 1e-12);
    assert_relative_eq!(s.hota.assa, 14.0 / 19.0, epsilon = 1e-12);
    assert_relative_eq!(s.hota.loca, (14.0 * 0.72 + 5.0) / 19.0, epsilon = 1e-12);
}

/// Bernardin and Stiefelhagen 2008, 2.1.1 step 1: a correspondence from the
/// last frame that is still valid is kept even when another result fits
/// better now. Frame 1: object matched to 5. Frame 2: 5 still overlaps (IoU
/// 0.6), 6 overlaps better (IoU 1): no switch, 6 is a false positive.
/// `MOTA = 1 - 1/2`.
#[test]
fn a_valid_correspondence_is_kept() {
    let gt = vec![row(1, 1, 0.0, 0.0, 10.0, 10.0), row(2, 1, 0.0, 0.0, 10.0, 10.0)];
    let hyp = vec![row(1, 5, 0.0, 0.0, 10.0, 10.0), row(2, 5, 0.0, 0.0, 10.0, 6.0), row(2, 6, 0.0, 0.0, 10.0, 10.0)];
    let s = evaluate(&gt, &hyp).unwrap();
    assert_eq!((s.clear.id_switches, s.clear.false_positives), (0, 1));
    assert_relative_eq!(s.clear.mota, 0.5, epsilon = 1e-12);
}

/// A miss (no results at all): MOTA 0, IDF1 0, HOTA 0 by every definition.
/// Bad input is an error, not a panic.
#[test]
fn empty_results_and_bad_input() {
    let gt = vec![row(1, 1, 0.0, 0.0, 10.0, 10.0)];
    let s = evaluate(&gt, &[]).unwrap();
    assert_relative_eq!(s.clear.mota, 0.0);
    assert_relative_eq!(s.identity.idf1, 0.0);
    assert_relative_eq!(s.hota.hota, 0.0);
    assert!(evaluate(&gt, &[row(1, 1, 0.0, 0.0, f64::NAN, 1.0)]).is_err());
    assert!(evaluate(&gt, &[row(1, 1, 0.0, 0.0, 1.0, 1.0), row(1, 1, 0.0, 0.0, 2.0, 1.0)]).is_err());
}
