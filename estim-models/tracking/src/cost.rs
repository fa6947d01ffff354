//! Association costs between a track and a detection. Lower is better;
//! `+inf` forbids the pair (a gate).
//!
//! Each cost is a small value type implementing [`Cost`], so a tracker takes
//! its cost as a parameter and a DeepSORT-style association is one
//! expression: `Gated { cost: Cosine, gate: Mahalanobis::chi_square_95() }`.

use crate::assignment::CostMatrix;
use crate::bbox::BBox;
use crate::error::TrackingError;
use crate::motion::{BoxModel, CHI2_95_4DOF};
use crate::track::{Detection, Track};

/// A pairing cost between a track (with its predicted box) and a detection.
///
/// # Example
///
/// ```
/// use estim_tracking::cost::{Cost, Iou};
/// use estim_tracking::track::{Detection, Track};
/// use estim_tracking::{BBox, BoxModel, SortBox};
///
/// let model = SortBox::original();
/// let b = BBox::new(0.0, 0.0, 10.0, 10.0).unwrap();
/// let det = Detection::new(b, 0.9);
/// let track = Track::new(1, model.initiate(&b).unwrap(), &det, 1);
/// let shifted = Detection::new(BBox::new(5.0, 0.0, 10.0, 10.0).unwrap(), 0.9);
/// assert!((Iou.cost(&model, &track, &shifted) - (1.0 - 50.0 / 150.0)).abs() < 1e-12);
/// ```
pub trait Cost<M: BoxModel> {
    /// The cost of pairing `track` with `det`; `+inf` forbids it.
    fn cost(&self, model: &M, track: &Track<M::Filter>, det: &Detection) -> f64;

    /// Whether the cost can only be below its threshold for boxes that
    /// overlap (IoU-like costs): trackers then look only at overlapping
    /// pairs, which keeps big scenes near linear.
    fn overlap_only(&self) -> bool {
        false
    }

    /// The dense matrix of tracks by detections.
    ///
    /// # Errors
    ///
    /// [`TrackingError::InvalidCost`] when the cost returned NaN.
    fn matrix(
        &self,
        model: &M,
        tracks: &[&Track<M::Filter>],
        dets: &[&Detection],
    ) -> Result<CostMatrix, TrackingError> {
        CostMatrix::from_fn(tracks.len(), dets.len(), |i, j| self.cost(model, tracks[i], dets[j]))
    }
}

fn predicted_or_inf<F>(track: &Track<F>, f: impl Fn(&BBox) -> f64) -> f64 {
    track.predicted.as_ref().map_or(f64::INFINITY, f)
}

/// `1 - IoU` of the predicted box and the detection, in [0, 1].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Iou;

impl<M: BoxModel> Cost<M> for Iou {
    fn cost(&self, _model: &M, track: &Track<M::Filter>, det: &Detection) -> f64 {
        predicted_or_inf(track, |p| 1.0 - p.iou(&det.bbox))
    }
    fn overlap_only(&self) -> bool {
        true
    }
}

/// `(1 - GIoU) / 2`, in [0, 1]: like [`Iou`] but still graded for boxes
/// that do not overlap (Rezatofighi et al., CVPR 2019).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Giou;

impl<M: BoxModel> Cost<M> for Giou {
    fn cost(&self, _model: &M, track: &Track<M::Filter>, det: &Detection) -> f64 {
        predicted_or_inf(track, |p| (1.0 - p.giou(&det.bbox)) / 2.0)
    }
}

/// The distance between box centres in pixels, forbidden beyond `max`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CentreDistance {
    /// The largest distance allowed, pixels.
    pub max: f64,
}

impl<M: BoxModel> Cost<M> for CentreDistance {
    fn cost(&self, _model: &M, track: &Track<M::Filter>, det: &Detection) -> f64 {
        predicted_or_inf(track, |p| {
            let d = p.centre_distance(&det.bbox);
            if d <= self.max { d } else { f64::INFINITY }
        })
    }
}

/// The squared Mahalanobis distance `yᵀ S⁻¹ y` under the track's own
/// innovation covariance `S = H P Hᵀ + R`, forbidden beyond `gate`: it
/// widens as a coasting track's `P` grows.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mahalanobis {
    /// The largest squared distance allowed.
    pub gate: f64,
}

impl Mahalanobis {
    /// The chi-square gate at 95 % for a 4-dimensional box measurement
    /// (9.4877, DeepSORT's `chi2inv95[4]`).
    pub fn chi_square_95() -> Self {
        Mahalanobis { gate: CHI2_95_4DOF }
    }

    /// A chi-square gate at `probability` for the 4-dimensional box
    /// measurement, from estim-core's quantile.
    ///
    /// # Errors
    ///
    /// [`TrackingError::Filter`] unless `0 < probability < 1`.
    pub fn chi_square(probability: f64) -> Result<Self, TrackingError> {
        match estim_core::Gate::chi_square(probability, 4)? {
            estim_core::Gate::ChiSquare { threshold, .. } => Ok(Mahalanobis { gate: threshold }),
            _ => Err(TrackingError::InvalidParameter { what: "gate", value: probability, expected: "chi-square" }),
        }
    }
}

