//! The INS as a flight controller runs it: IMU samples in, delayed sensor
//! readings fused at their own time, rejections counted per sensor, and a
//! continuous output at IMU rate.

use crate::downsample::{DownSampler, Next};
use crate::imu::{Imu, Strapdown};
use crate::sensors::{Airspeed, Baro, FakePosition, GpsPosition, GpsVelocity, MagHeading, Magnetometer, ZeroVelocity};
use crate::state::NavState;
use estim_core::history::{Fuse, Fused, History, Horizon};
use estim_core::{Angle, Error, Estimator, Predict, Process, Space, Update};
use nalgebra::{SVector, Vector2, Vector3};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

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
    fn check(&self) -> Result<(), Error> {
        let finite = match self {
            Fix::GpsPosition(_, z) | Fix::GpsVelocity(_, z) | Fix::Mag(_, z) => z.iter().all(|v| v.is_finite()),
            Fix::Baro(_, z) | Fix::Heading(_, z) | Fix::Airspeed(_, z) => z.is_finite(),
            Fix::ZeroVelocity(_) => true,
            Fix::FakePosition(_, z) => z.iter().all(|v| v.is_finite()),
        };
        if finite { Ok(()) } else { Err(Error::NonFinite { what: "measurement z" }) }
    }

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
/// every aiding sensor, and clones (a failed call puts the whole filter
/// back). Implemented for every filter that can (`Eskf`, `Ekf`, `UdEkf`,
/// `Ukf` and `Bounded` around them all qualify).
pub trait NavFilter:
    Predict<Strapdown, State = NavState<f64>>
    + Clone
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
        + Clone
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

/// Fused, rejected and failed counts per sensor.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Counts {
    /// Measurements fused, by [`Sensor`] order.
    pub fused: [usize; 8],
    /// Measurements the gate rejected.
    pub rejected: [usize; 8],
    /// Measurements whose fusion failed when the horizon reached them
    /// ([`Horizon`] only: through a [`History`] the error is returned).
    #[serde(default)]
    pub failed: [usize; 8],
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

    /// Failed count of `s`.
    pub fn failed(&self, s: Sensor) -> usize {
        self.failed[s.index()]
    }

    fn count(&mut self, sensor: Sensor, outcome: &Result<Fused, Error>) {
        let i = sensor.index();
        match outcome {
            Ok(r) if r.accepted => self.fused[i] += 1,
            Ok(_) => self.rejected[i] += 1,
            Err(_) => self.failed[i] += 1,
        }
    }
}

/// The output predictor: the navigation solution at IMU rate, at the
/// present, without jumps.
///
/// The output integrates the IMU itself (with the filter's biases), and
/// each sample is pulled towards the filter's estimate by `dt / τ` of the
/// difference, a first-order complementary filter: a correction arrives
/// smoothly over about `τ`, as in PX4 EKF2's output predictor (its time
/// constants are 0.25 s for velocity and position). The difference is
/// taken at the filter's time: through a [`History`] that is the present;
/// through a [`Horizon`] it is `lag` ago, against the output the predictor
/// gave then (kept, with the corrections applied since), and the
/// correction is applied at the present, which is how the output brings a
/// delayed filter forward without predicting it again.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Output {
    /// The output state (attitude, velocity, position are its own; the
    /// other fields are the filter's).
    pub state: NavState<f64>,
    /// The time constant, s.
    pub tau: f64,
    /// The outputs since the filter's time, oldest first (with a horizon).
    #[serde(default)]
    past: VecDeque<Past>,
    /// Every correction applied so far, summed (attitude, velocity,
    /// position): what a kept output has had since it was kept is the
    /// difference of two sums.
    #[serde(default)]
    applied: SVector<f64, 9>,
}

/// An output the predictor gave, and the corrections applied by then.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
struct Past {
    time: f64,
    state: NavState<f64>,
    applied: SVector<f64, 9>,
}

