//! The identity scores IDF1, IDP and IDR (Ristani et al. 2016, section 4).

use super::Sequence;
use crate::assignment::{CostMatrix, solve};
use crate::error::TrackingError;

/// Identity-level precision, recall and F1.
#[derive(Clone, Debug, PartialEq)]
pub struct Identity {
    /// `2 IDTP / (GT + results)`.
    pub idf1: f64,
    /// `IDTP / results`.
    pub idp: f64,
    /// `IDTP / GT`.
    pub idr: f64,
    /// Identity true positives under the best one-to-one map of ids.
    pub idtp: usize,
}

/// IDTP: the one-to-one map between ground-truth and result ids that
/// maximises the frames where mapped pairs overlap by `threshold` or more.
pub(crate) fn identity(seq: &Sequence, threshold: f64) -> Result<Identity, TrackingError> {
    let (ng, nh) = (seq.num_gt_ids, seq.num_hyp_ids);
    let mut overlap = vec![0usize; ng * nh];
    let (mut gt_total, mut hyp_total) = (0usize, 0usize);
    for f in &seq.frames {
        gt_total += f.gt.len();
        hyp_total += f.hyp.len();
        for (i, &o) in f.gt.iter().enumerate() {
            for (j, &h) in f.hyp.iter().enumerate() {
                if f.iou(i, j) >= threshold {
                    overlap[o * nh + h] += 1;
                }
            }
        }
    }
    let idtp = if ng == 0 || nh == 0 {
        0
    } else {
        let c = CostMatrix::from_fn(ng, nh, |o, h| -(overlap[o * nh + h] as f64))?;
        solve(&c)?.iter().enumerate().filter_map(|(o, h)| h.map(|h| overlap[o * nh + h])).sum()
    };
    let ratio = |a: usize, b: usize| if b > 0 { a as f64 / b as f64 } else { f64::NAN };
    Ok(Identity {
        idf1: ratio(2 * idtp, gt_total + hyp_total),
        idp: ratio(idtp, hyp_total),
        idr: ratio(idtp, gt_total),
        idtp,
    })
}
