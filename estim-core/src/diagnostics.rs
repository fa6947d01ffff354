//! Tuning diagnostics: the measurement noise `R` estimated from a log taken
//! while nothing moved, and a run's innovation check — is the average NIS in
//! its band, are the normalised innovations white — with a verdict on which
//! way `Q` or `R` is off.
//!
//! # References
//!
//! - Variance confidence interval from the chi-square distribution of
//!   `(n - 1) s² / σ²`: Montgomery and Runger, *Applied Statistics and
//!   Probability for Engineers* (3rd ed., 2003), 8.4.
//! - The innovation tests (average NIS against the `χ²(N m) / N` band, the
//!   whiteness test on the sample autocorrelation with its `±1.96 / √N`
//!   band): Bar-Shalom, Li and Kirubarajan, *Estimation with Applications to
//!   Tracking and Navigation* (2001), 5.4.2; Mehra, "On the identification
//!   of variances and adaptive Kalman filtering", IEEE TAC 15 (1970).

use crate::chi_square::{average_band, chi_square_quantile};
use crate::error::Error;
use crate::innovation::Innovation;
use crate::space::{Space, State};
use nalgebra::{Const, SMatrix, SVector};
use std::fmt;

/// The noise of a sensor estimated from samples of a constant quantity: the
/// sample mean, the unbiased sample covariance, and a confidence interval on
/// each variance.
///
/// # Example
///
/// ```
/// use estim_core::diagnostics::NoiseEstimate;
/// // a range read four times while the robot stood still
/// let r = NoiseEstimate::from_scalars(&[10.2, 9.9, 10.1, 9.8], 0.95).unwrap();
/// assert!((r.mean[0] - 10.0).abs() < 1e-12);
/// assert!((r.covariance[(0, 0)] - 0.1 / 3.0).abs() < 1e-12);
/// let (low, high) = r.variance_interval[0];
/// assert!(low < r.covariance[(0, 0)] && r.covariance[(0, 0)] < high);
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct NoiseEstimate<const M: usize> {
    /// How many samples went in.
    pub samples: usize,
    /// The degrees of freedom of the variance estimate (`samples - 1`, or
    /// the sum over the groups of a pooled estimate).
    pub dof: usize,
    /// The sample mean (the bias of the sensor, when the true value is known).
    pub mean: SVector<f64, M>,
    /// The unbiased sample covariance: `Σ (z - z̄)(z - z̄)ᵀ / dof`. Use it as `R`.
    pub covariance: SMatrix<f64, M, M>,
    /// For each component, the interval that covers its true variance with
    /// [`probability`](Self::probability): `(dof s² / χ²(1 - α/2; dof),
    /// dof s² / χ²(α/2; dof))`, `α = 1 - probability`.
    pub variance_interval: [(f64, f64); M],
    /// The interval's coverage probability.
    pub probability: f64,
}

impl<const M: usize> NoiseEstimate<M> {
    /// Estimates the noise from `samples` of a quantity that did not change
    /// (a sensor logged while the vehicle stood still), with intervals at
    /// `probability` (0.95 is usual).
    ///
    /// # Errors
    ///
    /// [`Error::NotEnoughData`] for fewer than two samples,
    /// [`Error::NonFinite`] for a NaN or infinite sample,
    /// [`Error::InvalidParameter`] unless `0 < probability < 1`.
    pub fn from_samples(samples: &[SVector<f64, M>], probability: f64) -> Result<Self, Error> {
        check_probability(probability)?;
        if samples.len() < 2 {
            return Err(Error::NotEnoughData { what: "a noise estimate", needed: 2, found: samples.len() });
        }
        if samples.iter().any(|z| z.iter().any(|v| !v.is_finite())) {
            return Err(Error::NonFinite { what: "noise sample" });
        }
        let n = samples.len();
        let mean = samples.iter().fold(SVector::<f64, M>::zeros(), |acc, z| acc + z) / n as f64;
        let scatter = samples.iter().fold(SMatrix::<f64, M, M>::zeros(), |acc, z| {
            let d = z - mean;
            acc + d * d.transpose()
        });
        Self::from_scatter(n, n - 1, mean, scatter, probability)
    }

