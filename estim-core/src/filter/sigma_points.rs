//! Sigma-point sets for the unscented transform, drawn on the manifold.
//!
//! Points are `x ⊞ (±columns of L)` with `L Lᵀ = c P` (lower Cholesky
//! factor), their mean is taken on the manifold and residuals use `⊟`.
//!
//! # References
//!
//! - Julier and Uhlmann, "A New Extension of the Kalman Filter to Nonlinear
//!   Systems", SPIE AeroSense (1997): the symmetric set with weight κ.
//! - Van der Merwe, *Sigma-Point Kalman Filters for Probabilistic Inference
//!   in Dynamic State-Space Models*, PhD thesis (2004), eqs. 3.164-3.168: the
//!   scaled set with α, β, κ.
//! - Hauberg, Lauze and Pedersen, "Unscented Kalman Filtering on Riemannian
//!   Manifolds", J. Math. Imaging Vis. 46 (2013): means on the manifold.

use crate::error::Error;
use crate::space::{Space, State, is_curved};
use nalgebra::{Const, SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// Which sigma-point set a [`Ukf`](crate::Ukf) draws.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum SigmaPoints {
    /// Van der Merwe's scaled set: `λ = α²(n + κ) - n`.
    Merwe {
        /// Spread of the points around the mean (small, e.g. 1e-3 to 1).
        alpha: f64,
        /// Prior knowledge of the distribution (2 is optimal for Gaussians).
        beta: f64,
        /// Secondary scaling (usually 0 or 3 - n).
        kappa: f64,
    },
    /// Julier's symmetric set with centre weight `κ / (n + κ)`.
    Julier {
        /// The centre point's weight parameter.
        kappa: f64,
    },
}

/// The weights of a `2n + 1` point set: centre mean and covariance weights,
/// and the one weight every other point shares.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Weights {
    /// The scale `c = n + λ` of the covariance the points span.
    pub scale: f64,
    /// Mean weight of the centre point.
    pub mean0: f64,
    /// Covariance weight of the centre point.
    pub cov0: f64,
    /// Weight of each of the other `2n` points (mean and covariance alike).
    pub other: f64,
}

impl SigmaPoints {
    /// Van der Merwe's scaled sigma points.
    pub fn merwe(alpha: f64, beta: f64, kappa: f64) -> Self {
        SigmaPoints::Merwe { alpha, beta, kappa }
    }

    /// Julier's sigma points.
    pub fn julier(kappa: f64) -> Self {
        SigmaPoints::Julier { kappa }
    }

    /// The weights for an `n`-dimensional tangent space.
    ///
    /// ```
    /// use estim_core::sigma_points::SigmaPoints;
    /// // filterpy's MerweScaledSigmaPoints(3, alpha=0.5, beta=2, kappa=0)
    /// let w = SigmaPoints::merwe(0.5, 2.0, 0.0).weights(3).unwrap();
    /// assert!((w.mean0 + 3.0).abs() < 1e-12 && (w.cov0 + 0.25).abs() < 1e-12);
    /// assert!((w.other - 2.0 / 3.0).abs() < 1e-12);
    /// ```
    ///
    /// # Errors
    ///
    /// [`Error::InvalidParameter`] when a parameter is not finite, `alpha`
    /// is not positive, `beta` is negative, or `n + λ <= 0`.
    pub fn weights(&self, n: usize) -> Result<Weights, Error> {
        match *self {
            SigmaPoints::Merwe { alpha, beta, kappa } => {
                if !(alpha > 0.0 && alpha.is_finite()) {
                    return Err(Error::InvalidParameter {
                        what: "alpha",
                        value: alpha,
                        expected: "positive and finite",
                    });
                }
                if !kappa.is_finite() {
                    return Err(Error::InvalidParameter { what: "kappa", value: kappa, expected: "finite" });
                }
                // β adds prior knowledge of the distribution's kurtosis to the
                // centre's covariance weight: 0 and above (2 for a Gaussian,
                // van der Merwe 2004); a negative β can make that weight, and
                // with it the covariance, as negative as β is large
                if !(beta >= 0.0 && beta.is_finite()) {
                    return Err(Error::InvalidParameter {
                        what: "beta",
                        value: beta,
                        expected: "finite and not negative",
                    });
                }
            }
            SigmaPoints::Julier { kappa } => {
                if !kappa.is_finite() {
                    return Err(Error::InvalidParameter { what: "kappa", value: kappa, expected: "finite" });
                }
            }
        }
        let w = self.weights_unchecked(n);
        if !(w.scale > 0.0 && w.scale.is_finite()) {
            return Err(Error::InvalidParameter { what: "n + lambda", value: w.scale, expected: "positive" });
        }
        Ok(w)
    }

