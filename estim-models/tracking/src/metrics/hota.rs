//! HOTA (Luiten et al. 2021), computed as TrackEval does.

use super::Sequence;
use crate::assignment::{CostMatrix, solve};
use crate::error::TrackingError;

/// The 19 localisation thresholds `0.05, 0.10, ..., 0.95`.
pub const ALPHAS: usize = 19;

/// HOTA and its parts, each averaged over the 19 thresholds.
#[derive(Clone, Debug, PartialEq)]
pub struct Hota {
    /// `sqrt(DetA · AssA)`, averaged over thresholds.
    pub hota: f64,
    /// Detection accuracy `TP / (TP + FN + FP)`.
    pub deta: f64,
    /// Association accuracy: mean over TPs of `TPA / (TPA + FNA + FPA)`.
    pub assa: f64,
    /// Localisation accuracy: mean IoU of the TPs.
    pub loca: f64,
    /// HOTA at each threshold.
    pub per_alpha: [f64; ALPHAS],
}

/// Luiten et al. 2021, eqs. 3-11: per frame, pairs are chosen by a
/// maximum-score assignment where the score is IoU weighted by how well the
/// two ids align over the whole sequence; at each threshold the pairs with
/// IoU at least alpha are the TPs.
pub(crate) fn hota(seq: &Sequence) -> Result<Hota, TrackingError> {
    let (ng, nh) = (seq.num_gt_ids, seq.num_hyp_ids);
    // global alignment from soft IoU-weighted co-occurrence (TrackEval)
    let mut potential = vec![0.0; ng * nh];
    let mut gt_count = vec![0.0; ng];
    let mut hyp_count = vec![0.0; nh];
    for f in &seq.frames {
        let (n, m) = (f.gt.len(), f.hyp.len());
        let row_sum: Vec<f64> = (0..n).map(|i| (0..m).map(|j| f.iou(i, j)).sum()).collect();
        let col_sum: Vec<f64> = (0..m).map(|j| (0..n).map(|i| f.iou(i, j)).sum()).collect();
        for i in 0..n {
            for j in 0..m {
                let s = f.iou(i, j);
                let denom = row_sum[i] + col_sum[j] - s;
                if denom > f64::EPSILON {
                    potential[f.gt[i] * nh + f.hyp[j]] += s / denom;
                }
            }
        }
        for &o in &f.gt {
            gt_count[o] += 1.0;
        }
        for &h in &f.hyp {
            hyp_count[h] += 1.0;
        }
    }
    let align: Vec<f64> = (0..ng * nh)
        .map(|k| {
            let (o, h) = (k / nh.max(1), k % nh.max(1));
            let d = gt_count[o] + hyp_count[h] - potential[k];
            if d > 0.0 { potential[k] / d } else { 0.0 }
        })
        .collect();
    let alpha = |a: usize| 0.05 * (a + 1) as f64;
    let mut tp = [0.0; ALPHAS];
    let mut fneg = [0.0; ALPHAS];
    let mut fp = [0.0; ALPHAS];
    let mut loc = [0.0; ALPHAS];
    let mut matches = vec![vec![0.0; ng * nh]; ALPHAS];
    for f in &seq.frames {
        let (n, m) = (f.gt.len(), f.hyp.len());
        if n == 0 || m == 0 {
            for a in 0..ALPHAS {
                fneg[a] += n as f64;
                fp[a] += m as f64;
            }
            continue;
        }
        let c = CostMatrix::from_fn(n, m, |i, j| -(align[f.gt[i] * nh + f.hyp[j]] * f.iou(i, j)))?;
        let pairs: Vec<(usize, usize)> = solve(&c)?.iter().enumerate().filter_map(|(i, j)| j.map(|j| (i, j))).collect();
        for a in 0..ALPHAS {
            let mut k = 0.0;
            for &(i, j) in &pairs {
                if f.iou(i, j) >= alpha(a) - f64::EPSILON {
                    k += 1.0;
                    loc[a] += f.iou(i, j);
                    matches[a][f.gt[i] * nh + f.hyp[j]] += 1.0;
                }
            }
            tp[a] += k;
            fneg[a] += n as f64 - k;
            fp[a] += m as f64 - k;
        }
    }
    let mut out = Hota { hota: 0.0, deta: 0.0, assa: 0.0, loca: 0.0, per_alpha: [0.0; ALPHAS] };
    for a in 0..ALPHAS {
        let mut ass = 0.0;
        for (k, &c) in matches[a].iter().enumerate() {
            if c > 0.0 {
                let (o, h) = (k / nh, k % nh);
                ass += c * c / (gt_count[o] + hyp_count[h] - c).max(1.0);
            }
        }
        let assa = ass / tp[a].max(1.0);
        let deta = tp[a] / (tp[a] + fneg[a] + fp[a]).max(1.0);
        let h = (deta * assa).sqrt();
        out.per_alpha[a] = h;
        out.hota += h / ALPHAS as f64;
        out.deta += deta / ALPHAS as f64;
        out.assa += assa / ALPHAS as f64;
        out.loca += loc[a].max(1e-10) / tp[a].max(1e-10) / ALPHAS as f64;
    }
    Ok(out)
}
