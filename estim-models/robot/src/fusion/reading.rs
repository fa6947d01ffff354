//! A sensor message reduced to the state variables it measures, and its
//! fusion: robot_localization's update-vector measurement, with the
//! variable count known only at run time.

use super::motion::Matrix15;
use super::state::{Body, Var};
use estim_core::chi_square::chi_square_cdf;
use estim_core::history::{Fuse, Fused};
use estim_core::{Cov, Error, Estimator, Gate, Measurement, Real, Update, wrap_angle};
use nalgebra::{SMatrix, SVector, Vector3};
use serde::{Deserialize, Serialize};

/// A variance at or above this (or not a number) says "not measured": the
/// ROS convention of drivers that fill unused covariance entries with a
/// huge number (1e6 … 1.8e308) or NaN. The variable is left out of the
/// update instead of being fused with a gain that rounds to zero (or, at
/// 1.8e308, with an `S` that overflows to infinity).
pub const IGNORED_VARIANCE: f64 = 1e100;

/// The smallest variance a measured variable is fused with, as in
/// robot_localization (`1e-9` on the diagonal): a driver's zero covariance
/// would otherwise claim a perfect measurement and collapse the posterior.
pub const MIN_VARIANCE: f64 = 1e-9;

/// One measurement of some of [`Body`]'s 15 variables: their values, their
/// covariance, and how it is fused. Built by the sensor handlers of a
/// [`Localizer`](super::Localizer) from a message and the sensor's
/// configuration vector; fused by any back-end that is a [`Backend`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Reading {
    measured: [bool; 15],
    values: [f64; 15],
    covariance: Matrix15,
    gate: f64,
    gravity: Option<f64>,
}

impl Reading {
    /// A reading of the variables `measured` (robot_localization's update
    /// vector), with `values` and `covariance` over all 15 in its order
    /// (entries of unmeasured variables are ignored), rejected when its
    /// Mahalanobis distance `√(νᵀ S⁻¹ ν)` exceeds `threshold` (infinite:
    /// never).
    ///
    /// A measured variable whose variance is NaN, infinite or at least
    /// [`IGNORED_VARIANCE`] is dropped (the "ignore me" convention); a
    /// negative one is taken by its size and one below [`MIN_VARIANCE`]
    /// raised to it (robot_localization's rules); a non-finite correlation
    /// between measured variables is taken as zero.
    ///
    /// # Errors
    ///
    /// [`Error::NonFinite`] for a measured value that is not finite (after
    /// the dropping above); [`Error::InvalidParameter`] for a threshold that
    /// is not positive.
    pub fn new(measured: [bool; 15], values: [f64; 15], covariance: Matrix15, threshold: f64) -> Result<Self, Error> {
        if threshold.is_nan() || threshold <= 0.0 {
            return Err(Error::InvalidParameter {
                what: "rejection threshold",
                value: threshold,
                expected: "positive (sigmas), or infinite for none",
            });
        }
        let mut measured = measured;
        let mut covariance = covariance;
        for i in 0..15 {
            if !measured[i] {
                continue;
            }
            // a negative variance is taken by its size, as robot_localization
            // does (a driver's sign error, not a claim of certainty)
            let v = covariance[(i, i)].abs();
            if v.is_nan() || v >= IGNORED_VARIANCE {
                measured[i] = false;
            } else if !values[i].is_finite() {
                return Err(Error::NonFinite { what: "a measured value of a reading" });
            } else {
                covariance[(i, i)] = v.max(MIN_VARIANCE);
            }
        }
        // a correlation that is not a number is unknown: taken as none
        for i in (0..15).filter(|&i| measured[i]) {
            for j in (0..15).filter(|&j| measured[j] && j != i) {
                if !covariance[(i, j)].is_finite() {
                    covariance[(i, j)] = 0.0;
                }
            }
        }
        Ok(Self { measured, values, covariance, gate: threshold, gravity: None })
    }

    /// The same reading with its accelerations taken as specific force (an
    /// accelerometer that feels gravity, magnitude `g` along the world's
    /// -z): `h = a + R(q)ᵀ (0, 0, g)`. robot_localization subtracts gravity
    /// from the reading using the IMU's own orientation
    /// (`remove_gravitational_acceleration`); this puts it in the model, so
    /// the orientation's uncertainty enters the update.
    pub fn with_gravity(mut self, g: f64) -> Self {
        self.gravity = Some(g);
        self
    }

