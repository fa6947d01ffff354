//! ByteTrack (Zhang et al., ECCV 2022): two-stage association that also
//! uses the low-score detections.

use super::{Matching, TrackView, TrackedBox, Tracker, associate, check_detections, overlapping_pairs, view};
use crate::bbox::BBox;
use crate::cost::{Iou, ScoreFused};
use crate::error::TrackingError;
use crate::motion::{BoxModel, XyahBox};
use crate::track::{Detection, Track, TrackStatus};

/// ByteTrack's parameters (defaults of the authors' `byte_tracker.py`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ByteTrackParams {
    /// Detections above this score are "high" (0.5).
    pub track_thresh: f64,
    /// Detections above this and below `track_thresh` are "low" (0.1).
    pub low_thresh: f64,
    /// A new track needs a detection above this (`track_thresh + 0.1`).
    pub new_track_thresh: f64,
    /// Largest cost (1 - IoU, score-fused) of a first-stage match (0.8).
    pub match_thresh: f64,
    /// Largest cost (1 - IoU) of a second-stage match with a low detection (0.5).
    pub second_match_thresh: f64,
    /// Largest cost of matching an unconfirmed track (0.7).
    pub unconfirmed_match_thresh: f64,
    /// Frames a lost track is kept (30 at 30 fps).
    pub track_buffer: u32,
    /// Tracks closer than this IoU distance to a lost track are duplicates (0.15).
    pub duplicate_thresh: f64,
}

impl Default for ByteTrackParams {
    fn default() -> Self {
        ByteTrackParams {
            track_thresh: 0.5,
            low_thresh: 0.1,
            new_track_thresh: 0.6,
            match_thresh: 0.8,
            second_match_thresh: 0.5,
            unconfirmed_match_thresh: 0.7,
            track_buffer: 30,
            duplicate_thresh: 0.15,
        }
    }
}

/// ByteTrack: every track is predicted; confirmed and lost tracks are
/// matched first to the high-score detections (IoU fused with the score),
/// the tracks left that were being tracked are then matched to the
/// low-score detections (plain IoU), tracks born last frame take what high
/// detections remain, and new tracks start only from confident detections.
/// Lost tracks coast for `track_buffer` frames with their height frozen and
/// keep their id when found again.
///
/// # References
///
/// Y. Zhang et al., "ByteTrack: Multi-Object Tracking by Associating Every
/// Detection Box", ECCV 2022, Algorithm 1; github.com/ifzhang/ByteTrack.
#[derive(Clone, Debug)]
pub struct ByteTrack<M: BoxModel = XyahBox> {
    model: M,
    params: ByteTrackParams,
    tracks: Vec<Track<M::Filter>>,
    frame: u32,
    next_id: u64,
}

impl ByteTrack<XyahBox> {
    /// ByteTrack with its own filter and defaults.
    pub fn original() -> Self {
        ByteTrack {
            model: XyahBox::bytetrack(),
            params: ByteTrackParams::default(),
            tracks: Vec::new(),
            frame: 0,
            next_id: 1,
        }
    }
}

fn iou_distance<M: BoxModel>(model: &M, t: &Track<M::Filter>, u: &Track<M::Filter>) -> f64 {
    match (model.bbox(&t.filter), model.bbox(&u.filter)) {
        (Some(a), Some(b)) => 1.0 - a.iou(&b),
        _ => 1.0,
    }
}

impl<M: BoxModel> ByteTrack<M> {
    /// ByteTrack's rules on another motion model or parameters.
    ///
    /// # Errors
    ///
    /// [`TrackingError::InvalidParameter`] for a threshold that is not finite.
    pub fn new(model: M, params: ByteTrackParams) -> Result<Self, TrackingError> {
        let p = params;
        for (what, value) in [
            ("track_thresh", p.track_thresh),
            ("low_thresh", p.low_thresh),
            ("new_track_thresh", p.new_track_thresh),
            ("match_thresh", p.match_thresh),
            ("second_match_thresh", p.second_match_thresh),
            ("unconfirmed_match_thresh", p.unconfirmed_match_thresh),
            ("duplicate_thresh", p.duplicate_thresh),
        ] {
            if !value.is_finite() {
                return Err(TrackingError::InvalidParameter { what, value, expected: "finite" });
            }
        }
        Ok(ByteTrack { model, params, tracks: Vec::new(), frame: 0, next_id: 1 })
    }

    /// The live tracks.
    pub fn tracks(&self) -> &[Track<M::Filter>] {
        &self.tracks
    }

    fn matched(&mut self, i: usize, det: &Detection) {
        let frame = self.frame;
        let t = &mut self.tracks[i];
        if self.model.update(&mut t.filter, &det.bbox).is_ok() {
            t.record(det, frame, 0);
            t.status = TrackStatus::Confirmed;
        }
    }
}

