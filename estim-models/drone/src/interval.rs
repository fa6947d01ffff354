//! RTS smoother steps that span many IMU samples.
//!
//! `estim_core::Rts` records one [`Step`] per prediction: two beliefs and a
//! cross-covariance, three 23×23 matrices (12.7 kB) for the INS. At IMU
//! rate that is 1.3 MB per second of run. Between two updates, though,
//! the predictions compose: the error-state transition over the interval is
//! the product `Φ = F_n ⋯ F_1` of the samples' transitions, and the step
//! from the belief after one update to the prediction before the next has
//! cross-covariance `P Φᵀ`, exactly what one step per sample would give the
//! smoother at the interval's ends (nothing is observed in between). An
//! [`Interval`] keeps `Φ` while the filter predicts and hands back that one
//! step.

use crate::imu::{Imu, Strapdown};
use crate::state::NavState;
use estim_core::smoother::Step;
use estim_core::{Belief, Error, Eskf, Estimator, Predict, Rts, Smoothed};
use nalgebra::SMatrix;

/// The predictions since the last update, composed: record them with
/// [`Interval::predict`], then push [`Interval::step`] into an
/// `estim_core::Rts` before the next update and [`Interval::restart`] after
/// it.
///
/// ```
/// use estim_core::{Eskf, Estimator, Rts, Update};
/// use estim_drone::{Baro, Imu, Interval, NavState, Strapdown};
/// use nalgebra::{SMatrix, UnitQuaternion, Vector3};
///
/// let x0 = NavState::at_rest(UnitQuaternion::identity(), Vector3::new(0.2, 0.0, 0.4));
/// let mut filter = Eskf::new(x0, SMatrix::<f64, 23, 23>::identity() * 0.01).unwrap();
/// let still = Imu::from_rates(Vector3::zeros(), Vector3::new(0.0, 0.0, -9.80665), 0.01);
/// let (process, baro) = (Strapdown::px4(), Baro::px4());
/// let mut rts = Rts::new();
/// let mut interval = Interval::new(&filter);
/// for _ in 0..3 {
///     for _ in 0..100 {
///         interval.predict(&mut filter, &process, &still, 0.01).unwrap();
///     }
///     rts.push(interval.step(&filter));
///     filter.update(&baro, &0.0).unwrap();
///     interval.restart(&filter);
/// }
/// assert_eq!(rts.len(), 3); // one step per second, not per sample
/// let smoothed = rts.smooth(filter.belief()).unwrap();
/// assert_eq!(smoothed.after_steps().len(), 3);
/// ```
#[derive(Clone, Debug)]
pub struct Interval {
    from: Belief<NavState<f64>>,
    phi: SMatrix<f64, 23, 23>,
    samples: usize,
}

impl Interval {
    /// An empty interval starting at `filter`'s belief.
    pub fn new(filter: &Eskf<NavState<f64>>) -> Self {
        Self { from: filter.belief().clone(), phi: SMatrix::identity(), samples: 0 }
    }

    /// Predicts `filter` with one sample and composes its transition.
    ///
    /// # Errors
    ///
    /// As [`Predict::predict`]; on error neither the filter nor the
    /// interval changes.
    pub fn predict(
        &mut self,
        filter: &mut Eskf<NavState<f64>>,
        process: &Strapdown,
        imu: &Imu,
        dt: f64,
    ) -> Result<(), Error> {
        let f = process.transition(filter.state(), imu, dt);
        filter.predict(process, imu, dt)?;
        self.phi = f * self.phi;
        self.samples += 1;
        Ok(())
    }

    /// The step from the interval's start to `filter`'s present belief
    /// (before the update that ends the interval).
    pub fn step(&self, filter: &Eskf<NavState<f64>>) -> Step<NavState<f64>> {
        Step::linearized(self.from.clone(), &self.phi, filter.belief().clone())
    }

    /// Starts a new interval at `filter`'s belief (after an update).
    pub fn restart(&mut self, filter: &Eskf<NavState<f64>>) {
        *self = Self::new(filter);
    }

    /// The composed transition `Φ` so far.
    pub fn transition(&self) -> &SMatrix<f64, 23, 23> {
        &self.phi
    }

    /// How many samples were composed.
    pub fn samples(&self) -> usize {
        self.samples
    }
}

/// `rts.smooth(last)` for the INS state: the same call, compiled in this
/// crate. Generic code is compiled where it is instantiated, so a debug
/// build of a caller would run the 23-state smoother unoptimised, orders
/// of magnitude slower; through this function it runs at this crate's
/// optimisation level.
///
/// # Errors
///
/// As `Rts::smooth`.
pub fn smooth(rts: &Rts<NavState<f64>>, last: &Belief<NavState<f64>>) -> Result<Smoothed<NavState<f64>>, Error> {
    rts.smooth(last)
}
