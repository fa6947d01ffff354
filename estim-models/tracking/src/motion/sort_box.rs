//! SORT's box model: centre, area and aspect ratio with constant velocity on
//! centre and area (Bewley et al., "Simple Online and Realtime Tracking",
//! ICIP 2016, section 3.2; the matrices are those of the authors' `sort.py`).

use super::{BoxModel, centre_block, mahalanobis_sq};
use crate::bbox::BBox;
use crate::error::TrackingError;
use estim_core::{
    Cov, Estimator, Jacobian, Kf, LinearMeasurement, LinearProcess, Measurement, Predict, Process, Real, Space, State,
    Update, check_covariance,
};
use nalgebra::{Matrix2, SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// SORT's state: centre `(u, v)`, area `s`, aspect ratio `r = w / h`, and
/// the rates of the first three (the aspect ratio is taken as constant).
#[derive(State, Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SortState<T> {
    /// Centre x, pixels.
    pub u: T,
    /// Centre y, pixels.
    pub v: T,
    /// Area, pixels².
    pub s: T,
    /// Aspect ratio `w / h`.
    pub r: T,
    /// Centre x rate, pixels per frame.
    pub du: T,
    /// Centre y rate, pixels per frame.
    pub dv: T,
    /// Area rate, pixels² per frame.
    pub ds: T,
}

/// SORT's measurement: a detection as centre, area and aspect ratio.
#[derive(State, Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Xysr<T> {
    /// Centre x.
    pub x: T,
    /// Centre y.
    pub y: T,
    /// Area.
    pub s: T,
    /// Aspect ratio `w / h`.
    pub r: T,
}

impl Xysr<f64> {
    /// A box as SORT measures it.
    pub fn from_bbox(b: &BBox) -> Self {
        let (x, y) = b.centre();
        Xysr { x, y, s: b.w * b.h, r: b.w / b.h }
    }
}

/// SORT's motion model: constant velocity of centre and area, one step per
/// frame, with `sort.py`'s process noise `Q = diag(1, 1, 1, 1, 0.01, 0.01,
/// 1e-4)` per frame, initial covariance `P0 = diag(10, 10, 10, 10, 1e4, 1e4,
/// 1e4)` and detection noise `R = diag(1, 1, 10, 10)`.
///
/// The process is [`Process`] + [`LinearProcess`] on [`SortState`]; its
/// sensor [`SortSensor`] is [`Measurement`] + [`LinearMeasurement`]; both run
/// on [`Kf`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SortBox {
    q: SMatrix<f64, 7, 7>,
    p0: SMatrix<f64, 7, 7>,
    sensor: SortSensor,
}

/// The detection sensor of [`SortBox`]: `z = [u, v, s, r]` with noise `R`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SortSensor {
    r: SMatrix<f64, 4, 4>,
}

impl SortSensor {
    /// The sensor with noise covariance `r`.
    ///
    /// # Errors
    ///
    /// [`TrackingError::Filter`] unless `r` is a covariance.
    pub fn new(r: SMatrix<f64, 4, 4>) -> Result<Self, TrackingError> {
        check_covariance("SORT detection noise R", &r, true)?;
        Ok(Self { r })
    }
}

impl SortBox {
    /// The matrices of the original `sort.py` (Bewley, 2016).
    pub fn original() -> Self {
        let q = SMatrix::<f64, 7, 7>::from_diagonal(&SVector::<f64, 7>::from([1.0, 1.0, 1.0, 1.0, 0.01, 0.01, 1e-4]));
        let p0 = SMatrix::<f64, 7, 7>::from_diagonal(&SVector::<f64, 7>::from([10.0, 10.0, 10.0, 10.0, 1e4, 1e4, 1e4]));
        let r = SMatrix::<f64, 4, 4>::from_diagonal(&SVector::<f64, 4>::from([1.0, 1.0, 10.0, 10.0]));
        SortBox { q, p0, sensor: SortSensor { r } }
    }

    /// A model with other noise matrices.
    ///
    /// # Errors
    ///
    /// [`TrackingError::Filter`] unless `q` and `r` are covariances and `p0`
    /// is positive definite.
    pub fn new(q: SMatrix<f64, 7, 7>, p0: SMatrix<f64, 7, 7>, r: SMatrix<f64, 4, 4>) -> Result<Self, TrackingError> {
        check_covariance("SORT process noise Q", &q, true)?;
        check_covariance("SORT initial covariance P0", &p0, false)?;
        Ok(SortBox { q, p0, sensor: SortSensor::new(r)? })
    }

    /// The detection sensor.
    pub fn sensor(&self) -> &SortSensor {
        &self.sensor
    }
}

impl Process for SortBox {
    type State = SortState<f64>;
    type Input = ();
    fn predict<T: Real>(&self, x: &SortState<T>, _u: &(), dt: f64) -> SortState<T> {
        SortState { u: x.u + x.du * dt, v: x.v + x.dv * dt, s: x.s + x.ds * dt, ..*x }
    }
    fn noise(&self, _x: &SortState<f64>, _u: &(), dt: f64) -> Cov<SortState<f64>> {
        // per frame; dt is in frames (1 in SORT)
        self.q * dt
    }
    fn jacobian(&self, _x: &SortState<f64>, u: &(), dt: f64) -> Option<Jacobian<SortState<f64>, SortState<f64>>> {
        Some(self.transition(u, dt))
    }
}

