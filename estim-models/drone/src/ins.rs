//! The INS as a flight controller runs it: IMU samples in, delayed sensor
//! readings fused at their own time, rejections counted per sensor, and a
//! continuous output at IMU rate.

use crate::imu::{Imu, Strapdown};
use crate::sensors::{Airspeed, Baro, FakePosition, GpsPosition, GpsVelocity, MagHeading, Magnetometer, ZeroVelocity};
use crate::state::NavState;
use estim_core::history::{Fuse, Fused, History};
use estim_core::{Angle, Error, Estimator, Predict, Process, Space, Update};
use nalgebra::{SVector, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// A reading of one aiding sensor with the model that explains it: the
/// measurement type a [`History`] of the INS keeps.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Fix {
    /// GPS position, NED m.
    GpsPosition(GpsPosition, Vector3<f64>),
    /// GPS velocity, NED m/s.
    GpsVelocity(GpsVelocity, Vector3<f64>),
    /// Baro height, m up.
    Baro(Baro, f64),
    /// Magnetometer, body gauss.
    Mag(Magnetometer, Vector3<f64>),
    /// Magnetic heading, rad.
    Heading(MagHeading, f64),
    /// True airspeed, m/s.
    Airspeed(Airspeed, f64),
    /// The vehicle is still.
    ZeroVelocity(ZeroVelocity),
    /// Fake horizontal position for flight without aiding, NE m.
    FakePosition(FakePosition, Vector2<f64>),
}

impl Fix {
    /// Which sensor it is.
    pub fn sensor(&self) -> Sensor {
        match self {
            Fix::GpsPosition(..) => Sensor::GpsPosition,
            Fix::GpsVelocity(..) => Sensor::GpsVelocity,
            Fix::Baro(..) => Sensor::Baro,
            Fix::Mag(..) => Sensor::Mag,
            Fix::Heading(..) => Sensor::Heading,
            Fix::Airspeed(..) => Sensor::Airspeed,
            Fix::ZeroVelocity(..) => Sensor::ZeroVelocity,
            Fix::FakePosition(..) => Sensor::FakePosition,
        }
    }
}

/// The aiding sensors, to index counts by.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Sensor {
    /// GPS position.
    GpsPosition,
    /// GPS velocity.
    GpsVelocity,
    /// Barometer.
    Baro,
    /// Magnetometer.
    Mag,
    /// Magnetic heading.
    Heading,
    /// Airspeed.
    Airspeed,
    /// Zero-velocity update.
    ZeroVelocity,
    /// Fake position.
    FakePosition,
}

impl Sensor {
    /// Every sensor, in count order.
    pub const ALL: [Sensor; 8] = [
        Sensor::GpsPosition,
        Sensor::GpsVelocity,
        Sensor::Baro,
        Sensor::Mag,
        Sensor::Heading,
        Sensor::Airspeed,
        Sensor::ZeroVelocity,
        Sensor::FakePosition,
    ];

    fn index(self) -> usize {
        self as usize
    }
}

impl<F> Fuse<F> for Fix
where
    F: Estimator<State = NavState<f64>>
        + Update<GpsPosition>
        + Update<GpsVelocity>
        + Update<Baro>
        + Update<Magnetometer>
        + Update<MagHeading>
        + Update<Airspeed>
        + Update<ZeroVelocity>
        + Update<FakePosition>,
{
    fn fuse(&self, f: &mut F) -> Result<Fused, Error> {
        Ok(match self {
            Fix::GpsPosition(m, z) => f.update(m, z)?.fused(),
            Fix::GpsVelocity(m, z) => f.update(m, z)?.fused(),
            Fix::Baro(m, z) => f.update(m, z)?.fused(),
            Fix::Mag(m, z) => f.update(m, z)?.fused(),
            Fix::Heading(m, z) => f.update(m, &Angle(*z))?.fused(),
            Fix::Airspeed(m, z) => f.update(m, z)?.fused(),
            Fix::ZeroVelocity(m) => f.update(m, &Vector3::zeros())?.fused(),
            Fix::FakePosition(m, z) => f.update(m, z)?.fused(),
        })
    }
}

/// A back-end the INS can run: it predicts with [`Strapdown`] and fuses
/// every aiding sensor. Implemented for every filter that can (`Eskf`,
/// `Ekf`, `Ukf` and `Bounded` around them all qualify).
pub trait NavFilter:
    Predict<Strapdown, State = NavState<f64>>
    + Update<GpsPosition>
    + Update<GpsVelocity>
    + Update<Baro>
    + Update<Magnetometer>
    + Update<MagHeading>
    + Update<Airspeed>
    + Update<ZeroVelocity>
    + Update<FakePosition>
{
}

impl<F> NavFilter for F where
    F: Predict<Strapdown, State = NavState<f64>>
        + Update<GpsPosition>
        + Update<GpsVelocity>
        + Update<Baro>
        + Update<Magnetometer>
        + Update<MagHeading>
        + Update<Airspeed>
        + Update<ZeroVelocity>
        + Update<FakePosition>
{
}

