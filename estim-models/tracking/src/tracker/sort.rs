//! SORT (Bewley et al., ICIP 2016), rule for rule as the authors' `sort.py`.

use super::{Matching, TrackView, TrackedBox, Tracker, associate, check_detections, view};
use crate::cost::{Cost, Iou};
use crate::error::TrackingError;
use crate::motion::{BoxModel, SortBox};
use crate::track::{Detection, Lifecycle, Track, TrackStatus};

/// SORT's three parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SortParams {
    /// Frames a track may go without a detection before it is deleted.
    pub max_age: u32,
    /// Consecutive hits before a track is reported (every track is reported
    /// during the first `min_hits` frames of the sequence).
    pub min_hits: u32,
    /// The least IoU of a match.
    pub iou_threshold: f64,
}

impl SortParams {
    /// `sort.py`'s defaults: `max_age 1, min_hits 3, iou_threshold 0.3`.
    pub const ORIGINAL: SortParams = SortParams { max_age: 1, min_hits: 3, iou_threshold: 0.3 };

    fn validate(&self) -> Result<(), TrackingError> {
        if !(self.iou_threshold >= 0.0 && self.iou_threshold <= 1.0) {
            return Err(TrackingError::InvalidParameter {
                what: "iou_threshold",
                value: self.iou_threshold,
                expected: "in [0, 1]",
            });
        }
        Ok(())
    }
}

/// Simple Online and Realtime Tracking: predict every track, pair tracks
/// and detections by the assignment of greatest total IoU keeping pairs
/// with IoU of at least 0.3, update the pairs, start a track on each
/// unpaired detection, drop tracks unseen for more than `max_age` frames;
/// report tracks updated this frame that have `min_hits` consecutive hits.
///
/// Generic over the motion model and cost: `Sort::original()` is the paper's
/// tracker, `Sort::new(XyahBox::bytetrack(), Iou, params)` the same rules on
/// ByteTrack's filter.
///
/// # References
///
/// A. Bewley, Z. Ge, L. Ott, F. Ramos and B. Upcroft, "Simple Online and
/// Realtime Tracking", ICIP 2016, section 3; github.com/abewley/sort.
#[derive(Clone, Debug)]
pub struct Sort<M: BoxModel = SortBox, C = Iou> {
    model: M,
    cost: C,
    params: SortParams,
    tracks: Vec<Track<M::Filter>>,
    frame: u32,
    next_id: u64,
}

impl Sort<SortBox, Iou> {
    /// The original SORT: its box model and noise, IoU, `max_age 1,
    /// min_hits 3, IoU 0.3`.
    pub fn original() -> Self {
        Sort {
            model: SortBox::original(),
            cost: Iou,
            params: SortParams::ORIGINAL,
            tracks: Vec::new(),
            frame: 0,
            next_id: 1,
        }
    }
}

impl<M: BoxModel, C: Cost<M>> Sort<M, C> {
    /// SORT's rules on motion model `model` with pairing cost `cost` (a pair
    /// is kept when its cost is at most `1 - iou_threshold`).
    ///
    /// # Errors
    ///
    /// [`TrackingError::InvalidParameter`] for an IoU threshold outside
    /// [0, 1].
    pub fn new(model: M, cost: C, params: SortParams) -> Result<Self, TrackingError> {
        params.validate()?;
        Ok(Sort { model, cost, params, tracks: Vec::new(), frame: 0, next_id: 1 })
    }

    /// The live tracks.
    pub fn tracks(&self) -> &[Track<M::Filter>] {
        &self.tracks
    }
}

impl<M: BoxModel, C: Cost<M>> Tracker for Sort<M, C> {
    fn update(&mut self, dets: &[Detection]) -> Result<Vec<TrackedBox>, TrackingError> {
        check_detections(&self.model, dets)?;
        self.frame += 1;
        // predict; a track whose state is no longer a box is dropped
        // (sort.py's `to_del` for NaN predictions).

        let model = &self.model;
        self.tracks.retain_mut(|t| {
            let ok = model.advance(&mut t.filter).is_ok();
            t.aged();
            t.predicted = model.bbox(&t.filter);
            ok && t.predicted.is_some()
        });
        let refs: Vec<&Track<M::Filter>> = self.tracks.iter().collect();
        let det_refs: Vec<&Detection> = dets.iter().collect();
        let a = associate(
            &self.model,
            &self.cost,
            &refs,
            &det_refs,
            Matching::BestThenFilter { max_cost: 1.0 - self.params.iou_threshold },
        )?;
        for &(i, j) in &a.pairs {
            let t = &mut self.tracks[i];
            if self.model.update(&mut t.filter, &dets[j].bbox).is_ok() {
                t.record(&dets[j], self.frame, 0);
            }
        }
        // settle the tracks and drop the deleted in one pass, then add the
        // new ones (settled alike): the same reports in the same order as
        // adding first, and the newborn take the places of the dead in the
        // list instead of growing it
        let mut out = Vec::new();
        let life = Lifecycle { max_age: self.params.max_age, min_hits: self.params.min_hits };
        let (model, frame) = (&self.model, self.frame);
        let mut report = |t: &mut Track<M::Filter>| {
            if life.settle(t, frame)
                && let Some(b) = model.bbox(&t.filter)
            {
                out.push(TrackedBox { id: t.id, bbox: b });
            }
            t.status != TrackStatus::Deleted
        };
        self.tracks.retain_mut(&mut report);
        for &j in &a.unmatched_cols {
            let mut t = Track::new(self.next_id, model.initiate(&dets[j].bbox)?, &dets[j], frame);
            self.next_id += 1;
            if report(&mut t) {
                self.tracks.push(t);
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
