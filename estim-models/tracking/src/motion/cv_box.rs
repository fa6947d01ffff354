//! The plain constant-velocity box: centre moving at constant velocity,
//! width and height as random walks.

use super::{BoxModel, centre_block, mahalanobis_sq};
use crate::bbox::BBox;
use crate::error::TrackingError;
use estim_core::{
    Cov, Estimator, Jacobian, Kf, LinearMeasurement, LinearProcess, Measurement, Predict, Process, Real, Space, State,
    Update,
};
use nalgebra::{Matrix2, SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// The state `[cx, cy, w, h, vx, vy]`.
#[derive(State, Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CvBoxState<T> {
    /// Centre x, pixels.
    pub cx: T,
    /// Centre y, pixels.
    pub cy: T,
    /// Width, pixels.
    pub w: T,
    /// Height, pixels.
    pub h: T,
    /// Centre x velocity, pixels per frame.
    pub vx: T,
    /// Centre y velocity, pixels per frame.
    pub vy: T,
}

/// A detection as centre and size.
#[derive(State, Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Cxcywh<T> {
    /// Centre x.
    pub cx: T,
    /// Centre y.
    pub cy: T,
    /// Width.
    pub w: T,
    /// Height.
    pub h: T,
}

impl Cxcywh<f64> {
    /// A box as centre and size.
    pub fn from_bbox(b: &BBox) -> Self {
        let (cx, cy) = b.centre();
        Cxcywh { cx, cy, w: b.w, h: b.h }
    }
}

/// Constant velocity of the centre under white acceleration noise (std
/// `accel` px/frame², the discrete white-noise acceleration model of
/// Bar-Shalom et al. 2001, 6.3.2), random-walk width and height (std `size`
/// px per √frame), and detections with std `detection` px on each of
/// `cx, cy, w, h`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CvBox {
    accel: f64,
    size: f64,
    sensor: CvBoxSensor,
}

/// The detection sensor of [`CvBox`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CvBoxSensor {
    std: f64,
}

impl CvBox {
    /// The model with its three standard deviations.
    ///
    /// # Errors
    ///
    /// [`TrackingError::InvalidParameter`] unless each is positive and
    /// finite.
    pub fn new(accel: f64, size: f64, detection: f64) -> Result<Self, TrackingError> {
        for (what, value) in [("acceleration std", accel), ("size std", size), ("detection std", detection)] {
            if !(value > 0.0 && value.is_finite()) {
                return Err(TrackingError::InvalidParameter { what, value, expected: "positive and finite" });
            }
        }
        Ok(CvBox { accel, size, sensor: CvBoxSensor { std: detection } })
    }

    /// The detection sensor.
    pub fn sensor(&self) -> &CvBoxSensor {
        &self.sensor
    }
}

impl Process for CvBox {
    type State = CvBoxState<f64>;
    type Input = ();
    fn predict<T: Real>(&self, x: &CvBoxState<T>, _u: &(), dt: f64) -> CvBoxState<T> {
        CvBoxState { cx: x.cx + x.vx * dt, cy: x.cy + x.vy * dt, ..*x }
    }
    fn noise(&self, _x: &CvBoxState<f64>, _u: &(), dt: f64) -> Cov<CvBoxState<f64>> {
        let qa = self.accel * self.accel;
        let mut q = SMatrix::<f64, 6, 6>::zeros();
        for (p, v) in [(0, 4), (1, 5)] {
            q[(p, p)] = qa * dt.powi(4) / 4.0;
            q[(p, v)] = qa * dt.powi(3) / 2.0;
            q[(v, p)] = qa * dt.powi(3) / 2.0;
            q[(v, v)] = qa * dt * dt;
        }
        q[(2, 2)] = self.size * self.size * dt;
        q[(3, 3)] = self.size * self.size * dt;
        q
    }
    fn jacobian(&self, _x: &CvBoxState<f64>, u: &(), dt: f64) -> Option<Jacobian<CvBoxState<f64>, CvBoxState<f64>>> {
        Some(self.transition(u, dt))
    }
}

impl LinearProcess for CvBox {
    fn transition(&self, _u: &(), dt: f64) -> SMatrix<f64, 6, 6> {
        let mut f = SMatrix::<f64, 6, 6>::identity();
        f[(0, 4)] = dt;
        f[(1, 5)] = dt;
        f
    }
    fn control(&self, _u: &(), _dt: f64) -> SVector<f64, 6> {
        SVector::<f64, 6>::zeros()
    }
    /// `F = I + dt` at the (position, velocity) pairs only.
    fn transition_pattern(&self) -> Option<&'static [(usize, usize)]> {
        Some(&[(0, 4), (1, 5)])
    }
}

