//! The classic filters against the Kalman filter on a noisy step and a
//! climbing altitude: how long each lags behind a change, and how much noise
//! it lets through.
//!
//! Every filter here is linear in its input (the KF's gains do not depend on
//! the data), so its estimate on the noisy readings is its response to the
//! clean signal plus its response to the noise alone. The example runs each
//! filter twice, on the readings and on the noise-free signal, and reports
//! the lag from the clean run, the noise passed from the difference of the
//! two, and the RMSE against the truth from the noisy run.

use crate::report::{Report, Table, mean, rms};
use crate::svg::{self, BLACK, BLUE, GRAY, GREEN, ORANGE, PURPLE, Plot, RED, Rgb};
use estim::classic::{LowPass, MovingAverage, RunningAverage, StreamFilter};
use estim::nalgebra::Matrix1x2;
use estim::prelude::*;
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};
use std::error::Error;

/// The RNG seed of the step's readings; the climb's use `SEED + 1`.
pub const SEED: u64 = 3;
/// The sample period: a 10 Hz sensor.
const DT: f64 = 0.1;
/// The moving average's window: 2 s.
const WINDOW: usize = 20;
/// The low-pass's time constant: 1 s.
const TAU: f64 = 1.0;
/// The step: from 0 to `STEP_HEIGHT` at `STEP_AT`, read with `STEP_STD`.
const STEP_AT: f64 = 10.0;
const STEP_HEIGHT: f64 = 1.0;
const STEP_STD: f64 = 0.2;
/// The climb: on the ground until `CLIMB_FROM`, up at `CLIMB_RATE` until
/// `CLIMB_TO`, then holding; a barometer with `CLIMB_STD` of noise.
const CLIMB_FROM: f64 = 5.0;
const CLIMB_TO: f64 = 25.0;
const CLIMB_RATE: f64 = 2.0;
const CLIMB_STD: f64 = 0.5;
/// The initial variance of the Kalman filters: large against the readings,
/// so the first reading sets the estimate as it does for the classic ones.
const P0: f64 = 1e4;

/// One of the two test signals.
struct Signal {
    /// Its name in the tables and file names.
    name: &'static str,
    /// The true value at each sample.
    truth: Vec<f64>,
    /// The noisy readings.
    readings: Vec<f64>,
    /// The reading noise standard deviation (the KFs' `√R`).
    std: f64,
    /// The white-acceleration std the position+velocity KF is tuned with.
    accel_std: f64,
}

impl Signal {
    fn new(name: &'static str, truth: Vec<f64>, std: f64, accel_std: f64, seed: u64) -> Result<Self, Box<dyn Error>> {
        let mut rng = StdRng::seed_from_u64(seed);
        let noise = Normal::new(0.0, std)?;
        let readings = truth.iter().map(|x| x + noise.sample(&mut rng)).collect();
        Ok(Self { name, truth, readings, std, accel_std })
    }
}

/// A linear KF fed one scalar reading per step (predict, then update), as a
/// [`StreamFilter`] so that it runs beside the classic filters. Its estimate
/// is the first state component.
struct KalmanStream<const D: usize> {
    start: Kf<SVector<f64, D>>,
    kf: Kf<SVector<f64, D>>,
    model: LinearModel<D, 0>,
    sensor: LinearSensor<D, 1>,
}

impl<const D: usize> KalmanStream<D> {
    fn new(model: LinearModel<D, 0>, sensor: LinearSensor<D, 1>) -> Result<Self, Box<dyn Error>> {
        let start = Kf::new(SVector::<f64, D>::zeros(), SMatrix::<f64, D, D>::identity() * P0)?;
        Ok(Self { kf: start.clone(), start, model, sensor })
    }
}

impl<const D: usize> StreamFilter for KalmanStream<D> {
    type Sample = f64;

    fn push(&mut self, z: f64) -> Result<f64, estim::Error> {
        // on a copy, so that a failed update leaves no half-done predict
        let mut next = self.kf.clone();
        next.predict(&self.model, &NO_INPUT, DT)?;
        next.update(&self.sensor, &Vector1::new(z))?;
        self.kf = next;
        Ok(self.kf.state()[0])
    }

    fn estimate(&self) -> Option<f64> {
        Some(self.kf.state()[0])
    }

    fn reset(&mut self) {
        self.kf = self.start.clone();
    }
}

/// The process noise that makes the constant-level KF's steady gain `K∞`
/// equal to `alpha`: from `K = M / (M + R)` and `M = P + Q`, `P = K R`,
/// `Q = K² R / (1 - K)`.
fn level_noise_for_gain(alpha: f64, r: f64) -> f64 {
    alpha * alpha * r / (1.0 - alpha)
}

