//! MOTChallenge text files: detections, ground truth and results.
//!
//! One object per line, `frame,id,x,y,w,h,conf[,...]` with a top-left box in
//! pixels (MOT15 adds `X,Y,Z` world coordinates, MOT16+ a class and a
//! visibility; both are read and ignored). Detections carry `id = -1`.
//! Every problem is an error naming its 1-based line: a missing or
//! unreadable field, a NaN or infinite value, a box whose width or height is
//! not positive, and (in files that must be sorted) a frame going backwards.
//! Blank lines are skipped.
//!
//! Reference: Milan et al., "MOT16: A Benchmark for Multi-Object Tracking",
//! arXiv:1603.00831, section 3.3 (the file format).

use crate::bbox::BBox;
use crate::error::TrackingError;
use crate::track::Detection;
use std::fmt::Write as _;
use std::path::Path;

/// One line of a MOTChallenge file.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotRow {
    /// The frame, 1-based.
    pub frame: u32,
    /// The object's id, the type trackers give their tracks
    /// ([`TrackedBox::id`](crate::tracker::TrackedBox)); `None` for a
    /// detection, written `-1` in the file.
    pub id: Option<u64>,
    /// The box.
    pub bbox: BBox,
    /// Detector confidence, or in ground truth the flag "consider this
    /// entry" (0 = ignore).
    pub conf: f64,
}

/// Whether a file must list its frames in order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameOrder {
    /// Frames must not decrease from one line to the next (detections and
    /// results, which trackers read front to back).
    Sorted,
    /// Any order; the rows are sorted by frame after reading (MOT16+ ground
    /// truth is sorted by id).
    Any,
}

fn field<T: std::str::FromStr>(parts: &[&str], k: usize, name: &str, line: usize) -> Result<T, TrackingError> {
    let s = parts.get(k).ok_or_else(|| TrackingError::Malformed {
        line,
        reason: format!("{} fields, expected at least 6 (missing {name})", parts.len()),
    })?;
    s.trim()
        .parse::<T>()
        .map_err(|_| TrackingError::Malformed { line, reason: format!("{name} {s:?} is not a number") })
}

/// Reads MOTChallenge text.
///
/// ```
/// use estim_tracking::mot::{FrameOrder, parse};
/// let rows = parse("1,-1,10,20,30,40,0.9,-1,-1,-1\n2,-1,11,20,30,40,0.8,-1,-1,-1\n", FrameOrder::Sorted).unwrap();
/// assert_eq!(rows.len(), 2);
/// let err = parse("2,-1,1,1,1,1,1\n1,-1,1,1,1,1,1\n", FrameOrder::Sorted).unwrap_err();
/// assert_eq!(err.to_string(), "line 2: frame 1 after frame 2 (frames must not decrease)");
/// ```
///
/// # Errors
///
/// [`TrackingError::Malformed`], [`TrackingError::BadBox`] and, with
/// [`FrameOrder::Sorted`], [`TrackingError::FrameOrder`], each with its
/// line.
pub fn parse(text: &str, order: FrameOrder) -> Result<Vec<MotRow>, TrackingError> {
    let mut rows = Vec::new();
    let mut previous: Option<(u32, usize)> = None;
    for (k, raw) in text.lines().enumerate() {
        let line = k + 1;
        let raw = raw.trim();
        if raw.is_empty() {
            continue;
        }
        let parts: Vec<&str> = raw.split(',').collect();
        if parts.len() < 6 {
            return Err(TrackingError::Malformed {
                line,
                reason: format!("{} fields, expected at least 6 (frame,id,x,y,w,h[,conf,...])", parts.len()),
            });
        }
        let frame_f: f64 = field(&parts, 0, "frame", line)?;
        if !(frame_f >= 1.0 && frame_f <= f64::from(MAX_FRAME) && frame_f.fract().abs() < 1e-9) {
            return Err(TrackingError::Malformed {
                line,
                reason: format!("frame {frame_f} is not an integer from 1 to {MAX_FRAME}"),
            });
        }
        let frame = frame_f as u32;
        let id_f: f64 = field(&parts, 1, "id", line)?;
        if !(id_f.is_finite() && id_f.fract().abs() < 1e-9 && id_f.abs() < 9e15) {
            return Err(TrackingError::Malformed { line, reason: format!("id {id_f} is not an integer") });
        }
        // -1 is the format's "no id" (detections); no other negative id
        // means anything
        // (an integer below 9e15 in magnitude: exact as an i64)
        let id = match id_f.round() as i64 {
            -1 => None,
            v if v >= 0 => Some(v as u64),
            v => {
                return Err(TrackingError::Malformed {
                    line,
                    reason: format!("id {v} is negative (only -1, no id, is)"),
                });
            }
        };
        let x: f64 = field(&parts, 2, "x", line)?;
        let y: f64 = field(&parts, 3, "y", line)?;
        let w: f64 = field(&parts, 4, "width", line)?;
        let h: f64 = field(&parts, 5, "height", line)?;
        let conf: f64 = if parts.len() > 6 { field(&parts, 6, "confidence", line)? } else { 1.0 };
        if ![x, y, w, h, conf].iter().all(|v| v.is_finite()) {
            return Err(TrackingError::BadBox { line, reason: "a box value or the confidence is NaN or infinite" });
        }
        if !(w > 0.0 && h > 0.0) {
            return Err(TrackingError::BadBox { line, reason: "the box width and height must be positive" });
        }
        if order == FrameOrder::Sorted
            && let Some((p, _)) = previous
            && frame < p
        {
            return Err(TrackingError::FrameOrder { line, frame, previous: p });
        }
        previous = Some((frame, line));
        rows.push(MotRow { frame, id, bbox: BBox { x, y, w, h }, conf });
    }
    if order == FrameOrder::Any {
        rows.sort_by_key(|r| (r.frame, r.id));
    }
    Ok(rows)
}

