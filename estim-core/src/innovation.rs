//! The update report and the gates that accept or reject a measurement.

use crate::chi_square::chi_square_quantile;
use crate::error::Error;
use crate::linalg::Ldl;
use crate::space::{Cov, Dimension, Jacobian, Space, State, Tangent};
use nalgebra::{Const, SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// An innovation gate: the test a measurement passes before it is fused.
/// A rejected measurement leaves the filter untouched.
///
/// # References
///
/// - Chi-square gate on the NIS: Bar-Shalom, Li and Kirubarajan,
///   *Estimation with Applications to Tracking and Navigation* (2001), 5.4.
/// - Sigma gate: PX4 EKF2's innovation test ratio,
///   `y_i² / (gate² · S_ii) <= 1` on every component.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Gate {
    /// Every measurement is fused.
    Off,
    /// Reject when the NIS `yᵀ S⁻¹ y` exceeds the chi-square quantile.
    ChiSquare {
        /// The probability the gate keeps a consistent measurement.
        probability: f64,
        /// The measurement dimension it was built for.
        dof: usize,
        /// The NIS threshold, `χ²⁻¹(probability; dof)`.
        threshold: f64,
    },
    /// Reject when any component lies more than `sigmas` standard deviations
    /// of its innovation from zero.
    Sigma {
        /// The gate size in standard deviations (PX4 uses 3 to 5).
        sigmas: f64,
    },
}

impl Gate {
    /// A chi-square gate at `probability` for a `dof`-dimensional measurement.
    ///
    /// ```
    /// use estim_core::Gate;
    /// let g = Gate::chi_square(0.99, 2).unwrap();
    /// assert!(g.test_ratio_of_nis(9.0) < 1.0 && g.test_ratio_of_nis(9.5) > 1.0);
    /// ```
    ///
    /// # Errors
    ///
    /// [`Error::InvalidParameter`] unless `0 < probability < 1` and `dof >= 1`.
    pub fn chi_square(probability: f64, dof: usize) -> Result<Self, Error> {
        if dof == 0 {
            return Err(Error::InvalidParameter { what: "gate dof", value: 0.0, expected: "at least 1" });
        }
        let threshold = chi_square_quantile(probability, dof as f64)?;
        Ok(Gate::ChiSquare { probability, dof, threshold })
    }

    /// A chi-square gate at `probability` sized for measurement space `O`.
    ///
    /// # Errors
    ///
    /// As [`Gate::chi_square`].
    pub fn chi_square_for<O: Space>(probability: f64) -> Result<Self, Error> {
        Self::chi_square(probability, <O::Dim as Dimension>::DIM)
    }

    /// A PX4-style sigma gate.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidParameter`] unless `sigmas` is positive and finite.
    pub fn sigma(sigmas: f64) -> Result<Self, Error> {
        if !(sigmas > 0.0 && sigmas.is_finite()) {
            return Err(Error::InvalidParameter {
                what: "gate sigmas",
                value: sigmas,
                expected: "positive and finite",
            });
        }
        Ok(Gate::Sigma { sigmas })
    }

    /// The chi-square test ratio of a NIS value (`nis / threshold`), or 0 for
    /// gates that do not test the NIS.
    pub fn test_ratio_of_nis(&self, nis: f64) -> f64 {
        match self {
            Gate::ChiSquare { threshold, .. } => nis / threshold,
            _ => 0.0,
        }
    }

