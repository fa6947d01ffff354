//! One tilt axis from a biased gyro and a shaky accelerometer: the
//! complementary blend swept from gyro only to accelerometer only, against
//! the Kalman filter that also estimates the gyro's bias.
//!
//! State `[angle, bias]`; the gyro rate is the input,
//! `angle' = angle + (ω_gyro - bias) dt`, `bias' = bias`, so
//! `F = [[1, -dt], [0, 1]]`, `B = [dt, 0]ᵀ`; the accelerometer's tilt
//! `atan2(a_y, a_z)` is the measurement, `H = [1, 0]`.

use crate::report::{Report, Table, mean, rms};
use crate::svg::{self, BLACK, BLUE, GRAY, GREEN, ORANGE, PURPLE, Plot, RED};
use estim::nalgebra::Matrix1x2;
use estim::prelude::*;
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};
use std::error::Error;
use std::f64::consts::TAU;

/// The RNG seed: the same gyro and accelerometer noise on every run.
pub const SEED: u64 = 11;
/// The IMU rate: 100 Hz.
const DT: f64 = 0.01;
/// The gyro's bias at the start [rad/s] (about 1.15 °/s, a cheap MEMS part).
const GYRO_BIAS: f64 = 0.02;
/// The gyro's white noise per sample [rad/s].
const GYRO_STD: f64 = 0.003;
/// The accelerometer tilt's noise [rad] (about 2.9°: vibration and the
/// accelerations it cannot tell from gravity).
const ACCEL_STD: f64 = 0.05;
/// The bias's random walk [rad/s/√s]: it wanders (with temperature) by
/// about 0.09 °/s a minute. The simulation and the KF share it, so the
/// matched KF's model is the truth.
const BIAS_WALK: f64 = 2e-4;
/// The KF's initial bias uncertainty [rad/s].
const BIAS_STD0: f64 = 0.05;
/// The blend weights swept: the accelerometer's share of each step's angle.
const WEIGHTS: [f64; 10] = [0.0, 0.0005, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.3, 1.0];
/// The accelerometer-trust factors of the KF rows: `R = factor · σ_a²`.
const R_FACTORS: [f64; 3] = [1.0, 100.0, 0.01];

/// The true tilt: a slow sway and a faster wobble [rad].
fn true_angle(t: f64) -> f64 {
    0.35 * (TAU * t / 7.0).sin() + 0.15 * (TAU * t / 2.3 + 1.0).sin()
}

/// A simulated run: at step `k` the gyro read the rate over `(t_{k-1}, t_k]`
/// and the accelerometer the tilt at `t_k`.
struct Imu {
    times: Vec<f64>,
    angle: Vec<f64>,
    /// The gyro's true bias over the step.
    bias: Vec<f64>,
    gyro: Vec<f64>,
    accel: Vec<f64>,
    /// The tilt at t = 0, where every filter starts from the first
    /// accelerometer reading `accel0`.
    accel0: f64,
}

fn simulate(steps: usize) -> Result<Imu, Box<dyn Error>> {
    let mut rng = StdRng::seed_from_u64(SEED);
    let gyro_noise = Normal::new(0.0, GYRO_STD)?;
    let accel_noise = Normal::new(0.0, ACCEL_STD)?;
    let bias_step = Normal::new(0.0, BIAS_WALK * DT.sqrt())?;
    let accel0 = true_angle(0.0) + accel_noise.sample(&mut rng);
    let mut imu =
        Imu { times: Vec::new(), angle: Vec::new(), bias: Vec::new(), gyro: Vec::new(), accel: Vec::new(), accel0 };
    let mut bias = GYRO_BIAS;
    for k in 1..=steps {
        bias += bias_step.sample(&mut rng);
        let t = k as f64 * DT;
        // the exact mean rate over the step, so that integrating a perfect
        // gyro reproduces the truth: every error below is the sensors'
        let rate = (true_angle(t) - true_angle(t - DT)) / DT;
        imu.times.push(t);
        imu.angle.push(true_angle(t));
        imu.bias.push(bias);
        imu.gyro.push(rate + bias + gyro_noise.sample(&mut rng));
        imu.accel.push(true_angle(t) + accel_noise.sample(&mut rng));
    }
    Ok(imu)
}