impl<M: BoxModel> Cost<M> for Mahalanobis {
    fn cost(&self, model: &M, track: &Track<M::Filter>, det: &Detection) -> f64 {
        match model.mahalanobis(&track.filter, &det.bbox) {
            Ok(d2) if d2 <= self.gate => d2,
            _ => f64::INFINITY,
        }
    }
}

/// `1 - cos θ` between the track's running embedding and the detection's,
/// in [0, 2]; forbidden when either has none or their lengths differ.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Cosine;

/// `1 - a·b / (|a| |b|)`, or `None` when the lengths differ or a vector is
/// zero or not finite.
pub fn cosine_distance(a: &[f32], b: &[f32]) -> Option<f64> {
    if a.len() != b.len() || a.is_empty() {
        return None;
    }
    let (mut ab, mut aa, mut bb) = (0.0f64, 0.0f64, 0.0f64);
    for (x, y) in a.iter().zip(b) {
        let (x, y) = (f64::from(*x), f64::from(*y));
        ab += x * y;
        aa += x * x;
        bb += y * y;
    }
    let d = 1.0 - ab / (aa.sqrt() * bb.sqrt());
    d.is_finite().then_some(d.clamp(0.0, 2.0))
}

impl<M: BoxModel> Cost<M> for Cosine {
    fn cost(&self, _model: &M, track: &Track<M::Filter>, det: &Detection) -> f64 {
        match (&track.embedding, &det.embedding) {
            (Some(a), Some(b)) => cosine_distance(a, b).unwrap_or(f64::INFINITY),
            _ => f64::INFINITY,
        }
    }
}

/// Cost `cost`, allowed only where `gate` is finite (DeepSORT: appearance
/// cost inside the Mahalanobis gate).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gated<C, G> {
    /// The cost that ranks the pairs.
    pub cost: C,
    /// The cost whose `+inf` forbids a pair.
    pub gate: G,
}

impl<M: BoxModel, C: Cost<M>, G: Cost<M>> Cost<M> for Gated<C, G> {
    fn cost(&self, model: &M, track: &Track<M::Filter>, det: &Detection) -> f64 {
        if self.gate.cost(model, track, det).is_finite() { self.cost.cost(model, track, det) } else { f64::INFINITY }
    }
    fn overlap_only(&self) -> bool {
        self.gate.overlap_only()
    }
}

/// ByteTrack's `fuse_score`: `1 - (1 - cost) · score`, so a confident
/// detection of the same overlap costs less.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScoreFused<C>(pub C);

impl<M: BoxModel, C: Cost<M>> Cost<M> for ScoreFused<C> {
    fn cost(&self, model: &M, track: &Track<M::Filter>, det: &Detection) -> f64 {
        1.0 - (1.0 - self.0.cost(model, track, det)) * det.score
    }
    fn overlap_only(&self) -> bool {
        self.0.overlap_only()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::SortBox;
    use approx::assert_relative_eq;

    #[test]
    fn cosine_of_known_angles() {
        // orthogonal: 1; opposite: 2; 60 degrees: 1 - 1/2
        assert_relative_eq!(cosine_distance(&[1.0, 0.0], &[0.0, 3.0]).unwrap(), 1.0, epsilon = 1e-12);
        assert_relative_eq!(cosine_distance(&[1.0, 0.0], &[-2.0, 0.0]).unwrap(), 2.0, epsilon = 1e-12);
        let c = cosine_distance(&[1.0, 0.0], &[0.5, 0.75f32.sqrt()]).unwrap();
        assert_relative_eq!(c, 0.5, epsilon = 1e-6);
        assert!(cosine_distance(&[1.0], &[1.0, 2.0]).is_none());
        assert!(cosine_distance(&[0.0, 0.0], &[1.0, 2.0]).is_none());
    }

    /// The 95 % quantile of chi-square with 4 dof is 9.4877 (tables, e.g.
    /// NIST/SEMATECH e-Handbook 1.3.6.7.4); estim-core's quantile agrees.
    #[test]
    fn mahalanobis_gate_is_the_chi_square_quantile() {
        assert_relative_eq!(Mahalanobis::chi_square(0.95).unwrap().gate, 9.4877, epsilon = 1e-4);
        let m = SortBox::original();
        let b = BBox::new(0.0, 0.0, 10.0, 10.0).unwrap();
        let det = Detection::new(b, 1.0);
        let track = Track::new(1, m.initiate(&b).unwrap(), &det, 1);
        let far = Detection::new(BBox::new(500.0, 0.0, 10.0, 10.0).unwrap(), 1.0);
        assert!(Mahalanobis::chi_square_95().cost(&m, &track, &far).is_infinite());
        assert_relative_eq!(Mahalanobis::chi_square_95().cost(&m, &track, &det), 0.0);
        let g = Gated { cost: Cosine, gate: Mahalanobis::chi_square_95() };
        assert!(g.cost(&m, &track, &det).is_infinite()); // no embeddings
    }
}
