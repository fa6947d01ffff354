//! Variance limits per state group for long flights.
//!
//! Over an hour, states that nothing observes for a while (the wind on a
//! multicopter, the field's vertical component in a hover) keep gaining
//! variance, and states that are observed very well can shrink to where
//! rounding makes `P` indefinite. PX4 EKF2 clamps each group's variance
//! after every step (its `fixCovarianceErrors`). Here the limits are a pair
//! of tangent vectors for `estim_core::Bounded`, which keeps `P` positive
//! definite while it applies them (a diagonal raise for the floors, a
//! congruence scaling for the ceilings).

use crate::state::{NavState, NavStateTangent};
use estim_core::Space;
use nalgebra::{SVector, Vector2, Vector3};

/// Floors and ceilings on the standard deviations of each state group, in
/// the state's units; [`Limits::variances`] gives them as `Bounded` wants.
#[derive(Clone, Debug)]
pub struct Limits {
    /// The smallest standard deviations kept.
    pub floor: NavStateTangent,
    /// The largest.
    pub ceiling: NavStateTangent,
}

impl Limits {
    /// Limits in the spirit of PX4 EKF2's:
    /// - floors far below any steady state the filter reaches, but far
    ///   above rounding: 1e-6 rad, 1e-4 m/s and m, 1e-6 rad/s of gyro bias,
    ///   1e-5 m/s² of accelerometer bias, 1e-6 gauss, 1e-3 m/s of wind;
    /// - ceilings where the quantity stops meaning what the model says: an
    ///   attitude uncertainty of 1 rad (PX4 caps its quaternion variances at
    ///   1), 1 km/s and 1000 km, a gyro bias of 0.1 rad/s (6 °/s) and an
    ///   accelerometer bias of 1 m/s², a field error of 1 gauss (twice the
    ///   earth's field) and 50 m/s of wind.
    pub fn px4() -> Self {
        let v3 = |s: f64| Vector3::new(s, s, s);
        Self {
            floor: NavStateTangent {
                attitude: v3(1e-6),
                velocity: v3(1e-4),
                position: v3(1e-4),
                gyro_bias: v3(1e-6),
                accel_bias: v3(1e-5),
                mag_earth: v3(1e-6),
                mag_bias: v3(1e-6),
                wind: Vector2::new(1e-3, 1e-3),
            },
            ceiling: NavStateTangent {
                attitude: v3(1.0),
                velocity: v3(1e3),
                position: v3(1e6),
                gyro_bias: v3(0.1),
                accel_bias: v3(1.0),
                mag_earth: v3(1.0),
                mag_bias: v3(1.0),
                wind: Vector2::new(50.0, 50.0),
            },
        }
    }

    /// The limits as variances (floor, ceiling), per tangent index.
    pub fn variances(&self) -> (SVector<f64, 23>, SVector<f64, 23>) {
        let sq = |v: SVector<f64, 23>| v.component_mul(&v);
        (sq(NavState::<f64>::unname(&self.floor)), sq(NavState::<f64>::unname(&self.ceiling)))
    }
}
