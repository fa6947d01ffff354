//! The seed story's attitude filter: a linear Kalman filter on the four
//! numbers of a quaternion, with the gyro in the transition and the
//! attitude the accelerometer and magnetometer imply as the measurement, on
//! the real PX4 flight beside the error-state filter.

use crate::px4_flight::{self, Flight, Start};
use crate::report::{Report, Table};
use crate::svg::{self, BLACK, BLUE, ORANGE, Plot, RED};
use estim::drone::MagHeading;
use estim::prelude::*;
use std::error::Error;
use std::path::Path;

/// The quaternion KF's model: `q_{k+1} = (I + dt/2 Ω(ω)) q_k`, linear in
/// `q` for a given gyro reading, so a `LinearModel` whose `F` is set every
/// step (a time-varying linear model), and `z = q` measured (`H = I`).
///
/// `Ω(ω)` is the matrix of `q ⊗ (0, ω)` (body rates, right product), so
/// `q̇ = ½ q ⊗ (0, ω)` in (w, x, y, z) order.
fn transition(rate: &Vector3<f64>, dt: f64) -> Matrix4<f64> {
    let (p, q, r) = (rate.x, rate.y, rate.z);
    let omega = Matrix4::new(0.0, -p, -q, -r, p, 0.0, r, -q, q, -r, 0.0, p, r, q, -p, 0.0);
    Matrix4::identity() + omega * (0.5 * dt)
}

fn as_vector(q: &UnitQuaternion<f64>) -> Vector4<f64> {
    Vector4::new(q.w, q.i, q.j, q.k)
}

fn as_quaternion(v: &Vector4<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(v[0], v[1], v[2], v[3]))
}

/// The attitude the accelerometer (roll, pitch) and the magnetometer (yaw)
/// imply, as the seed's measurement; the sign chosen next to `near` (`q`
/// and `-q` are one rotation, and the filter is linear in the four numbers).
fn measured(accel: &Vector3<f64>, mag: &Vector3<f64>, near: &Vector4<f64>) -> Vector4<f64> {
    let roll = (-accel.y).atan2(-accel.z);
    let pitch = accel.x.atan2((accel.y * accel.y + accel.z * accel.z).sqrt());
    let level = UnitQuaternion::from_euler_angles(roll, pitch, 0.0);
    let yaw = MagHeading::heading_of(&level, mag, 0.0);
    let z = as_vector(&UnitQuaternion::from_euler_angles(roll, pitch, yaw));
    if z.dot(near) < 0.0 { -z } else { z }
}

/// The noise, from the still start window (`NoiseEstimate`) when there is
/// one: per step, the gyro's rate noise moves each quaternion component by
/// about `σ_ω dt / 2`; the measured attitude's components are off by about
/// half its angle errors (tilt `σ_a / g` from the accelerometer, heading from
/// the magnetometer). Without a still window, data-sheet-like defaults.
fn noise(start: &Start) -> (f64, f64) {
    match &start.noise {
        Some(n) => {
            let gyro = n.gyro.0.max();
            let tilt = n.accel.max() / 9.81;
            let angle = tilt.max(n.heading.0);
            ((gyro * n.dt / 2.0).powi(2), (angle / 2.0).powi(2))
        }
        None => ((0.005 * 0.004 / 2.0f64).powi(2), (0.02f64 / 2.0).powi(2)),
    }
}

/// An attitude per IMU row: `(t, body to NED)`.
type Track = Vec<(f64, UnitQuaternion<f64>)>;