/// One filter of the comparison.
struct Entry {
    name: String,
    color: Rgb,
    /// Drawn dashed (a filter that lies on top of another).
    dashed: bool,
    filter: Box<dyn StreamFilter<Sample = f64>>,
}

/// The five filters, tuned for `signal`. The classic ones have one tuning
/// for both signals; the KFs take `R` from the sensor's noise, the level
/// model a `Q` that makes its steady gain the low-pass's `α`, the
/// position+velocity model the signal's white-acceleration `σa`.
fn filters(signal: &Signal) -> Result<Vec<Entry>, Box<dyn Error>> {
    let low_pass = LowPass::from_time_constant(TAU, DT)?;
    let alpha = low_pass.alpha();
    let r = signal.std * signal.std;
    let level = LinearModel::without_control(Matrix1::new(1.0), Matrix1::new(level_noise_for_gain(alpha, r)))?;
    let level_sensor = LinearSensor::new(Matrix1::new(1.0), Matrix1::new(r))?;
    let q = signal.accel_std * signal.accel_std;
    let cv = LinearModel::without_control(
        Matrix2::new(1.0, DT, 0.0, 1.0),
        Matrix2::new(DT.powi(4) / 4.0, DT.powi(3) / 2.0, DT.powi(3) / 2.0, DT * DT) * q,
    )?;
    let cv_sensor = LinearSensor::new(Matrix1x2::new(1.0, 0.0), Matrix1::new(r))?;
    Ok(vec![
        Entry { name: "running average".into(), color: PURPLE, dashed: false, filter: Box::new(RunningAverage::new()) },
        Entry {
            name: format!("moving average, N = {WINDOW}"),
            color: GREEN,
            dashed: false,
            filter: Box::new(MovingAverage::new(WINDOW)?),
        },
        Entry {
            name: format!("low-pass, τ = {TAU} s (α = {alpha:.4})"),
            color: ORANGE,
            dashed: false,
            filter: Box::new(low_pass),
        },
        Entry {
            name: "KF, constant level (K∞ = α)".into(),
            color: BLUE,
            dashed: true,
            filter: Box::new(KalmanStream::new(level, level_sensor)?),
        },
        Entry {
            name: format!("KF, position + velocity (σa = {})", signal.accel_std),
            color: RED,
            dashed: false,
            filter: Box::new(KalmanStream::new(cv, cv_sensor)?),
        },
    ])
}

/// Every estimate of `f` over `z`, from its constructed state.
fn run_filter(f: &mut dyn StreamFilter<Sample = f64>, z: &[f64]) -> Result<Vec<f64>, Box<dyn Error>> {
    f.reset();
    let mut out = Vec::with_capacity(z.len());
    for &z in z {
        out.push(f.push(z)?);
    }
    Ok(out)
}

/// What one filter did on one signal.
struct Outcome {
    name: String,
    color: Rgb,
    dashed: bool,
    /// On the readings.
    noisy: Vec<f64>,
    /// On the noise-free signal.
    clean: Vec<f64>,
}

impl Outcome {
    fn rmse(&self, truth: &[f64]) -> f64 {
        rms(self.noisy.iter().zip(truth).map(|(x, t)| x - t))
    }
    /// The noise the filter passes: the RMS of its response to the noise
    /// alone (noisy run minus clean run), after the first second.
    fn noise_passed(&self) -> f64 {
        let settle = (1.0 / DT) as usize;
        rms(self.noisy.iter().zip(&self.clean).skip(settle).map(|(a, b)| a - b))
    }
}

fn outcomes(signal: &Signal) -> Result<Vec<Outcome>, Box<dyn Error>> {
    let mut out = Vec::new();
    for mut entry in filters(signal)? {
        let noisy = run_filter(entry.filter.as_mut(), &signal.readings)?;
        let clean = run_filter(entry.filter.as_mut(), &signal.truth)?;
        out.push(Outcome { name: entry.name, color: entry.color, dashed: entry.dashed, noisy, clean });
    }
    Ok(out)
}

/// Step lag: after the step, the number of samples of the new level the
/// filter has taken when its clean response first reaches 90 % of the step
/// (1 = at the first sample of the new level). `None`: not within the run.
fn step_lag(clean: &[f64], step_index: usize) -> Option<usize> {
    clean[step_index..].iter().position(|&x| x >= 0.9 * STEP_HEIGHT).map(|i| i + 1)
}