    /// [`from_samples`](Self::from_samples) for rows of numbers read at run
    /// time (a CSV log), each `M` long.
    ///
    /// # Errors
    ///
    /// [`Error::Dimension`] for a row whose length is not `M` (naming what
    /// it found), and those of [`from_samples`](Self::from_samples).
    pub fn from_rows<R: AsRef<[f64]>>(rows: &[R], probability: f64) -> Result<Self, Error> {
        let mut samples = Vec::with_capacity(rows.len());
        for row in rows {
            let row = row.as_ref();
            if row.len() != M {
                return Err(Error::Dimension { what: "noise sample row", expected: M, found: row.len() });
            }
            samples.push(SVector::<f64, M>::from_column_slice(row));
        }
        Self::from_samples(&samples, probability)
    }

    fn from_scatter(
        samples: usize,
        dof: usize,
        mean: SVector<f64, M>,
        scatter: SMatrix<f64, M, M>,
        probability: f64,
    ) -> Result<Self, Error> {
        let covariance = scatter / dof as f64;
        let tail = (1.0 - probability) / 2.0;
        let lower_quantile = chi_square_quantile(tail, dof as f64)?;
        let upper_quantile = chi_square_quantile(1.0 - tail, dof as f64)?;
        let mut variance_interval = [(0.0, 0.0); M];
        for (i, interval) in variance_interval.iter_mut().enumerate() {
            *interval = (scatter[(i, i)] / upper_quantile, scatter[(i, i)] / lower_quantile);
        }
        Ok(Self { samples, dof, mean, covariance, variance_interval, probability })
    }

    /// Pools estimates of one sensor taken about different constant values
    /// (ranges to several beacons from one spot, one estimate per beacon):
    /// the scatter of each about its own mean, summed, over the summed
    /// degrees of freedom. The pooled mean is the samples-weighted mean of the
    /// means (meaningful only when the groups share their true value).
    ///
    /// # Errors
    ///
    /// [`Error::NotEnoughData`] for no estimates, [`Error::InvalidParameter`]
    /// when they were made at different probabilities.
    pub fn pool(estimates: &[NoiseEstimate<M>]) -> Result<Self, Error> {
        let first = estimates.first().ok_or(Error::NotEnoughData { what: "a pooled estimate", needed: 1, found: 0 })?;
        let probability = first.probability;
        let (mut samples, mut dof) = (0, 0);
        let mut mean = SVector::<f64, M>::zeros();
        let mut scatter = SMatrix::<f64, M, M>::zeros();
        for e in estimates {
            if (e.probability - probability).abs() > 1e-12 {
                return Err(Error::InvalidParameter {
                    what: "probability of a pooled estimate",
                    value: e.probability,
                    expected: "the same for every estimate pooled",
                });
            }
            samples += e.samples;
            dof += e.dof;
            mean += e.mean * e.samples as f64;
            scatter += e.covariance * e.dof as f64;
        }
        Self::from_scatter(samples, dof, mean / samples as f64, scatter, probability)
    }
}

impl NoiseEstimate<1> {
    /// [`from_samples`](Self::from_samples) for a scalar sensor.
    ///
    /// # Errors
    ///
    /// As [`from_samples`](Self::from_samples).
    pub fn from_scalars(samples: &[f64], probability: f64) -> Result<Self, Error> {
        let v: Vec<SVector<f64, 1>> = samples.iter().map(|&z| SVector::<f64, 1>::new(z)).collect();
        Self::from_samples(&v, probability)
    }
}

fn check_probability(probability: f64) -> Result<(), Error> {
    if probability > 0.0 && probability < 1.0 {
        Ok(())
    } else {
        Err(Error::InvalidParameter { what: "probability", value: probability, expected: "strictly between 0 and 1" })
    }
}

/// The most lags the bias test's effective sample size looks at (each costs
/// a pass over the run).
const BIAS_LAGS: usize = 250;

