//! Scoring filter variants on a simulated scenario: RMSE per named field,
//! NEES and NIS against their chi-square bands, time per step.
//!
//! A trial's loop stays the caller's (each scenario simulates and feeds its
//! filters its own way); a [`Scorecard`] collects what the loop shows it and
//! prints one table row per method, and [`MonteCarlo`] runs the trials:
//! each from its own seeded generator, across the cores, with the same
//! table on any number of threads. [`Belief::sampler`] draws a trial's
//! truth from a prior. With `N` Monte-Carlo trials the average
//! NEES at each step should lie inside the band of `χ²(N·D)/N`; a filter
//! that is consistent on average but not step by step shows it in the
//! "steps in band" column.
//!
//! # Example
//!
//! ```
//! use estim_core::evaluate::Scorecard;
//! use estim_core::{Belief, Estimator, Kf, LinearModel, LinearSensor, Predict, Update, NO_INPUT};
//! use nalgebra::{Const, Matrix1, Vector1};
//!
//! let still = LinearModel::without_control(Matrix1::new(1.0), Matrix1::new(0.0)).unwrap();
//! let sensor = LinearSensor::new(Matrix1::new(1.0), Matrix1::new(1.0)).unwrap();
//! let mut card = Scorecard::<Vector1<f64>>::new(&["kf"]);
//! for trial in 0..3 {
//!     let truth = Vector1::new(1.0);
//!     let mut f = Kf::new(Vector1::new(0.0), Matrix1::new(1.0)).unwrap();
//!     for k in 0..5 {
//!         f.predict(&still, &NO_INPUT, 1.0).unwrap();
//!         let z = Vector1::new(1.0 + 0.3 * ((trial * 5 + k) as f64).sin());
//!         let report = f.update(&sensor, &z).unwrap();
//!         card.innovation(0, &report);
//!         card.estimate(0, k, &truth, f.belief()).unwrap();
//!     }
//! }
//! let summary = card.summary(0.95).unwrap();
//! assert_eq!(summary[0].trials, 3);
//! assert_eq!(summary[0].rmse.len(), 1); // one field, "value"
//! println!("{}", card.table(0.95).unwrap());
//! ```

use crate::chi_square::chi_square_quantile;
use crate::error::Error;
use crate::filter::Belief;
use crate::innovation::Innovation;
use crate::space::{Space, State};
use nalgebra::Const;
use std::fmt::Write as _;
use std::time::Duration;

mod monte_carlo;
pub use monte_carlo::MonteCarlo;

/// `eᵀ P⁻¹ e` for the error `e = truth ⊟ x`: the normalised estimation
/// error squared, `χ²(D)` when the filter is consistent.
///
/// # Errors
///
/// [`Error::NotPositiveDefinite`] when `P` cannot be factored,
/// [`Error::NonFinite`] for a non-finite truth.
pub fn nees<S: State<Dim = Const<D>>, const D: usize>(truth: &S, belief: &Belief<S>) -> Result<f64, Error> {
    if !truth.is_finite() {
        return Err(Error::NonFinite { what: "true state" });
    }
    let e = truth.ominus(belief.state());
    let chol = belief.covariance().cholesky().ok_or(Error::NotPositiveDefinite { what: "covariance P" })?;
    Ok(e.dot(&chol.solve(&e)))
}

/// What one method accumulated.
#[derive(Clone, Debug, Default)]
struct Tally {
    name: String,
    /// per step: (sum of NEES over trials, count)
    nees: Vec<(f64, usize)>,
    /// per field: sum of squared errors, and the number of estimates
    squared: Vec<f64>,
    estimates: usize,
    /// sum of NIS, sum of their degrees of freedom, count
    nis: (f64, usize, usize),
    time: Duration,
    timed_steps: usize,
    trials: usize,
    failures: usize,
}

/// Collects estimates, innovations and timings of several methods over
/// Monte-Carlo trials, for a table.
#[derive(Clone, Debug)]
pub struct Scorecard<S: Space> {
    tallies: Vec<Tally>,
    _space: std::marker::PhantomData<S>,
}

/// A band and the value it is tested on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Banded {
    /// The average.
    pub value: f64,
    /// The lower end of the band.
    pub low: f64,
    /// The upper end of the band.
    pub high: f64,
}

impl Banded {
    /// Whether the value lies in the band.
    pub fn inside(&self) -> bool {
        (self.low..=self.high).contains(&self.value)
    }
}