impl Output {
    fn new(state: NavState<f64>) -> Self {
        Self { state, tau: 0.25, past: VecDeque::new(), applied: SVector::zeros() }
    }

    /// One IMU sample ending at `now`, with the filter's estimate `filter`
    /// valid at `filter_time`.
    fn step(&mut self, process: &Strapdown, filter: &NavState<f64>, filter_time: f64, imu: &Imu, now: f64, dt: f64) {
        let own = NavState {
            attitude: self.state.attitude,
            velocity: self.state.velocity,
            position: self.state.position,
            ..*filter
        };
        let mut next = process.predict::<f64>(&own, imu, dt);
        next.normalize();
        let e: SVector<f64, 23> = if filter_time >= now - SAME_TIME {
            self.past.clear();
            filter.ominus(&next)
        } else if self.past.front().is_some_and(|p| p.time > filter_time + SAME_TIME) {
            // the kept outputs do not reach back to the filter's time (a
            // snapshot without them): no correction until they do
            self.past.push_back(Past { time: now, state: next, applied: self.applied });
            SVector::zeros()
        } else {
            if self.past.is_empty() {
                // the output at the start of this sample, so that the filter's
                // time is found among the kept ones from the first sample on
                self.past.push_back(Past { time: now - dt, state: self.state, applied: self.applied });
            }
            self.past.push_back(Past { time: now, state: next, applied: self.applied });
            while self.past.len() > 1 && self.past[1].time <= filter_time + SAME_TIME {
                self.past.pop_front();
            }
            let then = &self.past[0];
            let mut since = SVector::<f64, 23>::zeros();
            since.fixed_rows_mut::<9>(0).copy_from(&(self.applied - then.applied));
            filter.ominus(&then.state.oplus(&since))
        };
        let gain = (dt / self.tau.max(dt)).min(1.0);
        let pull: SVector<f64, 9> = e.fixed_rows::<9>(0) * gain;
        self.applied += pull;
        let mut full = SVector::<f64, 23>::zeros();
        full.fixed_rows_mut::<9>(0).copy_from(&pull);
        let moved = next.oplus(&full);
        // the slow states are the filter's
        self.state =
            NavState { attitude: moved.attitude, velocity: moved.velocity, position: moved.position, ..*filter };
        self.state.normalize();
    }
}

use estim_core::history::{SAME_TIME, same_time};

/// How an [`Ins`] deals with late readings, one of two:
///
/// - [`History`] (the default): a reading is fused at its own time and the
///   filter replayed to the present; any delay within the window, in any
///   order; the filter is at the present and each fusion's [`Fused`]
///   report is returned at once. Cost: a replay of `delay / dt` IMU
///   predictions per late reading.
/// - [`Horizon`]: PX4 EKF2's design, the filter running `lag` seconds
///   behind, each reading fused when the filter reaches its time and each
///   IMU sample predicted once; the output predictor brings the estimate to
///   the present ([`Ins::output`]). A reading only queues (`()` is its
///   receipt); its outcome is counted in [`Ins::counts`] when fused, and
///   kept in [`Ins::last`]. Readings later than `lag` are refused.
///
/// Implemented by those two only.
pub trait Fusion<F>: sealed::Sealed + Clone {
    /// What taking a reading gives back at once.
    type Receipt: Copy;

    /// The filter.
    fn filter(&self) -> &F;

    /// The process model.
    fn process(&self) -> &Strapdown;

    /// The present.
    fn now(&self) -> f64;

    /// The time of the filter's estimate.
    fn filter_time(&self) -> f64;

    /// Whether a reading `delay` seconds late can be taken.
    fn takes_delay(&self, delay: f64) -> bool;

    /// One IMU sample; outcomes of fusions it brings go to `fused`.
    ///
    /// # Errors
    ///
    /// As [`Predict::predict`]; nothing changes on error.
    fn advance(&mut self, imu: &Imu, dt: f64, fused: &mut dyn FnMut(&Fix, Result<Fused, Error>)) -> Result<(), Error>;