/// Accumulates a run's innovation reports, then tests them
/// ([`InnovationCheck::summary`]).
///
/// Feed it the reports of one sensor type in time order (one check per
/// measurement dimension; several beacons of one kind may share a check).
/// Reports the gate rejected are counted but left out of the statistics: the
/// filter did not use them.
///
/// # Example
///
/// ```
/// use estim_core::diagnostics::{InnovationCheck, Verdict};
/// use estim_core::{Ekf, LinearModel, LinearSensor, NO_INPUT, Predict, Update};
/// use nalgebra::{Matrix1, Vector1};
/// use rand::{SeedableRng, rngs::StdRng};
/// use rand_distr::{Distribution, Normal};
///
/// // a random walk read directly, but the filter believes Q is 100 times
/// // smaller than it is: it lags, and its innovations say so
/// let (q, r) = (1.0, 1.0);
/// let walk = LinearModel::without_control(Matrix1::new(1.0), Matrix1::new(q * 0.01)).unwrap();
/// let sensor = LinearSensor::new(Matrix1::new(1.0), Matrix1::new(r)).unwrap();
/// let mut f = Ekf::new(Vector1::new(0.0), Matrix1::new(1.0)).unwrap();
/// let mut check = InnovationCheck::new();
/// let mut rng = StdRng::seed_from_u64(1);
/// let mut gauss = || Normal::new(0.0, 1.0).unwrap().sample(&mut rng);
/// let mut x = 0.0;
/// for _ in 0..500 {
///     x += gauss() * q.sqrt();
///     f.predict(&walk, &NO_INPUT, 1.0).unwrap();
///     let report = f.update(&sensor, &Vector1::new(x + gauss() * r.sqrt())).unwrap();
///     check.record(&report).unwrap();
/// }
/// let summary = check.summary(5, 0.95).unwrap();
/// assert_eq!(summary.verdict, Verdict::ProcessNoiseTooSmall);
/// ```
#[derive(Clone, Debug, Default)]
pub struct InnovationCheck {
    dimension: Option<usize>,
    nis: Vec<f64>,
    /// the normalised residuals, `dimension` numbers per accepted report
    normalized: Vec<f64>,
    rejected: usize,
}

impl InnovationCheck {
    /// An empty check.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds one update's report. A rejected report only counts as rejected.
    ///
    /// # Errors
    ///
    /// [`Error::Dimension`] when the report's dimension differs from the
    /// first one recorded, [`Error::NonFinite`] for a non-finite NIS or
    /// normalised residual (an innovation covariance that is not positive
    /// definite). On error nothing is recorded.
    pub fn record<O, S, const M: usize, const D: usize>(&mut self, report: &Innovation<O, S>) -> Result<(), Error>
    where
        O: State<Dim = Const<M>>,
        S: State<Dim = Const<D>>,
    {
        self.check_dimension(M)?;
        if !report.accepted {
            self.rejected += 1;
            self.dimension = Some(M);
            return Ok(());
        }
        self.record_normalized(report.nis, report.normalized_residual().as_slice())
    }

    /// Adds one accepted update from its NIS and normalised residual
    /// (`L⁻¹ y` with `S = L Lᵀ`), for innovations computed elsewhere.
    ///
    /// # Errors
    ///
    /// As [`record`](Self::record); also [`Error::Dimension`] for an empty
    /// residual.
    pub fn record_normalized(&mut self, nis: f64, normalized: &[f64]) -> Result<(), Error> {
        if normalized.is_empty() {
            return Err(Error::Dimension { what: "normalised residual", expected: 1, found: 0 });
        }
        self.check_dimension(normalized.len())?;
        if !nis.is_finite() || normalized.iter().any(|v| !v.is_finite()) {
            return Err(Error::NonFinite { what: "innovation (NIS or normalised residual)" });
        }
        self.dimension = Some(normalized.len());
        self.nis.push(nis);
        self.normalized.extend_from_slice(normalized);
        Ok(())
    }

    /// Counts one update the gate rejected.
    pub fn record_rejected(&mut self) {
        self.rejected += 1;
    }

