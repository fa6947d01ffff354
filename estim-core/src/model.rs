//! Process and measurement models: written once over a generic scalar, run by
//! every back-end.

use crate::error::Error;
use crate::innovation::Gate;
use crate::linalg::check_finite;
use crate::scalar::Real;
use crate::space::{Cov, Jacobian, State, Tangent, With};
use nalgebra::{SMatrix, SVector};

/// How the state moves between two instants: `x(t + dt) = f(x(t), u, dt)`,
/// plus the covariance of what `f` does not capture.
///
/// `predict` is generic over the scalar so that the same code runs in `f64`
/// (UKF sigma points, simulation) and in dual numbers (the EKF's derived
/// Jacobian `F = ∂[f(x ⊞ δ) ⊟ f(x)]/∂δ`). Write the concrete state type in
/// the impl (`x: &Pose<T>`), not the projection.
///
/// `predict` must be a function of its arguments (no interior state, no
/// random draws) that branches on real parts only (comparisons,
/// [`Real::re`]): a derived Jacobian evaluates it more than once per step,
/// on a [`Tracer`](crate::Tracer) for its pattern and then on jets, and
/// trusts the two to take the same path.
///
/// Rotate with the spaces' own operations (`q.oplus(&phi)` for
/// `q ⊗ Exp(φ)`): a function that branches on its argument's value can
/// drop the dual parts there, as nalgebra's
/// `UnitQuaternion::from_scaled_axis` does at a zero angle, and the derived
/// Jacobian then comes out wrong without an error.
/// [`check_process_jacobian`](crate::jacobian::check_process_jacobian)
/// catches that in a model's tests.
///
/// # Example
///
/// ```
/// use estim_core::{Cov, Process, Real};
/// use nalgebra::{Matrix2, Vector2};
///
/// /// Position and velocity, driven by white acceleration noise.
/// struct ConstantVelocity { accel_std: f64 }
///
/// impl Process for ConstantVelocity {
///     type State = Vector2<f64>;
///     type Input = ();
///     fn predict<T: Real>(&self, x: &Vector2<T>, _u: &(), dt: f64) -> Vector2<T> {
///         Vector2::new(x[0] + x[1] * dt, x[1])
///     }
///     fn noise(&self, _x: &Vector2<f64>, _u: &(), dt: f64) -> Cov<Vector2<f64>> {
///         let q = self.accel_std * self.accel_std;
///         Matrix2::new(dt.powi(4) / 4.0, dt.powi(3) / 2.0, dt.powi(3) / 2.0, dt * dt) * q
///     }
/// }
/// let next = ConstantVelocity { accel_std: 0.1 }.predict(&Vector2::new(1.0, 2.0), &(), 0.5);
/// assert!((next[0] - 2.0).abs() < 1e-12);
/// ```
pub trait Process {
    /// The state: a [`State`] (the `f64` member of its [`Space`](crate::Space) family).
    type State: State;
    /// The control input (plain `f64` data: IMU samples, wheel odometry).
    type Input;

    /// `f(x, u, dt)`.
    fn predict<T: Real>(&self, x: &With<Self::State, T>, u: &Self::Input, dt: f64) -> With<Self::State, T>;

    /// The process noise covariance `Q` over the step, on the tangent space.
    fn noise(&self, x: &Self::State, u: &Self::Input, dt: f64) -> Cov<Self::State>;

    /// An analytic `F`, when the model has one (faster, or to check the derived
    /// one). `None`, the default, lets the filter derive it by autodiff.
    fn jacobian(&self, _x: &Self::State, _u: &Self::Input, _dt: f64) -> Option<Jacobian<Self::State, Self::State>> {
        None
    }

    /// Checks input `u` over `dt` when it arrives, for a filter that
    /// predicts with it only later ([`Horizon`](crate::history::Horizon)
    /// buffers inputs for its lag): a bad input is then refused at once,
    /// instead of failing a prediction `lag` seconds on. Models whose inputs
    /// are measurements (an IMU sample, odometry) check them here. The
    /// default accepts every input: a prediction still checks its result.
    ///
    /// # Errors
    ///
    /// An error naming what is wrong with the input (usually
    /// [`Error::NonFinite`]).
    fn check_input(&self, _u: &Self::Input, _dt: f64) -> Result<(), Error> {
        Ok(())
    }
}

