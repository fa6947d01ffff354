//! OC-SORT (Cao et al., CVPR 2023): SORT made observation-centric.

use super::{Matching, TrackView, TrackedBox, Tracker, associate, check_detections, overlapping_pairs, view};
use crate::assignment::{CostMatrix, assign_sparse, solve};
use crate::bbox::BBox;
use crate::cost::Iou;
use crate::error::TrackingError;
use crate::motion::{BoxModel, SortBox};
use crate::track::{Detection, Lifecycle, Track, TrackStatus};

/// Scenes with at most this many track-detection pairs are associated
/// exactly as `ocsort.py` does, on the dense matrix.
pub const DENSE_LIMIT: usize = 2_500;

/// OC-SORT's parameters (defaults of the authors' `ocsort.py`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OcSortParams {
    /// Detections at or below this score are ignored (0.6).
    pub det_thresh: f64,
    /// Frames a track may coast unseen (30).
    pub max_age: u32,
    /// Consecutive hits before a track is reported (3).
    pub min_hits: u32,
    /// The least IoU of a match (0.3).
    pub iou_threshold: f64,
    /// How far back the motion direction is measured, frames (3).
    pub delta_t: u32,
    /// Weight of the velocity-direction consistency term (0.2).
    pub inertia: f64,
    /// ByteTrack's second stage: match the tracks left after the first
    /// round to detections scoring in `(low_thresh, det_thresh]` by IoU
    /// (`ocsort.py --use_byte`; off by default there).
    pub use_byte: bool,
    /// The floor of the low-score detections (0.1).
    pub low_thresh: f64,
}

impl Default for OcSortParams {
    fn default() -> Self {
        OcSortParams {
            det_thresh: 0.6,
            max_age: 30,
            min_hits: 3,
            iou_threshold: 0.3,
            delta_t: 3,
            inertia: 0.2,
            use_byte: false,
            low_thresh: 0.1,
        }
    }
}

/// OC-SORT, on SORT's box model:
///
/// - **OCM**, velocity-direction consistency: the association score is IoU
///   plus `inertia` times the agreement (in [-1/2, 1/2]) between the track's
///   direction of motion and the direction from its observation `delta_t`
///   frames back to the detection, weighted by the detection's score;
/// - **OCR**, observation-centric recovery: detections and tracks left over
///   are matched again by IoU against the track's *last observation*;
/// - **ORU**, observation-centric re-update: when a lost track is found
///   again, its filter is rolled back to the moment it was lost and updated
///   along a straight virtual path of boxes from the last observation to
///   the new one, undoing the error it accumulated while coasting.
///
/// Tracks report their latest observed box.
///
/// # References
///
/// J. Cao, J. Pang, X. Weng, R. Khirodkar and K. Kitani,
/// "Observation-Centric SORT: Rethinking SORT for Robust Multi-Object
/// Tracking", CVPR 2023, sections 4.1-4.3; github.com/noahcao/OC_SORT.
#[derive(Clone, Debug)]
pub struct OcSort<M: BoxModel = SortBox> {
    model: M,
    params: OcSortParams,
    tracks: Vec<Track<M::Filter>>,
    frame: u32,
    next_id: u64,
}

impl OcSort<SortBox> {
    /// OC-SORT with SORT's box model and the authors' defaults.
    pub fn original() -> Self {
        OcSort { model: SortBox::original(), params: OcSortParams::default(), tracks: Vec::new(), frame: 0, next_id: 1 }
    }
}

impl<M: BoxModel> OcSort<M> {
    /// OC-SORT's rules on another motion model or parameters.
    ///
    /// # Errors
    ///
    /// [`TrackingError::InvalidParameter`] for an IoU threshold outside
    /// [0, 1] or a non-finite threshold or inertia.
    pub fn new(model: M, params: OcSortParams) -> Result<Self, TrackingError> {
        if !(params.iou_threshold >= 0.0 && params.iou_threshold <= 1.0) {
            return Err(TrackingError::InvalidParameter {
                what: "iou_threshold",
                value: params.iou_threshold,
                expected: "in [0, 1]",
            });
        }
        for (what, value) in [("det_thresh", params.det_thresh), ("inertia", params.inertia)] {
            if !value.is_finite() {
                return Err(TrackingError::InvalidParameter { what, value, expected: "finite" });
            }
        }
        Ok(OcSort { model, params, tracks: Vec::new(), frame: 0, next_id: 1 })
    }