/// Climb lag: the mean of `(truth - clean response) / climb rate` over the
/// second half of the climb, in samples — how far behind in time the
/// estimate runs on a ramp (a filter with a constant delay `d` reads
/// `truth(t - d)` there).
fn climb_lag(clean: &[f64], truth: &[f64]) -> f64 {
    let from = ((0.5 * (CLIMB_FROM + CLIMB_TO)) / DT).round() as usize;
    let to = (CLIMB_TO / DT).round() as usize;
    mean((from..to).map(|k| (truth[k] - clean[k]) / (CLIMB_RATE * DT)))
}

fn fmt_lag(lag: Option<usize>) -> String {
    match lag {
        Some(n) => format!("{n} ({:.1} s)", n as f64 * DT),
        None => "never in the run".to_string(),
    }
}

/// The estimate tracks over the truth and readings, and a zoom on `window`.
fn plot(
    name: &str,
    title: &str,
    signal: &Signal,
    results: &[Outcome],
    y_range: (f64, f64),
    window: ((f64, f64), (f64, f64)),
) -> Result<std::path::PathBuf, Box<dyn Error>> {
    let time = |k: usize| (k + 1) as f64 * DT;
    let series = |v: &[f64]| -> Vec<(f64, f64)> { v.iter().enumerate().map(|(k, &x)| (time(k), x)).collect() };
    let panel = |title: &str| {
        let mut p = Plot::new(title)
            .x_label("time [s]")
            .y_label(if signal.name == "climb" { "altitude [m]" } else { "level" })
            .points(&format!("readings (σ = {})", signal.std), GRAY, series(&signal.readings))
            .line("truth", BLACK, series(&signal.truth));
        for r in results {
            p = if r.dashed {
                p.dashed(&format!("{} (dashed: on the low-pass)", r.name), r.color, series(&r.noisy))
            } else {
                p.line(&r.name, r.color, series(&r.noisy))
            };
        }
        p
    };
    // fixed ranges: round tick values, and the legend clear of the data
    let full = panel(title).y_range(y_range.0, y_range.1).legend(svg::Legend::LowerRight);
    let zoom = panel("Zoom on the change").window(window.0, window.1).legend(svg::Legend::Hidden);
    svg::save_panels(name, vec![full, zoom])
}

