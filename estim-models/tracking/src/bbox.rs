//! Axis-aligned boxes in image coordinates and their overlaps.

use crate::error::TrackingError;
use serde::{Deserialize, Serialize};

/// An axis-aligned box as MOTChallenge writes it: top-left corner `(x, y)`,
/// width `w` and height `h`, in pixels.
///
/// Built through [`BBox::new`] it is finite with positive width and height;
/// the overlap functions stay defined (zero overlap, no NaN) for degenerate
/// boxes too, because tracks predicted far enough can shrink to nothing.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BBox {
    /// Left edge.
    pub x: f64,
    /// Top edge.
    pub y: f64,
    /// Width.
    pub w: f64,
    /// Height.
    pub h: f64,
}

impl BBox {
    /// A box from its top-left corner and size.
    ///
    /// # Errors
    ///
    /// [`TrackingError::InvalidBox`] for a non-finite value, a width or
    /// height that is not positive, or a box so large its area overflows.
    pub fn new(x: f64, y: f64, w: f64, h: f64) -> Result<Self, TrackingError> {
        let b = BBox { x, y, w, h };
        b.validate()?;
        Ok(b)
    }

    /// A box from its centre and size.
    ///
    /// # Errors
    ///
    /// As [`BBox::new`].
    pub fn from_centre(cx: f64, cy: f64, w: f64, h: f64) -> Result<Self, TrackingError> {
        Self::new(cx - w / 2.0, cy - h / 2.0, w, h)
    }

    /// Checks that the box is finite with a positive size.
    ///
    /// # Errors
    ///
    /// As [`BBox::new`].
    pub fn validate(&self) -> Result<(), TrackingError> {
        if ![self.x, self.y, self.w, self.h].iter().all(|v| v.is_finite()) {
            return Err(TrackingError::InvalidBox { reason: "a coordinate is not finite" });
        }
        // written so that NaN could not pass either
        if !(self.w > 0.0 && self.h > 0.0) {
            return Err(TrackingError::InvalidBox { reason: "width and height must be positive" });
        }
        if !((self.w * self.h).is_finite() && self.right().is_finite() && self.bottom().is_finite()) {
            return Err(TrackingError::InvalidBox { reason: "the box is too large: its area or edges overflow" });
        }
        Ok(())
    }

    /// The centre `(cx, cy)`.
    pub fn centre(&self) -> (f64, f64) {
        (self.x + self.w / 2.0, self.y + self.h / 2.0)
    }

    /// The right edge.
    pub fn right(&self) -> f64 {
        self.x + self.w
    }

    /// The bottom edge.
    pub fn bottom(&self) -> f64 {
        self.y + self.h
    }

    /// The area (0 for a degenerate box).
    pub fn area(&self) -> f64 {
        self.w.max(0.0) * self.h.max(0.0)
    }

    /// The area of the intersection with `other`.
    pub fn intersection(&self, other: &BBox) -> f64 {
        let w = (self.right().min(other.right()) - self.x.max(other.x)).max(0.0);
        let h = (self.bottom().min(other.bottom()) - self.y.max(other.y)).max(0.0);
        w * h
    }

    /// Intersection over union, in [0, 1]; 0 when the union is empty or a
    /// value is not finite.
    ///
    /// ```
    /// use estim_tracking::BBox;
    /// let a = BBox::new(0.0, 0.0, 2.0, 2.0).unwrap();
    /// let b = BBox::new(1.0, 0.0, 2.0, 2.0).unwrap();
    /// assert!((a.iou(&b) - 2.0 / 6.0).abs() < 1e-12);
    /// ```
    pub fn iou(&self, other: &BBox) -> f64 {
        let inter = self.intersection(other);
        let union = self.area() + other.area() - inter;
        let iou = inter / union;
        if iou.is_finite() { iou.clamp(0.0, 1.0) } else { 0.0 }
    }

    /// Generalised IoU (Rezatofighi et al., CVPR 2019, Algorithm 1):
    /// `IoU - |C \ (A ∪ B)| / |C|` with `C` the smallest enclosing box, in
    /// [-1, 1]; unlike IoU it still ranks boxes that do not overlap.
    pub fn giou(&self, other: &BBox) -> f64 {
        let inter = self.intersection(other);
        let union = self.area() + other.area() - inter;
        let cw = self.right().max(other.right()) - self.x.min(other.x);
        let ch = self.bottom().max(other.bottom()) - self.y.min(other.y);
        let hull = cw.max(0.0) * ch.max(0.0);
        let g = inter / union - (hull - union) / hull;
        if g.is_finite() { g.clamp(-1.0, 1.0) } else { -1.0 }
    }

    /// The distance between the centres.
    pub fn centre_distance(&self, other: &BBox) -> f64 {
        let (ax, ay) = self.centre();
        let (bx, by) = other.centre();
        (ax - bx).hypot(ay - by)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn overlaps_of_hand_drawn_boxes() {
        // unit squares shifted by half: inter 0.5, union 1.5 -> 1/3;
        // hull 1.5 x 1 = union, so GIoU = IoU
        let a = BBox::new(0.0, 0.0, 1.0, 1.0).unwrap();
        let b = BBox::new(0.5, 0.0, 1.0, 1.0).unwrap();
        assert_relative_eq!(a.iou(&b), 1.0 / 3.0, epsilon = 1e-12);
        assert_relative_eq!(a.giou(&b), 1.0 / 3.0, epsilon = 1e-12);
        // disjoint diagonal squares: IoU 0, hull 2 x 2 = 4, union 2 -> -0.5
        let c = BBox::new(1.0, 1.0, 1.0, 1.0).unwrap();
        assert_relative_eq!(a.iou(&c), 0.0);
        assert_relative_eq!(a.giou(&c), -0.5, epsilon = 1e-12);
        assert_relative_eq!(a.centre_distance(&c), 2f64.sqrt(), epsilon = 1e-12);
    }

    #[test]
    fn bad_boxes_are_errors_and_degenerate_overlaps_are_zero() {
        assert!(BBox::new(f64::NAN, 0.0, 1.0, 1.0).is_err());
        assert!(BBox::new(0.0, 0.0, -1.0, 1.0).is_err());
        assert!(BBox::new(0.0, 0.0, 1.0, 0.0).is_err());
        let z = BBox { x: 0.0, y: 0.0, w: 0.0, h: 0.0 };
        assert_relative_eq!(z.iou(&z), 0.0);
        assert_relative_eq!(z.giou(&z), -1.0);
    }
}