impl Measurement<CvBoxState<f64>> for CvBoxSensor {
    type Output = Cxcywh<f64>;
    fn measure<T: Real>(&self, x: &CvBoxState<T>) -> Cxcywh<T> {
        Cxcywh { cx: x.cx, cy: x.cy, w: x.w, h: x.h }
    }
    fn noise(&self, _x: &CvBoxState<f64>) -> Cov<Cxcywh<f64>> {
        SMatrix::<f64, 4, 4>::identity() * (self.std * self.std)
    }
    fn jacobian(&self, _x: &CvBoxState<f64>) -> Option<SMatrix<f64, 4, 6>> {
        Some(self.observation())
    }
}

impl LinearMeasurement<CvBoxState<f64>> for CvBoxSensor {
    fn observation(&self) -> SMatrix<f64, 4, 6> {
        SMatrix::<f64, 4, 6>::identity()
    }
}

impl BoxModel for CvBox {
    type Filter = Kf<CvBoxState<f64>>;

    fn initiate(&self, b: &BBox) -> Result<Self::Filter, TrackingError> {
        b.validate()?;
        let z = Cxcywh::from_bbox(b);
        let x = CvBoxState { cx: z.cx, cy: z.cy, w: z.w, h: z.h, vx: 0.0, vy: 0.0 };
        // position as uncertain as a detection; speed unknown up to about a
        // box height per frame
        let d = self.sensor.std * self.sensor.std;
        let v = (b.h * b.h).max(d);
        let p0 = SMatrix::<f64, 6, 6>::from_diagonal(&SVector::<f64, 6>::from([d, d, d, d, v, v]));
        Ok(Kf::new(x, p0)?)
    }

    /// [`Predict::predict`] with this model on the track's [`Kf`] (whose
    /// products skip the zeros of `F = I + dt` pairs).
    fn advance(&self, f: &mut Self::Filter) -> Result<(), TrackingError> {
        Ok(Predict::predict(f, self, &(), 1.0)?)
    }

    /// [`Update::update`] with [`CvBox::sensor`] (`H = [I₄ 0]`: the filter
    /// reads `P Hᵀ` and `S` instead of multiplying).
    fn update(&self, f: &mut Self::Filter, b: &BBox) -> Result<(), TrackingError> {
        b.validate()?;
        f.update(&self.sensor, &Cxcywh::from_bbox(b))?;
        Ok(())
    }

    fn bbox(&self, f: &Self::Filter) -> Option<BBox> {
        let x = f.state();
        BBox::from_centre(x.cx, x.cy, x.w, x.h).ok()
    }

    fn mahalanobis(&self, f: &Self::Filter, b: &BBox) -> Result<f64, TrackingError> {
        b.validate()?;
        let y = Cxcywh::from_bbox(b).ominus(&self.sensor.measure(f.state()));
        mahalanobis_sq(f.covariance(), &self.sensor.observation(), &self.sensor.noise(f.state()), &y)
    }

    fn centre_covariance(&self, f: &Self::Filter) -> Matrix2<f64> {
        centre_block(f.covariance(), &self.sensor.observation(), &self.sensor.noise(f.state()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// The discrete white-noise acceleration model (Bar-Shalom et al. 2001,
    /// eq. 6.3.2-4): per axis `Q = σ² [[dt⁴/4, dt³/2], [dt³/2, dt²]]`; at
    /// dt = 2, σ = 3: 36, 36, 36 on (p, p), (p, v), (v, v).
    #[test]
    fn process_noise_is_the_textbook_matrix() {
        let m = CvBox::new(3.0, 0.5, 1.0).unwrap();
        let x = CvBoxState { cx: 0.0, cy: 0.0, w: 1.0, h: 1.0, vx: 0.0, vy: 0.0 };
        let q = Process::noise(&m, &x, &(), 2.0);
        assert_relative_eq!(q[(0, 0)], 9.0 * 16.0 / 4.0);
        assert_relative_eq!(q[(0, 4)], 9.0 * 8.0 / 2.0);
        assert_relative_eq!(q[(4, 4)], 9.0 * 4.0);
        assert_relative_eq!(q[(2, 2)], 0.25 * 2.0);
        assert!(CvBox::new(0.0, 1.0, 1.0).is_err());
    }
}