    /// Takes `other` into this reading, when fusing them together is the
    /// same as fusing them in turn: neither gated (a gate tests its own
    /// reading's Mahalanobis distance, which a joint one would change),
    /// disjoint variables, and gravity the same or only one of them
    /// measuring accelerations. Their errors are taken as independent (no
    /// cross-covariance), as separate updates take them. For the linear
    /// readings (all but angles and specific force) the joint update is the
    /// sequential one exactly; for the others it linearises both at the
    /// prior instead of the second at the first's posterior. Returns
    /// whether it did (unchanged when not).
    pub fn merge(&mut self, other: &Reading) -> bool {
        let accel = |r: &Reading| r.measured[Var::Ax.index()..].iter().any(|&m| m);
        let gravity = match (self.gravity, other.gravity) {
            (a, b) if a == b => a,
            (Some(g), None) if !accel(other) => Some(g),
            (None, Some(g)) if !accel(self) => Some(g),
            _ => return false,
        };
        if self.gate.is_finite() || other.gate.is_finite() || (0..15).any(|i| self.measured[i] && other.measured[i]) {
            return false;
        }
        for i in (0..15).filter(|&i| other.measured[i]) {
            self.values[i] = other.values[i];
            for j in 0..15 {
                // other's block; no correlation with this reading's own
                let c = if other.measured[j] { other.covariance[(i, j)] } else { 0.0 };
                self.covariance[(i, j)] = c;
                self.covariance[(j, i)] = c;
            }
        }
        for i in (0..15).filter(|&i| other.measured[i]) {
            self.measured[i] = true;
        }
        self.gravity = gravity;
        true
    }

    /// robot_localization's `two_d_mode` on this reading: `vars` fused as
    /// `values` with variance `variance` and no correlation, whether it
    /// measured them or not.
    pub(crate) fn force(&mut self, vars: &[(Var, f64)], variance: f64) {
        for &(v, value) in vars {
            let i = v.index();
            self.measured[i] = true;
            self.values[i] = value;
            for j in 0..15 {
                self.covariance[(i, j)] = 0.0;
                self.covariance[(j, i)] = 0.0;
            }
            self.covariance[(i, i)] = variance;
        }
    }

    /// Which variables it measures.
    pub fn measured(&self) -> &[bool; 15] {
        &self.measured
    }

    /// How many variables it measures.
    pub fn len(&self) -> usize {
        self.measured.iter().filter(|&&m| m).count()
    }

    /// Whether it measures nothing (every variable dropped or unselected).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The values, in robot_localization's order.
    pub fn values(&self) -> &[f64; 15] {
        &self.values
    }

    /// The covariance, in robot_localization's order.
    pub fn covariance(&self) -> &Matrix15 {
        &self.covariance
    }

    /// The rejection threshold, sigmas (infinite: none).
    pub fn threshold(&self) -> f64 {
        self.gate
    }

    /// Gravity's magnitude when the accelerations are specific force.
    pub fn gravity(&self) -> Option<f64> {
        self.gravity
    }
}

/// The measurement model of `K` of [`Body`]'s variables: `h(x)` is their
/// values (roll, pitch and yaw from the quaternion, accelerations plus
/// gravity for specific force). Its `H` is derived by the core's autodiff.
#[derive(Clone, Debug)]
pub struct Selected<const K: usize> {
    vars: [Var; K],
    r: SMatrix<f64, K, K>,
    gate: Gate,
    gravity: Option<f64>,
}

impl<const K: usize> Selected<K> {
    /// The model of variables `vars` with noise `r` (no gate), their
    /// accelerations specific force when `gravity` is given (its
    /// magnitude): what [`Reading`]'s fusion builds, for tests and for
    /// users' own fixed-size sensors.
    pub fn new(vars: [Var; K], r: SMatrix<f64, K, K>, gravity: Option<f64>) -> Self {
        Self { vars, r, gate: Gate::Off, gravity }
    }
}

