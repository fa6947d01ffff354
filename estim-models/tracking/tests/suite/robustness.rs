//! Bad input never panics: trackers take arbitrary frames (empty, huge,
//! tiny, far away, overlapping) and either track or return a typed error
//! that leaves them unchanged; metrics and I/O take arbitrary text.

use estim_tracking::BBox;
use estim_tracking::TrackingError;
use estim_tracking::metrics::evaluate;
use estim_tracking::mot::{FrameOrder, parse};
use estim_tracking::track::Detection;
use estim_tracking::tracker::{ByteTrack, OcSort, Sort, Tracker};
use proptest::prelude::*;

fn detection() -> impl Strategy<Value = Detection> {
    (-1e4f64..1e4, -1e4f64..1e4, 1e-3f64..1e4, 1e-3f64..1e4, 0.0f64..1.0)
        .prop_map(|(x, y, w, h, s)| Detection::new(BBox { x, y, w, h }, s))
}

fn frames() -> impl Strategy<Value = Vec<Vec<Detection>>> {
    proptest::collection::vec(proptest::collection::vec(detection(), 0..12), 1..25)
}

fn all_trackers() -> Vec<Box<dyn Tracker>> {
    vec![Box::new(Sort::original()), Box::new(ByteTrack::original()), Box::new(OcSort::original())]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn trackers_never_panic_and_report_finite_boxes(frames in frames()) {
        for mut t in all_trackers() {
            for dets in &frames {
                let out = t.update(dets).unwrap();
                for b in out {
                    prop_assert!(b.bbox.validate().is_ok());
                }
            }
        }
    }

    #[test]
    fn mot_text_never_panics(text in "[0-9,.\\-e\\nNa ]{0,200}") {
        let _ = parse(&text, FrameOrder::Sorted);
        if let Ok(rows) = parse(&text, FrameOrder::Any) {
            let _ = evaluate(&rows, &rows);
        }
    }
}

#[test]
fn a_bad_detection_is_an_error_and_changes_nothing() {
    for mut t in all_trackers() {
        let good = [Detection::new(BBox::new(10.0, 10.0, 20.0, 40.0).unwrap(), 0.9)];
        t.update(&good).unwrap();
        let before = t.live();
        for bad in [
            Detection::new(BBox { x: f64::NAN, y: 0.0, w: 1.0, h: 1.0 }, 0.9),
            Detection::new(BBox { x: 0.0, y: 0.0, w: -1.0, h: 1.0 }, 0.9),
            Detection::new(BBox { x: 0.0, y: 0.0, w: 1.0, h: 1.0 }, f64::INFINITY),
            Detection::new(BBox { x: 0.0, y: 0.0, w: 1e300, h: 1e300 }, 0.9),
        ] {
            let e = t.update(&[good[0].clone(), bad]).unwrap_err();
            assert!(matches!(e, TrackingError::InvalidBox { .. }), "{e}");
            assert_eq!(t.frame(), 1);
            assert_eq!(t.live(), before);
        }
        // an empty frame is a frame
        t.update(&[]).unwrap();
        assert_eq!(t.frame(), 2);
    }
}

/// Boxes that are valid boxes but not ones the motion models can take
/// (issue 13: `w = 50, h = 5e-324` and `w = 1e300, h = 1e-300`, whose
/// aspect ratio overflows SORT's `[x, y, s, r]`) used to fail after the
/// frame counter moved and tracks were predicted and updated: now the
/// frame is refused before anything moves.
#[test]
fn a_box_the_motion_model_cannot_take_is_refused_before_anything_moves() {
    for mut t in all_trackers() {
        let good = [Detection::new(BBox::new(10.0, 10.0, 20.0, 40.0).unwrap(), 0.9)];
        for _ in 0..3 {
            t.update(&good).unwrap();
        }
        let before = t.live();
        for bad in [BBox { x: 0.0, y: 0.0, w: 50.0, h: 5e-324 }, BBox { x: 0.0, y: 0.0, w: 1e300, h: 1e-300 }] {
            assert!(bad.validate().is_ok(), "a box by its own rules");
            let e = t.update(&[good[0].clone(), Detection::new(bad, 0.9)]).unwrap_err();
            assert_eq!((t.frame(), t.live()), (3, before.clone()), "{e}");
        }
    }
}

fn wild_detection() -> impl Strategy<Value = Detection> {
    let size = prop_oneof![Just(5e-324), Just(1e-300), Just(1e300), 1e-3f64..1e4];
    (-1e4f64..1e4, -1e4f64..1e4, size.clone(), size, 0.0f64..1.0)
        .prop_map(|(x, y, w, h, s)| Detection::new(BBox { x, y, w, h }, s))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Random frames with extreme boxes among ordinary ones: every update
    /// either succeeds or fails leaving the frame count and every track as
    /// they were (`Tracker::update`'s promise).
    #[test]
    fn a_failed_update_changes_nothing(frames in proptest::collection::vec(proptest::collection::vec(wild_detection(), 0..8), 1..20)) {
        for mut t in all_trackers() {
            for dets in &frames {
                let (frame, live) = (t.frame(), t.live());
                if t.update(dets).is_err() {
                    prop_assert_eq!((t.frame(), t.live()), (frame, live));
                }
            }
        }
    }
}

/// Ground truth without rows used to score MOTA = NaN (its size is every
/// score's denominator): a typed error now.
#[test]
fn empty_ground_truth_is_an_error() {
    let hyp = estim_tracking::mot::parse("1,1,0,0,10,10,1\n", estim_tracking::mot::FrameOrder::Any).unwrap();
    let e = estim_tracking::metrics::evaluate(&[], &hyp).expect_err("nothing to score against");
    assert!(matches!(e, estim_tracking::TrackingError::EmptyGroundTruth), "{e}");
}

/// Ids: `-1` is the MOTChallenge format's "no id" (detection files), read
/// as `None` and written back as `-1`; any other negative id is refused with
/// its line; a row without an id cannot be scored (the format's spec,
/// motchallenge.net/instructions: "-1 for detections").
#[test]
fn ids_are_the_trackers_type_and_minus_one_is_none() {
    let rows = parse("1,-1,10,20,30,60,0.9\n1,7,10,20,30,60,1\n", FrameOrder::Sorted).unwrap();
    assert_eq!((rows[0].id, rows[1].id), (None, Some(7)));
    let text = estim_tracking::mot::format_results(&rows);
    assert!(text.starts_with("1,-1,10.00,20.00,30.00,60.00"), "{text}");
    let back = parse(&text, FrameOrder::Sorted).unwrap();
    assert_eq!(back.iter().map(|r| r.id).collect::<Vec<_>>(), [None, Some(7)]);
    let e = parse("1,-2,10,20,30,60,1\n", FrameOrder::Sorted).unwrap_err();
    assert!(matches!(e, TrackingError::Malformed { line: 1, .. }), "{e}");
    let scored = evaluate(&rows[1..], &rows[..1]);
    assert!(matches!(scored, Err(TrackingError::MissingId { what: "results", frame: 1 })), "{scored:?}");
}