/// The complementary filter: `θ_k = (1 - w) (θ_{k-1} + ω_k dt) + w a_k`.
/// `w = 0` integrates the gyro alone, `w = 1` takes the accelerometer alone.
fn complementary(imu: &Imu, w: f64) -> Vec<f64> {
    let mut angle = imu.accel0;
    imu.gyro
        .iter()
        .zip(&imu.accel)
        .map(|(&g, &a)| {
            angle = (1.0 - w) * (angle + g * DT) + w * a;
            angle
        })
        .collect()
}

/// The complementary filter's steady error, in closed form. With
/// `e_k = θ̂_k - θ_k`, one step is `e_k = (1 - w) (e_{k-1} + (b + n_k) dt) + w v_k`
/// (gyro noise `n`, accelerometer noise `v`), so at the fixed points the
/// mean is `(1 - w) b dt / w` and the variance
/// `((1 - w)² σ_g² dt² + w² σ_a²) / (w (2 - w))` (for a constant bias `b`;
/// the true one wanders by a few per cent, slowly against the `1/w`
/// samples the filter takes to settle). Returns `(mean, rms)`.
fn complementary_steady(w: f64, b: f64) -> (f64, f64) {
    let offset = (1.0 - w) * b * DT / w;
    let variance = ((1.0 - w).powi(2) * (GYRO_STD * DT).powi(2) + (w * ACCEL_STD).powi(2)) / (w * (2.0 - w));
    (offset, (offset * offset + variance).sqrt())
}

/// The `w` minimising the closed-form steady RMS for bias `b` (a
/// log-spaced scan).
fn best_weight(b: f64) -> f64 {
    (0..=4000)
        .map(|i| 10f64.powf(-5.0 + 5.0 * i as f64 / 4000.0))
        .min_by(|x, y| complementary_steady(*x, b).1.total_cmp(&complementary_steady(*y, b).1))
        .unwrap_or(1.0)
}

/// What the KF produced.
struct KalmanRun {
    angle: Vec<f64>,
    angle_std: Vec<f64>,
    bias: Vec<f64>,
    bias_std: Vec<f64>,
    /// The angle gain of the last update: the KF's own blend weight.
    angle_gain: f64,
}

fn kalman(imu: &Imu, r_factor: f64) -> Result<KalmanRun, Box<dyn Error>> {
    let model = LinearModel::new(
        Matrix2::new(1.0, -DT, 0.0, 1.0),
        SMatrix::<f64, 2, 1>::new(DT, 0.0),
        Matrix2::new((GYRO_STD * DT).powi(2), 0.0, 0.0, BIAS_WALK * BIAS_WALK * DT),
    )?;
    let accelerometer = LinearSensor::new(Matrix1x2::new(1.0, 0.0), Matrix1::new(r_factor * ACCEL_STD * ACCEL_STD))?;
    let mut kf = Kf::new(Vector2::new(imu.accel0, 0.0), Matrix2::new(ACCEL_STD.powi(2), 0.0, 0.0, BIAS_STD0.powi(2)))?;
    let n = imu.gyro.len();
    let mut out = KalmanRun {
        angle: Vec::with_capacity(n),
        angle_std: Vec::with_capacity(n),
        bias: Vec::with_capacity(n),
        bias_std: Vec::with_capacity(n),
        angle_gain: f64::NAN,
    };
    for (&g, &a) in imu.gyro.iter().zip(&imu.accel) {
        kf.predict(&model, &Vector1::new(g), DT)?;
        let report = kf.update(&accelerometer, &Vector1::new(a))?;
        out.angle_gain = report.gain[(0, 0)];
        let std = kf.std_dev();
        out.angle.push(kf.state()[0]);
        out.angle_std.push(std[0]);
        out.bias.push(kf.state()[1]);
        out.bias_std.push(std[1]);
    }
    Ok(out)
}

