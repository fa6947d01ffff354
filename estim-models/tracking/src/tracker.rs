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

/// Checks a frame of detections before anything changes: each box valid
/// ([`BBox::validate`](crate::BBox::validate)), each score finite, and each
/// box one the motion model can start a track from (its measurement
/// finite: a box of `w = 50, h = 5e-324` is valid, but its aspect ratio
/// overflows SORT's `[x, y, s, r]`). Starting a track is the only step of
/// a frame that fails on a detection the model cannot take; checked here,
/// the trackers' `update` is all-or-nothing (`Tracker::update`'s promise).
/// Cost: one `initiate` per detection (a small filter).
pub(crate) fn check_detections<M: BoxModel>(model: &M, dets: &[Detection]) -> Result<(), TrackingError> {
    for d in dets {
        d.bbox.validate()?;
        if !d.score.is_finite() {
            return Err(TrackingError::InvalidBox { reason: "detection score is not finite" });
        }
        model.initiate(&d.bbox)?;
    }
    Ok(())
}

/// Runs `tracker` over frames `1..=frames.len()` and collects its reports
/// as MOTChallenge rows.
///
/// # Errors
///
/// The first error of [`Tracker::update`], as [`TrackingError::Frame`] naming
/// the frame (the tracker is left as it was before it).
pub fn run<T: Tracker + ?Sized>(tracker: &mut T, frames: &[Vec<Detection>]) -> Result<Vec<MotRow>, TrackingError> {
    let mut rows = Vec::new();
    for dets in frames {
        let out = tracker
            .update(dets)
            .map_err(|e| TrackingError::Frame { frame: tracker.frame() + 1, source: Box::new(e) })?;
        let frame = tracker.frame();
        rows.extend(out.into_iter().map(|t| MotRow { frame, id: Some(t.id), bbox: t.bbox, conf: 1.0 }));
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

/// Pairs of boxes `(i, j)` from `a` and `b` whose interiors overlap,
/// ordered by `i`, then by the left edge of `b[j]`.
///
/// The boxes of `b` are binned into a uniform grid of cells about a box in
/// size (each box in every cell its extent touches), and each box of `a`
/// looks only at the cells its own extent touches: `O(n + m + pairs)` for
/// scenes of boxes small against the image, whatever the image's shape. A
/// pair is reported from the one cell holding the top-left corner of its
/// intersection, so it is found once. (A sweep over left edges alone, the
/// earlier method, looks at a whole vertical strip of the image per box,
/// which grows as `√m` at constant density: 1000 to 10000 objects cost
/// 15 times, not 10.) Fewer than 2048 boxes in `b`, or non-finite ones,
/// take that sweep.
pub fn overlapping_pairs(a: &[Option<BBox>], b: &[BBox]) -> Vec<(usize, usize)> {
    // the order pairs are reported in: b by left edge
    let mut order: Vec<usize> = (0..b.len()).collect();
    order.sort_unstable_by(|&p, &q| b[p].x.total_cmp(&b[q].x));
    // the sweep's strip holds about √m candidates per box, the grid's cells
    // a few; below a couple of thousand boxes the sweep's simpler loop is
    // still as fast (frame benchmark: 10 to 1000 objects a few per cent
    // slower on the grid, 10000 faster), and both give the same pairs in
    // the same order
    let grid = if b.len() >= GRID_FROM { BoxGrid::new(b, &order) } else { None };
    match grid {
        Some(grid) => grid.pairs(a, b),
        None => sweep_pairs(a, b, &order),
    }
}

/// From this many boxes in `b` up, [`overlapping_pairs`] bins them in a
/// grid; below, it sweeps.
const GRID_FROM: usize = 2048;

/// The sweep over left edges: candidates of `a[i]` are the boxes of `b`
/// whose left edge lies in `(a.x - widest, a.right())`.
fn sweep_pairs(a: &[Option<BBox>], b: &[BBox], order: &[usize]) -> Vec<(usize, usize)> {
    let lefts: Vec<f64> = order.iter().map(|&k| b[k].x).collect();
    let widest = b.iter().map(|r| r.w).fold(0.0, f64::max);
    let mut out = Vec::new();
    for (i, ai) in a.iter().enumerate() {
        let Some(ai) = ai else { continue };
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

/// Boxes binned by the cells of a uniform grid they touch, each cell's
/// boxes in left-edge order (compressed rows: `items[start[c]..start[c +
/// 1]]` are cell `c`'s).
struct BoxGrid {
    x0: f64,
    y0: f64,
    inv_cell: f64,
    nx: usize,
    ny: usize,
    start: Vec<usize>,
    items: Vec<usize>,
    /// each box's position in left-edge order
    rank: Vec<usize>,
}

impl BoxGrid {
    /// The grid over `b` (`order`: `b`'s indices by left edge), or `None`
    /// when `b` is empty or not finite.
    fn new(b: &[BBox], order: &[usize]) -> Option<Self> {
        if b.is_empty() || !b.iter().all(|r| r.validate().is_ok()) {
            return None;
        }
        let (mut x0, mut y0, mut x1, mut y1) = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
        let (mut sw, mut sh) = (0.0, 0.0);
        for r in b {
            x0 = x0.min(r.x);
            y0 = y0.min(r.y);
            x1 = x1.max(r.right());
            y1 = y1.max(r.bottom());
            sw += r.w;
            sh += r.h;
        }
        // cells about a box in size, but no more cells than a few per box
        let n = b.len() as f64;
        let mut cell = (sw / n).max(sh / n);
        let (w, h) = (x1 - x0, y1 - y0);
        let most = 4.0 * n + 16.0;
        if (w / cell + 1.0) * (h / cell + 1.0) > most {
            cell = ((w * h) / most).sqrt().max(cell);
        }
        // and a thin strip of boxes gets no more cells than that either
        cell = cell.max((w + h) / most);
        if !(cell.is_finite() && cell > 0.0) {
            return None;
        }
        let inv_cell = 1.0 / cell;
        let nx = ((w * inv_cell) as usize + 1).min(1 << 20);
        let ny = ((h * inv_cell) as usize + 1).min(1 << 20);
        let mut g = BoxGrid {
            x0,
            y0,
            inv_cell,
            nx,
            ny,
            start: vec![0; nx * ny + 1],
            items: Vec::new(),
            rank: vec![0; b.len()],
        };
        for (k, &j) in order.iter().enumerate() {
            g.rank[j] = k;
        }
        for r in b {
            let (cx, cy) = g.cells(r);
            for y in cy.clone() {
                for x in cx.clone() {
                    g.start[y * nx + x + 1] += 1;
                }
            }
        }
        for c in 0..nx * ny {
            g.start[c + 1] += g.start[c];
        }
        let mut fill = g.start.clone();
        g.items = vec![0; g.start[nx * ny]];
        for &j in order {
            let (cx, cy) = g.cells(&b[j]);
            for y in cy.clone() {
                for x in cx.clone() {
                    let c = y * nx + x;
                    g.items[fill[c]] = j;
                    fill[c] += 1;
                }
            }
        }
        Some(g)
    }

    /// The cell column of `x` and row of `y`, clamped to the grid (NaN goes
    /// to 0).
    fn cell_of(&self, x: f64, y: f64) -> (usize, usize) {
        // truncation is floor for the non-negative values that reach it (and
        // it is no library call, unlike `floor` without SSE4.1); it
        // saturates for huge ones
        let index = |v: f64, n: usize| if v > 0.0 { (v as usize).min(n - 1) } else { 0 };
        (index((x - self.x0) * self.inv_cell, self.nx), index((y - self.y0) * self.inv_cell, self.ny))
    }

    /// The columns and rows of the cells `r` touches.
    fn cells(&self, r: &BBox) -> (std::ops::RangeInclusive<usize>, std::ops::RangeInclusive<usize>) {
        let (ax, ay) = self.cell_of(r.x, r.y);
        let (bx, by) = self.cell_of(r.right(), r.bottom());
        (ax..=bx, ay..=by)
    }

    fn pairs(&self, a: &[Option<BBox>], b: &[BBox]) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        let mut found: Vec<(usize, usize)> = Vec::new();
        for (i, ai) in a.iter().enumerate() {
            let Some(ai) = ai else { continue };
            found.clear();
            let (cx, cy) = self.cells(ai);
            for y in cy {
                for x in cx.clone() {
                    let c = y * self.nx + x;
                    for &j in &self.items[self.start[c]..self.start[c + 1]] {
                        let bj = &b[j];
                        // once: from the cell of the intersection's top-left corner
                        if ai.intersection(bj) > 0.0 && self.cell_of(ai.x.max(bj.x), ai.y.max(bj.y)) == (x, y) {
                            found.push((self.rank[j], j));
                        }
                    }
                }
            }
            found.sort_unstable();
            out.extend(found.iter().map(|&(_, j)| (i, j)));
        }
        out
    }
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
            // (pairs that already form a matching are the assignment as they
            // are: no solver, as `assign_sparse` on them would give the same)
            if within.is_empty() {
                return Ok(Assignment::from_pairs(n, m, Vec::new()));
            }
            if row_count.iter().all(|&c| c <= 1) && col_count.iter().all(|&c| c <= 1) {
                return Ok(Assignment::from_pairs(n, m, within));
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
            // the best pairs that are within the limit: `best` is a matching,
            // so a row's column says it (no hash set of `within`); a
            // matching is its own assignment
            let mut best_col = vec![usize::MAX; n];
            for &(i, j) in &best {
                best_col[i] = j;
            }
            let kept: Vec<(usize, usize)> = within.into_iter().filter(|&(i, j)| best_col[i] == j).collect();
            Ok(Assignment::from_pairs(n, m, kept))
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

    /// A crowd of 3000 (the benchmark's scene, 13 000 px wide): the grid
    /// and the sweep give the same pairs in the same order, frame to frame.
    #[test]
    fn grid_equals_sweep_on_a_big_crowd() {
        let scene = crate::synthetic::crowd(3000, 2, 11);
        let a: Vec<Option<BBox>> = scene.frames[0].iter().map(|d| Some(d.bbox)).collect();
        let b: Vec<BBox> = scene.frames[1].iter().map(|d| d.bbox).collect();
        let mut order: Vec<usize> = (0..b.len()).collect();
        order.sort_unstable_by(|&p, &q| b[p].x.total_cmp(&b[q].x));
        let pairs = overlapping_pairs(&a, &b);
        assert!(pairs.len() >= 2900, "{}", pairs.len());
        assert_eq!(pairs, sweep_pairs(&a, &b, &order));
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

        /// The grid reports the pairs in the sweep's order (by track, then
        /// by left edge), on small and on wide, sparse images.
        #[test]
        fn grid_order_equals_sweep_order(a in boxes(30), b in boxes(30), spread in 1.0f64..50.0) {
            let scale = |v: &[BBox]| -> Vec<BBox> { v.iter().map(|r| BBox { x: r.x * spread, ..*r }).collect() };
            let (a, b) = (scale(&a), scale(&b));
            let wrapped: Vec<Option<BBox>> = a.iter().copied().map(Some).collect();
            let mut order: Vec<usize> = (0..b.len()).collect();
            order.sort_unstable_by(|&p, &q| b[p].x.total_cmp(&b[q].x));
            let sweep = sweep_pairs(&wrapped, &b, &order);
            // the grid itself (overlapping_pairs sweeps scenes this small)
            if let Some(grid) = BoxGrid::new(&b, &order) {
                prop_assert_eq!(grid.pairs(&wrapped, &b), sweep.clone());
            }
            prop_assert_eq!(overlapping_pairs(&wrapped, &b), sweep);
        }
    }
}
