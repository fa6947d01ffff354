//! Trackers: SORT, ByteTrack and OC-SORT, built from the same parts.
//!
//! Each is generic over its motion model ([`BoxModel`]) and takes its costs
//! ([`Cost`]) as values; association ([`associate`]) and the track
//! lifecycle ([`Track`]) are shared. They differ only in the rules that
//! glue those parts, which are what their papers define.

mod bytetrack;
mod ocsort;
mod sort;

pub use bytetrack::{ByteTrack, ByteTrackParams};
pub use ocsort::{OcSort, OcSortParams};
pub use sort::{Sort, SortParams};

use crate::assignment::{Assignment, CostMatrix, assign_sparse, solve};
use crate::bbox::BBox;
use crate::cost::Cost;
use crate::error::TrackingError;
use crate::mot::MotRow;
use crate::motion::BoxModel;
use crate::track::{Detection, Track};

/// A box a tracker reports for the current frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackedBox {
    /// The track's id.
    pub id: u64,
    /// The reported box.
    pub bbox: BBox,
}

/// A multi-object tracker: fed one frame of detections at a time, it
/// returns the boxes of the tracks it reports in that frame.
///
/// # Example
///
/// ```
/// use estim_tracking::tracker::{Sort, Tracker};
/// use estim_tracking::track::Detection;
/// use estim_tracking::BBox;
///
/// let mut sort = Sort::original();
/// for k in 0..5 {
///     let b = BBox::new(10.0 + 2.0 * k as f64, 20.0, 30.0, 60.0).unwrap();
///     let out = sort.update(&[Detection::new(b, 0.9)]).unwrap();
///     assert_eq!(out.len(), 1); // reported from the start and kept (min_hits)
///     assert_eq!(out[0].id, 1);
/// }
/// ```
pub trait Tracker {
    /// Processes the next frame's detections (an empty slice for a frame
    /// without any) and returns what is reported in it.
    ///
    /// # Errors
    ///
    /// [`TrackingError::InvalidBox`] for a detection that is not a finite
    /// box of positive size or has a non-finite score; the tracker is
    /// unchanged then.
    fn update(&mut self, detections: &[Detection]) -> Result<Vec<TrackedBox>, TrackingError>;

    /// The number of frames processed.
    fn frame(&self) -> u32;

    /// The tracks currently alive (any status but deleted), for inspection
    /// and plotting: id, status, coasting time, predicted box and centre
    /// gate covariance.
    fn live(&self) -> Vec<TrackView>;
}

/// What a tracker shows of one live track.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackView {
    /// The id.
    pub id: u64,
    /// Its lifecycle status.
    pub status: crate::track::TrackStatus,
    /// Frames since its last detection.
    pub time_since_update: u32,
    /// The box its filter estimates now.
    pub bbox: Option<BBox>,
    /// The innovation covariance of the box centre (the gate's ellipse).
    pub centre_covariance: nalgebra::Matrix2<f64>,
}

pub(crate) fn view<M: BoxModel>(model: &M, t: &Track<M::Filter>) -> TrackView {
    TrackView {
        id: t.id,
        status: t.status,
        time_since_update: t.time_since_update,
        bbox: model.bbox(&t.filter),
        centre_covariance: model.centre_covariance(&t.filter),
    }
}

/// Checks a frame of detections before anything changes.
pub(crate) fn check_detections(dets: &[Detection]) -> Result<(), TrackingError> {
    for d in dets {
        d.bbox.validate()?;
        if !d.score.is_finite() {
            return Err(TrackingError::InvalidBox { reason: "detection score is not finite" });
        }
    }
    Ok(())
}

/// Runs `tracker` over frames `1..=frames.len()` and collects its reports
/// as MOTChallenge rows.
///
/// # Errors
///
/// The first error of [`Tracker::update`].
pub fn run<T: Tracker + ?Sized>(tracker: &mut T, frames: &[Vec<Detection>]) -> Result<Vec<MotRow>, TrackingError> {
    let mut rows = Vec::new();
    for dets in frames {
        let out = tracker.update(dets)?;
        let frame = tracker.frame();
        rows.extend(out.into_iter().map(|t| MotRow { frame, id: t.id as i64, bbox: t.bbox, conf: 1.0 }));
    }
    Ok(rows)
}

/// How tracks and detections are paired.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Matching {
    /// SORT's rule: the assignment of least total cost over all pairs, then
    /// pairs costing more than `max_cost` are dropped. When every track and
    /// every detection has at most one pair within `max_cost`, those pairs
    /// are taken directly (as `sort.py` does).
    BestThenFilter {
        /// The largest cost kept (SORT: `1 - 0.3`).
        max_cost: f64,
    },
    /// Pairs costing more than `max_cost` are never made; among the rest
    /// the total is least (`lapjv` with `cost_limit`, as in ByteTrack).
    Limited {
        /// The largest cost allowed.
        max_cost: f64,
    },
}

/// Pairs of boxes `(i, j)` from `a` and `b` whose interiors overlap, found
/// by sorting `b` on its left edge: `O((n + m) log m + pairs)` for scenes
/// where boxes are small against the image.
pub fn overlapping_pairs(a: &[Option<BBox>], b: &[BBox]) -> Vec<(usize, usize)> {
    let mut order: Vec<usize> = (0..b.len()).collect();
    order.sort_unstable_by(|&p, &q| b[p].x.total_cmp(&b[q].x));
    let lefts: Vec<f64> = order.iter().map(|&k| b[k].x).collect();
    let widest = b.iter().map(|r| r.w).fold(0.0, f64::max);
    let mut out = Vec::new();
    for (i, ai) in a.iter().enumerate() {
        let Some(ai) = ai else { continue };
        // candidates: left edge in (ai.x - widest, ai.right())
        let start = lefts.partition_point(|&x| x <= ai.x - widest);
        for (k, &left) in lefts.iter().enumerate().skip(start) {
            if left >= ai.right() {
                break;
            }
            let j = order[k];
            if ai.intersection(&b[j]) > 0.0 {
                out.push((i, j));
            }
        }
    }
    out
}