/// What a sensor sees of state `S`: `z = h(x) ⊞ v`, `v ~ N(0, R)`.
///
/// A filter is not typed by its measurements: `update` takes any model of its
/// state, at any rate, in any order.
///
/// Like [`Process::predict`], `measure` must be a function of its
/// arguments that branches on real parts only: a derived `H` evaluates it
/// on a [`Tracer`](crate::Tracer) and then on jets. Rotate with the
/// spaces' own operations there too, and check a new model's `H` with
/// [`check_measurement_jacobian`](crate::jacobian::check_measurement_jacobian).
///
/// # Example
///
/// ```
/// use estim_core::{Cov, Measurement, Real, cov_from_std};
/// use nalgebra::Vector2;
///
/// /// Reads the position only.
/// struct PositionSensor { std: f64 }
///
/// impl Measurement<Vector2<f64>> for PositionSensor {
///     type Output = f64;
///     fn measure<T: Real>(&self, x: &Vector2<T>) -> T {
///         x[0]
///     }
///     fn noise(&self, _x: &Vector2<f64>) -> Cov<f64> {
///         cov_from_std::<f64>(&self.std)
///     }
/// }
/// assert_eq!(PositionSensor { std: 1.0 }.measure(&Vector2::new(3.0, 4.0)), 3.0);
/// ```
pub trait Measurement<S: State> {
    /// The measurement space.
    type Output: State;

    /// `h(x)`: the measurement the state predicts.
    fn measure<T: Real>(&self, x: &With<S, T>) -> With<Self::Output, T>;

    /// The measurement noise covariance `R` (it may depend on the state, as a
    /// box tracker's noise scales with the box).
    fn noise(&self, x: &S) -> Cov<Self::Output>;

    /// An analytic `H`, when the model has one. `None` derives it by autodiff.
    fn jacobian(&self, _x: &S) -> Option<Jacobian<Self::Output, S>> {
        None
    }

    /// The innovation gate this sensor's updates go through. Off by default.
    fn gate(&self) -> Gate {
        Gate::Off
    }
}

/// A process that is linear: `x' = F x + B u` on tangent coordinates. The
/// linear [`Kf`](crate::Kf) takes only these.
pub trait LinearProcess: Process {
    /// The transition matrix `F` for this step (it may depend on `u` and `dt`).
    fn transition(&self, u: &Self::Input, dt: f64) -> Jacobian<Self::State, Self::State>;
    /// The control term `B u` for this step.
    fn control(&self, u: &Self::Input, dt: f64) -> Tangent<Self::State>;

    /// Where `F` may differ from the identity, as off-diagonal
    /// `(row, column)` tangent indices, each once, when they are fixed: a
    /// discretised kinematic model's `F = I + dt Σ e_p e_vᵀ` differs at its
    /// (position, velocity) pairs only. A hint for speed: when `F` is the
    /// identity everywhere else (the [`Kf`](crate::Kf) checks, `D²`
    /// comparisons), `F x` and `F P Fᵀ` are computed as additions of those
    /// rows and columns, `2 n D` products for `n` positions instead of a
    /// product of matrices; when it is not (a diagonal entry other than 1,
    /// an entry outside the positions, a position repeated or outside the
    /// state), the filter uses the product as without the hint, so a wrong
    /// hint costs speed, never accuracy. `None`, the default: the filter
    /// reads `F` as it is.
    ///
    /// ```
    /// use estim_core::{Estimator, Kf, LinearModel, LinearProcess, NO_INPUT, Predict};
    /// use nalgebra::{Matrix2, Vector2};
    ///
    /// /// Constant velocity on a line, saying where its F is not the identity.
    /// struct Cv(LinearModel<2, 0>);
    /// impl estim_core::Process for Cv {
    ///     type State = Vector2<f64>;
    ///     type Input = nalgebra::SVector<f64, 0>;
    ///     fn predict<T: estim_core::Real>(&self, x: &Vector2<T>, u: &Self::Input, dt: f64) -> Vector2<T> {
    ///         self.0.predict(x, u, dt)
    ///     }
    ///     fn noise(&self, x: &Vector2<f64>, u: &Self::Input, dt: f64) -> Matrix2<f64> {
    ///         estim_core::Process::noise(&self.0, x, u, dt)
    ///     }
    /// }
    /// impl LinearProcess for Cv {
    ///     fn transition(&self, u: &Self::Input, dt: f64) -> Matrix2<f64> {
    ///         self.0.transition(u, dt)
    ///     }
    ///     fn control(&self, u: &Self::Input, dt: f64) -> Vector2<f64> {
    ///         self.0.control(u, dt)
    ///     }
    ///     fn transition_pattern(&self) -> Option<&'static [(usize, usize)]> {
    ///         Some(&[(0, 1)])
    ///     }
    /// }
    /// let model = LinearModel::without_control(Matrix2::new(1.0, 0.1, 0.0, 1.0), Matrix2::identity() * 0.01).unwrap();
    /// let mut hinted = Kf::new(Vector2::new(0.0, 1.0), Matrix2::identity()).unwrap();
    /// let mut plain = hinted.clone();
    /// hinted.predict(&Cv(model.clone()), &NO_INPUT, 0.1).unwrap();
    /// plain.predict(&model, &NO_INPUT, 0.1).unwrap();
    /// assert!((hinted.covariance() - plain.covariance()).amax() < 1e-15);
    /// assert!((hinted.state() - plain.state()).amax() < 1e-15);
    /// ```
    fn transition_pattern(&self) -> Option<&'static [(usize, usize)]> {
        None
    }
}