    /// The weights' formulas without the parameter checks, for parameters
    /// [`SigmaPoints::weights`] has already accepted.
    pub(crate) fn weights_unchecked(&self, n: usize) -> Weights {
        let n = n as f64;
        let (scale, mean0, cov0) = match *self {
            SigmaPoints::Merwe { alpha, beta, kappa } => {
                let lambda = alpha * alpha * (n + kappa) - n;
                let scale = n + lambda;
                let mean0 = lambda / scale;
                (scale, mean0, mean0 + 1.0 - alpha * alpha + beta)
            }
            SigmaPoints::Julier { kappa } => {
                let scale = n + kappa;
                (scale, kappa / scale, kappa / scale)
            }
        };
        Weights { scale, mean0, cov0, other: 0.5 / scale }
    }
}

/// A drawn set: the centre and the points along `±` each column of `L`.
/// Stored in arrays, so drawing allocates nothing.
#[derive(Clone, Debug)]
pub(crate) struct SigmaSet<T, const D: usize> {
    pub center: T,
    pub plus: [T; D],
    pub minus: [T; D],
}

impl<T, const D: usize> SigmaSet<T, D> {
    /// `x ⊞ (±columns of chol(c P))`.
    pub fn draw(x: &T, p: &SMatrix<f64, D, D>, w: &Weights) -> Result<Self, Error>
    where
        T: State<Dim = Const<D>>,
    {
        let l = (p * w.scale)
            .cholesky()
            .ok_or(Error::NotPositiveDefinite { what: "covariance P (sigma points)" })?
            .unpack();
        Ok(SigmaSet {
            center: x.clone(),
            plus: std::array::from_fn(|i| x.oplus(&l.column(i).into_owned())),
            minus: std::array::from_fn(|i| x.oplus(&(-l.column(i).into_owned()))),
        })
    }

    /// Each point through `g`.
    pub fn map<U>(&self, mut g: impl FnMut(&T) -> U) -> SigmaSet<U, D> {
        SigmaSet {
            center: g(&self.center),
            plus: std::array::from_fn(|i| g(&self.plus[i])),
            minus: std::array::from_fn(|i| g(&self.minus[i])),
        }
    }

    /// `Σ w_i (X_i ⊟ m)` with the given centre weight.
    fn weighted_deviation<const N: usize>(&self, m: &T, w0: f64, w: f64) -> SVector<f64, N>
    where
        T: State<Dim = Const<N>>,
    {
        let mut d = self.center.ominus(m) * w0;
        for i in 0..D {
            d += (self.plus[i].ominus(m) + self.minus[i].ominus(m)) * w;
        }
        d
    }

    /// The weighted mean on the manifold: starting at the centre point,
    /// `m ← m ⊞ Σ w_i (X_i ⊟ m)` until the step vanishes. On flat spaces and
    /// angles one step is exact (it is the mean around the first point that
    /// filterpy takes); rotations iterate.
    pub fn mean<const N: usize>(&self, w: &Weights) -> T
    where
        T: State<Dim = Const<N>>,
    {
        let curved = is_curved::<T>();
        let mut m = self.center.clone();
        for _ in 0..if curved { 20 } else { 1 } {
            let d = self.weighted_deviation(&m, w.mean0, w.other);
            m = m.oplus(&d);
            m.normalize();
            if d.norm() < 1e-13 {
                break;
            }
        }
        m
    }

    /// `X_i ⊟ m` for every point: each residual computed once, then shared
    /// by the covariance and the cross-covariance.
    pub fn deviations<const N: usize>(&self, m: &T) -> SigmaSet<SVector<f64, N>, D>
    where
        T: State<Dim = Const<N>>,
    {
        self.map(|x| x.ominus(m))
    }
}

impl<const N: usize, const D: usize> SigmaSet<SVector<f64, N>, D> {
    /// `Σ wc_i a_i b_iᵀ` over two deviation sets drawn from the same points.
    pub fn covariance<const K: usize>(&self, other: &SigmaSet<SVector<f64, K>, D>, w: &Weights) -> SMatrix<f64, N, K> {
        let mut c = self.center * other.center.transpose() * w.cov0;
        for i in 0..D {
            c += (self.plus[i] * other.plus[i].transpose() + self.minus[i] * other.minus[i].transpose()) * w.other;
        }
        c
    }
}

impl<T: Space, const D: usize> SigmaSet<T, D> {
    /// Whether every point is finite.
    pub fn all_finite(&self) -> bool {
        self.center.is_finite() && self.plus.iter().chain(self.minus.iter()).all(Space::is_finite)
    }
}
