//! Offline gap filling: boxes for the frames a track went unreported,
//! interpolated linearly between the reports either side.
//!
//! ByteTrack and OC-SORT both report their MOT17 results with this step
//! (gaps up to 20 frames; ByteTrack's `tools/interpolation.py`, OC-SORT's
//! "linear interpolation" in section 5.1). It needs the whole sequence, so
//! it is not online.

use crate::bbox::BBox;
use crate::mot::MotRow;
use std::collections::BTreeMap;

/// The gap the ByteTrack and OC-SORT papers fill: 20 frames.
pub const PAPER_MAX_GAP: u32 = 20;

/// `rows` plus, for each id, a linearly interpolated box in every frame of
/// a gap of at most `max_gap` frames between two of its reports. The result
/// is sorted by frame, then id.
///
/// ```
/// use estim_tracking::BBox;
/// use estim_tracking::interpolation::interpolate;
/// use estim_tracking::mot::MotRow;
/// let r = |frame, x| MotRow { frame, id: Some(1), bbox: BBox { x, y: 0.0, w: 10.0, h: 10.0 }, conf: 1.0 };
/// let filled = interpolate(&[r(1, 0.0), r(4, 30.0)], 20);
/// assert_eq!(filled.len(), 4);
/// assert!((filled[1].bbox.x - 10.0).abs() < 1e-12 && (filled[2].bbox.x - 20.0).abs() < 1e-12);
/// ```
pub fn interpolate(rows: &[MotRow], max_gap: u32) -> Vec<MotRow> {
    let mut by_id: BTreeMap<u64, Vec<MotRow>> = BTreeMap::new();
    let mut out = Vec::with_capacity(rows.len());
    for r in rows {
        match r.id {
            Some(id) => by_id.entry(id).or_default().push(*r),
            // a row without an id belongs to no track: kept as it is
            None => out.push(*r),
        }
    }
    for (_, mut track) in by_id {
        track.sort_by_key(|r| r.frame);
        track.dedup_by_key(|r| r.frame);
        for pair in track.windows(2) {
            let (a, b) = (pair[0], pair[1]);
            out.push(a);
            let gap = b.frame - a.frame;
            if gap > 1 && gap <= max_gap {
                for k in 1..gap {
                    let t = f64::from(k) / f64::from(gap);
                    let lerp = |p: f64, q: f64| p + (q - p) * t;
                    let bbox = BBox {
                        x: lerp(a.bbox.x, b.bbox.x),
                        y: lerp(a.bbox.y, b.bbox.y),
                        w: lerp(a.bbox.w, b.bbox.w),
                        h: lerp(a.bbox.h, b.bbox.h),
                    };
                    out.push(MotRow { frame: a.frame + k, id: a.id, bbox, conf: a.conf });
                }
            }
        }
        if let Some(last) = track.last() {
            out.push(*last);
        }
    }
    out.sort_by_key(|r| (r.frame, r.id));
    out
}