/// A measurement that is linear: `z = H x` on tangent coordinates.
pub trait LinearMeasurement<S: State>: Measurement<S> {
    /// The observation matrix `H`.
    fn observation(&self) -> Jacobian<Self::Output, S>;
}

/// A linear process given by matrices: `x' = F x + B u`, noise `Q`.
///
/// `D` is the state dimension, `U` the input dimension (0 without control).
/// The matrices may be changed between steps with the setters for a
/// time-varying model; each setter validates its argument.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LinearModel<const D: usize, const U: usize> {
    f: SMatrix<f64, D, D>,
    b: SMatrix<f64, D, U>,
    q: SMatrix<f64, D, D>,
}

/// The input of a linear model without control.
pub const NO_INPUT: SVector<f64, 0> = SVector::<f64, 0>::from_array_storage(nalgebra::ArrayStorage([[]]));

impl<const D: usize, const U: usize> LinearModel<D, U> {
    /// `x' = F x + B u` with process noise `Q`.
    ///
    /// # Errors
    ///
    /// [`Error::NonFinite`] for a NaN or infinite entry, and the errors of
    /// [`check_covariance`](crate::check_covariance) for `Q`.
    pub fn new(f: SMatrix<f64, D, D>, b: SMatrix<f64, D, U>, q: SMatrix<f64, D, D>) -> Result<Self, Error> {
        check_finite("transition matrix F", f.as_slice())?;
        check_finite("control matrix B", b.as_slice())?;
        crate::linalg::check_covariance("process noise Q", &q, true)?;
        Ok(Self { f, b, q })
    }

    /// The transition matrix.
    pub fn f(&self) -> &SMatrix<f64, D, D> {
        &self.f
    }
    /// The control matrix.
    pub fn b(&self) -> &SMatrix<f64, D, U> {
        &self.b
    }
    /// The process noise.
    pub fn q(&self) -> &SMatrix<f64, D, D> {
        &self.q
    }
    /// Replaces `F`. On error the model is unchanged.
    ///
    /// # Errors
    ///
    /// [`Error::NonFinite`].
    pub fn set_f(&mut self, f: SMatrix<f64, D, D>) -> Result<(), Error> {
        check_finite("transition matrix F", f.as_slice())?;
        self.f = f;
        Ok(())
    }
    /// Replaces `Q`. On error the model is unchanged.
    ///
    /// # Errors
    ///
    /// As [`LinearModel::new`] for `Q`.
    pub fn set_q(&mut self, q: SMatrix<f64, D, D>) -> Result<(), Error> {
        crate::linalg::check_covariance("process noise Q", &q, true)?;
        self.q = q;
        Ok(())
    }
}

impl<const D: usize> LinearModel<D, 0> {
    /// `x' = F x` with process noise `Q`; predict with [`NO_INPUT`].
    ///
    /// # Errors
    ///
    /// As [`LinearModel::new`].
    pub fn without_control(f: SMatrix<f64, D, D>, q: SMatrix<f64, D, D>) -> Result<Self, Error> {
        Self::new(f, SMatrix::<f64, D, 0>::zeros(), q)
    }
}