    /// The live tracks.
    pub fn tracks(&self) -> &[Track<M::Filter>] {
        &self.tracks
    }

    /// Fuses `det` into track `i`, re-updating along a virtual path first
    /// when the track had been lost (ORU).
    fn observe(&mut self, i: usize, det: &Detection) {
        let (frame, delta_t) = (self.frame, self.params.delta_t);
        let model = &self.model;
        let t = &mut self.tracks[i];
        if let (Some(frozen), Some(last)) = (t.frozen.take(), t.last_observation()) {
            // the filter as it was one predict after the last observation;
            // the gap is the frames from that observation to this one
            let gap = t.time_since_update.max(1);
            let mut f = frozen;
            let (x1, y1) = last.centre();
            let (x2, y2) = det.bbox.centre();
            let g = f64::from(gap);
            let (dx, dy, dw, dh) = ((x2 - x1) / g, (y2 - y1) / g, (det.bbox.w - last.w) / g, (det.bbox.h - last.h) / g);
            let mut ok = true;
            for k in 1..=gap {
                let kf = f64::from(k);
                let virtual_box = BBox::from_centre(x1 + kf * dx, y1 + kf * dy, last.w + kf * dw, last.h + kf * dh);
                ok &= virtual_box.is_ok_and(|b| model.update(&mut f, &b).is_ok());
                if k < gap {
                    ok &= model.advance(&mut f).is_ok();
                }
            }
            if ok {
                t.filter = f;
            }
        }
        if model.update(&mut t.filter, &det.bbox).is_ok() {
            t.record(det, frame, delta_t);
        }
    }
}

