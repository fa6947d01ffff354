//! The trackers run each box model on the framework's `Kf`, whose products
//! skip the zeros of the box models' `F = I + dt` pairs and `H = [I₄ 0]`.
//! Here each tracker is run twice on the same detections: on the box model
//! as it is, and on a wrapper whose steps are the textbook Kalman filter
//! written out with plain dense nalgebra products in this file
//! (`x = F x`, `P = F P Fᵀ + Q`; `K = P Hᵀ S⁻¹` by Cholesky, the Joseph
//! form `(I - K H) P (I - K H)ᵀ + K R Kᵀ`), the second method. The reports
//! must be the same: the same frames and ids, boxes to rounding. Sequences:
//! MOT15 TUD-Campus (public detections, when the data are present) and a
//! seeded synthetic crowd.

use estim_core::{Estimator, Kf, LinearMeasurement, LinearProcess, Measurement, Process, Space, State};
use estim_tracking::mot::{MotRow, detections_by_frame, read_detections};
use estim_tracking::motion::{CvBoxState, Cxcywh, SortState, Xyah, XyahState, Xysr};
use estim_tracking::track::Detection;
use estim_tracking::tracker::{ByteTrack, ByteTrackParams, OcSort, OcSortParams, Sort, SortParams, run};
use estim_tracking::{BBox, BoxModel, CvBox, SortBox, TrackingError, XyahBox};
use nalgebra::{Const, Matrix2, SMatrix};
use std::path::PathBuf;

/// A box model whose filter steps are the dense textbook Kalman filter.
#[derive(Clone, Debug)]
struct Textbook<M>(M);

/// `x = F x`, `P = F P Fᵀ + Q` with dense products.
fn textbook_predict<P, S, const D: usize>(f: &mut Kf<S>, model: &P) -> Result<(), TrackingError>
where
    S: State<Dim = Const<D>>,
    P: LinearProcess<State = S, Input = ()>,
{
    let fm = model.transition(&(), 1.0);
    let x = S::from_tangent(&(fm * f.state().to_tangent()));
    let p = fm * f.covariance() * fm.transpose() + Process::noise(model, f.state(), &(), 1.0);
    Ok(f.reset(x, p)?)
}

/// The Joseph-form update with dense products and `S⁻¹` by Cholesky.
fn textbook_update<M, S, const D: usize, const MD: usize>(
    f: &mut Kf<S>,
    sensor: &M,
    z: &M::Output,
) -> Result<(), TrackingError>
where
    S: State<Dim = Const<D>>,
    M: LinearMeasurement<S>,
    M::Output: State<Dim = Const<MD>>,
{
    let (h, r, p) = (sensor.observation(), Measurement::noise(sensor, f.state()), *f.covariance());
    let s_inv = (h * p * h.transpose() + r).cholesky().expect("S positive definite").inverse();
    let k = p * h.transpose() * s_inv;
    let y = z.ominus(&M::Output::from_tangent(&(h * f.state().to_tangent())));
    let i_kh = SMatrix::<f64, D, D>::identity() - k * h;
    let p = i_kh * p * i_kh.transpose() + k * r * k.transpose();
    let x = f.state().oplus(&(k * y));
    Ok(f.reset(x, p)?)
}