impl<const K: usize> Measurement<Body<f64>> for Selected<K> {
    type Output = SVector<f64, K>;

    fn measure<T: Real>(&self, x: &Body<T>) -> SVector<T, K> {
        let up = self.gravity.map(|g| x.orientation.inverse() * Vector3::new(T::zero(), T::zero(), T::from(g)));
        SVector::from_fn(|j, _| {
            let v = self.vars[j];
            match (v, &up) {
                (Var::Ax | Var::Ay | Var::Az, Some(up)) => v.of(x) + up[v.index() - Var::Ax.index()],
                _ => v.of(x),
            }
        })
    }

    fn noise(&self, _x: &Body<f64>) -> Cov<SVector<f64, K>> {
        self.r
    }

    /// Analytic: rows of the identity for the variables it selects; for an
    /// Euler angle, the row of `W(roll, pitch)`, the map from body rates to
    /// Euler rates (`e(q ⊗ Exp(δ)) ≈ e(q) + W δ` for the body-frame
    /// perturbation); for specific force, `+[Rᵀ g]×` on the orientation
    /// (`Exp(-δ) Rᵀ g ≈ Rᵀ g + [Rᵀ g]× δ`). The model's tests hold it
    /// against the derived `H` and central differences.
    fn jacobian(&self, x: &Body<f64>) -> Option<SMatrix<f64, K, 15>> {
        let mut h = SMatrix::<f64, K, 15>::zeros();
        // W and [Rᵀ g]× only when a row needs them (a wheel odometry
        // reading of velocities is rows of the identity)
        let angles = self.vars.iter().any(|v| v.is_angle());
        let w = if angles {
            let [roll, pitch, _] = super::state::euler(&x.orientation);
            let (sr, cr) = roll.sin_cos();
            let (sp, cp) = pitch.sin_cos();
            // near gimbal lock (|cos pitch| below 1e-9) W is not defined:
            // the derived H, which differentiates the model's own h, is
            // used there
            if cp.abs() <= 1e-9 {
                return None;
            }
            nalgebra::Matrix3::new(1.0, sr * sp / cp, cr * sp / cp, 0.0, cr, -sr, 0.0, sr / cp, cr / cp)
        } else {
            nalgebra::Matrix3::zeros()
        };
        let accel = self.vars.iter().any(|v| matches!(v, Var::Ax | Var::Ay | Var::Az));
        let up = match self.gravity {
            Some(g) if accel => Some((x.orientation.inverse() * Vector3::new(0.0, 0.0, g)).cross_matrix()),
            _ => None,
        };
        for (j, v) in self.vars.iter().enumerate() {
            let i = v.index();
            match i {
                3..6 => {
                    for c in 0..3 {
                        h[(j, 3 + c)] = w[(i - 3, c)];
                    }
                }
                12..15 => {
                    h[(j, i)] = 1.0;
                    if let Some(up) = &up {
                        for c in 0..3 {
                            h[(j, 3 + c)] = up[(i - 12, c)];
                        }
                    }
                }
                _ => h[(j, i)] = 1.0,
            }
        }
        Some(h)
    }

    fn gate(&self) -> Gate {
        self.gate
    }
}

