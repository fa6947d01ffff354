//! ByteTrack's (and DeepSORT's) box model: centre, aspect ratio and height,
//! with noise proportional to the box height.

use super::{BoxModel, centre_block, mahalanobis_sq};
use crate::bbox::BBox;
use crate::error::TrackingError;
use estim_core::{
    Cov, Estimator, Jacobian, Kf, LinearMeasurement, LinearProcess, Measurement, Predict, Process, Real, Space, State,
    Update,
};
use nalgebra::{Matrix2, SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// The state `[x, y, a, h, vx, vy, va, vh]`: centre, aspect ratio `w / h`,
/// height and their rates.
#[derive(State, Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct XyahState<T> {
    /// Centre x, pixels.
    pub x: T,
    /// Centre y, pixels.
    pub y: T,
    /// Aspect ratio `w / h`.
    pub a: T,
    /// Height, pixels.
    pub h: T,
    /// Centre x rate.
    pub vx: T,
    /// Centre y rate.
    pub vy: T,
    /// Aspect ratio rate.
    pub va: T,
    /// Height rate.
    pub vh: T,
}

/// A detection as centre, aspect ratio and height.
#[derive(State, Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Xyah<T> {
    /// Centre x.
    pub x: T,
    /// Centre y.
    pub y: T,
    /// Aspect ratio `w / h`.
    pub a: T,
    /// Height.
    pub h: T,
}

impl Xyah<f64> {
    /// A box as centre, aspect ratio and height.
    pub fn from_bbox(b: &BBox) -> Self {
        let (x, y) = b.centre();
        Xyah { x, y, a: b.w / b.h, h: b.h }
    }
}

/// The model of ByteTrack's `kalman_filter.py` (inherited from DeepSORT,
/// Wojke et al., ICIP 2017): constant velocity on all four coordinates, with
/// standard deviations proportional to the current height `h`:
/// position `h / 20`, velocity `h / 160` (aspect ratio fixed at 1e-2 and
/// 1e-5); detections `h / 20` (aspect 1e-1); initial `2 h / 20` and
/// `10 h / 160`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct XyahBox {
    position: f64,
    velocity: f64,
    sensor: XyahSensor,
}

/// The detection sensor of [`XyahBox`]: noise scaled by the track's height.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct XyahSensor {
    position: f64,
}

impl XyahBox {
    /// ByteTrack's weights, 1/20 and 1/160.
    pub fn bytetrack() -> Self {
        Self { position: 1.0 / 20.0, velocity: 1.0 / 160.0, sensor: XyahSensor { position: 1.0 / 20.0 } }
    }

    /// Other weights (std per pixel of height).
    ///
    /// # Errors
    ///
    /// [`TrackingError::InvalidParameter`] unless both are positive and
    /// finite.
    pub fn new(position: f64, velocity: f64) -> Result<Self, TrackingError> {
        for (what, value) in [("position weight", position), ("velocity weight", velocity)] {
            if !(value > 0.0 && value.is_finite()) {
                return Err(TrackingError::InvalidParameter { what, value, expected: "positive and finite" });
            }
        }
        Ok(Self { position, velocity, sensor: XyahSensor { position } })
    }

    /// The detection sensor.
    pub fn sensor(&self) -> &XyahSensor {
        &self.sensor
    }
}

fn diag8(s: [f64; 8]) -> SMatrix<f64, 8, 8> {
    SMatrix::<f64, 8, 8>::from_diagonal(&SVector::<f64, 8>::from(s.map(|v| v * v)))
}

impl Process for XyahBox {
    type State = XyahState<f64>;
    type Input = ();
    fn predict<T: Real>(&self, x: &XyahState<T>, _u: &(), dt: f64) -> XyahState<T> {
        XyahState { x: x.x + x.vx * dt, y: x.y + x.vy * dt, a: x.a + x.va * dt, h: x.h + x.vh * dt, ..*x }
    }
    fn noise(&self, x: &XyahState<f64>, _u: &(), dt: f64) -> Cov<XyahState<f64>> {
        let (p, v) = (self.position * x.h, self.velocity * x.h);
        diag8([p, p, 1e-2, p, v, v, 1e-5, v]) * dt
    }
    fn jacobian(&self, _x: &XyahState<f64>, u: &(), dt: f64) -> Option<Jacobian<XyahState<f64>, XyahState<f64>>> {
        Some(self.transition(u, dt))
    }
}

impl LinearProcess for XyahBox {
    fn transition(&self, _u: &(), dt: f64) -> SMatrix<f64, 8, 8> {
        let mut f = SMatrix::<f64, 8, 8>::identity();
        for i in 0..4 {
            f[(i, i + 4)] = dt;
        }
        f
    }
    fn control(&self, _u: &(), _dt: f64) -> SVector<f64, 8> {
        SVector::<f64, 8>::zeros()
    }
    /// `F = I + dt` at the (position, velocity) pairs only.
    fn transition_pattern(&self) -> Option<&'static [(usize, usize)]> {
        Some(&[(0, 4), (1, 5), (2, 6), (3, 7)])
    }
}