/// What the textbook wrapper takes from the box model as it is: the start,
/// the box read-out and the gate (only the steps are the textbook's).
macro_rules! delegated {
    () => {
        fn initiate(&self, b: &BBox) -> Result<Self::Filter, TrackingError> {
            self.0.initiate(b)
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
    };
}

impl BoxModel for Textbook<SortBox> {
    type Filter = Kf<SortState<f64>>;
    delegated!();
    fn advance(&self, f: &mut Self::Filter) -> Result<(), TrackingError> {
        let x = *f.state();
        if x.s + x.ds <= 0.0 {
            // sort.py: an area about to turn negative stops shrinking
            f.reset(SortState { ds: 0.0, ..x }, *f.covariance())?;
        }
        textbook_predict(f, &self.0)
    }
    fn update(&self, f: &mut Self::Filter, b: &BBox) -> Result<(), TrackingError> {
        b.validate()?;
        textbook_update(f, self.0.sensor(), &Xysr::from_bbox(b))
    }
}

impl BoxModel for Textbook<XyahBox> {
    type Filter = Kf<XyahState<f64>>;
    delegated!();
    fn advance(&self, f: &mut Self::Filter) -> Result<(), TrackingError> {
        textbook_predict(f, &self.0)
    }
    fn update(&self, f: &mut Self::Filter, b: &BBox) -> Result<(), TrackingError> {
        b.validate()?;
        textbook_update(f, self.0.sensor(), &Xyah::from_bbox(b))
    }
    fn hold_size(&self, f: &mut Self::Filter) {
        let x = *f.state();
        if x.vh.abs() > 0.0 {
            f.reset(XyahState { vh: 0.0, ..x }, *f.covariance()).unwrap();
        }
    }
}

impl BoxModel for Textbook<CvBox> {
    type Filter = Kf<CvBoxState<f64>>;
    delegated!();
    fn advance(&self, f: &mut Self::Filter) -> Result<(), TrackingError> {
        textbook_predict(f, &self.0)
    }
    fn update(&self, f: &mut Self::Filter, b: &BBox) -> Result<(), TrackingError> {
        b.validate()?;
        textbook_update(f, self.0.sensor(), &Cxcywh::from_bbox(b))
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

/// SORT on its box model and on the textbook filter: the same report.
fn sort_agrees(frames: &[Vec<Detection>], what: &str) {
    let sort = run(&mut Sort::original(), frames).unwrap();
    let reference = run(
        &mut Sort::new(Textbook(SortBox::original()), estim_tracking::cost::Iou, SortParams::ORIGINAL).unwrap(),
        frames,
    )
    .unwrap();
    same(&sort, &reference, &format!("SORT on {what}"));
    assert!(!sort.is_empty(), "SORT on {what}: nothing reported");
}

/// ByteTrack on its box model and on the textbook filter.
fn bytetrack_agrees(frames: &[Vec<Detection>], what: &str) {
    let byte = run(&mut ByteTrack::original(), frames).unwrap();
    let reference =
        run(&mut ByteTrack::new(Textbook(XyahBox::bytetrack()), ByteTrackParams::default()).unwrap(), frames).unwrap();
    same(&byte, &reference, &format!("ByteTrack on {what}"));
    assert!(!byte.is_empty(), "ByteTrack on {what}: nothing reported");
}

/// OC-SORT on its box model and on the textbook filter.
fn ocsort_agrees(frames: &[Vec<Detection>], what: &str) {
    let oc = run(&mut OcSort::original(), frames).unwrap();
    let reference =
        run(&mut OcSort::new(Textbook(SortBox::original()), OcSortParams::default()).unwrap(), frames).unwrap();
    same(&oc, &reference, &format!("OC-SORT on {what}"));
    assert!(!oc.is_empty(), "OC-SORT on {what}: nothing reported");
}

/// The seeded synthetic crowd of 300 (one test per tracker, so that they
/// run side by side).
fn crowd() -> Vec<Vec<Detection>> {
    estim_tracking::synthetic::crowd(300, 40, 3).frames
}

#[test]
fn sort_reports_what_it_reports_on_the_textbook_kf_in_a_crowd() {
    sort_agrees(&crowd(), "a crowd of 300");
}

#[test]
fn bytetrack_reports_what_it_reports_on_the_textbook_kf_in_a_crowd() {
    bytetrack_agrees(&crowd(), "a crowd of 300");
}

#[test]
fn ocsort_reports_what_it_reports_on_the_textbook_kf_in_a_crowd() {
    ocsort_agrees(&crowd(), "a crowd of 300");
}

#[test]
fn trackers_report_what_they_report_on_the_textbook_kf_on_tud_campus() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/mot15/TUD-Campus");
    match read_detections(dir.join("det.txt")) {
        Ok(det) => {
            let frames = detections_by_frame(&det).unwrap();
            sort_agrees(&frames, "TUD-Campus");
            bytetrack_agrees(&frames, "TUD-Campus");
            ocsort_agrees(&frames, "TUD-Campus");
        }
        Err(_) => println!("TUD-Campus skipped: {} not found", dir.display()),
    }
}

/// A random positive definite covariance: `B Bᵀ + diag`, with entries of
/// the sizes box filters carry (up to a few hundred pixels²).
fn covariance<const D: usize>(entries: &[f64], diag: &[f64]) -> SMatrix<f64, D, D> {
    let b = SMatrix::<f64, D, D>::from_fn(|i, j| entries[i * D + j]);
    b * b.transpose() + SMatrix::<f64, D, D>::from_diagonal(&nalgebra::SVector::<f64, D>::from_fn(|i, _| diag[i]))
}

/// Agreement to 1e-10 of the largest entry: the `Kf` evaluates the Joseph
/// form expanded (`P − K Uᵀ − W Kᵀ`) and the textbook as a product of
/// three matrices, so they round differently.
fn close(a: &[f64], b: &[f64]) -> bool {
    let scale = b.iter().fold(1.0f64, |m, v| m.max(v.abs()));
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-10 * scale)
}

/// Three frames of predict (+ update with the case's detection on two of
/// them) from a random covariance and velocity: the box model's own steps
/// (what the trackers run) against the textbook wrapper's.
fn agree<M, const D: usize>(model: M, start: BBox, velocity: [f64; 4], entries: &[f64], diag: &[f64], det: BBox)
where
    M: BoxModel + Clone,
    M::Filter: Estimator,
    Textbook<M>: BoxModel<Filter = M::Filter>,
    <M::Filter as Estimator>::State: State<Dim = Const<D>>,
{
    let f0 = model.initiate(&start).unwrap();
    let mut x = f0.state().to_tangent();
    for (k, v) in velocity.iter().enumerate() {
        if 4 + k < D {
            x[4 + k] = *v;
        }
    }
    let mut ours = f0.clone();
    ours.reset(Space::from_tangent(&x), covariance::<D>(entries, diag)).unwrap();
    let mut reference = ours.clone();
    let textbook = Textbook(model.clone());
    for frame in 0..3 {
        model.advance(&mut ours).unwrap();
        textbook.advance(&mut reference).unwrap();
        if frame != 1 {
            model.update(&mut ours, &det).unwrap();
            textbook.update(&mut reference, &det).unwrap();
        }
        assert!(close(ours.state().to_tangent().as_slice(), reference.state().to_tangent().as_slice()));
        assert!(close(ours.covariance().as_slice(), reference.covariance().as_slice()), "frame {frame}");
    }
}

proptest::proptest! {
    #[test]
    fn box_model_steps_are_the_textbook_filter(
        s in (0.0f64..2000.0, 0.0f64..1000.0, 5.0f64..200.0, 5.0f64..300.0),
        d in (0.0f64..2000.0, 0.0f64..1000.0, 5.0f64..200.0, 5.0f64..300.0),
        velocity in proptest::array::uniform4(-5.0f64..5.0),
        entries in proptest::collection::vec(-6.0f64..6.0, 64),
        diag in proptest::collection::vec(0.01f64..50.0, 8),
    ) {
        let (start, det) = (BBox { x: s.0, y: s.1, w: s.2, h: s.3 }, BBox { x: d.0, y: d.1, w: d.2, h: d.3 });
        agree::<_, 7>(SortBox::original(), start, velocity, &entries, &diag, det);
        agree::<_, 8>(XyahBox::bytetrack(), start, velocity, &entries, &diag, det);
        agree::<_, 6>(CvBox::new(1.0, 0.5, 2.0).unwrap(), start, velocity, &entries, &diag, det);
    }
}

/// SORT's area stop keeps a shrinking area at its value (as `sort.py`
/// does: 4 px² here), and a refused update or predict leaves the filter as
/// it was (compared whole).
#[test]
fn area_stop_and_refusals_leave_the_filter_unchanged() {
    let m = SortBox::original();
    let mut kf = m.initiate(&BBox::new(0.0, 0.0, 2.0, 2.0).unwrap()).unwrap();
    kf.reset(SortState { ds: -10.0, ..*kf.state() }, *kf.covariance()).unwrap();
    m.advance(&mut kf).unwrap();
    approx::assert_relative_eq!(kf.state().s, 4.0);
    let before = kf.clone();
    assert!(m.update(&mut kf, &BBox { x: 0.0, y: 0.0, w: f64::NAN, h: 1.0 }).is_err());
    assert_eq!(kf, before);
    // a state that overflows in the predict, with the area stop on: refused,
    // and the stop undone
    kf.reset(SortState { u: f64::MAX, du: f64::MAX, ds: -1e9, ..*kf.state() }, *kf.covariance()).unwrap();
    let before = kf.clone();
    assert!(m.advance(&mut kf).is_err());
    assert_eq!(kf, before);
}