impl<M: BoxModel> Tracker for OcSort<M> {
    fn update(&mut self, all: &[Detection]) -> Result<Vec<TrackedBox>, TrackingError> {
        check_detections(&self.model, all)?;
        self.frame += 1;
        let p = self.params;
        let dets: Vec<&Detection> = all.iter().filter(|d| d.score > p.det_thresh).collect();
        // predict every track on its own `Kf`
        let model = &self.model;
        self.tracks.retain_mut(|t| {
            let ok = model.advance(&mut t.filter).is_ok();
            t.aged();
            t.predicted = model.bbox(&t.filter);
            ok && t.predicted.is_some()
        });
        // first round: IoU plus direction consistency (OCM)
        let (n, m) = (self.tracks.len(), dets.len());
        let pred: Vec<Option<BBox>> = self.tracks.iter().map(|t| t.predicted).collect();
        let boxes: Vec<BBox> = dets.iter().map(|d| d.bbox).collect();
        let tracks = &self.tracks;
        let score = |i: usize, j: usize| -> f64 {
            let t = &tracks[i];
            let iou = pred[i].map_or(0.0, |b| b.iou(&boxes[j]));
            let mut angle = 0.0;
            if let (Some(before), Some((vy, vx))) = (t.observation_before(p.delta_t), t.direction) {
                let (x0, y0) = before.centre();
                let (x1, y1) = boxes[j].centre();
                let norm = (x1 - x0).hypot(y1 - y0) + 1e-6;
                let cos = (vx * (x1 - x0) / norm + vy * (y1 - y0) / norm).clamp(-1.0, 1.0);
                angle = (std::f64::consts::FRAC_PI_2 - cos.acos().abs()) / std::f64::consts::PI;
            }
            iou + p.inertia * angle * dets[j].score
        };
        let overlapping = overlapping_pairs(&pred, &boxes);
        let within: Vec<(usize, usize)> = overlapping
            .iter()
            .copied()
            .filter(|&(i, j)| pred[i].is_some_and(|b| b.iou(&boxes[j]) > p.iou_threshold))
            .collect();
        let unique = {
            let mut rc = vec![0u32; n];
            let mut cc = vec![0u32; m];
            for &(i, j) in &within {
                rc[i] += 1;
                cc[j] += 1;
            }
            !within.is_empty() && rc.iter().all(|&c| c <= 1) && cc.iter().all(|&c| c <= 1)
        };
        let keep = |&(i, j): &(usize, usize)| pred[i].is_some_and(|b: BBox| b.iou(&boxes[j]) >= p.iou_threshold);
        let first: Vec<(usize, usize)> = if unique {
            within
        } else if n * m <= DENSE_LIMIT {
            // ocsort.py's assignment: greatest total score over all pairs
            let c = CostMatrix::from_fn(n, m, |i, j| -score(i, j))?;
            solve(&c)?.iter().enumerate().filter_map(|(i, j)| j.map(|j| (i, j))).filter(keep).collect()
        } else {
            // big scenes: only overlapping pairs are scored (a pair that
            // does not overlap is never kept, but in the dense problem its
            // direction bonus could still move the optimum: an
            // approximation, stated)
            let edges: Vec<_> = overlapping.iter().map(|&(i, j)| (i, j, -score(i, j) - 1.0)).collect();
            assign_sparse(n, m, &edges, 0.0)?.pairs.into_iter().filter(keep).collect()
        };
        let mut track_done = vec![false; n];
        let mut det_done = vec![false; m];
        for &(i, j) in &first {
            track_done[i] = true;
            det_done[j] = true;
            self.observe(i, dets[j]);
        }
        // BYTE: tracks left against the low-score detections, by predicted IoU
        let low: Vec<&Detection> =
            all.iter().filter(|d| p.use_byte && d.score > p.low_thresh && d.score <= p.det_thresh).collect();
        if !low.is_empty() {
            let left_t: Vec<usize> = (0..n).filter(|&i| !track_done[i]).collect();
            let refs: Vec<&Track<M::Filter>> = left_t.iter().map(|&i| &self.tracks[i]).collect();
            let byte = associate(
                &self.model,
                &Iou,
                &refs,
                &low,
                Matching::BestThenFilter { max_cost: 1.0 - p.iou_threshold },
            )?;
            for &(a, b) in &byte.pairs {
                track_done[left_t[a]] = true;
                self.observe(left_t[a], low[b]);
            }
        }
        // second round: leftovers against the last observations (OCR)
        let left_t: Vec<usize> = (0..n).filter(|&i| !track_done[i]).collect();
        let left_d: Vec<usize> = (0..m).filter(|&j| !det_done[j]).collect();
        if !left_t.is_empty() && !left_d.is_empty() {
            let mut ghosts: Vec<Track<M::Filter>> = left_t.iter().map(|&i| self.tracks[i].clone()).collect();
            for g in &mut ghosts {
                g.predicted = g.last_observation();
            }
            let refs: Vec<&Track<M::Filter>> = ghosts.iter().collect();
            let drefs: Vec<&Detection> = left_d.iter().map(|&j| dets[j]).collect();
            let second = associate(
                &self.model,
                &Iou,
                &refs,
                &drefs,
                Matching::BestThenFilter { max_cost: 1.0 - p.iou_threshold },
            )?;
            for &(a, b) in &second.pairs {
                track_done[left_t[a]] = true;
                det_done[left_d[b]] = true;
                self.observe(left_t[a], drefs[b]);
            }
        }
        // unmatched tracks: freeze the filter at the first missed frame
        for (i, t) in self.tracks.iter_mut().enumerate() {
            if !track_done[i] && t.frozen.is_none() && t.time_since_update == 1 && t.last_observation().is_some() {
                t.frozen = Some(t.filter.clone());
            }
        }
        // settle and drop the deleted in one pass, then add the new tracks
        // (as `Sort::update`: the same reports, in the same order)
        let mut out = Vec::new();
        let life = Lifecycle { max_age: p.max_age, min_hits: p.min_hits };
        let (model, frame) = (&self.model, self.frame);
        let mut report = |t: &mut Track<M::Filter>| {
            // OC-SORT reports the latest observation, not the filter's box
            if life.settle(t, frame)
                && let Some(b) = t.last_observation().or_else(|| model.bbox(&t.filter))
            {
                out.push(TrackedBox { id: t.id, bbox: b });
            }
            t.status != TrackStatus::Deleted
        };
        self.tracks.retain_mut(&mut report);
        for (j, d) in dets.iter().enumerate() {
            if !det_done[j] {
                let mut t = Track::new(self.next_id, model.initiate(&d.bbox)?, d, frame);
                // ocsort.py keeps no observation for the birth detection
                t.observations.clear();
                self.next_id += 1;
                if report(&mut t) {
                    self.tracks.push(t);
                }
            }
        }
        Ok(out)
    }

    fn frame(&self) -> u32 {
        self.frame
    }

    fn live(&self) -> Vec<TrackView> {
        self.tracks.iter().map(|t| view(&self.model, t)).collect()
    }
}