impl Measurement<XyahState<f64>> for XyahSensor {
    type Output = Xyah<f64>;
    fn measure<T: Real>(&self, x: &XyahState<T>) -> Xyah<T> {
        Xyah { x: x.x, y: x.y, a: x.a, h: x.h }
    }
    fn noise(&self, x: &XyahState<f64>) -> Cov<Xyah<f64>> {
        let p = self.position * x.h;
        SMatrix::<f64, 4, 4>::from_diagonal(&SVector::<f64, 4>::from([p * p, p * p, 1e-2, p * p]))
    }
    fn jacobian(&self, _x: &XyahState<f64>) -> Option<SMatrix<f64, 4, 8>> {
        Some(self.observation())
    }
}

impl LinearMeasurement<XyahState<f64>> for XyahSensor {
    fn observation(&self) -> SMatrix<f64, 4, 8> {
        SMatrix::<f64, 4, 8>::identity()
    }
}

impl BoxModel for XyahBox {
    type Filter = Kf<XyahState<f64>>;

    fn initiate(&self, b: &BBox) -> Result<Self::Filter, TrackingError> {
        b.validate()?;
        let z = Xyah::from_bbox(b);
        let x = XyahState { x: z.x, y: z.y, a: z.a, h: z.h, vx: 0.0, vy: 0.0, va: 0.0, vh: 0.0 };
        let (p, v) = (2.0 * self.position * b.h, 10.0 * self.velocity * b.h);
        Ok(Kf::new(x, diag8([p, p, 1e-2, p, v, v, 1e-5, v]))?)
    }

    /// [`Predict::predict`] with this model on the track's [`Kf`] (whose
    /// products skip the zeros of `F = I + dt` pairs).
    fn advance(&self, f: &mut Self::Filter) -> Result<(), TrackingError> {
        Ok(Predict::predict(f, self, &(), 1.0)?)
    }

    /// [`Update::update`] with [`XyahBox::sensor`] (`H = [I₄ 0]`: the filter
    /// reads `P Hᵀ` and `S` instead of multiplying).
    fn update(&self, f: &mut Self::Filter, b: &BBox) -> Result<(), TrackingError> {
        b.validate()?;
        f.update(&self.sensor, &Xyah::from_bbox(b))?;
        Ok(())
    }

    fn bbox(&self, f: &Self::Filter) -> Option<BBox> {
        let x = f.state();
        BBox::from_centre(x.x, x.y, x.a * x.h, x.h).ok()
    }

    fn mahalanobis(&self, f: &Self::Filter, b: &BBox) -> Result<f64, TrackingError> {
        b.validate()?;
        let y = Xyah::from_bbox(b).ominus(&self.sensor.measure(f.state()));
        mahalanobis_sq(f.covariance(), &self.sensor.observation(), &self.sensor.noise(f.state()), &y)
    }

    fn centre_covariance(&self, f: &Self::Filter) -> Matrix2<f64> {
        centre_block(f.covariance(), &self.sensor.observation(), &self.sensor.noise(f.state()))
    }

    fn hold_size(&self, f: &mut Self::Filter) {
        let x = *f.state();
        // once held, the rate stays zero while the track coasts: nothing to
        // do then. The state was finite, so is the held one (`with_state`
        // keeps the covariance and checks only the state).
        if x.vh.abs() > 0.0
            && let Ok(b) = f.belief().with_state(XyahState { vh: 0.0, ..x })
        {
            f.restore(b);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// ByteTrack's `predict` noise at height 80: position std 80/20 = 4,
    /// velocity std 80/160 = 0.5, aspect 1e-2 and 1e-5.
    #[test]
    fn process_noise_scales_with_height() {
        let m = XyahBox::bytetrack();
        let x = XyahState { x: 0.0, y: 0.0, a: 0.5, h: 80.0, vx: 0.0, vy: 0.0, va: 0.0, vh: 0.0 };
        let q = Process::noise(&m, &x, &(), 1.0);
        assert_relative_eq!(q[(0, 0)], 16.0, epsilon = 1e-12);
        assert_relative_eq!(q[(2, 2)], 1e-4, epsilon = 1e-18);
        assert_relative_eq!(q[(5, 5)], 0.25, epsilon = 1e-12);
        assert_relative_eq!(q[(6, 6)], 1e-10, epsilon = 1e-22);
        let r = Measurement::noise(m.sensor(), &x);
        assert_relative_eq!(r[(3, 3)], 16.0, epsilon = 1e-12);
    }

    /// ByteTrack's `initiate` for a box of height 100: position std
    /// `2 * 100 / 20 = 10`, velocity std `10 * 100 / 160 = 6.25`.
    #[test]
    fn initial_covariance_scales_with_height() {
        let m = XyahBox::bytetrack();
        let f = m.initiate(&BBox::new(0.0, 0.0, 50.0, 100.0).unwrap()).unwrap();
        assert_relative_eq!(f.covariance()[(0, 0)], 100.0, epsilon = 1e-12);
        assert_relative_eq!(f.covariance()[(7, 7)], 6.25 * 6.25, epsilon = 1e-12);
        assert_relative_eq!(f.state().a, 0.5);
    }
}