impl<const D: usize, const U: usize> Process for LinearModel<D, U> {
    type State = SVector<f64, D>;
    type Input = SVector<f64, U>;

    fn predict<T: Real>(&self, x: &SVector<T, D>, u: &SVector<f64, U>, _dt: f64) -> SVector<T, D> {
        apply(&self.f, x) + (self.b * u).map(T::from)
    }
    fn noise(&self, _x: &SVector<f64, D>, _u: &SVector<f64, U>, _dt: f64) -> SMatrix<f64, D, D> {
        self.q
    }
    fn jacobian(&self, _x: &SVector<f64, D>, _u: &SVector<f64, U>, _dt: f64) -> Option<SMatrix<f64, D, D>> {
        Some(self.f)
    }
    fn check_input(&self, u: &SVector<f64, U>, _dt: f64) -> Result<(), Error> {
        check_finite("control input u", u.as_slice())
    }
}

impl<const D: usize, const U: usize> LinearProcess for LinearModel<D, U> {
    fn transition(&self, _u: &SVector<f64, U>, _dt: f64) -> SMatrix<f64, D, D> {
        self.f
    }
    fn control(&self, u: &SVector<f64, U>, _dt: f64) -> SVector<f64, D> {
        // without control inputs the product is an empty sum; skip nalgebra's
        // general product for it (U is a constant, so this folds away)
        if U == 0 { SVector::<f64, D>::zeros() } else { self.b * u }
    }
}

/// A linear sensor given by matrices: `z = H x + v`, `v ~ N(0, R)`.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LinearSensor<const D: usize, const M: usize> {
    h: SMatrix<f64, M, D>,
    r: SMatrix<f64, M, M>,
    gate: Gate,
}

impl<const D: usize, const M: usize> LinearSensor<D, M> {
    /// `z = H x + v` with noise covariance `R`.
    ///
    /// # Errors
    ///
    /// [`Error::NonFinite`] for a NaN or infinite entry of `H`; `R` must be
    /// symmetric positive semi-definite.
    pub fn new(h: SMatrix<f64, M, D>, r: SMatrix<f64, M, M>) -> Result<Self, Error> {
        check_finite("observation matrix H", h.as_slice())?;
        crate::linalg::check_covariance("measurement noise R", &r, true)?;
        Ok(Self { h, r, gate: Gate::Off })
    }
    /// The same sensor behind an innovation gate.
    pub fn with_gate(mut self, gate: Gate) -> Self {
        self.gate = gate;
        self
    }
    /// The observation matrix.
    pub fn h(&self) -> &SMatrix<f64, M, D> {
        &self.h
    }
    /// The noise covariance.
    pub fn r(&self) -> &SMatrix<f64, M, M> {
        &self.r
    }
    /// Replaces `R`. On error the sensor is unchanged.
    ///
    /// # Errors
    ///
    /// As [`LinearSensor::new`] for `R`.
    pub fn set_r(&mut self, r: SMatrix<f64, M, M>) -> Result<(), Error> {
        crate::linalg::check_covariance("measurement noise R", &r, true)?;
        self.r = r;
        Ok(())
    }
}

impl<const D: usize, const M: usize> Measurement<SVector<f64, D>> for LinearSensor<D, M> {
    type Output = SVector<f64, M>;
    fn measure<T: Real>(&self, x: &SVector<T, D>) -> SVector<T, M> {
        apply(&self.h, x)
    }
    fn noise(&self, _x: &SVector<f64, D>) -> SMatrix<f64, M, M> {
        self.r
    }
    fn jacobian(&self, _x: &SVector<f64, D>) -> Option<SMatrix<f64, M, D>> {
        Some(self.h)
    }
    fn gate(&self) -> Gate {
        self.gate
    }
}

impl<const D: usize, const M: usize> LinearMeasurement<SVector<f64, D>> for LinearSensor<D, M> {
    fn observation(&self) -> SMatrix<f64, M, D> {
        self.h
    }
}

/// `m x` for an `f64` matrix and a vector over any scalar (nalgebra's product
/// needs both sides over one scalar).
fn apply<T: Real, const R: usize, const C: usize>(m: &SMatrix<f64, R, C>, x: &SVector<T, C>) -> SVector<T, R> {
    SVector::<T, R>::from_fn(|i, _| (0..C).fold(T::zero(), |acc, j| acc + x[j] * m[(i, j)]))
}