/// [`Backend`] and its blanket implementation, their bound (the fifteen
/// update sizes of [`Selected`], and ranges) written once.
macro_rules! backend {
    ($(#[$doc:meta])* $($k:literal)+) => {
        $(#[$doc])*
        pub trait Backend: Estimator<State = Body<f64>> + Update<super::RangeTo> $(+ Update<Selected<$k>>)+ {}
        impl<F> Backend for F where F: Estimator<State = Body<f64>> + Update<super::RangeTo> $(+ Update<Selected<$k>>)+ {}
    };
}

backend! {
    /// A back-end that can fuse a [`Reading`] of any size: an [`Ekf`](estim_core::Ekf),
    /// [`Ukf`](estim_core::Ukf) or [`Eskf`](estim_core::Eskf) of [`Body`] is
    /// one. (The bound lists the fifteen update sizes and ranges; it is
    /// implemented for every filter that has them.)
    ///
    /// ```
    /// use estim_core::history::Fuse;
    /// use estim_core::{Ekf, Estimator};
    /// use estim_robot::fusion::{Body, Matrix15, Reading, Var};
    ///
    /// // a wheel odometry reading of vx and vyaw into an EKF of the 15 variables
    /// let mut f = Ekf::new(Body::at_rest(), Matrix15::identity()).unwrap();
    /// let mut measured = [false; 15];
    /// let mut values = [0.0; 15];
    /// for (v, value) in [(Var::Vx, 1.5), (Var::Vyaw, 0.2)] {
    ///     measured[v.index()] = true;
    ///     values[v.index()] = value;
    /// }
    /// let r = Reading::new(measured, values, Matrix15::identity() * 0.01, f64::INFINITY).unwrap();
    /// assert!(r.fuse(&mut f).unwrap().accepted);
    /// assert!((f.state().velocity.x - 1.5 / 1.01).abs() < 1e-12); // K = 1 / (1 + 0.01)
    /// ```
    1 2 3 4 5 6 7 8 9 10 11 12 13 14 15
}

/// The gate of a Mahalanobis threshold in sigmas: reject when
/// `νᵀ S⁻¹ ν > d²` (robot_localization rejects at `≥`; the two differ only
/// on the boundary).
pub(crate) fn mahalanobis_gate(distance: f64, dof: usize) -> Gate {
    if distance.is_finite() {
        let threshold = distance * distance;
        Gate::ChiSquare { probability: chi_square_cdf(threshold, dof as f64), dof, threshold }
    } else {
        Gate::Off
    }
}

fn fuse_sized<const K: usize, F>(filter: &mut F, reading: &Reading, vars: &[Var]) -> Result<Fused, Error>
where
    F: Estimator<State = Body<f64>> + Update<Selected<K>>,
{
    let vars: [Var; K] = std::array::from_fn(|j| vars[j]);
    let x = filter.state();
    let mut z = SVector::<f64, K>::from_fn(|j, _| reading.values[vars[j].index()]);
    // an angle's residual wraps: the reading is moved by whole turns to
    // within half a turn of the prediction
    for (j, v) in vars.iter().enumerate() {
        if v.is_angle() {
            let h = v.of(x);
            z[j] = h + wrap_angle(z[j] - h);
        }
    }
    let r = SMatrix::<f64, K, K>::from_fn(|a, b| reading.covariance[(vars[a].index(), vars[b].index())]);
    let model = Selected { vars, r, gate: mahalanobis_gate(reading.gate, K), gravity: reading.gravity };
    Ok(filter.update(&model, &z)?.fused())
}

impl<F: Backend> Fuse<F> for Reading {
    /// Fuses the measured variables as one update of their size.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidParameter`] when the reading measures nothing;
    /// otherwise the filter's update errors (the filter is unchanged).
    fn fuse(&self, filter: &mut F) -> Result<Fused, Error> {
        let mut vars = [Var::X; 15];
        let mut k = 0;
        for (i, _) in self.measured.iter().enumerate().filter(|(_, m)| **m) {
            vars[k] = Var::ALL[i];
            k += 1;
        }
        let vars = &vars[..k];
        match k {
            1 => fuse_sized::<1, F>(filter, self, vars),
            2 => fuse_sized::<2, F>(filter, self, vars),
            3 => fuse_sized::<3, F>(filter, self, vars),
            4 => fuse_sized::<4, F>(filter, self, vars),
            5 => fuse_sized::<5, F>(filter, self, vars),
            6 => fuse_sized::<6, F>(filter, self, vars),
            7 => fuse_sized::<7, F>(filter, self, vars),
            8 => fuse_sized::<8, F>(filter, self, vars),
            9 => fuse_sized::<9, F>(filter, self, vars),
            10 => fuse_sized::<10, F>(filter, self, vars),
            11 => fuse_sized::<11, F>(filter, self, vars),
            12 => fuse_sized::<12, F>(filter, self, vars),
            13 => fuse_sized::<13, F>(filter, self, vars),
            14 => fuse_sized::<14, F>(filter, self, vars),
            15 => fuse_sized::<15, F>(filter, self, vars),
            _ => Err(Error::InvalidParameter {
                what: "reading's measured variables",
                value: 0.0,
                expected: "at least one",
            }),
        }
    }
}
