//! The extended Kalman filter carried in U-D factors: the square-root
//! option.

use crate::error::Error;
use crate::filter::linearized::{diagnose_update, gain, innovation_products, with_linearized_process};
use crate::filter::{Belief, Estimator, Predict, PredictStep, Step, Update};
use crate::innovation::Innovation;
use crate::jacobian::measurement_jacobian;
use crate::linalg::{
    all_finite, bierman, check_diagonal, check_dt, check_noise, check_process_noise, thornton, ud_factor, ud_product,
    ud_valid, unit_upper, unit_upper_solve,
};
use crate::model::{Measurement, Process};
use crate::space::{Cov, Dimension, Space, State};
use nalgebra::{Const, SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// The extended Kalman filter with its covariance carried as U-D factors,
/// `P = U D Uᵀ` (unit upper triangular `U`, diagonal `D ≥ 0`): the
/// square-root filter of the aerospace and GNSS heritage, for users who
/// need its numerics.
///
/// The same models as [`Ekf`](crate::Ekf), the same `F` and `H` (the
/// model's, or derived), and the same estimate to rounding; what differs is
/// how `P` is carried:
///
/// - **predict**: Thornton's modified weighted Gram-Schmidt gives the
///   factors of `F P Fᵀ + Q` from those of `P` and of `Q`;
/// - **update**: the reading is decorrelated (`R = U_R D_R U_Rᵀ`, then
///   `U_R⁻¹ z` has independent components) and fused one component at a
///   time by Bierman's scalar update, which rescales `D` by ratios of sums
///   of non-negative terms.
///
/// `D` can therefore never turn negative, and a prior far larger than the
/// noise (a first GPS fix on a filter started at `1e10`) keeps the noise's
/// contribution to rounding, with no special path, for noise-to-prior
/// ratios down to about `1e-300` (where the noise nears the subnormals).
/// [`Estimator::covariance`] is `U D Uᵀ`, formed after each step.
///
/// The gate, the NIS and the reported [`Innovation`] (`S`, the batch gain
/// `K = P Hᵀ S⁻¹`) are computed from `P` as [`Ekf`](crate::Ekf) computes
/// them; the correction applied is the sequential updates' (the same to
/// rounding).
///
/// # Cost
///
/// Predict `O(D³)`: `F U` (`D³`) and the orthogonalisation (`2 D³`), where
/// [`Ekf`](crate::Ekf) skips `F`'s zeros; update `O(D² M)` for the scalar
/// updates plus `U D Uᵀ` (`D³ / 6`). `docs/performance.md` gives the
/// measured cost beside [`Ekf`](crate::Ekf)'s on the robot and drone
/// benches.
///
/// # Errors
///
/// Those of [`Ekf`](crate::Ekf), for the same inputs: a failed call changes
/// nothing. A covariance or noise that passes the checks always factors
/// (one only semi-definite to within their `1e-12` is factored with their
/// jitter).
///
/// # References
///
/// - Bierman, *Factorization Methods for Discrete Sequential Estimation*
///   (1977), ch. V and VI.
/// - Thornton and Bierman, "Gram-Schmidt algorithms for covariance
///   propagation", Int. J. Control 25(2) (1977).
/// - Grewal and Andrews, *Kalman Filtering: Theory and Practice* (4th ed.,
///   2015), ch. 6.
///
/// ```
/// use estim_core::{Estimator, LinearSensor, UdEkf, Update};
/// use nalgebra::{Matrix1, Matrix1x2, Matrix2, Vector1, Vector2};
///
/// // a prior 1e18 times the noise: the posterior variance is R's, not 0
/// let mut f = UdEkf::new(Vector2::zeros(), Matrix2::new(1e10, 0.5, 0.5, 1.0)).unwrap();
/// let gps = LinearSensor::new(Matrix1x2::new(1.0, 0.0), Matrix1::new(1e-8)).unwrap();
/// f.update(&gps, &Vector1::new(1.0)).unwrap();
/// assert!((f.covariance()[(0, 0)] - 1e-8).abs() < 1e-12 * 1e-8);
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Snapshot<S>")]
pub struct UdEkf<S: State> {
    belief: Belief<S>,
    /// `U` above the diagonal, `D` on it; `None` after the belief was
    /// written through [`Estimator::belief_mut`], until the next step
    /// factors it (and a snapshot then has no `factors`).
    #[serde(skip_serializing_if = "Option::is_none")]
    factors: Option<Cov<S>>,
}

/// A [`UdEkf`] as serialised, before it is checked.
#[derive(Deserialize)]
struct Snapshot<S: State> {
    belief: Belief<S>,
    // a named default: `#[serde(default)]` would ask `S: Default`
    #[serde(default = "no_factors")]
    factors: Option<Cov<S>>,
}

fn no_factors<T>() -> Option<T> {
    None
}

/// A snapshot read back holds factors as the filter keeps them (finite,
/// `D ≥ 0`, zeros below the diagonal), or is refused. The belief is what
/// the snapshot says: factors whose product is not its covariance (to
/// `1e-12` of its largest entry; a snapshot whose `P` was edited by hand,
/// say) are dropped, as are absent ones, and the next step factors the
/// belief. Factors that agree travel on, so that a restored filter
/// continues bit for bit.
impl<S: State> TryFrom<Snapshot<S>> for UdEkf<S> {
    type Error = Error;
    fn try_from(s: Snapshot<S>) -> Result<Self, Error> {
        let factors = match s.factors {
            Some(ud) => <S::Dim as Dimension>::ud_factors_of(UD_FACTORS, &ud, s.belief.covariance())?.then_some(ud),
            None => None,
        };
        Ok(Self { belief: s.belief, factors })
    }
}

/// The name a snapshot's malformed factors are refused under.
const UD_FACTORS: &str = "U-D factors of P";

impl<S: State<Dim = Const<D>>, const D: usize> UdEkf<S> {
    /// A filter at estimate `x0` with covariance `p0`.
    ///
    /// # Errors
    ///
    /// As [`Belief::new`].
    pub fn new(x0: S, p0: SMatrix<f64, D, D>) -> Result<Self, Error> {
        let belief = Belief::new(x0, p0)?;
        let factors = ud_factor(&p0).ok_or(Error::NotPositiveDefinite { what: "covariance P" })?;
        Ok(Self { belief, factors: Some(factors) })
    }

    /// `U` and `D` of `P = U D Uᵀ`: `U` unit upper triangular, `D` the
    /// diagonal as a vector. `O(D²)`, or `D³ / 6` after the belief was
    /// written through [`Estimator::belief_mut`] (the factors are formed
    /// then).
    ///
    /// # Errors
    ///
    /// [`Error::NotPositiveDefinite`] when a belief written since the last
    /// step does not factor, which a belief (checked on every way in)
    /// always does: kept for safety, not expected.
    pub fn factors(&self) -> Result<(SMatrix<f64, D, D>, SVector<f64, D>), Error> {
        let ud = self.current_factors()?;
        Ok((unit_upper(&ud), ud.diagonal()))
    }

    /// The factors carried, or those of the belief written last.
    fn current_factors(&self) -> Result<SMatrix<f64, D, D>, Error> {
        match self.factors {
            Some(ud) => Ok(ud),
            None => ud_factor(self.belief.covariance()).ok_or(Error::NotPositiveDefinite { what: "covariance P" }),
        }
    }
}

impl<S: State> Estimator for UdEkf<S> {
    type State = S;
    fn belief(&self) -> &Belief<S> {
        &self.belief
    }
    /// The belief to write; the factors are formed again from what is
    /// written, at the next step (`D³ / 6`).
    fn belief_mut(&mut self) -> &mut Belief<S> {
        self.factors = None;
        &mut self.belief
    }
    /// Puts back a belief; the factors (of `P` alone) are kept when its
    /// covariance is the one the filter holds, and formed again at the next
    /// step otherwise.
    fn restore(&mut self, belief: Belief<S>) {
        if belief.covariance() != self.belief.covariance() {
            self.factors = None;
        }
        self.belief = belief;
    }
}

impl<S: State<Dim = Const<D>>, const D: usize> UdEkf<S> {
    /// The prediction, then `then` on the `F` it used.
    #[inline(always)]
    fn predict_then<P, R>(
        &mut self,
        process: &P,
        u: &P::Input,
        dt: f64,
        then: impl FnOnce(&SMatrix<f64, D, D>) -> R,
    ) -> Result<R, Error>
    where
        P: Process<State = S>,
    {
        check_dt(dt)?;
        let ud = self.current_factors()?;
        let factors = &mut self.factors;
        with_linearized_process(&mut self.belief, process, u, dt, |belief, mut fx, f, _, q| {
            check_process_noise(q)?;
            let qud = ud_factor(q).ok_or(Error::NotPositiveDefinite { what: "process noise Q" })?;
            fx.normalize();
            let next = thornton(&ud, f, &qud);
            if !fx.is_finite() {
                return Err(Error::NonFinite { what: "predicted state" });
            }
            if !all_finite(next.as_slice()) {
                return Err(if !all_finite(f.as_slice()) {
                    Error::NonFinite { what: "process Jacobian F" }
                } else {
                    Error::NonFinite { what: "predicted covariance P" }
                });
            }
            let p = ud_product(&next);
            if !all_finite(p.as_slice()) {
                return Err(Error::NonFinite { what: "predicted covariance P" });
            }
            belief.set_unchecked(fx, p);
            *factors = Some(next);
            Ok(then(f))
        })
    }
}

impl<S, P, const D: usize> Predict<P> for UdEkf<S>
where
    S: State<Dim = Const<D>>,
    P: Process<State = S>,
{
    fn predict(&mut self, process: &P, u: &P::Input, dt: f64) -> Result<(), Error> {
        self.predict_then(process, u, dt, |_| ())
    }
}

impl<S, P, const D: usize> PredictStep<P> for UdEkf<S>
where
    S: State<Dim = Const<D>>,
    P: Process<State = S>,
{
    fn predict_step(&mut self, process: &P, u: &P::Input, dt: f64) -> Result<Step<S>, Error> {
        let from = self.belief.clone();
        let f = self.predict_then(process, u, dt, |f| *f)?;
        Ok(Step::linearized(from, &f, self.belief.clone()))
    }
}

impl<S, M, const D: usize, const MD: usize> Update<M> for UdEkf<S>
where
    S: State<Dim = Const<D>>,
    M: Measurement<S>,
    M::Output: State<Dim = Const<MD>>,
{
    fn update(&mut self, m: &M, z: &M::Output) -> Result<Innovation<M::Output, S>, Error> {
        let ud = self.current_factors()?;
        let x = self.belief.state();
        let r = m.noise(x);
        let (hx, h) = measurement_jacobian::<S, M, D, MD>(m, x);
        check_noise("measurement noise R", &r)?;
        let y = z.ominus(&hx);
        // the gate, the NIS and the report from P, as the Ekf has them
        let (pxz, s) = innovation_products(self.belief.covariance(), &h, &r);
        let g = gain(&pxz, s, &y, &m.gate()).map_err(|e| diagnose_update(z, &hx, &h, &r, e))?;
        let report = g.report(y);
        if !g.accepted() {
            return Ok(report);
        }
        // decorrelate: R = U_R D_R U_Rᵀ, and U_R⁻¹ (z - h(x)) = U_R⁻¹ H δ + v
        // with cov(v) = D_R, one scalar reading per component
        let rud = ud_factor(&r).ok_or(Error::NotPositiveDefinite { what: "measurement noise R" })?;
        let diagonal = (0..MD).all(|i| (0..MD).all(|j| i == j || r[(i, j)] == 0.0));
        let (hw, yw) = if diagonal { (h, y) } else { (unit_upper_solve(&rud, &h), unit_upper_solve(&rud, &y)) };
        let mut next = ud;
        let mut dx = SVector::<f64, D>::zeros();
        for c in 0..MD {
            let row = hw.row(c).transpose();
            let innovation = yw[c] - row.dot(&dx);
            let k = bierman(&mut next, &row, rud[(c, c)]);
            dx += k * innovation;
        }
        let x = self.belief.state().oplus(&dx);
        if !x.is_finite() {
            return Err(diagnose_update(z, &hx, &h, &r, Error::NonFinite { what: "updated state" }));
        }
        if !ud_valid(&next) {
            return Err(diagnose_update(z, &hx, &h, &r, Error::NonFinite { what: "updated covariance P" }));
        }
        let p = ud_product(&next);
        if !all_finite(p.as_slice()) {
            return Err(Error::NonFinite { what: "updated covariance P" });
        }
        check_diagonal("updated covariance P", &p)?;
        self.belief.set_unchecked(x, p);
        self.factors = Some(next);
        Ok(report)
    }
}