/// Runs the comparison; `quick` shortens the hold after each change.
pub fn run(quick: bool) -> Result<Report, Box<dyn Error>> {
    let duration = if quick { 30.0 } else { 40.0 };
    let samples = (duration / DT).round() as usize;
    let times: Vec<f64> = (1..=samples).map(|k| k as f64 * DT).collect();
    // the sample at time t is the signal at t: the step's first new sample
    // is the one at t = STEP_AT
    let step_truth: Vec<f64> = times.iter().map(|&t| if t >= STEP_AT - 1e-9 { STEP_HEIGHT } else { 0.0 }).collect();
    let climb_truth: Vec<f64> =
        times.iter().map(|&t| CLIMB_RATE * (t.clamp(CLIMB_FROM, CLIMB_TO) - CLIMB_FROM)).collect();
    let step = Signal::new("step", step_truth, STEP_STD, 0.5, SEED)?;
    let climb = Signal::new("climb", climb_truth, CLIMB_STD, 1.0, SEED + 1)?;
    let step_index = step.truth.iter().position(|&x| x > 0.5 * STEP_HEIGHT).ok_or("the step is not in the run")?;

    let step_results = outcomes(&step)?;
    let climb_results = outcomes(&climb)?;

    let alpha = LowPass::<f64>::from_time_constant(TAU, DT)?.alpha();
    // closed forms, in the order of `filters` (None: no closed form here).
    // Lag to 90 %: the running average after 9x as many new samples as old
    // ones (m / (s + m) ≥ 0.9), the moving average after ⌈0.9 N⌉, the
    // low-pass after ⌈ln 0.1 / ln(1 - α)⌉ (1 - (1 - α)^m ≥ 0.9). Delay on a
    // ramp: (N - 1) / 2 for the moving average, (1 - α) / α for the low-pass
    // (the mean age of its weights α (1 - α)^k). Noise passed from white
    // noise σ: σ / √N, and σ √(α / (2 - α)) (Σ α² (1 - α)^2k). The
    // constant-level KF has the low-pass's figures once its gain has settled
    // on K∞ = α.
    let n = WINDOW as f64;
    let low_pass_lag = (0.1f64.ln() / (1.0 - alpha).ln()).ceil() as usize;
    let running_lag = if 10 * step_index <= samples { (9 * step_index).to_string() } else { "never in the run".into() };
    let step_lag_closed =
        [running_lag, (0.9 * n).ceil().to_string(), low_pass_lag.to_string(), low_pass_lag.to_string(), String::new()];
    let ramp_lag_closed = [None, Some((n - 1.0) / 2.0), Some((1.0 - alpha) / alpha), Some((1.0 - alpha) / alpha), None];
    let noise_gain =
        [None, Some(1.0 / n.sqrt()), Some((alpha / (2.0 - alpha)).sqrt()), Some((alpha / (2.0 - alpha)).sqrt()), None];
    let closed = |v: Option<f64>, std: f64, digits: usize| v.map_or(String::new(), |g| format!("{:.digits$}", g * std));

    let mut out = Report::new("filters_compare");
    out.line(format!(
        "filters_compare: {samples} samples at dt = {DT} s; step 0 → {STEP_HEIGHT} at t = {STEP_AT} s read with σ = \
         {STEP_STD} (seed {SEED}); climb at {CLIMB_RATE} m/s from t = {CLIMB_FROM} s to {CLIMB_TO} s read with σ = \
         {CLIMB_STD} m (seed {})",
        SEED + 1
    ));
    out.line(
        "Lag and noise passed are measured apart (every filter is linear in its input): lag on the noise-free \
         signal, noise passed as the RMS of the response to the noise alone (noisy run minus clean run, after \
         the first second). Step lag: how many samples of the new level the filter has taken when its estimate \
         first reaches 90 % of the step. Climb lag: the mean of (truth - estimate) / (rate · dt) over the \
         climb's second half, i.e. how many samples behind the estimate runs.",
    );
    out.line("");

    out.line("(a) noisy step");
    let mut table =
        Table::new(&["filter", "lag to 90 % [samples]", "closed form", "noise passed", "closed form", "RMSE"]);
    for (i, s) in step_results.iter().enumerate() {
        table.row([
            s.name.clone(),
            fmt_lag(step_lag(&s.clean, step_index)),
            step_lag_closed[i].clone(),
            format!("{:.4}", s.noise_passed()),
            closed(noise_gain[i], step.std, 4),
            format!("{:.4}", s.rmse(&step.truth)),
        ]);
    }
    out.table(&table);

    out.line("(b) climbing altitude");
    let mut table = Table::new(&[
        "filter",
        "lag on the climb [samples]",
        "closed form",
        "noise passed [m]",
        "closed form",
        "RMSE [m]",
    ]);
    for (i, c) in climb_results.iter().enumerate() {
        table.row([
            c.name.clone(),
            format!("{:.2}", climb_lag(&c.clean, &climb.truth)),
            ramp_lag_closed[i].map_or(String::new(), |d| format!("{d:.2}")),
            format!("{:.3}", c.noise_passed()),
            closed(noise_gain[i], climb.std, 3),
            format!("{:.3}", c.rmse(&climb.truth)),
        ]);
    }
    out.table(&table);

    let raw_step = rms(step.readings.iter().zip(&step.truth).map(|(z, t)| z - t));
    let raw_climb = rms(climb.readings.iter().zip(&climb.truth).map(|(z, t)| z - t));
    out.line(format!("The raw readings' RMSE: {raw_step:.4} on the step, {raw_climb:.3} m on the climb."));
    out.line(
        "The running average is the KF of a constant with no prior: it never forgets, so it cannot follow a \
         change. The moving average and the low-pass trade lag for noise (N = 20 and τ = 1 s lag a ramp by \
         about the same 9.5 samples). The constant-level KF, with the Q that makes its steady gain the \
         low-pass's α, is the low-pass once it has converged: same lag, same noise. Only the \
         position+velocity model removes the lag on the climb, because it expects the level to move.",
    );
    out.line("");

    let step_zoom = ((STEP_AT - 2.0, STEP_AT + 6.0), (-0.4, 1.5));
    let climb_zoom = ((CLIMB_TO - 4.0, CLIMB_TO + 5.0), (28.0, 43.0));
    out.plots = vec![
        plot(
            "filters_compare_step",
            "A noisy step: classic filters and Kalman",
            &step,
            &step_results,
            (-0.4, 1.6),
            step_zoom,
        )?,
        plot(
            "filters_compare_climb",
            "A climbing altitude: classic filters and Kalman",
            &climb,
            &climb_results,
            (-4.0, 44.0),
            climb_zoom,
        )?,
    ];

    let lag_of = |i: usize| step_lag(&step_results[i].clean, step_index).map_or("never".to_string(), |n| n.to_string());
    out.headline = format!(
        "step lag to 90 % [samples]: moving avg {}, low-pass {}, KF p+v {}; climb RMSE [m]: low-pass {:.2}, KF p+v {:.2}",
        lag_of(1),
        lag_of(2),
        lag_of(4),
        climb_results[2].rmse(&climb.truth),
        climb_results[4].rmse(&climb.truth)
    );
    Ok(out)
}