    fn check_dimension(&self, m: usize) -> Result<(), Error> {
        match self.dimension {
            Some(expected) if expected != m => {
                Err(Error::Dimension { what: "innovation recorded in this check", expected, found: m })
            }
            _ => Ok(()),
        }
    }

    /// The accepted reports recorded.
    pub fn len(&self) -> usize {
        self.nis.len()
    }

    /// Whether no accepted report was recorded.
    pub fn is_empty(&self) -> bool {
        self.nis.is_empty()
    }

    /// The reports the gate rejected.
    pub fn rejected(&self) -> usize {
        self.rejected
    }

    /// The NIS of each accepted report, in order.
    pub fn nis(&self) -> &[f64] {
        &self.nis
    }

    /// The normalised residuals of the accepted reports, in order,
    /// `dimension` numbers each.
    pub fn normalized(&self) -> &[f64] {
        &self.normalized
    }

    /// Tests the run: average NIS against its two-sided band at
    /// `probability`, the autocorrelation at lags `1..=lags` against
    /// `±z / √(N m)` (`z` the normal quantile at `probability`, two-sided;
    /// 1.96 at 0.95), the mean of each normalised component against its band
    /// ([`InnovationSummary::mean_band`]), and a verdict.
    ///
    /// The autocorrelation is pooled over the `m` components, each about its
    /// own mean: `ρ(l) = Σᵢ Σₖ ν̃ₖᵢ ν̃₍ₖ₊ₗ₎ᵢ / Σᵢ Σₖ ν̃ₖᵢ²`, `ν̃ = ν - ν̄`. For
    /// a 1-D sensor the band is the usual `±1.96 / √N`.
    ///
    /// # Errors
    ///
    /// [`Error::NotEnoughData`] unless more than `lags + 1` reports were
    /// accepted (and `lags >= 1`), [`Error::InvalidParameter`] unless
    /// `0 < probability < 1`.
    pub fn summary(&self, lags: usize, probability: f64) -> Result<InnovationSummary, Error> {
        check_probability(probability)?;
        if lags == 0 {
            return Err(Error::InvalidParameter { what: "lags", value: 0.0, expected: "at least 1" });
        }
        let n = self.nis.len();
        if n < lags + 2 {
            return Err(Error::NotEnoughData { what: "an innovation check", needed: lags + 2, found: n });
        }
        let m = self.dimension.unwrap_or(1);
        let average_nis = self.nis.iter().sum::<f64>() / n as f64;
        let nis_band = average_band(probability, m, n)?;
        let z = normal_quantile(probability)?;
        let mean: Vec<f64> =
            (0..m).map(|i| self.normalized.iter().skip(i).step_by(m).sum::<f64>() / n as f64).collect();
        let centred = |k: usize, i: usize| self.normalized[k * m + i] - mean[i];
        let energy: f64 = (0..n).flat_map(|k| (0..m).map(move |i| (k, i))).map(|(k, i)| centred(k, i).powi(2)).sum();
        let rho = |l: usize| {
            let s: f64 = (0..n - l)
                .flat_map(|k| (0..m).map(move |i| (k, i)))
                .map(|(k, i)| centred(k, i) * centred(k + l, i))
                .sum();
            if energy > 0.0 { s / energy } else { 0.0 }
        };
        let autocorrelation: Vec<f64> = (1..=lags).map(rho).collect();
        let correlation_band = z / ((n * m) as f64).sqrt();
        let nis_level = if average_nis > nis_band.1 {
            Level::High
        } else if average_nis < nis_band.0 {
            Level::Low
        } else {
            Level::InBand
        };
        let lag1 = autocorrelation[0];
        let correlation = if lag1 > correlation_band {
            Correlation::Positive
        } else if lag1 < -correlation_band {
            Correlation::Negative
        } else {
            Correlation::White
        };
        // the mean's band: its sample std about the mean, over the effective
        // sample size of a correlated series, N / (1 + 2 Σ ρ(l)), the sum
        // taken over the initial run of positive lags (as far as N / 4 or
        // `BIAS_LAGS`, whichever is fewer), however few lags were asked for
        let mut correlation_sum = 0.0;
        for l in 1..=(n / 4).clamp(1, BIAS_LAGS.max(lags)) {
            let r = if l <= lags { autocorrelation[l - 1] } else { rho(l) };
            if r <= 0.0 {
                break;
            }
            correlation_sum += r;
        }
        let inflation = 1.0 + 2.0 * correlation_sum;
        let mean_band: Vec<f64> = (0..m)
            .map(|i| {
                let variance = (0..n).map(|k| centred(k, i).powi(2)).sum::<f64>() / (n - 1) as f64;
                z * (variance * inflation / n as f64).sqrt()
            })
            .collect();
        let biased = mean.iter().zip(&mean_band).any(|(v, band)| v.abs() > *band);
        let verdict = Verdict::from_tests(nis_level, correlation, biased);
        Ok(InnovationSummary {
            samples: n,
            dimension: m,
            rejected: self.rejected,
            probability,
            average_nis,
            nis_band,
            nis_level,
            mean,
            mean_band,
            biased,
            autocorrelation,
            correlation_band,
            correlation,
            verdict,
        })
    }
}

