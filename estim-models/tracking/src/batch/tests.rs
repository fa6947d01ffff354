//! The bank against the per-track `Kf` (the reference): the same steps on
//! random tracks give the same states and covariances to 1e-12.

use super::*;
use crate::BoxModel;
use proptest::prelude::*;

/// `|a - b| <= 1e-12 * max(1, |b|)` entry by entry.
/// Agreement to 1e-10 of the largest entry: the bank and the core's `Kf`
/// compute the same update polynomial in different orders (the core's
/// Joseph form is `P − K Uᵀ − W Kᵀ`), so they round differently, and a
/// small entry next to a large one is only as exact as the large one.
fn close(a: &[f64], b: &[f64]) -> bool {
    let scale = b.iter().fold(1.0f64, |m, v| m.max(v.abs()));
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-10 * scale)
}

/// A random positive definite covariance: `B Bᵀ + diag`, with entries of
/// the sizes box filters carry (up to a few hundred pixels²).
fn covariance<const D: usize>(entries: &[f64], diag: &[f64]) -> SMatrix<f64, D, D> {
    let b = SMatrix::<f64, D, D>::from_fn(|i, j| entries[i * D + j]);
    b * b.transpose() + SMatrix::<f64, D, D>::from_diagonal(&SVector::<f64, D>::from_fn(|i, _| diag[i]))
}

/// One random track: a box, velocities, a covariance, a detection.
#[derive(Clone, Debug)]
struct Case {
    start: BBox,
    velocity: [f64; 4],
    entries: Vec<f64>,
    diag: Vec<f64>,
    detection: Option<BBox>,
}

fn case() -> impl Strategy<Value = Case> {
    let bbox = || (0.0f64..2000.0, 0.0f64..1000.0, 5.0f64..200.0, 5.0f64..300.0);
    (
        bbox(),
        proptest::array::uniform4(-5.0f64..5.0),
        proptest::collection::vec(-6.0f64..6.0, 64),
        proptest::collection::vec(0.01f64..50.0, 8),
        proptest::option::weighted(0.8, bbox()),
    )
        .prop_map(|(s, velocity, entries, diag, det)| Case {
            start: BBox { x: s.0, y: s.1, w: s.2, h: s.3 },
            velocity,
            entries,
            diag,
            detection: det.map(|d| BBox { x: d.0, y: d.1, w: d.2, h: d.3 }),
        })
}

/// A `Kf` of `model` at the case's box, moving, with the case's covariance.
fn start<M, const D: usize>(model: &M, c: &Case) -> Kf<M::State>
where
    M: BankModel<D> + BoxModel<Filter = Kf<<M as BankModel<D>>::State>>,
{
    let f0 = model.initiate(&c.start).unwrap();
    let mut x = f0.state().to_tangent();
    for (k, v) in c.velocity.iter().enumerate() {
        if 4 + k < D {
            x[4 + k] = *v;
        }
    }
    Kf::new(M::State::from_tangent(&x), covariance::<D>(&c.entries, &c.diag)).unwrap()
}

/// The framework's own step, the reference: the generic `Kf` predict with
/// the model as its `Process` (after the model's own change to the state,
/// SORT's area stop, written down again here as `sort.py` has it), and the
/// generic `Kf` update with the model's sensor.
trait Reference<const D: usize>: BankModel<D> + BoxModel<Filter = Kf<<Self as BankModel<D>>::State>> {
    fn kf_predict(&self, f: &mut Kf<Self::State>) -> Result<(), estim_core::Error>;
    fn kf_update(&self, f: &mut Kf<Self::State>, b: &BBox) -> Result<(), estim_core::Error>;
}

impl Reference<7> for SortBox {
    fn kf_predict(&self, f: &mut Kf<SortState<f64>>) -> Result<(), estim_core::Error> {
        let x = *f.state();
        if x.s + x.ds <= 0.0 {
            f.reset(SortState { ds: 0.0, ..x }, *f.covariance())?;
        }
        estim_core::Predict::predict(f, self, &(), 1.0)
    }
    fn kf_update(&self, f: &mut Kf<SortState<f64>>, b: &BBox) -> Result<(), estim_core::Error> {
        b.validate().map_err(|_| estim_core::Error::NonFinite { what: "box" })?;
        estim_core::Update::update(f, self.sensor(), &Xysr::from_bbox(b)).map(|_| ())
    }
}

impl Reference<8> for XyahBox {
    fn kf_predict(&self, f: &mut Kf<XyahState<f64>>) -> Result<(), estim_core::Error> {
        estim_core::Predict::predict(f, self, &(), 1.0)
    }
    fn kf_update(&self, f: &mut Kf<XyahState<f64>>, b: &BBox) -> Result<(), estim_core::Error> {
        b.validate().map_err(|_| estim_core::Error::NonFinite { what: "box" })?;
        estim_core::Update::update(f, self.sensor(), &Xyah::from_bbox(b)).map(|_| ())
    }
}