    /// Readings valid at `t`, in order.
    ///
    /// # Errors
    ///
    /// [`Error::OutOfWindow`] for a time it cannot take, or as the fusion;
    /// nothing changes on error.
    fn take<const N: usize>(&mut self, t: f64, fixes: [Fix; N]) -> Result<[Self::Receipt; N], Error>;

    /// The report in a receipt, if it has one.
    fn report(receipt: &Self::Receipt) -> Option<&Fused>;

    /// The earliest time a reading can be taken at.
    fn earliest(&self) -> f64;
}

mod sealed {
    pub trait Sealed {}
    impl<F: estim_core::Estimator, Z> Sealed for estim_core::history::History<F, crate::Strapdown, Z> {}
    impl<F, Z> Sealed for estim_core::history::Horizon<F, crate::Strapdown, Z> {}
}

impl<F: NavFilter> Fusion<F> for History<F, Strapdown, Fix> {
    type Receipt = Fused;
    fn filter(&self) -> &F {
        History::filter(self)
    }
    fn process(&self) -> &Strapdown {
        History::process(self)
    }
    fn now(&self) -> f64 {
        History::now(self)
    }
    fn filter_time(&self) -> f64 {
        History::now(self)
    }
    fn takes_delay(&self, delay: f64) -> bool {
        // strictly: at exactly the window a reading lands on the oldest
        // epoch kept, which the next sample may drop
        delay < self.window()
    }
    fn advance(&mut self, imu: &Imu, dt: f64, _: &mut dyn FnMut(&Fix, Result<Fused, Error>)) -> Result<(), Error> {
        self.predict(imu, dt)
    }
    fn take<const N: usize>(&mut self, t: f64, fixes: [Fix; N]) -> Result<[Fused; N], Error> {
        self.update_all(t, fixes)
    }
    fn report(receipt: &Fused) -> Option<&Fused> {
        Some(receipt)
    }
    fn earliest(&self) -> f64 {
        History::now(self) - self.window()
    }
}

impl<F: NavFilter> Fusion<F> for Horizon<F, Strapdown, Fix> {
    type Receipt = ();
    fn filter(&self) -> &F {
        Horizon::filter(self)
    }
    fn process(&self) -> &Strapdown {
        Horizon::process(self)
    }
    fn now(&self) -> f64 {
        Horizon::now(self)
    }
    fn filter_time(&self) -> f64 {
        self.horizon()
    }
    fn takes_delay(&self, delay: f64) -> bool {
        delay <= self.lag()
    }
    fn advance(&mut self, imu: &Imu, dt: f64, fused: &mut dyn FnMut(&Fix, Result<Fused, Error>)) -> Result<(), Error> {
        self.predict(imu, dt, fused)
    }
    fn take<const N: usize>(&mut self, t: f64, fixes: [Fix; N]) -> Result<[(); N], Error> {
        self.update_all(t, fixes).map(|()| [(); N])
    }
    fn report(_: &()) -> Option<&Fused> {
        None
    }
    fn earliest(&self) -> f64 {
        self.horizon()
    }
}