/// Runs the sweep; `quick` halves the run.
pub fn run(quick: bool) -> Result<Report, Box<dyn Error>> {
    let duration = if quick { 30.0 } else { 60.0 };
    let steps = (duration / DT).round() as usize;
    let imu = simulate(steps)?;
    let half = steps / 2;
    let deg = 180.0 / std::f64::consts::PI;
    let errors = |est: &[f64]| -> Vec<f64> { est.iter().zip(&imu.angle).map(|(e, t)| e - t).collect() };
    let rmse = |err: &[f64]| rms(err.iter().copied()) * deg;
    let late_rmse = |err: &[f64]| rms(err[half..].iter().copied()) * deg;
    let late_mean = |err: &[f64]| mean(err[half..].iter().copied()) * deg;

    let mut out = Report::new("gyro_accel_fusion");
    out.line(format!(
        "gyro_accel_fusion: {steps} IMU samples at {:.0} Hz; gyro bias from {:.2} °/s, wandering {:.3} °/s/√s; \
         gyro noise {:.2} °/s per sample; accelerometer tilt noise {:.1}°; seed {SEED}",
        1.0 / DT,
        GYRO_BIAS * deg,
        BIAS_WALK * deg,
        GYRO_STD * deg,
        ACCEL_STD * deg
    ));
    out.line(
        "Complementary filter θ = (1 - w)(θ + ω dt) + w a for a sweep of the accelerometer's weight w, and the \
         KF on [angle, bias] (R = factor · σa²; its w is its steady angle gain). Closed forms (steady state, \
         no bias estimate): mean error (1 - w) b dt / w, RMS √(mean² + ((1 - w)² σg² dt² + w² σa²) / (w (2 - w))).",
    );
    out.line("");

    // the closed forms take the true bias's mean over the second half
    let b_late = mean(imu.bias[half..].iter().copied());
    let w_best = best_weight(b_late);
    let mut weights: Vec<f64> = WEIGHTS.to_vec();
    weights.push(w_best);
    weights.sort_by(f64::total_cmp);

    let mut table = Table::new(&[
        "filter",
        "w",
        "angle RMSE [°]",
        "2nd half RMSE [°]",
        "closed form",
        "2nd half mean error [°]",
        "closed form",
        "bias estimate [°/s]",
    ]);
    let mut tracks = Vec::new();
    for &w in &weights {
        let est = complementary(&imu, w);
        let err = errors(&est);
        let (closed_mean, closed_rms) = if w > 0.0 {
            let (m, r) = complementary_steady(w, b_late);
            (format!("{:.3}", m * deg), format!("{:.3}", r * deg))
        } else {
            ("grows as b t".to_string(), "grows".to_string())
        };
        let name = if w == 0.0 {
            "gyro only".to_string()
        } else if (w - 1.0).abs() < 1e-12 {
            "accelerometer only".to_string()
        } else if (w - w_best).abs() < 1e-15 {
            "complementary, best w (closed form)".to_string()
        } else {
            "complementary".to_string()
        };
        table.row([
            name,
            format!("{w:.4}"),
            format!("{:.3}", rmse(&err)),
            format!("{:.3}", late_rmse(&err)),
            closed_rms,
            format!("{:.3}", late_mean(&err)),
            closed_mean,
            "not estimated".to_string(),
        ]);
        tracks.push((w, est, err));
    }
    let mut kalman_runs = Vec::new();
    for factor in R_FACTORS {
        let k = kalman(&imu, factor)?;
        let err = errors(&k.angle);
        let label = if (factor - 1.0).abs() < 1e-12 {
            "KF, R = σa² (matched)".to_string()
        } else {
            format!("KF, R = {factor} σa²")
        };
        table.row([
            label,
            format!("{:.4}", k.angle_gain),
            format!("{:.3}", rmse(&err)),
            format!("{:.3}", late_rmse(&err)),
            String::new(),
            format!("{:.3}", late_mean(&err)),
            String::new(),
            format!(
                "{:.3} ± {:.3} (error {:+.3})",
                k.bias[steps - 1] * deg,
                k.bias_std[steps - 1] * deg,
                (k.bias[steps - 1] - imu.bias[steps - 1]) * deg
            ),
        ]);
        kalman_runs.push((factor, k, err));
    }
    out.table(&table);

    let (_, best_est, best_err) = tracks.iter().find(|(w, _, _)| (*w - w_best).abs() < 1e-15).ok_or("no best w")?;
    let (_, gyro_est, gyro_err) = tracks.iter().find(|(w, _, _)| *w == 0.0).ok_or("no w = 0")?;
    let (_, kf, kf_err) = kalman_runs.first().ok_or("no KF")?;
    out.line(format!(
        "True bias {:.3} °/s at the end. The blend cannot remove a bias, only trade it: at the best w = {w_best:.4} the \
         offset (1 - w) b dt / w is still {:.3}° in a {:.3}° RMSE. The KF learns the bias ({:.3} ± {:.3} °/s) \
         and, with no offset left, reaches {:.3}° with its own blend w = {:.4}.",
        imu.bias[steps - 1] * deg,
        complementary_steady(w_best, b_late).0 * deg,
        late_rmse(best_err),
        kf.bias[steps - 1] * deg,
        kf.bias_std[steps - 1] * deg,
        late_rmse(kf_err),
        kf.angle_gain
    ));
    out.line(format!(
        "The measured mean errors sit about {:.3}° from the closed forms in every row: that is the accelerometer \
         noise's own mean over the second half (the w = 1 row). w = 0.0005 settles over 1/w = 2000 samples, so its \
         second half is not yet steady.",
        late_mean(&errors(&imu.accel))
    ));
    out.line("");

    // plots: tracks (points every 5th sample), errors, and the bias
    let at = |v: &[f64]| -> Vec<(f64, f64)> { imu.times.iter().zip(v).map(|(&t, &x)| (t, x * deg)).collect() };
    let accel_points: Vec<(f64, f64)> =
        imu.times.iter().zip(&imu.accel).step_by(5).map(|(&t, &a)| (t, a * deg)).collect();
    let angles = Plot::new("Tilt: gyro integration, accelerometer, blend and KF")
        .x_label("time [s]")
        .y_label("angle [°]")
        .points(&format!("accelerometer (σ = {:.1}°), every 5th", ACCEL_STD * deg), GRAY, accel_points)
        .line("truth", BLACK, at(&imu.angle))
        .line("gyro only (w = 0): drifts", PURPLE, at(gyro_est))
        .line(&format!("complementary, best w = {w_best:.4}"), GREEN, at(best_est))
        .line("KF [angle, bias]", BLUE, at(&kf.angle))
        .legend(svg::Legend::UpperLeft);
    let error_panel = Plot::new("Angle error (zoom on ±3°)")
        .x_label("time [s]")
        .y_label("estimate - truth [°]")
        .y_range(-3.0, 3.0)
        .sigma_band("KF ±2σ", BLUE, 2.0, (0..steps).map(|k| (imu.times[k], kf_err[k] * deg, kf.angle_std[k] * deg)))
        .line("gyro only", PURPLE, at(gyro_err))
        .line(&format!("complementary, w = {w_best:.4}"), GREEN, at(best_err))
        .dashed(
            "its closed-form offset (1 - w) b dt / w",
            ORANGE,
            [
                (0.0, complementary_steady(w_best, b_late).0 * deg),
                (duration, complementary_steady(w_best, b_late).0 * deg),
            ],
        )
        .line("KF", BLUE, at(kf_err))
        .legend(svg::Legend::LowerLeft);
    let mut bias_panel = Plot::new("Gyro bias: the KF's estimate")
        .x_label("time [s]")
        .y_label("bias [°/s]")
        .y_range(0.6, 1.8)
        .sigma_band(
            "±2σ, R = σa²",
            BLUE,
            2.0,
            (0..steps).map(|k| (imu.times[k], kf.bias[k] * deg, kf.bias_std[k] * deg)),
        )
        .line("true bias", BLACK, at(&imu.bias));
    for ((factor, k, _), color) in kalman_runs.iter().zip([BLUE, RED, ORANGE]) {
        let label = if (*factor - 1.0).abs() < 1e-12 {
            "KF, R = σa² (matched)".to_string()
        } else {
            format!("KF, R = {factor} σa²")
        };
        bias_panel = bias_panel.line(&label, color, at(&k.bias));
    }
    out.plots = vec![svg::save_panels("gyro_accel_fusion", vec![angles, error_panel, bias_panel])?];

    let accel_err = &tracks.iter().find(|(w, _, _)| (*w - 1.0).abs() < 1e-12).ok_or("no w = 1")?.2;
    out.headline = format!(
        "angle RMSE [°]: gyro only {:.1}, accel only {:.2}, best blend {:.2}, KF {:.2}; KF bias {:.3} °/s (true {:.3})",
        rmse(gyro_err),
        rmse(accel_err),
        rmse(best_err),
        rmse(kf_err),
        kf.bias[steps - 1] * deg,
        imu.bias[steps - 1] * deg
    );
    Ok(out)
}