/// Fused and rejected counts per sensor, and the largest test ratio seen.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Counts {
    /// Measurements fused, by [`Sensor`] order.
    pub fused: [usize; 8],
    /// Measurements the gate rejected.
    pub rejected: [usize; 8],
}

impl Counts {
    /// Fused count of `s`.
    pub fn fused(&self, s: Sensor) -> usize {
        self.fused[s.index()]
    }

    /// Rejected count of `s`.
    pub fn rejected(&self, s: Sensor) -> usize {
        self.rejected[s.index()]
    }
}

/// The output predictor: the navigation solution at IMU rate without jumps.
///
/// A delayed fix corrects the filter's past, and the replay moves its
/// present estimate by the whole correction at once. The output instead
/// integrates the IMU itself (with the filter's biases) and is pulled
/// towards the filter's estimate by `dt / τ` of the difference each sample,
/// a first-order complementary filter: the correction arrives smoothly over
/// about `τ`, as in PX4 EKF2's output predictor (its time constants are
/// 0.25 s for velocity and position).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Output {
    /// The output state (attitude, velocity, position are its own; the
    /// other fields follow the filter's).
    pub state: NavState<f64>,
    /// The time constant, s.
    pub tau: f64,
}

impl Output {
    fn step(&mut self, process: &Strapdown, filter: &NavState<f64>, imu: &Imu, dt: f64) {
        let own = NavState {
            attitude: self.state.attitude,
            velocity: self.state.velocity,
            position: self.state.position,
            ..*filter
        };
        let mut next = process.predict::<f64>(&own, imu, dt);
        next.normalize();
        let gain = (dt / self.tau.max(dt)).min(1.0);
        let e: SVector<f64, 23> = filter.ominus(&next);
        let mut pull = SVector::<f64, 23>::zeros();
        pull.fixed_rows_mut::<9>(0).copy_from(&(e.fixed_rows::<9>(0) * gain));
        // the slow states are the filter's
        pull.fixed_rows_mut::<14>(9).copy_from(&e.fixed_rows::<14>(9));
        self.state = next.oplus(&pull);
        self.state.normalize();
    }
}

/// An INS: a filter with a history for delayed fixes, the strapdown
/// process, per-sensor counts and the output predictor.
///
/// ```
/// use estim_core::Eskf;
/// use estim_drone::{Ins, NavState, Strapdown, Imu, Baro};
/// use nalgebra::{SMatrix, UnitQuaternion, Vector3};
///
/// let x0 = NavState::at_rest(UnitQuaternion::identity(), Vector3::new(0.2, 0.0, 0.4));
/// let p0 = SMatrix::<f64, 23, 23>::identity() * 0.01;
/// let mut ins = Ins::new(Eskf::new(x0, p0).unwrap(), Strapdown::px4(), 0.0, 0.5).unwrap();
/// let still = Imu::from_rates(Vector3::zeros(), Vector3::new(0.0, 0.0, -9.80665), 0.004);
/// for _ in 0..50 {
///     ins.imu(&still, 0.004).unwrap();
/// }
/// let report = ins.baro(&Baro::px4(), 0.19, 0.0).unwrap();
/// assert!(report.accepted);
/// assert!(ins.output().position.norm() < 0.01);
/// ```
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(bound(serialize = "F: Serialize", deserialize = "F: Deserialize<'de>"))]
pub struct Ins<F: Estimator<State = NavState<f64>>> {
    history: History<F, Strapdown, Fix>,
    counts: Counts,
    output: Output,
    #[serde(default)]
    delays: Delays,
}

/// How long after the instant it describes each sensor's reading arrives,
/// s: [`Ins::arrived`] fuses a reading at `now - delay`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Delays {
    /// GPS position and velocity.
    pub gps: f64,
    /// Barometer.
    pub baro: f64,
    /// Magnetometer and magnetic heading.
    pub mag: f64,
    /// Airspeed.
    pub airspeed: f64,
    /// Zero-velocity and fake-position updates (usually 0).
    pub other: f64,
}

impl Default for Delays {
    /// PX4 EKF2's defaults: `EKF2_GPS_DELAY` 110 ms, `EKF2_BARO_DELAY` and
    /// `EKF2_MAG_DELAY` 0, `EKF2_ASP_DELAY` 100 ms.
    fn default() -> Self {
        Self { gps: 0.11, baro: 0.0, mag: 0.0, airspeed: 0.1, other: 0.0 }
    }
}

impl Delays {
    /// The delay of `sensor`'s readings.
    pub fn of(&self, sensor: Sensor) -> f64 {
        match sensor {
            Sensor::GpsPosition | Sensor::GpsVelocity => self.gps,
            Sensor::Baro => self.baro,
            Sensor::Mag | Sensor::Heading => self.mag,
            Sensor::Airspeed => self.airspeed,
            Sensor::ZeroVelocity | Sensor::FakePosition => self.other,
        }
    }
}