/// An INS: a filter with a way to fuse late readings ([`Fusion`]: a
/// [`History`] by default, or PX4's delayed [`Horizon`]), the strapdown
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
///
/// // the same at PX4's delayed horizon: the reading is queued, and fused
/// // when the filter (0.12 s behind) gets there
/// let mut px4 = Ins::delayed(Eskf::new(x0, p0).unwrap(), Strapdown::px4(), 0.0, 0.12).unwrap();
/// for _ in 0..50 {
///     px4.imu(&still, 0.004).unwrap();
/// }
/// px4.baro(&Baro::px4(), 0.19, 0.0).unwrap();
/// assert_eq!(px4.counts().fused(estim_drone::Sensor::Baro), 0);
/// for _ in 0..30 {
///     px4.imu(&still, 0.004).unwrap();
/// }
/// assert_eq!(px4.counts().fused(estim_drone::Sensor::Baro), 1);
/// ```
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(
    bound(serialize = "E: Serialize", deserialize = "E: Deserialize<'de> + Fusion<F>, F: NavFilter"),
    try_from = "InsSnapshot<F, E>"
)]
pub struct Ins<F: Estimator<State = NavState<f64>>, E = History<F, Strapdown, Fix>> {
    engine: E,
    counts: Counts,
    output: Output,
    #[serde(default)]
    delays: Delays,
    /// The latest outcome per sensor.
    #[serde(default)]
    last: [Option<Fused>; 8],
    /// The IMU samples since the filter's last step, combined.
    #[serde(default)]
    down: DownSampler,
    /// Fusions a reading's split brought (at a horizon), for the next
    /// [`Ins::imu_with`]'s callback (counted already; not in a snapshot).
    #[serde(skip)]
    unreported: Vec<(Sensor, Result<Fused, Error>)>,
    #[serde(skip)]
    filter: std::marker::PhantomData<F>,
}

/// What an [`Ins`] snapshot holds, checked into one.
#[derive(Deserialize)]
#[serde(bound(deserialize = "E: Deserialize<'de>"))]
struct InsSnapshot<F: Estimator<State = NavState<f64>>, E> {
    engine: E,
    counts: Counts,
    output: Output,
    #[serde(default)]
    delays: Delays,
    #[serde(default)]
    last: [Option<Fused>; 8],
    #[serde(default)]
    down: DownSampler,
    #[serde(skip)]
    filter: std::marker::PhantomData<F>,
}

impl<F: NavFilter, E: Fusion<F>> TryFrom<InsSnapshot<F, E>> for Ins<F, E> {
    type Error = Error;
    /// The engine checks itself; here what lies between it and the
    /// present: a filter period the engine can take (as
    /// [`Ins::set_filter_period`]) and delays it can take (as
    /// [`Ins::set_delays`]); the down-sampler checked its samples.
    fn try_from(s: InsSnapshot<F, E>) -> Result<Self, Error> {
        let mut ins = Self::around(s.engine, s.output);
        ins.set_filter_period(s.down.period())?;
        ins.set_delays(s.delays)?;
        ins.counts = s.counts;
        ins.last = s.last;
        ins.down = s.down;
        Ok(ins)
    }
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

/// A fusion's outcome into the counts and, when it has a report, the
/// sensor's latest.
fn record(counts: &mut Counts, last: &mut [Option<Fused>; 8], sensor: Sensor, outcome: &Result<Fused, Error>) {
    counts.count(sensor, outcome);
    if let Ok(r) = outcome {
        last[sensor.index()] = Some(*r);
    }
}

/// An [`Ins`] at PX4's delayed horizon ([`Ins::delayed`]).
pub type DelayedIns<F> = Ins<F, Horizon<F, Strapdown, Fix>>;

impl<F: NavFilter> Ins<F> {
    /// An INS around `filter` (estimate valid at time `now`), predicting
    /// with `process` and keeping `window` seconds of history (at least the
    /// largest sensor delay): readings are fused at their time and the
    /// filter replayed to the present.
    ///
    /// # Errors
    ///
    /// As [`History::new`].
    pub fn new(filter: F, process: Strapdown, now: f64, window: f64) -> Result<Self, Error> {
        let output = Output::new(*filter.state());
        Ok(Self::around(History::new(filter, process, now, window)?, output))
    }

