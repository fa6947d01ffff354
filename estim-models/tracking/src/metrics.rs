//! Multi-object tracking scores: CLEAR MOT (MOTA, MOTP), the identity
//! scores (IDF1, IDP, IDR) and HOTA (with DetA, AssA, LocA).
//!
//! [`evaluate`] scores a results file against ground truth the way the
//! MOTChallenge tools do: boxes are similar by IoU; CLEAR and identity
//! scores count a pair as a match at IoU >= 0.5 (py-motmetrics'
//! `iou_matrix(max_iou=0.5)`); HOTA averages over the 19 thresholds
//! 0.05..0.95 (TrackEval).
//!
//! # References
//!
//! - K. Bernardin and R. Stiefelhagen, "Evaluating Multiple Object Tracking
//!   Performance: The CLEAR MOT Metrics", EURASIP J. Image and Video
//!   Processing (2008), section 2.1.
//! - E. Ristani et al., "Performance Measures and a Data Set for
//!   Multi-Target, Multi-Camera Tracking", ECCV workshops (2016), section 4.
//! - J. Luiten et al., "HOTA: A Higher Order Metric for Evaluating
//!   Multi-Object Tracking", IJCV 129 (2021), section 5.

mod clear;
mod hota;
mod identity;

pub use clear::Clear;
pub use hota::Hota;
pub use identity::Identity;

use crate::error::TrackingError;
use crate::mot::{MotRow, rows_by_frame};
use std::collections::HashMap;

/// Every score of one sequence.
#[derive(Clone, Debug, PartialEq)]
pub struct Scores {
    /// CLEAR MOT counts and MOTA, MOTP.
    pub clear: Clear,
    /// IDF1, IDP, IDR.
    pub identity: Identity,
    /// HOTA, DetA, AssA, LocA.
    pub hota: Hota,
}

/// One frame of ground truth and results, ids turned into dense indices and
/// the IoU of every pair.
pub(crate) struct Frame {
    pub gt: Vec<usize>,
    pub hyp: Vec<usize>,
    /// `iou[i * hyp.len() + j]`.
    pub iou: Vec<f64>,
}

impl Frame {
    pub(crate) fn iou(&self, i: usize, j: usize) -> f64 {
        self.iou[i * self.hyp.len() + j]
    }
}

/// The frames of a sequence with dense ids.
pub(crate) struct Sequence {
    pub frames: Vec<Frame>,
    pub num_gt_ids: usize,
    pub num_hyp_ids: usize,
}

fn dense(ids: &mut HashMap<u64, usize>, id: u64) -> usize {
    let n = ids.len();
    *ids.entry(id).or_insert(n)
}

impl Sequence {
    pub(crate) fn new(gt: &[MotRow], hyp: &[MotRow]) -> Result<Self, TrackingError> {
        for r in gt.iter().chain(hyp) {
            r.bbox.validate()?;
        }
        crate::mot::check_frames(gt)?;
        crate::mot::check_frames(hyp)?;
        let last = gt.iter().chain(hyp).map(|r| r.frame).max().unwrap_or(0);
        let (gt_frames, hyp_frames) = (rows_by_frame(gt, last), rows_by_frame(hyp, last));
        let (mut gt_ids, mut hyp_ids) = (HashMap::new(), HashMap::new());
        let mut frames = Vec::with_capacity(last as usize);
        for (g, h) in gt_frames.iter().zip(&hyp_frames) {
            for (what, rows) in [("ground truth", g), ("results", h)] {
                let mut seen = Vec::with_capacity(rows.len());
                for r in rows.iter() {
                    seen.push(r.id.ok_or(TrackingError::MissingId { what, frame: r.frame })?);
                }
                seen.sort_unstable();
                if let Some(w) = seen.windows(2).find(|w| w[0] == w[1]) {
                    return Err(TrackingError::DuplicateId { what, id: w[0], frame: rows[0].frame });
                }
            }
            let mut iou = Vec::with_capacity(g.len() * h.len());
            for a in g {
                for b in h {
                    iou.push(a.bbox.iou(&b.bbox));
                }
            }
            frames.push(Frame {
                // every id was checked present above
                gt: g.iter().map(|r| dense(&mut gt_ids, r.id.unwrap_or_default())).collect(),
                hyp: h.iter().map(|r| dense(&mut hyp_ids, r.id.unwrap_or_default())).collect(),
                iou,
            });
        }
        Ok(Sequence { frames, num_gt_ids: gt_ids.len(), num_hyp_ids: hyp_ids.len() })
    }
}

/// Scores results `hyp` against ground truth `gt` (rows to ignore already
/// removed, as [`read_ground_truth`](crate::mot::read_ground_truth) does).
///
/// ```
/// use estim_tracking::mot::{FrameOrder, parse};
/// use estim_tracking::metrics::evaluate;
/// let gt = parse("1,1,0,0,10,10,1\n2,1,1,0,10,10,1\n", FrameOrder::Any).unwrap();
/// let s = evaluate(&gt, &gt).unwrap();
/// assert!((s.clear.mota - 1.0).abs() < 1e-12 && (s.hota.hota - 1.0).abs() < 1e-12);
/// ```
///
/// # Errors
///
/// [`TrackingError::InvalidBox`] for a box that is not finite and positive,
/// [`TrackingError::InvalidParameter`] for a frame outside
/// `1..=`[`MAX_FRAME`](crate::mot::MAX_FRAME),
/// [`TrackingError::DuplicateId`] for an id repeated within a frame,
/// [`TrackingError::EmptyGroundTruth`] for ground truth without rows (the
/// scores' denominators).
pub fn evaluate(gt: &[MotRow], hyp: &[MotRow]) -> Result<Scores, TrackingError> {
    if gt.is_empty() {
        return Err(TrackingError::EmptyGroundTruth);
    }
    let seq = Sequence::new(gt, hyp)?;
    Ok(Scores { clear: clear::clear(&seq, 0.5)?, identity: identity::identity(&seq, 0.5)?, hota: hota::hota(&seq)? })
}

#[cfg(test)]
mod tests;