/// Runs the quaternion KF over the flight from the shared start.
fn quaternion_kf(flight: &Flight, start: &Start) -> Result<Track, Box<dyn Error>> {
    let (q_var, r_var) = noise(start);
    let mut model = LinearModel::<4, 0>::without_control(Matrix4::identity(), Matrix4::identity() * q_var)?;
    let sensor = LinearSensor::<4, 4>::new(Matrix4::identity(), Matrix4::identity() * r_var)?;
    let mut kf = Kf::new(as_vector(&start.attitude), Matrix4::identity() * r_var)?;
    let mut mag = flight.mag.iter().skip_while(|m| m.0 <= start.t).peekable();
    let mut last_field = start.field;
    let mut track = Vec::with_capacity(flight.imu.len());
    for row in &flight.imu[start.index..] {
        model.set_f(transition(&row.rate, row.gyro_dt))?;
        kf.predict(&model, &NO_INPUT, row.gyro_dt)?;
        while let Some(&&(t, field)) = mag.peek() {
            if t > row.t {
                break;
            }
            mag.next();
            last_field = field;
        }
        let z = measured(&row.accel, &last_field, kf.state());
        kf.update(&sensor, &z)?;
        // the four numbers drift off the unit sphere: the seed normalises
        // after every step
        let x = *kf.state();
        let p = *kf.covariance();
        kf.reset(x / x.norm(), p)?;
        track.push((row.t, as_quaternion(kf.state())));
    }
    Ok(track)
}

/// Runs the example on `px4_flight`'s default data folder.
pub fn run(_quick: bool) -> Result<Report, Box<dyn Error>> {
    run_on(Path::new(px4_flight::DEFAULT_DIR))
}

/// Runs the example on the flight in `dir`.
pub fn run_on(dir: &Path) -> Result<Report, Box<dyn Error>> {
    let o = px4_flight::evaluate(dir, false)?;
    let kf = quaternion_kf(&o.flight, &o.start)?;
    let kf_vs = px4_flight::compare(&kf, &o.flight.px4, 0.0);
    let (q_var, r_var) = noise(&o.start);
    let mut out = Report::new("attitude_quaternion_kf");
    out.line(format!(
        "The seed's 4-state quaternion KF on the PX4 flight ({:.0} s, {} IMU rows): F = I + dt/2 Ω(gyro) set every \
         step, z = the attitude the accelerometer and magnetometer imply (H = I), Q = {q_var:.2e} I and R = \
         {r_var:.2e} I from the still start window, normalised after every step.",
        o.flight.imu.last().map_or(0.0, |r| r.t),
        o.flight.imu.len()
    ));
    out.line("");
    let mut table = Table::new(&["filter vs PX4 EKF2", "roll RMS [deg]", "pitch RMS [deg]", "yaw RMS [deg]"]);
    for (name, c) in [
        ("error-state INS (estim::drone)", &o.ours_vs_px4),
        ("complementary filter", &o.cf_vs_px4),
        ("4-state quaternion KF (the seed's)", &kf_vs),
    ] {
        table.row([
            name.to_string(),
            format!("{:.3}", c.rms[0]),
            format!("{:.3}", c.rms[1]),
            format!("{:.3}", c.rms[2]),
        ]);
    }
    out.table(&table);
    out.line(
        "The linear filter treats the accelerometer's direction as gravity's at every step, so it tilts whenever \
         the vehicle accelerates, and its four numbers carry no gyro bias; the error-state filter estimates the \
         biases and weighs the accelerometer through the velocity states.",
    );
    let mut panels = Vec::new();
    for (axis, name) in ["roll", "pitch", "yaw"].iter().enumerate() {
        let series =
            |c: &px4_flight::Comparison| c.difference.iter().map(move |(t, d)| (*t, d[axis])).collect::<Vec<_>>();
        panels.push(
            Plot::new(&format!("{name}: each filter minus PX4 EKF2"))
                .x_label("time [s]")
                .y_label("difference [deg]")
                .y_range(-4.0, 4.0)
                .line("quaternion KF", RED, series(&kf_vs))
                .dashed("complementary", ORANGE, series(&o.cf_vs_px4))
                .line("error-state", BLUE, series(&o.ours_vs_px4))
                .dashed("zero", BLACK, [(0.0, 0.0), (o.flight.imu.last().map_or(1.0, |r| r.t), 0.0)]),
        );
    }
    out.plots.push(svg::save_panels("attitude_quaternion_kf", panels)?);
    out.headline = format!(
        "roll/pitch/yaw RMS vs PX4 [deg]: quaternion KF {:.2}/{:.2}/{:.2}, error-state {:.2}/{:.2}/{:.2}",
        kf_vs.rms[0], kf_vs.rms[1], kf_vs.rms[2], o.ours_vs_px4.rms[0], o.ours_vs_px4.rms[1], o.ours_vs_px4.rms[2]
    );
    Ok(out)
}