/// Pairs `tracks` with `dets` under `cost` and rule `matching`: rows are
/// tracks, columns detections. Costs that look only at overlapping boxes
/// ([`Cost::overlap_only`]) are evaluated on overlapping pairs only, and
/// the assignment is solved per connected group of them.
///
/// # Errors
///
/// [`TrackingError::InvalidCost`] when the cost returns NaN;
/// [`TrackingError::InvalidParameter`] for a non-finite `max_cost`.
pub fn associate<M: BoxModel, C: Cost<M>>(
    model: &M,
    cost: &C,
    tracks: &[&Track<M::Filter>],
    dets: &[&Detection],
    matching: Matching,
) -> Result<Assignment, TrackingError> {
    let (n, m) = (tracks.len(), dets.len());
    // every candidate pair with its cost
    let edges: Vec<(usize, usize, f64)> = if cost.overlap_only() {
        let pred: Vec<Option<BBox>> = tracks.iter().map(|t| t.predicted).collect();
        let boxes: Vec<BBox> = dets.iter().map(|d| d.bbox).collect();
        overlapping_pairs(&pred, &boxes)
            .into_iter()
            .map(|(i, j)| (i, j, cost.cost(model, tracks[i], dets[j])))
            .collect()
    } else {
        let mut e = Vec::with_capacity(n * m);
        for (i, t) in tracks.iter().enumerate() {
            for (j, d) in dets.iter().enumerate() {
                e.push((i, j, cost.cost(model, t, d)));
            }
        }
        e
    };
    if let Some(&(row, col, value)) = edges.iter().find(|e| e.2.is_nan()) {
        return Err(TrackingError::InvalidCost { row, col, value });
    }
    match matching {
        Matching::Limited { max_cost } => assign_sparse(n, m, &edges, max_cost),
        Matching::BestThenFilter { max_cost } => {
            let within: Vec<(usize, usize)> = edges.iter().filter(|e| e.2 <= max_cost).map(|e| (e.0, e.1)).collect();
            let mut row_count = vec![0u32; n];
            let mut col_count = vec![0u32; m];
            for &(i, j) in &within {
                row_count[i] += 1;
                col_count[j] += 1;
            }
            if within.is_empty() {
                return assign_sparse(n, m, &[], 0.0);
            }
            if row_count.iter().all(|&c| c <= 1) && col_count.iter().all(|&c| c <= 1) {
                return assign_sparse(n, m, &within.iter().map(|&(i, j)| (i, j, 0.0)).collect::<Vec<_>>(), 0.0);
            }
            let best = if cost.overlap_only() {
                // pairs that do not overlap cost 1 (nothing shared): the
                // least-total assignment over all pairs is the one that
                // gains most below 1 over the overlapping ones
                let shifted: Vec<_> = edges.iter().filter(|e| e.2 < 1.0).map(|&(i, j, c)| (i, j, c - 1.0)).collect();
                assign_sparse(n, m, &shifted, 0.0)?.pairs
            } else {
                let mut data = vec![f64::INFINITY; n * m];
                for &(i, j, c) in &edges {
                    data[i * m + j] = c;
                }
                // forbidden pairs priced just above the limit so that a
                // complete assignment always exists; they are dropped below
                let cap = edges.iter().map(|e| e.2).filter(|c| c.is_finite()).fold(max_cost, f64::max) + 1.0;
                for v in &mut data {
                    if !v.is_finite() {
                        *v = cap;
                    }
                }
                let c = CostMatrix::new(n, m, data)?;
                solve(&c)?.iter().enumerate().filter_map(|(i, j)| j.map(|j| (i, j))).collect()
            };
            let allowed: std::collections::HashSet<(usize, usize)> = within.into_iter().collect();
            let kept: Vec<(usize, usize, f64)> =
                best.into_iter().filter(|p| allowed.contains(p)).map(|(i, j)| (i, j, 0.0)).collect();
            assign_sparse(n, m, &kept, 0.0)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn boxes(n: usize) -> impl Strategy<Value = Vec<BBox>> {
        proptest::collection::vec((0.0f64..200.0, 0.0f64..200.0, 0.5f64..60.0, 0.5f64..60.0), 0..n)
            .prop_map(|v| v.into_iter().map(|(x, y, w, h)| BBox { x, y, w, h }).collect())
    }

    proptest! {
        /// The sweep finds exactly the pairs a brute-force double loop finds.
        #[test]
        fn overlapping_pairs_equal_brute_force(a in boxes(20), b in boxes(20)) {
            let wrapped: Vec<Option<BBox>> = a.iter().copied().map(Some).collect();
            let mut fast = overlapping_pairs(&wrapped, &b);
            fast.sort_unstable();
            let mut slow = Vec::new();
            for (i, p) in a.iter().enumerate() {
                for (j, q) in b.iter().enumerate() {
                    if p.intersection(q) > 0.0 {
                        slow.push((i, j));
                    }
                }
            }
            prop_assert_eq!(fast, slow);
        }
    }
}