/// One method's scores.
#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    /// The method's name.
    pub name: String,
    /// RMSE per named field of the state (a field's error is the norm of its
    /// tangent block, so an attitude's is its rotation angle), in order.
    pub rmse: Vec<(&'static str, f64)>,
    /// Average NEES over all steps and trials, against the band of one
    /// step's average over the trials, `χ²(N D)/N` for `N` trials. (Not the
    /// band of all estimates pooled: a run's errors are correlated in time,
    /// so pooling them would give a band far too narrow.)
    pub nees: Option<Banded>,
    /// Each step's NEES averaged over the trials that reached it.
    pub nees_by_step: Vec<f64>,
    /// Steps whose NEES averaged over trials lies in its band, and the
    /// number of steps.
    pub steps_in_band: (usize, usize),
    /// Average NIS against its band: every innovation pooled (a consistent
    /// filter's innovations are white, so they are independent) and the
    /// band from their summed degrees of freedom.
    pub nis: Option<Banded>,
    /// Wall time per recorded step.
    pub time_per_step: Option<Duration>,
    /// Trials recorded (estimates recorded at step 0).
    pub trials: usize,
    /// Failures recorded with [`Scorecard::failure`].
    pub failures: usize,
}

impl<S: State> Scorecard<S> {
    /// A scorecard for the methods named, in the order they will be
    /// referred to by index.
    pub fn new(methods: &[&str]) -> Self {
        let tallies = methods
            .iter()
            .map(|n| Tally { name: n.to_string(), squared: vec![0.0; S::FIELDS.len()], ..Tally::default() })
            .collect();
        Self { tallies, _space: std::marker::PhantomData }
    }

    fn tally(&mut self, method: usize) -> &mut Tally {
        let n = self.tallies.len();
        assert!(method < n, "method {method} of a scorecard of {n}");
        &mut self.tallies[method]
    }

    /// Records method `method`'s estimate at step `step` of a trial against
    /// the truth.
    ///
    /// # Errors
    ///
    /// As [`nees`]; nothing is recorded on error.
    ///
    /// # Panics
    ///
    /// When `method` is not an index of the methods named in
    /// [`Scorecard::new`] (a programming error, not bad data).
    pub fn estimate<const D: usize>(
        &mut self,
        method: usize,
        step: usize,
        truth: &S,
        belief: &Belief<S>,
    ) -> Result<f64, Error>
    where
        S: State<Dim = Const<D>>,
    {
        let value = nees(truth, belief)?;
        let e = truth.ominus(belief.state());
        let t = self.tally(method);
        if t.nees.len() <= step {
            t.nees.resize(step + 1, (0.0, 0));
        }
        t.nees[step].0 += value;
        t.nees[step].1 += 1;
        if step == 0 {
            t.trials += 1;
        }
        for (sum, field) in t.squared.iter_mut().zip(S::FIELDS) {
            *sum += e.rows(field.offset, field.dim).norm_squared();
        }
        t.estimates += 1;
        Ok(value)
    }

    /// Records an innovation report of method `method` (accepted or not).
    pub fn innovation<O: Space>(&mut self, method: usize, report: &Innovation<O, S>) {
        let dof = O::FIELDS.iter().map(|f| f.dim).sum::<usize>();
        let t = self.tally(method);
        t.nis.0 += report.nis;
        t.nis.1 += dof;
        t.nis.2 += 1;
    }

    /// Adds the time method `method` took for `steps` steps.
    pub fn time(&mut self, method: usize, elapsed: Duration, steps: usize) {
        let t = self.tally(method);
        t.time += elapsed;
        t.timed_steps += steps;
    }

    /// Counts a failed step or trial of method `method` (a filter error).
    pub fn failure(&mut self, method: usize) {
        self.tally(method).failures += 1;
    }

    /// Adds `other`'s records to this card's, as if they had been recorded
    /// here (after this card's, in that order): how the trials of a run
    /// split over threads or machines come back together. `O(steps)`.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidParameter`] when the two cards do not name the same
    /// methods in the same order (nothing is added).
    pub fn merge(&mut self, other: &Scorecard<S>) -> Result<(), Error> {
        let same = self.tallies.len() == other.tallies.len()
            && self.tallies.iter().zip(&other.tallies).all(|(a, b)| a.name == b.name);
        if !same {
            return Err(Error::InvalidParameter {
                what: "scorecard to merge",
                value: other.tallies.len() as f64,
                expected: "the same methods, in the same order",
            });
        }
        self.absorb(other);
        Ok(())
    }

