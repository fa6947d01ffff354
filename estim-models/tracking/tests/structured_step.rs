//! The trackers run the box models' structured Kalman step (`BoxModel::advance`
//! and `update` are `batch::predict_filter` and `update_filter`). Here each
//! tracker is run twice on the same detections: on the box model as it is,
//! and on a wrapper whose steps are the framework's generic `Kf` predict and
//! update with the same model (the reference, the trackers' filter before the
//! structured step). The reports must be the same: the same frames and ids,
//! boxes to rounding. Sequences: MOT15 TUD-Campus (public detections, when
//! the data are present) and a seeded synthetic crowd.

use estim_core::{Estimator, Kf, Predict, Update};
use estim_tracking::mot::{MotRow, detections_by_frame, read_detections};
use estim_tracking::motion::{SortState, Xyah, XyahState, Xysr};
use estim_tracking::track::Detection;
use estim_tracking::tracker::{ByteTrack, ByteTrackParams, OcSort, OcSortParams, Sort, SortParams, run};
use estim_tracking::{BBox, BoxModel, SortBox, TrackingError, XyahBox};
use nalgebra::Matrix2;
use std::path::PathBuf;

/// A box model whose filter steps are the framework's generic `Kf` steps.
#[derive(Clone, Debug)]
struct Generic<M>(M);

impl BoxModel for Generic<SortBox> {
    type Filter = Kf<SortState<f64>>;
    fn initiate(&self, b: &BBox) -> Result<Self::Filter, TrackingError> {
        self.0.initiate(b)
    }
    fn advance(&self, f: &mut Self::Filter) -> Result<(), TrackingError> {
        let x = *f.state();
        if x.s + x.ds <= 0.0 {
            // sort.py: an area about to turn negative stops shrinking
            f.reset(SortState { ds: 0.0, ..x }, *f.covariance())?;
        }
        Ok(Predict::predict(f, &self.0, &(), 1.0)?)
    }
    fn update(&self, f: &mut Self::Filter, b: &BBox) -> Result<(), TrackingError> {
        b.validate()?;
        f.update(self.0.sensor(), &Xysr::from_bbox(b))?;
        Ok(())
    }
    fn bbox(&self, f: &Self::Filter) -> Option<BBox> {
        self.0.bbox(f)
    }
    fn mahalanobis(&self, f: &Self::Filter, b: &BBox) -> Result<f64, TrackingError> {
        self.0.mahalanobis(f, b)
    }
    fn centre_covariance(&self, f: &Self::Filter) -> Matrix2<f64> {
        self.0.centre_covariance(f)
    }
}

impl BoxModel for Generic<XyahBox> {
    type Filter = Kf<XyahState<f64>>;
    fn initiate(&self, b: &BBox) -> Result<Self::Filter, TrackingError> {
        self.0.initiate(b)
    }
    fn advance(&self, f: &mut Self::Filter) -> Result<(), TrackingError> {
        Ok(Predict::predict(f, &self.0, &(), 1.0)?)
    }
    fn update(&self, f: &mut Self::Filter, b: &BBox) -> Result<(), TrackingError> {
        b.validate()?;
        f.update(self.0.sensor(), &Xyah::from_bbox(b))?;
        Ok(())
    }
    fn bbox(&self, f: &Self::Filter) -> Option<BBox> {
        self.0.bbox(f)
    }
    fn mahalanobis(&self, f: &Self::Filter, b: &BBox) -> Result<f64, TrackingError> {
        self.0.mahalanobis(f, b)
    }
    fn centre_covariance(&self, f: &Self::Filter) -> Matrix2<f64> {
        self.0.centre_covariance(f)
    }
    fn hold_size(&self, f: &mut Self::Filter) {
        let x = *f.state();
        if x.vh.abs() > 0.0 {
            f.reset(XyahState { vh: 0.0, ..x }, *f.covariance()).unwrap();
        }
    }
}

/// The same reports: frame, id and box (to 1e-6 px) row by row.
fn same(ours: &[MotRow], reference: &[MotRow], what: &str) {
    assert_eq!(ours.len(), reference.len(), "{what}: {} rows against {}", ours.len(), reference.len());
    for (a, b) in ours.iter().zip(reference) {
        assert_eq!((a.frame, a.id), (b.frame, b.id), "{what}");
        for (u, v) in [(a.bbox.x, b.bbox.x), (a.bbox.y, b.bbox.y), (a.bbox.w, b.bbox.w), (a.bbox.h, b.bbox.h)] {
            assert!((u - v).abs() <= 1e-6 * v.abs().max(1.0), "{what}, frame {}: {u} against {v}", a.frame);
        }
    }
}

fn every_tracker(frames: &[Vec<Detection>], what: &str) {
    let sort = run(&mut Sort::original(), frames).unwrap();
    let reference = run(
        &mut Sort::new(Generic(SortBox::original()), estim_tracking::cost::Iou, SortParams::ORIGINAL).unwrap(),
        frames,
    )
    .unwrap();
    same(&sort, &reference, &format!("SORT on {what}"));
    let byte = run(&mut ByteTrack::original(), frames).unwrap();
    let reference =
        run(&mut ByteTrack::new(Generic(XyahBox::bytetrack()), ByteTrackParams::default()).unwrap(), frames).unwrap();
    same(&byte, &reference, &format!("ByteTrack on {what}"));
    let oc = run(&mut OcSort::original(), frames).unwrap();
    let reference =
        run(&mut OcSort::new(Generic(SortBox::original()), OcSortParams::default()).unwrap(), frames).unwrap();
    same(&oc, &reference, &format!("OC-SORT on {what}"));
    assert!(!sort.is_empty() && !byte.is_empty() && !oc.is_empty(), "{what}: nothing reported");
}

#[test]
fn trackers_report_what_they_reported_on_the_generic_kf() {
    every_tracker(&estim_tracking::synthetic::crowd(300, 40, 3).frames, "a crowd of 300");
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/mot15/TUD-Campus");
    match read_detections(dir.join("det.txt")) {
        Ok(det) => every_tracker(&detections_by_frame(&det).unwrap(), "TUD-Campus"),
        Err(_) => println!("TUD-Campus skipped: {} not found", dir.display()),
    }
}
