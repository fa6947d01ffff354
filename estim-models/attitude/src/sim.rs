//! A simulated rotating body with a MEMS gyro, an accelerometer and a
//! magnetometer, drawn exactly from the models' own noise assumptions so
//! that a consistent filter's NEES is `χ²(6)`.

use crate::model::{Attitude, GyroDriven, VectorSensor};
use estim_core::Space;
use nalgebra::{UnitQuaternion, Vector3};

/// One step's readings with the truth they came from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Readings {
    /// The true attitude and bias at the end of the step.
    pub truth: Attitude<f64>,
    /// The gyro reading that drove the step, rad/s.
    pub gyro: Vector3<f64>,
    /// The accelerometer reading at the end of the step, if one was due.
    pub accel: Option<Vector3<f64>>,
    /// The magnetometer reading at the end of the step, if one was due.
    pub mag: Option<Vector3<f64>>,
}

/// A body turning with a smooth, aperiodic rate on all three axes.
///
/// Per step of `dt`: the true rate `ω(t)` is a sum of sines; the truth
/// moves `q ← q Exp(ω dt)`, `b ← b + σ_b √dt n`; the gyro reads
/// `ω + b + (σ_g / √dt) n` (white rate noise of density `σ_g` averaged over
/// the step, which is the angle random walk [`GyroDriven`] assumes); every
/// `vector_every`-th step the vector sensors read `q⁻¹ v + σ n`. The
/// standard normal draws `n` come from the caller, so any generator and
/// seed can drive it.
#[derive(Clone, Debug)]
pub struct Simulator {
    /// The gyro's noise (the same densities a filter should be given).
    pub gyro: GyroDriven,
    /// The accelerometer.
    pub accel: VectorSensor,
    /// The magnetometer.
    pub mag: VectorSensor,
    /// Step, s.
    pub dt: f64,
    /// Vector sensors read every this many steps (at least 1).
    pub vector_every: usize,
    /// Peak angular rate per axis, rad/s.
    pub rate: f64,
    truth: Attitude<f64>,
    steps: usize,
}

impl Simulator {
    /// A 100 Hz simulation of a consumer MEMS IMU (gyro 0.005 rad/s/√Hz,
    /// bias walk 2e-4 rad/s²/√Hz), accelerometer (0.05 m/s²) and magnetometer
    /// (0.5 µT in a 50 µT field dipping 60°), vector sensors at 10 Hz,
    /// turning at up to 0.5 rad/s, starting at `truth`.
    pub fn consumer(truth: Attitude<f64>) -> Self {
        let dip = 60f64.to_radians();
        Self {
            gyro: GyroDriven::new(0.005, 2e-4),
            accel: VectorSensor::gravity(9.81, 0.05),
            mag: VectorSensor::new(Vector3::new(0.0, 50.0 * dip.cos(), -50.0 * dip.sin()), 0.5),
            dt: 0.01,
            vector_every: 10,
            rate: 0.5,
            truth,
            steps: 0,
        }
    }

    /// The true state now.
    pub fn truth(&self) -> &Attitude<f64> {
        &self.truth
    }

    /// The true rate at time `t`.
    pub fn true_rate(&self, t: f64) -> Vector3<f64> {
        // incommensurate frequencies: the motion never repeats exactly
        self.rate * Vector3::new((0.7 * t).sin(), (1.1 * t + 1.0).sin(), (0.37 * t + 2.0).sin())
    }

    /// Advances one step, drawing standard normal numbers from `normal`.
    pub fn step(&mut self, normal: &mut impl FnMut() -> f64) -> Readings {
        let t = self.steps as f64 * self.dt;
        let w = self.true_rate(t);
        let mut draw3 = || Vector3::new(normal(), normal(), normal());
        let gyro = w + self.truth.gyro_bias + draw3() * (self.gyro.rate_noise / self.dt.sqrt());
        let orientation = self.truth.orientation.oplus(&(w * self.dt));
        let gyro_bias = self.truth.gyro_bias + draw3() * (self.gyro.bias_walk * self.dt.sqrt());
        self.truth = Attitude { orientation: UnitQuaternion::new_normalize(orientation.into_inner()), gyro_bias };
        self.steps += 1;
        let due = self.steps.is_multiple_of(self.vector_every.max(1));
        let read = |s: &VectorSensor, n: Vector3<f64>| s.measure_truth(&self.truth) + n * s.std;
        let accel = due.then(|| read(&self.accel, draw3()));
        let mag = due.then(|| read(&self.mag, draw3()));
        Readings { truth: self.truth, gyro, accel, mag }
    }
}

impl VectorSensor {
    /// The noiseless reading of a state.
    pub fn measure_truth(&self, x: &Attitude<f64>) -> Vector3<f64> {
        x.orientation.inverse_transform_vector(&self.reference)
    }
}
