//! One tracked object: its filter, its lifecycle and what it has seen.

use crate::bbox::BBox;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// How many past observations a track keeps (OC-SORT looks back 3 frames).
pub const OBSERVATION_MEMORY: usize = 8;

/// Where a track is in its life.
///
/// A track is born [`Tentative`](TrackStatus::Tentative), becomes
/// [`Confirmed`](TrackStatus::Confirmed) after enough consecutive hits,
/// turns [`Lost`](TrackStatus::Lost) when a frame brings it no detection
/// (it coasts on its prediction and its gate grows with `P`), and is
/// [`Deleted`](TrackStatus::Deleted) when it has coasted too long. A lost
/// track that is matched again keeps its id.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum TrackStatus {
    /// Not yet seen often enough to be reported.
    Tentative,
    /// Seen in enough consecutive frames; reported while observed.
    Confirmed,
    /// Confirmed once, now coasting without detections.
    Lost,
    /// Finished; never matched again.
    Deleted,
}

/// A detection in one frame: a box, its detector score, and an optional
/// appearance embedding (for [`Cosine`](crate::cost::Cosine) costs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Detection {
    /// The box.
    pub bbox: BBox,
    /// The detector's confidence.
    pub score: f64,
    /// An appearance embedding, if the detector gives one.
    pub embedding: Option<Vec<f32>>,
}

impl Detection {
    /// A detection without an embedding.
    pub fn new(bbox: BBox, score: f64) -> Self {
        Detection { bbox, score, embedding: None }
    }
}

/// One object being tracked: filter `F` (from a [`BoxModel`](crate::BoxModel))
/// plus its lifecycle counters and recent observations.
///
/// The filter is boxed, so that the trackers' list of tracks holds only
/// what their many passes over it read (ids, counters, the predicted box):
/// 184 bytes a SORT track instead of 624, of which the filter's belief
/// was 448 and is read by the two filter steps only. At 10000 objects the
/// list is then 1.8 MB, not 6.2 MB, which is what decides whether a
/// frame's passes (prediction, candidate search, lifecycle, compaction of
/// the dead) run from cache (the 2 MB of L2 per core here) or from memory.
#[derive(Clone, Debug)]
pub struct Track<F> {
    /// The id reported in results (1-based, stable for the track's life).
    pub id: u64,
    /// The object's Kalman filter (boxed: see the type's documentation).
    pub filter: Box<F>,
    /// Where the track is in its life.
    pub status: TrackStatus,
    /// The box predicted for the current frame (after the predict step;
    /// `None` when the state no longer describes a box).
    pub predicted: Option<BBox>,
    /// Detections fused since birth (the detection a track is born from does
    /// not count, as in `sort.py`).
    pub hits: u32,
    /// Consecutive frames with a detection, up to now (birth not counted).
    pub hit_streak: u32,
    /// Frames since the track was born (its predict count).
    pub age: u32,
    /// Frames since the last detection (0 when updated this frame).
    pub time_since_update: u32,
    /// The frame the track was born in.
    pub start_frame: u32,
    /// The last frame with a detection.
    pub last_frame: u32,
    /// The score of the last detection.
    pub score: f64,
    /// The last observed box, with the track's age when it was seen, most
    /// recent last; at most [`OBSERVATION_MEMORY`].
    pub observations: VecDeque<(u32, BBox)>,
    /// OC-SORT's motion direction: the unit vector `(dy, dx)` from an
    /// observation a few frames back to the latest one.
    pub direction: Option<(f64, f64)>,
    /// A running appearance embedding (exponential average of the
    /// detections'), if detections carry them.
    pub embedding: Option<Vec<f32>>,
    /// The filter as it was when observations stopped (OC-SORT's freeze),
    /// to re-update from once the object is seen again. Boxed: most tracks
    /// have none, and inline it would double the size of every track, which
    /// the trackers' per-frame `Vec` compaction moves (a 10000-track scene
    /// moved about 11 MB a frame with it inline).
    pub frozen: Option<Box<F>>,
}

impl<F> Track<F> {
    /// A tentative track born at `frame` from detection `det`.
    pub fn new(id: u64, filter: F, det: &Detection, frame: u32) -> Self {
        let mut observations = VecDeque::with_capacity(OBSERVATION_MEMORY);
        observations.push_back((0, det.bbox));
        Track {
            id,
            filter: Box::new(filter),
            status: TrackStatus::Tentative,
            predicted: Some(det.bbox),
            hits: 0,
            hit_streak: 0,
            age: 0,
            time_since_update: 0,
            start_frame: frame,
            last_frame: frame,
            score: det.score,
            observations,
            direction: None,
            embedding: det.embedding.clone(),
            frozen: None,
        }
    }

    /// The last observed box.
    pub fn last_observation(&self) -> Option<BBox> {
        self.observations.back().map(|o| o.1)
    }