impl LinearProcess for SortBox {
    fn transition(&self, _u: &(), dt: f64) -> SMatrix<f64, 7, 7> {
        let mut f = SMatrix::<f64, 7, 7>::identity();
        f[(0, 4)] = dt;
        f[(1, 5)] = dt;
        f[(2, 6)] = dt;
        f
    }
    fn control(&self, _u: &(), _dt: f64) -> SVector<f64, 7> {
        SVector::<f64, 7>::zeros()
    }
    /// `F = I + dt` at the (position, velocity) pairs only.
    fn transition_pattern(&self) -> Option<&'static [(usize, usize)]> {
        Some(&[(0, 4), (1, 5), (2, 6)])
    }
}

impl Measurement<SortState<f64>> for SortSensor {
    type Output = Xysr<f64>;
    fn measure<T: Real>(&self, x: &SortState<T>) -> Xysr<T> {
        Xysr { x: x.u, y: x.v, s: x.s, r: x.r }
    }
    fn noise(&self, _x: &SortState<f64>) -> Cov<Xysr<f64>> {
        self.r
    }
    fn jacobian(&self, _x: &SortState<f64>) -> Option<SMatrix<f64, 4, 7>> {
        Some(self.observation())
    }
}

impl LinearMeasurement<SortState<f64>> for SortSensor {
    fn observation(&self) -> SMatrix<f64, 4, 7> {
        SMatrix::<f64, 4, 7>::identity()
    }
}

impl BoxModel for SortBox {
    type Filter = Kf<SortState<f64>>;

    fn initiate(&self, b: &BBox) -> Result<Self::Filter, TrackingError> {
        b.validate()?;
        let z = Xysr::from_bbox(b);
        let x = SortState { u: z.x, v: z.y, s: z.s, r: z.r, du: 0.0, dv: 0.0, ds: 0.0 };
        Ok(Kf::new(x, self.p0)?)
    }

    /// [`Predict::predict`] with this model on the track's [`Kf`] (whose
    /// products skip the zeros of `F = I + dt` pairs), after `sort.py`'s
    /// area stop: an area about to turn negative stops shrinking (the rate
    /// is zeroed first, the covariance kept). Unchanged on error.
    fn advance(&self, f: &mut Self::Filter) -> Result<(), TrackingError> {
        let x = *f.state();
        if x.s + x.ds <= 0.0 {
            let before = f.belief().clone();
            f.restore(before.with_state(SortState { ds: 0.0, ..x })?);
            return Predict::predict(f, self, &(), 1.0).map_err(|e| {
                f.restore(before);
                e.into()
            });
        }
        Ok(Predict::predict(f, self, &(), 1.0)?)
    }

    /// [`Update::update`] with [`SortBox::sensor`] (`H = [I₄ 0]`: the
    /// filter reads `P Hᵀ` and `S` instead of multiplying).
    fn update(&self, f: &mut Self::Filter, b: &BBox) -> Result<(), TrackingError> {
        b.validate()?;
        f.update(&self.sensor, &Xysr::from_bbox(b))?;
        Ok(())
    }

    fn bbox(&self, f: &Self::Filter) -> Option<BBox> {
        let x = f.state();
        let w = (x.s * x.r).sqrt();
        let h = x.s / w;
        BBox::from_centre(x.u, x.v, w, h).ok()
    }

    fn mahalanobis(&self, f: &Self::Filter, b: &BBox) -> Result<f64, TrackingError> {
        b.validate()?;
        let y = Xysr::from_bbox(b).ominus(&self.sensor.measure(f.state()));
        mahalanobis_sq(f.covariance(), &self.sensor.observation(), &self.sensor.r, &y)
    }

    fn centre_covariance(&self, f: &Self::Filter) -> Matrix2<f64> {
        centre_block(f.covariance(), &self.sensor.observation(), &self.sensor.r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// One predict + update by hand, from the matrices in `sort.py`: with
    /// `P0 = diag(10, .., 1e4, ..)` a predict gives `P_uu = 10 + 1e4 + 1 =
    /// 10011`, and a detection 10 px right of the prior moves `u` by
    /// `10 * 10011 / (10011 + 1)`.
    #[test]
    fn one_step_matches_the_closed_form() {
        let m = SortBox::original();
        let b = BBox::new(0.0, 0.0, 20.0, 40.0).unwrap();
        let mut f = m.initiate(&b).unwrap();
        m.advance(&mut f).unwrap();
        assert_relative_eq!(f.covariance()[(0, 0)], 10011.0, epsilon = 1e-9);
        m.update(&mut f, &BBox::new(10.0, 0.0, 20.0, 40.0).unwrap()).unwrap();
        assert_relative_eq!(f.state().u, 10.0 + 10.0 * 10011.0 / 10012.0, epsilon = 1e-9);
    }

    #[test]
    fn shrinking_area_stops_at_zero_rate_and_bad_boxes_are_errors() {
        let m = SortBox::original();
        let mut f = m.initiate(&BBox::new(0.0, 0.0, 2.0, 2.0).unwrap()).unwrap();
        let x = SortState { ds: -10.0, ..*f.state() };
        f.reset(x, *f.covariance()).unwrap();
        m.advance(&mut f).unwrap();
        assert_relative_eq!(f.state().s, 4.0);
        assert!(m.update(&mut f, &BBox { x: 0.0, y: 0.0, w: f64::NAN, h: 1.0 }).is_err());
        assert!(m.initiate(&BBox { x: 0.0, y: 0.0, w: -1.0, h: 1.0 }).is_err());
    }
}
