//! Covariance limits around any back-end.

use crate::error::Error;
use crate::filter::{Belief, Estimator, Predict, PredictStep, Step, Update};
use crate::innovation::Innovation;
use crate::model::{Measurement, Process};
use crate::space::State;
use nalgebra::{Const, SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// A back-end whose variances are kept within per-state limits after every
/// prediction and update ([`Belief::bounded`]): the covariance hygiene a
/// long run needs (PX4 EKF2 constrains its variances the same way), for any
/// filter, composable with a [`History`](crate::history::History) or a
/// smoother like the filter it wraps.
///
/// ```
/// use estim_core::{Bounded, Ekf, Estimator, LinearModel, Predict, NO_INPUT};
/// use nalgebra::{Matrix1, Vector1};
///
/// let walk = LinearModel::without_control(Matrix1::new(1.0), Matrix1::new(1.0)).unwrap();
/// let inner = Ekf::new(Vector1::new(0.0), Matrix1::new(1.0)).unwrap();
/// let mut f = Bounded::new(inner, Vector1::new(0.0), Vector1::new(3.0)).unwrap();
/// for _ in 0..10 {
///     f.predict(&walk, &NO_INPUT, 1.0).unwrap();
/// }
/// assert_eq!(f.covariance()[0], 3.0); // 11 without the ceiling
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Snapshot<F, D>")]
pub struct Bounded<F, const D: usize> {
    inner: F,
    floor: SVector<f64, D>,
    #[serde(with = "ceiling_or_none")]
    ceiling: SVector<f64, D>,
}

/// A [`Bounded`] as serialised, before it is checked.
#[derive(Deserialize)]
struct Snapshot<F, const D: usize> {
    inner: F,
    floor: SVector<f64, D>,
    #[serde(with = "ceiling_or_none")]
    ceiling: SVector<f64, D>,
}

/// Ceilings as serialised: `null` for none (an infinite ceiling), since
/// JSON has no infinity.
mod ceiling_or_none {
    use nalgebra::SVector;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer, const D: usize>(c: &SVector<f64, D>, s: S) -> Result<S::Ok, S::Error> {
        let entries: Vec<Option<f64>> = c.iter().map(|v| (*v != f64::INFINITY).then_some(*v)).collect();
        entries.serialize(s)
    }

    pub fn deserialize<'de, De: Deserializer<'de>, const D: usize>(d: De) -> Result<SVector<f64, D>, De::Error> {
        let entries = Vec::<Option<f64>>::deserialize(d)?;
        if entries.len() != D {
            return Err(serde::de::Error::invalid_length(entries.len(), &"one ceiling per tangent index"));
        }
        Ok(SVector::from_iterator(entries.into_iter().map(|v| v.unwrap_or(f64::INFINITY))))
    }
}

/// A snapshot read back has limits [`Bounded::new`] would take. The
/// wrapped filter checks its own snapshot; its variances are not held to
/// the limits again (they were applied by the run that wrote it, and a
/// ceiling met by scaling may sit an ulp above itself).
impl<F, const D: usize> TryFrom<Snapshot<F, D>> for Bounded<F, D> {
    type Error = Error;
    fn try_from(s: Snapshot<F, D>) -> Result<Self, Error> {
        check_limits(&s.floor, &s.ceiling)?;
        Ok(Self { inner: s.inner, floor: s.floor, ceiling: s.ceiling })
    }
}

/// Every floor finite and non-negative, every ceiling at least its floor.
fn check_limits<const D: usize>(floor: &SVector<f64, D>, ceiling: &SVector<f64, D>) -> Result<(), Error> {
    for i in 0..D {
        let (lo, hi) = (floor[i], ceiling[i]);
        if !(lo.is_finite() && lo >= 0.0 && !hi.is_nan() && hi >= lo) {
            return Err(Error::InvalidParameter {
                what: "variance limits",
                value: if lo.is_finite() { hi } else { lo },
                expected: "0 <= floor <= ceiling, floor finite",
            });
        }
    }
    Ok(())
}

impl<F, S, const D: usize> Bounded<F, D>
where
    F: Estimator<State = S>,
    S: State<Dim = Const<D>>,
{
    /// `inner` with variance floors and ceilings per tangent index.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidParameter`] unless every limit is finite (a ceiling
    /// may be infinite), non-negative, and each floor at most its ceiling.
    pub fn new(inner: F, floor: SVector<f64, D>, ceiling: SVector<f64, D>) -> Result<Self, Error> {
        check_limits(&floor, &ceiling)?;
        let mut out = Self { inner, floor, ceiling };
        out.apply();
        Ok(out)
    }

    /// The wrapped filter.
    pub fn inner(&self) -> &F {
        &self.inner
    }

    /// The floors and ceilings.
    pub fn limits(&self) -> (&SVector<f64, D>, &SVector<f64, D>) {
        (&self.floor, &self.ceiling)
    }

    fn apply(&mut self) {
        let b = self.inner.belief();
        let p = b.covariance();
        if (0..D).any(|i| p[(i, i)] < self.floor[i] || p[(i, i)] > self.ceiling[i]) {
            let bounded = b.bounded(&self.floor, &self.ceiling);
            self.inner.restore(bounded);
        }
    }
}

impl<F, S, const D: usize> Estimator for Bounded<F, D>
where
    F: Estimator<State = S>,
    S: State<Dim = Const<D>>,
{
    type State = S;
    fn belief(&self) -> &Belief<S> {
        self.inner.belief()
    }
    fn belief_mut(&mut self) -> &mut Belief<S> {
        self.inner.belief_mut()
    }
    /// Resets the wrapped filter, then applies the limits.
    fn reset(&mut self, x: S, p: SMatrix<f64, D, D>) -> Result<(), Error> {
        self.inner.reset(x, p)?;
        self.apply();
        Ok(())
    }
    /// Restores the wrapped filter, then applies the limits.
    fn restore(&mut self, belief: Belief<S>) {
        self.inner.restore(belief);
        self.apply();
    }
}

impl<F, S, P, const D: usize> Predict<P> for Bounded<F, D>
where
    F: Predict<P, State = S>,
    S: State<Dim = Const<D>>,
    P: Process<State = S>,
{
    fn predict(&mut self, process: &P, u: &P::Input, dt: f64) -> Result<(), Error> {
        self.inner.predict(process, u, dt)?;
        self.apply();
        Ok(())
    }
}

impl<F, S, P, const D: usize> PredictStep<P> for Bounded<F, D>
where
    F: PredictStep<P, State = S>,
    S: State<Dim = Const<D>>,
    P: Process<State = S>,
{
    fn predict_step(&mut self, process: &P, u: &P::Input, dt: f64) -> Result<Step<S>, Error> {
        let mut step = self.inner.predict_step(process, u, dt)?;
        self.apply();
        step.to = self.inner.belief().clone();
        Ok(step)
    }
}

impl<F, S, M, const D: usize> Update<M> for Bounded<F, D>
where
    F: Update<M> + Estimator<State = S>,
    S: State<Dim = Const<D>>,
    M: Measurement<S>,
{
    fn update(&mut self, m: &M, z: &M::Output) -> Result<Innovation<M::Output, S>, Error> {
        let report = self.inner.update(m, z)?;
        self.apply();
        Ok(report)
    }
}