impl<M: BoxModel> Tracker for ByteTrack<M> {
    fn update(&mut self, dets: &[Detection]) -> Result<Vec<TrackedBox>, TrackingError> {
        check_detections(&self.model, dets)?;
        self.frame += 1;
        let p = self.params;
        let high: Vec<&Detection> = dets.iter().filter(|d| d.score > p.track_thresh).collect();
        let low: Vec<&Detection> = dets.iter().filter(|d| d.score > p.low_thresh && d.score < p.track_thresh).collect();
        // the pool (confirmed and lost) is predicted; tracks born last frame
        // are not (byte_tracker.py predicts only the pool)
        let model = &self.model;
        for t in &mut self.tracks {
            if t.status == TrackStatus::Tentative {
                t.predicted = model.bbox(&t.filter);
                continue;
            }
            if t.status == TrackStatus::Lost {
                model.hold_size(&mut t.filter);
            }
            if model.advance(&mut t.filter).is_err() {
                t.status = TrackStatus::Deleted;
            }
            t.aged();
            t.predicted = model.bbox(&t.filter);
        }
        let pool: Vec<usize> = (0..self.tracks.len())
            .filter(|&i| matches!(self.tracks[i].status, TrackStatus::Confirmed | TrackStatus::Lost))
            .collect();
        let unconfirmed: Vec<usize> =
            (0..self.tracks.len()).filter(|&i| self.tracks[i].status == TrackStatus::Tentative).collect();
        // 1. pool against high detections, IoU fused with the score
        let refs: Vec<&Track<M::Filter>> = pool.iter().map(|&i| &self.tracks[i]).collect();
        let first =
            associate(&self.model, &ScoreFused(Iou), &refs, &high, Matching::Limited { max_cost: p.match_thresh })?;
        let mut updated = vec![false; self.tracks.len()];
        for &(a, b) in &first.pairs {
            self.matched(pool[a], high[b]);
            updated[pool[a]] = true;
        }
        // 2. tracks left that were being tracked, against low detections
        let left: Vec<usize> = first
            .unmatched_rows
            .iter()
            .map(|&a| pool[a])
            .filter(|&i| self.tracks[i].status == TrackStatus::Confirmed)
            .collect();
        let refs: Vec<&Track<M::Filter>> = left.iter().map(|&i| &self.tracks[i]).collect();
        let second = associate(&self.model, &Iou, &refs, &low, Matching::Limited { max_cost: p.second_match_thresh })?;
        for &(a, b) in &second.pairs {
            self.matched(left[a], low[b]);
            updated[left[a]] = true;
        }
        for &a in &second.unmatched_rows {
            self.tracks[left[a]].status = TrackStatus::Lost;
        }
        // 3. tracks born last frame against the high detections left
        let rest: Vec<&Detection> = first.unmatched_cols.iter().map(|&b| high[b]).collect();
        let refs: Vec<&Track<M::Filter>> = unconfirmed.iter().map(|&i| &self.tracks[i]).collect();
        let third = associate(
            &self.model,
            &ScoreFused(Iou),
            &refs,
            &rest,
            Matching::Limited { max_cost: p.unconfirmed_match_thresh },
        )?;
        for &(a, b) in &third.pairs {
            self.matched(unconfirmed[a], rest[b]);
            updated[unconfirmed[a]] = true;
        }
        for &a in &third.unmatched_rows {
            self.tracks[unconfirmed[a]].status = TrackStatus::Deleted;
        }
        // 4. new tracks from confident detections left over
        for &b in &third.unmatched_cols {
            let d = rest[b];
            if d.score < p.new_track_thresh {
                continue;
            }
            let f = self.model.initiate(&d.bbox)?;
            let mut t = Track::new(self.next_id, f, d, self.frame);
            self.next_id += 1;
            if self.frame == 1 {
                t.status = TrackStatus::Confirmed;
            }
            self.tracks.push(t);
            updated.push(true);
        }
        // 5. lost too long
        let frame = self.frame;
        for t in &mut self.tracks {
            if t.status == TrackStatus::Lost && frame - t.last_frame > p.track_buffer {
                t.status = TrackStatus::Deleted;
            }
        }
        // duplicates between tracked and lost: the younger one goes
        let tracked: Vec<usize> =
            (0..self.tracks.len()).filter(|&i| updated[i] && self.tracks[i].status == TrackStatus::Confirmed).collect();
        let lost: Vec<usize> = (0..self.tracks.len()).filter(|&i| self.tracks[i].status == TrackStatus::Lost).collect();
        // only overlapping boxes can be that close: look at those pairs alone
        let boxes_of = |ids: &[usize]| -> Vec<Option<BBox>> {
            ids.iter().map(|&i| self.model.bbox(&self.tracks[i].filter)).collect()
        };
        let (tracked_boxes, lost_boxes) = (boxes_of(&tracked), boxes_of(&lost));
        let lost_present: Vec<(usize, BBox)> =
            lost_boxes.iter().enumerate().filter_map(|(k, b)| b.map(|b| (k, b))).collect();
        let lost_flat: Vec<BBox> = lost_present.iter().map(|p| p.1).collect();
        let mut drop = Vec::new();
        for (a, b) in overlapping_pairs(&tracked_boxes, &lost_flat) {
            let (i, j) = (tracked[a], lost[lost_present[b].0]);
            if iou_distance(&self.model, &self.tracks[i], &self.tracks[j]) < p.duplicate_thresh {
                let (ti, tj) = (&self.tracks[i], &self.tracks[j]);
                let age = |t: &Track<M::Filter>| t.last_frame - t.start_frame;
                drop.push(if age(ti) > age(tj) { j } else { i });
            }
        }
        for k in drop {
            self.tracks[k].status = TrackStatus::Deleted;
        }
        let mut out = Vec::new();
        for (i, t) in self.tracks.iter().enumerate() {
            if updated[i]
                && t.status == TrackStatus::Confirmed
                && let Some(b) = self.model.bbox(&t.filter)
            {
                out.push(TrackedBox { id: t.id, bbox: b });
            }
        }
        self.tracks.retain(|t| t.status != TrackStatus::Deleted);
        Ok(out)
    }

    fn frame(&self) -> u32 {
        self.frame
    }

    fn live(&self) -> Vec<TrackView> {
        self.tracks.iter().map(|t| view(&self.model, t)).collect()
    }
}
