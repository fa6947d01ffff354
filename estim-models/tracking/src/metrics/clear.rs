//! CLEAR MOT: MOTA and MOTP (Bernardin and Stiefelhagen 2008), with the
//! matching rules of py-motmetrics.

use super::Sequence;
use crate::assignment::{CostMatrix, assign};
use crate::error::TrackingError;

/// The CLEAR MOT counts and scores.
#[derive(Clone, Debug, PartialEq)]
pub struct Clear {
    /// `1 - (FN + FP + IDSW) / GT`.
    pub mota: f64,
    /// Mean `1 - IoU` over the matches (lower is better; py-motmetrics'
    /// convention).
    pub motp: f64,
    /// Ground-truth boxes.
    pub num_gt: usize,
    /// Matches (including switches).
    pub matches: usize,
    /// Missed ground-truth boxes.
    pub false_negatives: usize,
    /// Result boxes matching nothing.
    pub false_positives: usize,
    /// Identity switches: a ground-truth object matched to another result
    /// id than the last time it was matched.
    pub id_switches: usize,
}

/// Per frame: matches of the last frame that still overlap enough are kept;
/// the rest are paired by a minimum-distance assignment that makes as many
/// pairs as possible; a pair whose result id differs from the object's last
/// one is a switch (Bernardin and Stiefelhagen 2008, 2.1.1 steps 1-3).
pub(crate) fn clear(seq: &Sequence, threshold: f64) -> Result<Clear, TrackingError> {
    let mut last_match: Vec<Option<usize>> = vec![None; seq.num_gt_ids];
    let (mut num_gt, mut matches, mut fp, mut fneg, mut sw, mut dist) = (0, 0, 0, 0, 0, 0.0);
    for f in &seq.frames {
        let (n, m) = (f.gt.len(), f.hyp.len());
        num_gt += n;
        let mut gt_done = vec![false; n];
        let mut hyp_done = vec![false; m];
        // 1. keep last frame's correspondences that are still valid
        for i in 0..n {
            if let Some(h) = last_match[f.gt[i]]
                && let Some(j) = (0..m).find(|&j| !hyp_done[j] && f.hyp[j] == h)
                && f.iou(i, j) >= threshold
            {
                gt_done[i] = true;
                hyp_done[j] = true;
                matches += 1;
                dist += 1.0 - f.iou(i, j);
            }
        }
        // 2. the rest: most pairs, then least distance. Leaving a row out
        // costs more than any set of valid pairs could, so cardinality comes
        // first.
        let rows: Vec<usize> = (0..n).filter(|&i| !gt_done[i]).collect();
        let cols: Vec<usize> = (0..m).filter(|&j| !hyp_done[j]).collect();
        if !rows.is_empty() && !cols.is_empty() {
            let big = 1.0 + rows.len().min(cols.len()) as f64;
            let c = CostMatrix::from_fn(rows.len(), cols.len(), |a, b| {
                let iou = f.iou(rows[a], cols[b]);
                if iou >= threshold { 1.0 - iou } else { f64::INFINITY }
            })?;
            for (a, b) in assign(&c, big)?.pairs {
                let (i, j) = (rows[a], cols[b]);
                let o = f.gt[i];
                if last_match[o].is_some_and(|h| h != f.hyp[j]) {
                    sw += 1;
                }
                last_match[o] = Some(f.hyp[j]);
                gt_done[i] = true;
                hyp_done[j] = true;
                matches += 1;
                dist += 1.0 - f.iou(i, j);
            }
        }
        fneg += gt_done.iter().filter(|d| !**d).count();
        fp += hyp_done.iter().filter(|d| !**d).count();
    }
    let mota = if num_gt > 0 { 1.0 - (fneg + fp + sw) as f64 / num_gt as f64 } else { f64::NAN };
    let motp = if matches > 0 { dist / matches as f64 } else { f64::NAN };
    Ok(Clear { mota, motp, num_gt, matches, false_negatives: fneg, false_positives: fp, id_switches: sw })
}