    /// The test ratio of an innovation: above 1 the gate rejects it.
    pub(crate) fn test_ratio<const M: usize>(
        &self,
        y: &SVector<f64, M>,
        s: &SMatrix<f64, M, M>,
        nis: f64,
    ) -> Result<f64, Error> {
        match *self {
            Gate::Off => Ok(0.0),
            Gate::ChiSquare { dof, threshold, .. } => {
                if dof != M {
                    return Err(Error::GateDimension { gate: dof, measurement: M });
                }
                // the variants are public: a gate built by hand is checked here
                if !(threshold > 0.0 && threshold.is_finite()) {
                    return Err(Error::InvalidParameter {
                        what: "chi-square gate threshold",
                        value: threshold,
                        expected: "positive and finite",
                    });
                }
                Ok(nis / threshold)
            }
            Gate::Sigma { sigmas } => {
                if !(sigmas > 0.0 && sigmas.is_finite()) {
                    return Err(Error::InvalidParameter {
                        what: "sigma gate size",
                        value: sigmas,
                        expected: "positive and finite",
                    });
                }
                let g2 = sigmas * sigmas;
                Ok((0..M).map(|i| y[i] * y[i] / (g2 * s[(i, i)])).fold(0.0, f64::max))
            }
        }
    }
}

/// The scalar parts of an [`Innovation`], the same for every measurement
/// type: what a [`History`](crate::history::History) reports of a fusion.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Fused {
    /// `yᵀ S⁻¹ y`.
    pub nis: f64,
    /// The gate's test ratio (at most 1 passes).
    pub test_ratio: f64,
    /// Whether the gate let the measurement in.
    pub accepted: bool,
    /// The measurement's dimension (the NIS's degrees of freedom).
    pub dof: usize,
    /// `ln N(y; 0, S)`.
    pub log_likelihood: f64,
}

/// What an update did: the innovation, its covariance, the consistency
/// statistics and the gate's verdict.
///
/// `O` is the measurement space, `S` the state space.
/// Built by the back-ends only (`#[non_exhaustive]`): its `log_det` is of
/// `covariance` as the update factorised it.
#[derive(Clone, Debug)]
#[non_exhaustive]
pub struct Innovation<O: Space, S: Space> {
    /// `y = z ⊟ h(x)`, the residual of the prior.
    pub residual: Tangent<O>,
    /// `S = H P Hᵀ + R`, the residual's covariance.
    pub covariance: Cov<O>,
    /// The gain `K`, whether or not it was applied.
    pub gain: Jacobian<S, O>,
    /// The normalised innovation squared `yᵀ S⁻¹ y`.
    pub nis: f64,
    /// The gate's test ratio (1 at the gate's edge; 0 without a gate).
    pub test_ratio: f64,
    /// Whether the measurement passed the gate and was fused.
    pub accepted: bool,
    /// `ln det S`, from the factorisation the gain was solved with (NaN
    /// when unknown: [`log_likelihood`](Self::log_likelihood) then
    /// factorises `S` itself).
    pub log_det: f64,
}

impl<O, S, const M: usize, const D: usize> Innovation<O, S>
where
    O: State<Dim = Const<M>>,
    S: State<Dim = Const<D>>,
{
    /// `log N(y; 0, S)`, the measurement's log-likelihood under the prior.
    pub fn log_likelihood(&self) -> f64 {
        let log_det = if self.log_det.is_nan() {
            match Ldl::new(&self.covariance) {
                Some(f) => f.log_det(),
                None => return f64::NEG_INFINITY,
            }
        } else {
            self.log_det
        };
        -0.5 * (self.nis + log_det + M as f64 * (2.0 * std::f64::consts::PI).ln())
    }

    /// The scalar parts of the report, the same for every measurement type
    /// (what a [`History`](crate::history::History) returns).
    pub fn fused(&self) -> Fused {
        Fused {
            nis: self.nis,
            test_ratio: self.test_ratio,
            accepted: self.accepted,
            dof: M,
            log_likelihood: self.log_likelihood(),
        }
    }

    /// The likelihood `N(y; 0, S)`.
    pub fn likelihood(&self) -> f64 {
        self.log_likelihood().exp()
    }

    /// The residual scaled by `L⁻¹` (`S = L Lᵀ`): white with unit variance
    /// when the filter is consistent. The innovation checks use it.
    pub fn normalized_residual(&self) -> SVector<f64, M> {
        match Ldl::new(&self.covariance) {
            Some(f) => f.whiten(&self.residual),
            None => SVector::<f64, M>::from_element(f64::NAN),
        }
    }
}