fn read(path: &Path) -> Result<String, TrackingError> {
    std::fs::read_to_string(path).map_err(|source| TrackingError::Io { path: path.display().to_string(), source })
}

/// Reads a detection file (frames in order).
///
/// # Errors
///
/// [`TrackingError::Io`] and those of [`parse`].
pub fn read_detections(path: impl AsRef<Path>) -> Result<Vec<MotRow>, TrackingError> {
    parse(&read(path.as_ref())?, FrameOrder::Sorted)
}

/// Reads a ground-truth file (any order) and drops the entries marked
/// "ignore" (confidence 0), as the MOTChallenge evaluation does.
///
/// # Errors
///
/// [`TrackingError::Io`] and those of [`parse`].
pub fn read_ground_truth(path: impl AsRef<Path>) -> Result<Vec<MotRow>, TrackingError> {
    Ok(parse(&read(path.as_ref())?, FrameOrder::Any)?.into_iter().filter(|r| r.conf > 0.0).collect())
}

/// Reads a results file (any order).
///
/// # Errors
///
/// [`TrackingError::Io`] and those of [`parse`].
pub fn read_results(path: impl AsRef<Path>) -> Result<Vec<MotRow>, TrackingError> {
    parse(&read(path.as_ref())?, FrameOrder::Any)
}

/// Results as MOTChallenge text: `frame,id,x,y,w,h,1,-1,-1,-1`, two decimals
/// (the format `sort.py` writes).
pub fn format_results(rows: &[MotRow]) -> String {
    let mut s = String::with_capacity(rows.len() * 48);
    for r in rows {
        let b = r.bbox;
        let id = r.id.map_or(-1, |id| id as i128);
        let _ = writeln!(s, "{},{},{:.2},{:.2},{:.2},{:.2},1,-1,-1,-1", r.frame, id, b.x, b.y, b.w, b.h);
    }
    s
}

/// Writes results to `path`.
///
/// # Errors
///
/// [`TrackingError::Io`].
pub fn write_results(path: impl AsRef<Path>, rows: &[MotRow]) -> Result<(), TrackingError> {
    let path = path.as_ref();
    std::fs::write(path, format_results(rows))
        .map_err(|source| TrackingError::Io { path: path.display().to_string(), source })
}