impl<F> Ins<F>
where
    F: NavFilter,
{
    /// An INS around `filter` (estimate valid at time `now`), predicting
    /// with `process` and keeping `window` seconds of history (at least the
    /// largest sensor delay).
    ///
    /// # Errors
    ///
    /// As [`History::new`].
    pub fn new(filter: F, process: Strapdown, now: f64, window: f64) -> Result<Self, Error> {
        let output = Output { state: *filter.state(), tau: 0.25 };
        Ok(Self {
            history: History::new(filter, process, now, window)?,
            counts: Counts::default(),
            output,
            delays: Delays::default(),
        })
    }

    /// The sensors' delays ([`Ins::arrived`] uses them).
    pub fn delays(&self) -> &Delays {
        &self.delays
    }

    /// Sets the sensors' delays.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidParameter`] for a negative or non-finite delay, or one
    /// not shorter than the history window (it could never be fused; the
    /// window must exceed the longest delay by at least one IMU interval).
    pub fn set_delays(&mut self, delays: Delays) -> Result<(), Error> {
        for (what, d) in [
            ("GPS delay", delays.gps),
            ("baro delay", delays.baro),
            ("magnetometer delay", delays.mag),
            ("airspeed delay", delays.airspeed),
            ("other delay", delays.other),
        ] {
            if !(d.is_finite() && d >= 0.0 && d < self.history.window()) {
                return Err(Error::InvalidParameter {
                    what,
                    value: d,
                    expected: "finite, >= 0 and shorter than the history window",
                });
            }
        }
        self.delays = delays;
        Ok(())
    }

    /// Fuses `fix`, arriving now: at the time it was valid, `now` minus its
    /// sensor's delay.
    ///
    /// # Errors
    ///
    /// As [`Ins::fuse`].
    pub fn arrived(&mut self, fix: Fix) -> Result<Fused, Error> {
        let t = self.now() - self.delays.of(fix.sensor());
        self.fuse(t, fix)
    }

    /// The filter (at the present).
    pub fn filter(&self) -> &F {
        self.history.filter()
    }

    /// The history.
    pub fn history(&self) -> &History<F, Strapdown, Fix> {
        &self.history
    }

    /// The continuous output at IMU rate.
    pub fn output(&self) -> &NavState<f64> {
        &self.output.state
    }

    /// Sets the output predictor's time constant (s).
    pub fn set_output_tau(&mut self, tau: f64) {
        self.output.tau = tau;
    }

    /// Counts of fused and rejected measurements per sensor.
    pub fn counts(&self) -> &Counts {
        &self.counts
    }

    /// The present time.
    pub fn now(&self) -> f64 {
        self.history.now()
    }

    /// Predicts with one IMU sample of interval `dt`.
    ///
    /// # Errors
    ///
    /// As [`Predict::predict`]; nothing changes on error.
    pub fn imu(&mut self, imu: &Imu, dt: f64) -> Result<(), Error> {
        self.history.predict(imu, dt)?;
        let filter = *self.history.filter().state();
        let process = *self.history.process();
        self.output.step(&process, &filter, imu, dt);
        Ok(())
    }

    /// Fuses `fix`, valid at time `t`.
    ///
    /// # Errors
    ///
    /// As [`History::update`]; nothing changes on error.
    pub fn fuse(&mut self, t: f64, fix: Fix) -> Result<Fused, Error> {
        let sensor = fix.sensor();
        let report = self.history.update(t, fix)?;
        self.count(sensor, &report);
        Ok(report)
    }

    fn count(&mut self, sensor: Sensor, report: &Fused) {
        if report.accepted {
            self.counts.fused[sensor.index()] += 1;
        } else {
            self.counts.rejected[sensor.index()] += 1;
        }
    }

    /// Fuses a GPS fix (position and velocity) valid at `t`.
    ///
    /// # Errors
    ///
    /// As [`Ins::fuse`]; on error neither is fused. (Position then
    /// velocity, as two [`Ins::fuse`] calls would, but in one replay of the
    /// history: [`History::update_all`].)
    pub fn gps(
        &mut self,
        position: &GpsPosition,
        velocity: &GpsVelocity,
        t: f64,
        pos: Vector3<f64>,
        vel: Vector3<f64>,
    ) -> Result<(Fused, Fused), Error> {
        let [p, v] =
            self.history.update_all(t, [Fix::GpsPosition(*position, pos), Fix::GpsVelocity(*velocity, vel)])?;
        self.count(Sensor::GpsPosition, &p);
        self.count(Sensor::GpsVelocity, &v);
        Ok((p, v))
    }

    /// Fuses a baro height valid at `t`.
    ///
    /// # Errors
    ///
    /// As [`Ins::fuse`].
    pub fn baro(&mut self, baro: &Baro, t: f64, height: f64) -> Result<Fused, Error> {
        self.fuse(t, Fix::Baro(*baro, height))
    }

    /// Fuses a magnetometer reading valid at `t`.
    ///
    /// # Errors
    ///
    /// As [`Ins::fuse`].
    pub fn mag(&mut self, mag: &Magnetometer, t: f64, field: Vector3<f64>) -> Result<Fused, Error> {
        self.fuse(t, Fix::Mag(*mag, field))
    }
}