    /// [`Scorecard::merge`] of a card known to name the same methods.
    fn absorb(&mut self, other: &Scorecard<S>) {
        for (t, o) in self.tallies.iter_mut().zip(&other.tallies) {
            if t.nees.len() < o.nees.len() {
                t.nees.resize(o.nees.len(), (0.0, 0));
            }
            for (a, b) in t.nees.iter_mut().zip(&o.nees) {
                a.0 += b.0;
                a.1 += b.1;
            }
            for (a, b) in t.squared.iter_mut().zip(&o.squared) {
                *a += b;
            }
            t.estimates += o.estimates;
            t.nis.0 += o.nis.0;
            t.nis.1 += o.nis.1;
            t.nis.2 += o.nis.2;
            t.time += o.time;
            t.timed_steps += o.timed_steps;
            t.trials += o.trials;
            t.failures += o.failures;
        }
    }

    /// Every method's scores, with bands at `probability`.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidParameter`] unless `0 < probability < 1`.
    pub fn summary(&self, probability: f64) -> Result<Vec<Summary>, Error> {
        let d = S::FIELDS.iter().map(|f| f.dim).sum::<usize>() as f64;
        self.tallies
            .iter()
            .map(|t| {
                let band = |sum: f64, dof: f64, n: usize| -> Result<Banded, Error> {
                    let lo = chi_square_quantile((1.0 - probability) / 2.0, dof)?;
                    let hi = chi_square_quantile((1.0 + probability) / 2.0, dof)?;
                    Ok(Banded { value: sum / n as f64, low: lo / n as f64, high: hi / n as f64 })
                };
                let by_step: Vec<f64> = t.nees.iter().filter(|s| s.1 > 0).map(|s| s.0 / s.1 as f64).collect();
                let nees = if by_step.is_empty() || t.trials == 0 {
                    None
                } else {
                    let per_step = band(0.0, d * t.trials as f64, t.trials)?;
                    let value = by_step.iter().sum::<f64>() / by_step.len() as f64;
                    Some(Banded { value, ..per_step })
                };
                let mut inside = 0;
                for (sum, n) in t.nees.iter().filter(|s| s.1 > 0) {
                    if band(*sum, d * *n as f64, *n)?.inside() {
                        inside += 1;
                    }
                }
                let nis = if t.nis.2 > 0 { Some(band(t.nis.0, t.nis.1 as f64, t.nis.2)?) } else { None };
                let rmse = S::FIELDS
                    .iter()
                    .zip(&t.squared)
                    .map(|(f, s)| (f.name, if t.estimates > 0 { (s / t.estimates as f64).sqrt() } else { f64::NAN }))
                    .collect();
                Ok(Summary {
                    name: t.name.clone(),
                    rmse,
                    nees,
                    nees_by_step: by_step,
                    steps_in_band: (inside, t.nees.iter().filter(|s| s.1 > 0).count()),
                    nis,
                    time_per_step: (t.timed_steps > 0)
                        .then(|| Duration::from_secs_f64(t.time.as_secs_f64() / t.timed_steps as f64)),
                    trials: t.trials,
                    failures: t.failures,
                })
            })
            .collect()
    }

    /// The summary as a text table: a row per method, RMSE columns by field
    /// name.
    ///
    /// # Errors
    ///
    /// As [`Scorecard::summary`].
    pub fn table(&self, probability: f64) -> Result<String, Error> {
        let rows = self.summary(probability)?;
        let mut head: Vec<String> = vec!["method".into()];
        head.extend(S::FIELDS.iter().map(|f| format!("RMSE {}", f.name)));
        head.extend(["NEES [band]", "steps in band", "NIS [band]", "time/step", "failures"].map(String::from));
        let banded = |b: &Option<Banded>| match b {
            Some(b) => format!("{:.3} [{:.3}, {:.3}]{}", b.value, b.low, b.high, if b.inside() { "" } else { " !" }),
            None => "-".into(),
        };
        let body: Vec<Vec<String>> = rows
            .iter()
            .map(|s| {
                let mut r = vec![s.name.clone()];
                r.extend(s.rmse.iter().map(|(_, v)| format!("{v:.4}")));
                r.push(banded(&s.nees));
                r.push(format!("{}/{}", s.steps_in_band.0, s.steps_in_band.1));
                r.push(banded(&s.nis));
                r.push(s.time_per_step.map_or("-".into(), |t| format!("{:.0} ns", t.as_nanos())));
                r.push(s.failures.to_string());
                r
            })
            .collect();
        let widths: Vec<usize> = (0..head.len())
            .map(|c| body.iter().map(|r| r[c].chars().count()).chain([head[c].chars().count()]).max().unwrap_or(0))
            .collect();
        let mut out = String::new();
        for row in std::iter::once(&head).chain(&body) {
            let cells: Vec<String> = row.iter().zip(&widths).map(|(c, w)| format!("{c:<w$}")).collect();
            let _ = writeln!(out, "{}", cells.join("  ").trim_end());
        }
        Ok(out)
    }
}