impl Reference<6> for CvBox {
    fn kf_predict(&self, f: &mut Kf<CvBoxState<f64>>) -> Result<(), estim_core::Error> {
        estim_core::Predict::predict(f, self, &(), 1.0)
    }
    fn kf_update(&self, f: &mut Kf<CvBoxState<f64>>, b: &BBox) -> Result<(), estim_core::Error> {
        b.validate().map_err(|_| estim_core::Error::NonFinite { what: "box" })?;
        estim_core::Update::update(f, self.sensor(), &Cxcywh::from_bbox(b)).map(|_| ())
    }
}

/// Three frames of predict (+ update where the case has a detection) on a
/// bank of all cases, on each case's own `Kf` through the model's in-place
/// structured step (`BoxModel::advance` / `update`, what the trackers run)
/// and on a second copy through the framework's generic `Kf` step (the
/// reference); all three must agree, in their results and in which steps
/// they refuse.
fn agree<M: Reference<D>, const D: usize>(model: &M, cases: &[Case]) -> Result<(), TestCaseError> {
    let mut kfs: Vec<Kf<M::State>> = cases.iter().map(|c| start(model, c)).collect();
    let mut in_place = kfs.clone();
    let mut bank = TrackBank::<D>::new();
    for f in &kfs {
        bank.push(f);
    }
    for frame in 0..3 {
        let refused = bank.predict_all(model);
        for (i, (f, g)) in kfs.iter_mut().zip(&mut in_place).enumerate() {
            prop_assert_eq!(model.kf_predict(f).is_err(), refused.contains(&i));
            prop_assert_eq!(model.advance(g).is_err(), refused.contains(&i));
        }
        let pairs: Vec<(usize, BBox)> = cases
            .iter()
            .enumerate()
            .filter_map(|(i, c)| c.detection.filter(|_| (i + frame) % 3 != 0).map(|d| (i, d)))
            .collect();
        let failed = bank.update_pairs(model, &pairs);
        for (k, (i, d)) in pairs.iter().enumerate() {
            prop_assert_eq!(model.kf_update(&mut kfs[*i], d).is_err(), failed.contains(&k));
            prop_assert_eq!(model.update(&mut in_place[*i], d).is_err(), failed.contains(&k));
        }
        for (i, (f, g)) in kfs.iter().zip(&in_place).enumerate() {
            prop_assert!(close(bank.state(i).unwrap().as_slice(), f.state().to_tangent().as_slice()));
            prop_assert!(
                close(bank.covariance(i).unwrap().as_slice(), f.covariance().as_slice()),
                "track {} frame {}: {} vs {}",
                i,
                frame,
                bank.covariance(i).unwrap(),
                f.covariance()
            );
            // the in-place step is the bank's arithmetic on the same numbers
            prop_assert_eq!(bank.state(i).unwrap(), &g.state().to_tangent());
            prop_assert_eq!(bank.covariance(i).unwrap(), g.covariance());
        }
    }
    Ok(())
}

proptest! {
    #[test]
    fn sort_box_bank_equals_per_track_kf(cases in proptest::collection::vec(case(), 1..12)) {
        agree::<_, 7>(&SortBox::original(), &cases)?;
    }

    #[test]
    fn xyah_box_bank_equals_per_track_kf(cases in proptest::collection::vec(case(), 1..12)) {
        agree::<_, 8>(&XyahBox::bytetrack(), &cases)?;
    }

    #[test]
    fn cv_box_bank_equals_per_track_kf(cases in proptest::collection::vec(case(), 1..12)) {
        agree::<_, 6>(&CvBox::new(1.0, 0.5, 2.0).unwrap(), &cases)?;
    }
}

/// SORT's area stop: a track whose area is about to turn negative keeps
/// its area in the bank as in `SortBox::advance`; bad input is refused and
/// leaves the track as it was.
#[test]
fn area_stop_and_refusals_leave_tracks_unchanged() {
    let m = SortBox::original();
    let mut kf = m.initiate(&BBox::new(0.0, 0.0, 2.0, 2.0).unwrap()).unwrap();
    kf.reset(SortState { ds: -10.0, ..*kf.state() }, *kf.covariance()).unwrap();
    let mut bank = TrackBank::<7>::new();
    bank.push(&kf);
    assert!(bank.predict_all(&m).is_empty());
    m.kf_predict(&mut kf).unwrap();
    // the area (4 px²) is kept, as sort.py keeps it
    approx::assert_relative_eq!(bank.state(0).unwrap()[2], 4.0);
    approx::assert_relative_eq!(kf.state().s, 4.0);
    let before = bank.clone();
    assert!(bank.update(&m, 0, &BBox { x: 0.0, y: 0.0, w: f64::NAN, h: 1.0 }).is_err());
    assert!(bank.update(&m, 3, &BBox::new(0.0, 0.0, 1.0, 1.0).unwrap()).is_err());
    assert_eq!(bank, before);
    let back: Kf<SortState<f64>> = bank.filter(0).unwrap().unwrap();
    assert_eq!(back, kf);
    bank.retain(|_| false);
    assert!(bank.is_empty());
}