/// Where the average NIS fell against its band.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Level {
    /// Below the band: the filter believes its noise is larger than it is.
    Low,
    /// In the band.
    InBand,
    /// Above the band: the noise is larger than the filter believes, or the
    /// model misses something.
    High,
}

/// The sign of the lag-1 autocorrelation of the normalised innovations.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Correlation {
    /// Significantly negative: the gain is too high (it over-corrects).
    Negative,
    /// Inside the band: white.
    White,
    /// Significantly positive: the gain is too low (the filter lags).
    Positive,
}

/// Which way the tuning is off, from the NIS level and the lag-1
/// autocorrelation together.
///
/// The gain grows with `Q / R`. Too low a gain (`Q` too small or `R` too
/// large) leaves part of each error for the next innovation: positive
/// correlation. Too high a gain over-corrects: negative correlation. The NIS
/// level then tells which of the two noises carries the error: a high NIS
/// means the filter's `S` is too small, a low NIS too large.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// NIS in band, innovations white and unbiased.
    Consistent,
    /// NIS high, positive correlation: `Q` too small (the filter lags the
    /// truth), or a motion the model does not have.
    ProcessNoiseTooSmall,
    /// NIS high, negative correlation: `R` too small (the filter chases the
    /// noise).
    MeasurementNoiseTooSmall,
    /// NIS high, white: both noises too small, or outliers the model does not
    /// expect (gate them).
    NoiseTooSmall,
    /// NIS low, negative correlation: `Q` too large.
    ProcessNoiseTooLarge,
    /// NIS low, positive correlation: `R` too large.
    MeasurementNoiseTooLarge,
    /// NIS low, white: both noises too large.
    NoiseTooLarge,
    /// NIS in band, positive correlation: `Q` too small relative to `R`.
    GainTooLow,
    /// NIS in band, negative correlation: `Q` too large relative to `R`.
    GainTooHigh,
    /// A component's mean is off zero beyond its band while the innovations
    /// are otherwise white: a bias the model does not have (a sensor offset
    /// or scale). With correlated innovations the mean is tested too
    /// ([`InnovationSummary::biased`]) but the verdict stays with the NIS and
    /// the correlation: a filter that lags also wanders off zero for long
    /// stretches, and over one run that cannot be told from a bias for
    /// sure.
    Biased,
}

impl Verdict {
    fn from_tests(nis: Level, correlation: Correlation, biased: bool) -> Self {
        if biased && correlation == Correlation::White {
            return Verdict::Biased;
        }
        match (nis, correlation) {
            (Level::High, Correlation::Positive) => Verdict::ProcessNoiseTooSmall,
            (Level::High, Correlation::Negative) => Verdict::MeasurementNoiseTooSmall,
            (Level::High, Correlation::White) => Verdict::NoiseTooSmall,
            (Level::Low, Correlation::Negative) => Verdict::ProcessNoiseTooLarge,
            (Level::Low, Correlation::Positive) => Verdict::MeasurementNoiseTooLarge,
            (Level::Low, Correlation::White) => Verdict::NoiseTooLarge,
            (Level::InBand, Correlation::Positive) => Verdict::GainTooLow,
            (Level::InBand, Correlation::Negative) => Verdict::GainTooHigh,
            (Level::InBand, Correlation::White) => Verdict::Consistent,
        }
    }

