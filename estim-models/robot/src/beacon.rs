//! Beacons at known positions, seen by range and bearing or by range alone.

use crate::unicycle::Pose;
use estim_core::{Cov, Error, Gate, Measurement, Real, State, check_covariance, wrap_angle};
use nalgebra::{Matrix1, Matrix1x3, Matrix2, Matrix2x3, Vector2};
use serde::{Deserialize, Serialize};

/// A range (metres) and a bearing (radians, relative to the heading,
/// wrapped). 2 DOF.
#[derive(State, Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RangeBearing<T> {
    /// Distance to the beacon, metres.
    pub range: T,
    /// Direction of the beacon from the robot's heading, radians.
    #[angle]
    pub bearing: T,
}

/// A beacon at a known position seen by range and bearing:
/// `h(x) = [‖b - p‖, wrap(atan2(b_y - y, b_x - x) - θ)]`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Beacon {
    at: Vector2<f64>,
    r: Matrix2<f64>,
    gate: Gate,
}

impl Beacon {
    /// A beacon at `at` with measurement noise covariance `r` on
    /// (range, bearing).
    ///
    /// # Errors
    ///
    /// [`Error::NonFinite`] for a non-finite position; `r` must be a
    /// covariance ([`check_covariance`]).
    pub fn new(at: Vector2<f64>, r: Matrix2<f64>) -> Result<Self, Error> {
        check_position(&at)?;
        check_covariance("beacon noise R", &r, true)?;
        Ok(Self { at, r, gate: Gate::Off })
    }

    /// The same beacon behind a gate.
    pub fn with_gate(mut self, gate: Gate) -> Self {
        self.gate = gate;
        self
    }

    /// Where the beacon is.
    pub fn position(&self) -> Vector2<f64> {
        self.at
    }
}

impl Measurement<Pose<f64>> for Beacon {
    type Output = RangeBearing<f64>;

    fn measure<T: Real>(&self, x: &Pose<T>) -> RangeBearing<T> {
        let dx = -x.x + self.at.x;
        let dy = -x.y + self.at.y;
        RangeBearing { range: (dx * dx + dy * dy).sqrt(), bearing: wrap_angle(dy.atan2(dx) - x.heading) }
    }

    fn noise(&self, _x: &Pose<f64>) -> Cov<RangeBearing<f64>> {
        self.r
    }

    fn jacobian(&self, x: &Pose<f64>) -> Option<Matrix2x3<f64>> {
        let (dx, dy) = (self.at.x - x.x, self.at.y - x.y);
        let q = dx * dx + dy * dy;
        let r = q.sqrt();
        Some(Matrix2x3::new(-dx / r, -dy / r, 0.0, dy / q, -dx / q, -1.0))
    }

    fn gate(&self) -> Gate {
        self.gate
    }
}

/// A beacon seen by range only: `h(x) = ‖b - p‖` (radio ranging, UWB).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RangeBeacon {
    at: Vector2<f64>,
    std: f64,
    gate: Gate,
}

impl RangeBeacon {
    /// A beacon at `at` ranged with noise standard deviation `std` (metres).
    ///
    /// # Errors
    ///
    /// [`Error::NonFinite`] for a non-finite position,
    /// [`Error::InvalidParameter`] for a negative or non-finite std.
    pub fn new(at: Vector2<f64>, std: f64) -> Result<Self, Error> {
        check_position(&at)?;
        if !(std >= 0.0 && std.is_finite()) {
            return Err(Error::InvalidParameter { what: "range std", value: std, expected: "finite and not negative" });
        }
        Ok(Self { at, std, gate: Gate::Off })
    }

    /// The same beacon behind a gate.
    pub fn with_gate(mut self, gate: Gate) -> Self {
        self.gate = gate;
        self
    }

    /// Where the beacon is.
    pub fn position(&self) -> Vector2<f64> {
        self.at
    }
}

impl Measurement<Pose<f64>> for RangeBeacon {
    type Output = f64;

    fn measure<T: Real>(&self, x: &Pose<T>) -> T {
        let dx = -x.x + self.at.x;
        let dy = -x.y + self.at.y;
        (dx * dx + dy * dy).sqrt()
    }

    fn noise(&self, _x: &Pose<f64>) -> Matrix1<f64> {
        Matrix1::new(self.std * self.std)
    }

    fn jacobian(&self, x: &Pose<f64>) -> Option<Matrix1x3<f64>> {
        let (dx, dy) = (self.at.x - x.x, self.at.y - x.y);
        let r = (dx * dx + dy * dy).sqrt();
        Some(Matrix1x3::new(-dx / r, -dy / r, 0.0))
    }

    fn gate(&self) -> Gate {
        self.gate
    }
}

fn check_position(at: &Vector2<f64>) -> Result<(), Error> {
    if at.iter().all(|v| v.is_finite()) { Ok(()) } else { Err(Error::NonFinite { what: "beacon position" }) }
}