    /// The observation `k` frames before the track's current age, or the
    /// nearest one after that which exists, or the latest (OC-SORT's
    /// `k_previous_obs`).
    pub fn observation_before(&self, k: u32) -> Option<BBox> {
        for dt in (1..=k).rev() {
            if let Some(target) = self.age.checked_sub(dt)
                && let Some(o) = self.observations.iter().find(|o| o.0 == target)
            {
                return Some(o.1);
            }
        }
        self.last_observation()
    }

    /// Books a detection: counters, memory, direction and embedding (the
    /// filter update is the tracker's job). `delta_t` is how far back the
    /// direction is measured; 0 skips it (trackers that do not use it).
    pub fn record(&mut self, det: &Detection, frame: u32, delta_t: u32) {
        if delta_t > 0 && self.last_observation().is_some() {
            let before = self.observation_before(delta_t).unwrap_or(det.bbox);
            let (x0, y0) = before.centre();
            let (x1, y1) = det.bbox.centre();
            let norm = (x1 - x0).hypot(y1 - y0) + 1e-6;
            self.direction = Some(((y1 - y0) / norm, (x1 - x0) / norm));
        }
        if self.observations.len() == OBSERVATION_MEMORY {
            self.observations.pop_front();
        }
        self.observations.push_back((self.age, det.bbox));
        self.time_since_update = 0;
        self.hits += 1;
        self.hit_streak += 1;
        self.last_frame = frame;
        self.score = det.score;
        if let Some(e) = &det.embedding {
            self.embedding = Some(match self.embedding.take() {
                // the smoothing of StrongSORT / BoT-SORT, alpha 0.9, then unit length
                Some(old) if old.len() == e.len() => {
                    let mixed: Vec<f32> = old.iter().zip(e).map(|(a, b)| 0.9 * a + 0.1 * b).collect();
                    let n = mixed.iter().map(|v| v * v).sum::<f32>().sqrt().max(f32::MIN_POSITIVE);
                    mixed.into_iter().map(|v| v / n).collect()
                }
                _ => e.clone(),
            });
        }
    }

    /// Books a predict step: age and coasting counters.
    pub fn aged(&mut self) {
        self.age += 1;
        if self.time_since_update > 0 {
            self.hit_streak = 0;
        }
        self.time_since_update += 1;
    }
}

/// SORT's lifecycle rules, shared by [`Sort`](crate::tracker::Sort) and
/// [`OcSort`](crate::tracker::OcSort): a track is confirmed after
/// `min_hits` consecutive hits, lost (coasting) from its first miss,
/// deleted after more than `max_age` misses, and reported in the frames it
/// is matched once confirmed, or in any of the sequence's first `min_hits`
/// frames (as `sort.py` and `ocsort.py` do).
///
/// ```
/// use estim_tracking::track::{Detection, Lifecycle, Track, TrackStatus};
/// use estim_tracking::BBox;
/// let life = Lifecycle { max_age: 1, min_hits: 3 };
/// let det = Detection::new(BBox::new(0.0, 0.0, 1.0, 1.0).unwrap(), 1.0);
/// let mut t = Track::new(1, (), &det, 10);
/// assert!(!life.settle(&mut t, 10)); // frame 10: too late to report early, no hits yet
/// t.aged();
/// t.aged(); // two misses
/// life.settle(&mut t, 12);
/// assert_eq!(t.status, TrackStatus::Deleted);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Lifecycle {
    /// Misses after which a track is deleted (it is kept while
    /// `time_since_update <= max_age`).
    pub max_age: u32,
    /// Consecutive hits before a track is confirmed and reported.
    pub min_hits: u32,
}

impl Lifecycle {
    /// Moves `track` to its status after frame `frame`'s matching and says
    /// whether it is reported in that frame.
    pub fn settle<F>(&self, track: &mut Track<F>, frame: u32) -> bool {
        let seen = track.time_since_update == 0;
        if track.time_since_update > self.max_age {
            track.status = TrackStatus::Deleted;
            return false;
        }
        if seen && track.hit_streak >= self.min_hits {
            track.status = TrackStatus::Confirmed;
        } else if !seen && track.status == TrackStatus::Confirmed {
            track.status = TrackStatus::Lost;
        }
        seen && (track.hit_streak >= self.min_hits || frame <= self.min_hits)
    }
}

#[cfg(test)]
mod size_tests {
    /// A track of SORT's filter stays small: its filter is boxed (the
    /// track was 1.1 KB with OC-SORT's frozen filter inline, 624 bytes with
    /// the filter itself inline).
    #[test]
    fn a_track_is_small() {
        let size = std::mem::size_of::<super::Track<estim_core::Kf<crate::motion::SortState<f64>>>>();
        assert!(size <= 192, "{size} bytes");
        eprintln!("Track<Kf<SortState>>: {size} bytes");
    }
}