    /// The history.
    pub fn history(&self) -> &History<F, Strapdown, Fix> {
        &self.engine
    }
}

impl<F: NavFilter> DelayedIns<F> {
    /// An INS around `filter` (estimate valid at time `now`) at PX4 EKF2's
    /// delayed horizon: the filter runs `lag` seconds behind the IMU (at
    /// least the largest sensor delay; PX4 takes the largest configured),
    /// each IMU sample is predicted once, and the output predictor gives the
    /// present. The default delays ([`Delays::default`], GPS 110 ms) need a
    /// lag of at least 0.11 s for [`Ins::arrived`]; with a shorter one set
    /// the delays that apply ([`Ins::set_delays`]).
    ///
    /// # Errors
    ///
    /// As [`Horizon::new`].
    pub fn delayed(filter: F, process: Strapdown, now: f64, lag: f64) -> Result<Self, Error> {
        let output = Output::new(*filter.state());
        Ok(Self::around(Horizon::new(filter, process, now, lag)?, output))
    }

    /// The horizon.
    pub fn horizon(&self) -> &Horizon<F, Strapdown, Fix> {
        &self.engine
    }
}

impl<F, E> Ins<F, E>
where
    F: NavFilter,
    E: Fusion<F>,
{
    fn around(engine: E, output: Output) -> Self {
        Self {
            engine,
            counts: Counts::default(),
            output,
            delays: Delays::default(),
            last: [None; 8],
            down: DownSampler::default(),
            unreported: Vec::new(),
            filter: std::marker::PhantomData,
        }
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
    /// the fusion cannot take: not shorter than a history's window, or
    /// longer than a horizon's lag.
    pub fn set_delays(&mut self, delays: Delays) -> Result<(), Error> {
        for (what, d) in [
            ("GPS delay", delays.gps),
            ("baro delay", delays.baro),
            ("magnetometer delay", delays.mag),
            ("airspeed delay", delays.airspeed),
            ("other delay", delays.other),
        ] {
            if !(d.is_finite() && d >= 0.0 && self.engine.takes_delay(d)) {
                return Err(Error::InvalidParameter {
                    what,
                    value: d,
                    expected: "finite, >= 0 and shorter than the history window (within a horizon's lag)",
                });
            }
        }
        self.delays = delays;
        Ok(())
    }

    /// Takes `fix`, arriving now: valid at `now` minus its sensor's delay.
    ///
    /// # Errors
    ///
    /// As [`Ins::fuse`].
    pub fn arrived(&mut self, fix: Fix) -> Result<E::Receipt, Error> {
        let t = self.now() - self.delays.of(fix.sensor());
        self.fuse(t, fix)
    }

    /// The filter (at [`Ins::filter_time`]).
    pub fn filter(&self) -> &F {
        self.engine.filter()
    }

    /// The time of the filter's estimate: the present through a history,
    /// `lag` ago at a horizon; with a filter period
    /// ([`Ins::set_filter_period`]), the filter's last step (through a
    /// history, up to a period ago).
    pub fn filter_time(&self) -> f64 {
        self.engine.filter_time()
    }

    /// The continuous output at IMU rate, at the present.
    pub fn output(&self) -> &NavState<f64> {
        &self.output.state
    }

    /// Sets the output predictor's time constant (s).
    pub fn set_output_tau(&mut self, tau: f64) {
        self.output.tau = tau;
    }

    /// Counts of fused, rejected and failed measurements per sensor.
    pub fn counts(&self) -> &Counts {
        &self.counts
    }

    /// The latest fusion's report of `sensor` (at a horizon, the way to see
    /// one).
    pub fn last(&self, sensor: Sensor) -> Option<&Fused> {
        self.last[sensor.index()].as_ref()
    }

    /// The present time: the end of the last IMU sample.
    pub fn now(&self) -> f64 {
        self.engine.now() + self.down.pending()
    }

    /// The filter's period (0, the default: every IMU sample).
    pub fn filter_period(&self) -> f64 {
        self.down.period()
    }

    /// The IMU samples taken since the filter's last step.
    pub fn pending_samples(&self) -> usize {
        self.down.samples()
    }

    /// Runs the filter at `period` seconds instead of at every IMU sample,
    /// as PX4 EKF2 does (`EKF2_PREDICT_US`, 10 ms by default): the samples
    /// in between are combined with coning and sculling corrections
    /// ([`DownSampler`]) and predicted as one step, while the output
    /// predictor goes on at the IMU's rate. A reading newer than the
    /// filter's last step splits the samples not yet predicted at its time
    /// (the last sample's end at or before it, where the filter at every
    /// sample fuses it): the filter steps there once more. Cost: a
    /// combination per sample (about a quaternion product and a rotation)
    /// and one prediction per period instead of one per sample, plus one
    /// per reading that arrives between steps, with a copy of the engine
    /// (through a history, its records). Samples taken before the call and
    /// not yet predicted stay in the next step.
    ///
    /// Process noise given as densities ([`Strapdown::px4`]) adds the same
    /// over a period whatever the filter rate; [`Strapdown::px4_per_step`]
    /// should be given the filter's period, which is the step PX4 applies
    /// its parameters to.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidParameter`] for a negative or non-finite period, or
    /// one the fusion cannot hold a reading for (not shorter than a
    /// history's window; longer than a horizon's lag); nothing changes on
    /// error.
    pub fn set_filter_period(&mut self, period: f64) -> Result<(), Error> {
        let down = DownSampler::new(period)?;
        if !self.engine.takes_delay(period) {
            return Err(Error::InvalidParameter {
                what: "filter period",
                value: period,
                expected: "shorter than the history window (within a horizon's lag)",
            });
        }
        self.down.set_period(down.period());
        Ok(())
    }

    /// Predicts with one IMU sample of interval `dt` (at a horizon the
    /// filter predicts the samples that are due, usually the one `lag` old,
    /// fusing the readings before each).
    ///
    /// # Errors
    ///
    /// [`Error::NonFinite`] for a non-finite sample and
    /// [`Error::InvalidTimeStep`] for a bad `dt`, both refused at once; as
    /// [`Predict::predict`] for the prediction that runs (at a horizon, of
    /// a sample taken earlier); nothing changes on error.
    pub fn imu(&mut self, imu: &Imu, dt: f64) -> Result<(), Error> {
        self.imu_with(imu, dt, |_, _| {})
    }

    /// [`Ins::imu`], passing each fusion the step brings (at a horizon) to
    /// `fused` with its sensor, after counting it; first those that a
    /// reading's split of the pending samples brought since the last call.
    ///
    /// # Errors
    ///
    /// As [`Ins::imu`].
    pub fn imu_with(
        &mut self,
        imu: &Imu,
        dt: f64,
        mut fused: impl FnMut(Sensor, &Result<Fused, Error>),
    ) -> Result<(), Error> {
        // the sample is taken only once the step it completes (if any) has
        // succeeded; with no period and nothing pending it is the step, as
        // it came
        match self.down.completed_by(imu, dt)? {
            Next::Step(combined, step) => {
                let (counts, last, earlier) = (&mut self.counts, &mut self.last, &mut self.unreported);
                self.engine.advance(&combined, step, &mut |fix, outcome| {
                    // what a reading's split brought first, in time order
                    for (sensor, outcome) in earlier.drain(..) {
                        fused(sensor, &outcome);
                    }
                    let sensor = fix.sensor();
                    record(counts, last, sensor, &outcome);
                    fused(sensor, &outcome);
                })?;
                self.down.stepped(dt);
            }
            Next::Pending(sum) => self.down.keep(sum, imu, dt),
        }
        for (sensor, outcome) in self.unreported.drain(..) {
            fused(sensor, &outcome);
        }
        let filter = *self.engine.filter().state();
        let process = *self.engine.process();
        let now = self.now();
        self.output.step(&process, &filter, self.engine.filter_time(), imu, now, dt);
        Ok(())
    }

    /// Readings valid at `t` into the engine. A reading inside the samples
    /// not yet predicted splits them: those that end at or before `t` are
    /// predicted as one step (at a horizon, buffered) and the reading is
    /// fused at their end, the last sample's end at or before its time,
    /// which is where the filter at every sample fuses it; the other
    /// samples stay pending. Nothing changes on error (the engine is
    /// copied on this path only).
    fn take<const N: usize>(&mut self, t: f64, fixes: [Fix; N]) -> Result<[E::Receipt; N], Error> {
        let now = self.engine.now();
        if self.down.samples() == 0 || t <= now + same_time(now) {
            return self.engine.take(t, fixes);
        }
        let present = self.now();
        if !(t.is_finite() && t <= present + same_time(present)) {
            return Err(Error::OutOfWindow { time: t, earliest: self.engine.earliest(), latest: present });
        }
        for z in &fixes {
            Fuse::<F>::check(z)?;
        }
        let mut down = self.down.clone();
        let saved = (self.engine.clone(), self.counts, self.last, self.unreported.len());
        let stepped = match down.split(t - now, same_time(now)) {
            Some((imu, dt)) => {
                // the fusions a horizon's step brings are counted, and
                // passed to the next `imu_with`'s callback
                let (counts, last, unreported) = (&mut self.counts, &mut self.last, &mut self.unreported);
                self.engine.advance(&imu, dt, &mut |fix, outcome| {
                    let sensor = fix.sensor();
                    record(counts, last, sensor, &outcome);
                    unreported.push((sensor, outcome));
                })
            }
            None => Ok(()),
        };
        // at the split's end, or the filter's last step when the first
        // pending sample already ends after t
        let taken = stepped.and_then(|()| self.engine.take(self.engine.now().min(t), fixes));
        match taken {
            Ok(receipts) => {
                self.down = down;
                Ok(receipts)
            }
            Err(e) => {
                let (engine, counts, last, reported) = saved;
                (self.engine, self.counts, self.last) = (engine, counts, last);
                self.unreported.truncate(reported);
                Err(e)
            }
        }
    }

    /// Takes `fix`, valid at time `t`.
    ///
    /// # Errors
    ///
    /// As [`Fusion::take`]; nothing changes on error.
    pub fn fuse(&mut self, t: f64, fix: Fix) -> Result<E::Receipt, Error> {
        let sensor = fix.sensor();
        let [receipt] = self.take(t, [fix])?;
        self.receipt(sensor, &receipt);
        Ok(receipt)
    }

    fn receipt(&mut self, sensor: Sensor, receipt: &E::Receipt) {
        if let Some(r) = E::report(receipt) {
            record(&mut self.counts, &mut self.last, sensor, &Ok(*r));
        }
    }

    /// Takes a GPS fix (position and velocity) valid at `t`.
    ///
    /// # Errors
    ///
    /// As [`Ins::fuse`]; on error neither is taken. (Position then
    /// velocity, as two [`Ins::fuse`] calls would, but through a history
    /// in one replay: [`History::update_all`].)
    pub fn gps(
        &mut self,
        position: &GpsPosition,
        velocity: &GpsVelocity,
        t: f64,
        pos: Vector3<f64>,
        vel: Vector3<f64>,
    ) -> Result<(E::Receipt, E::Receipt), Error> {
        let [p, v] = self.take(t, [Fix::GpsPosition(*position, pos), Fix::GpsVelocity(*velocity, vel)])?;
        self.receipt(Sensor::GpsPosition, &p);
        self.receipt(Sensor::GpsVelocity, &v);
        Ok((p, v))
    }

    /// Takes a baro height valid at `t`.
    ///
    /// # Errors
    ///
    /// As [`Ins::fuse`].
    pub fn baro(&mut self, baro: &Baro, t: f64, height: f64) -> Result<E::Receipt, Error> {
        self.fuse(t, Fix::Baro(*baro, height))
    }

    /// Takes a magnetometer reading valid at `t`.
    ///
    /// # Errors
    ///
    /// As [`Ins::fuse`].
    pub fn mag(&mut self, mag: &Magnetometer, t: f64, field: Vector3<f64>) -> Result<E::Receipt, Error> {
        self.fuse(t, Fix::Mag(*mag, field))
    }
}