    /// What to do about it, in a few words.
    pub fn advice(self) -> &'static str {
        match self {
            Verdict::Consistent => "consistent: Q and R fit the data",
            Verdict::ProcessNoiseTooSmall => "Q too small (the filter lags) or the motion model misses something",
            Verdict::MeasurementNoiseTooSmall => "R too small (the filter chases the noise)",
            Verdict::NoiseTooSmall => "Q and R too small, or outliers: gate them",
            Verdict::ProcessNoiseTooLarge => "Q too large",
            Verdict::MeasurementNoiseTooLarge => "R too large",
            Verdict::NoiseTooLarge => "Q and R too large",
            Verdict::GainTooLow => "Q too small relative to R (the filter lags)",
            Verdict::GainTooHigh => "Q too large relative to R",
            Verdict::Biased => "innovations biased: the sensor model misses an offset or scale",
        }
    }
}

impl fmt::Display for Verdict {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.advice())
    }
}

/// The outcome of an [`InnovationCheck`].
#[derive(Clone, Debug, PartialEq)]
pub struct InnovationSummary {
    /// Accepted reports tested (`N`).
    pub samples: usize,
    /// The measurement dimension (`m`).
    pub dimension: usize,
    /// Reports the gate rejected (not tested).
    pub rejected: usize,
    /// The probability the bands were drawn at.
    pub probability: f64,
    /// The average NIS; `m` for a consistent filter.
    pub average_nis: f64,
    /// The two-sided band of the average NIS: `χ²(N m)` quantiles over `N`.
    pub nis_band: (f64, f64),
    /// Where the average NIS fell.
    pub nis_level: Level,
    /// The mean of each normalised component; 0 for a consistent filter.
    pub mean: Vec<f64>,
    /// The band of each mean: `±z s / √N_eff`, `s` the component's sample
    /// std and `N_eff = N / (1 + 2 Σ ρ(l))` the effective sample size of a
    /// correlated series (the sum over the initial run of lags whose
    /// autocorrelation is positive, at most 250 or `N / 4`, after Geyer's
    /// initial positive sequence estimator), so that a filter that only lags
    /// is not called biased.
    pub mean_band: Vec<f64>,
    /// Whether some component's mean is outside its band.
    pub biased: bool,
    /// The autocorrelation at lags `1..=k` (index 0 is lag 1).
    pub autocorrelation: Vec<f64>,
    /// The whiteness band: `±z / √(N m)`.
    pub correlation_band: f64,
    /// The sign of the lag-1 autocorrelation against the band.
    pub correlation: Correlation,
    /// Which way the tuning is off.
    pub verdict: Verdict,
}

impl InnovationSummary {
    /// The fraction of lags `1..=k` whose autocorrelation lies outside the
    /// band (about `1 - probability` for white innovations).
    pub fn lags_outside_band(&self) -> f64 {
        let outside = self.autocorrelation.iter().filter(|r| r.abs() > self.correlation_band).count();
        outside as f64 / self.autocorrelation.len() as f64
    }

    /// The fraction of recorded updates the gate rejected.
    pub fn rejection_rate(&self) -> f64 {
        self.rejected as f64 / (self.samples + self.rejected) as f64
    }
}

/// The two-sided standard normal quantile `z` with `P(|X| <= z) =
/// probability`, by the chi-square one: `X²` is `χ²(1)`, so
/// `z = √χ²⁻¹(probability; 1)` (1.96 at 0.95).
fn normal_quantile(probability: f64) -> Result<f64, Error> {
    Ok(chi_square_quantile(probability, 1.0)?.sqrt())
}