/// The largest frame number accepted (a sanity bound: MOTChallenge
/// sequences have a few thousand frames, and frames are stored densely).
pub const MAX_FRAME: u32 = 10_000_000;

/// The detections of every frame from 1 to the last one in `rows` (frames
/// with none give an empty list): the input a tracker steps through.
///
/// # Errors
///
/// [`TrackingError::InvalidParameter`] for a row with frame 0 or above
/// [`MAX_FRAME`].
pub fn detections_by_frame(rows: &[MotRow]) -> Result<Vec<Vec<Detection>>, TrackingError> {
    check_frames(rows)?;
    let last = rows.iter().map(|r| r.frame).max().unwrap_or(0) as usize;
    let mut frames = vec![Vec::new(); last];
    for r in rows {
        frames[r.frame as usize - 1].push(Detection::new(r.bbox, r.conf));
    }
    Ok(frames)
}

pub(crate) fn check_frames(rows: &[MotRow]) -> Result<(), TrackingError> {
    match rows.iter().find(|r| r.frame == 0 || r.frame > MAX_FRAME) {
        Some(r) => Err(TrackingError::InvalidParameter {
            what: "frame",
            value: f64::from(r.frame),
            expected: "from 1 to MAX_FRAME",
        }),
        None => Ok(()),
    }
}

/// Rows grouped by frame, from frame 1 to `last` (empty frames included).
pub fn rows_by_frame(rows: &[MotRow], last: u32) -> Vec<Vec<MotRow>> {
    let mut frames = vec![Vec::new(); last as usize];
    for r in rows {
        if r.frame >= 1 && r.frame <= last {
            frames[r.frame as usize - 1].push(*r);
        }
    }
    frames
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line_of(e: TrackingError) -> usize {
        match e {
            TrackingError::Malformed { line, .. }
            | TrackingError::BadBox { line, .. }
            | TrackingError::FrameOrder { line, .. } => line,
            other => panic!("unexpected {other}"),
        }
    }

    #[test]
    fn every_bad_line_is_a_typed_error_with_its_number() {
        let ok = "1,-1,1,2,3,4,0.5,-1,-1,-1\n";
        let cases = [
            ("1,-1,1,2,3\n", 2),
            ("1,-1,1,two,3,4,1\n", 2),
            ("1,-1,nan,2,3,4,1\n", 2),
            ("1,-1,1,2,-3,4,1\n", 2),
            ("1,-1,1,2,3,0,1\n", 2),
            ("0,-1,1,2,3,4,1\n", 2),
            ("1.5,-1,1,2,3,4,1\n", 2),
            ("1,-1,1,2,3,inf,1\n", 2),
        ];
        for (bad, line) in cases {
            let text = format!("{ok}{bad}");
            let e = parse(&text, FrameOrder::Sorted).unwrap_err();
            assert_eq!(line_of(e), line, "{bad}");
        }
        let e = parse("3,-1,1,2,3,4,1\n\n2,-1,1,2,3,4,1\n", FrameOrder::Sorted).unwrap_err();
        assert!(matches!(e, TrackingError::FrameOrder { line: 3, frame: 2, previous: 3 }));
        let any = parse("3,-1,1,2,3,4,1\n2,-1,1,2,3,4,1\n", FrameOrder::Any).unwrap();
        assert_eq!(any[0].frame, 2);
        assert!(read_detections("/nonexistent/det.txt").is_err());
    }

    #[test]
    fn results_round_trip_and_empty_frames_are_kept() {
        let rows = parse("1,3,1.25,2,3,4,1\n3,3,2,2,3,4,1\n", FrameOrder::Sorted).unwrap();
        let back = parse(&format_results(&rows), FrameOrder::Sorted).unwrap();
        assert_eq!(back, rows);
        let frames = detections_by_frame(&rows).unwrap();
        assert_eq!(frames.iter().map(Vec::len).collect::<Vec<_>>(), vec![1, 0, 1]);
        assert!(parse("", FrameOrder::Sorted).unwrap().is_empty());
    }
}
