//! Snapshots through a user's own plain `serde_json`, as the README
//! promises them: every float back to its bits, a filter restored mid-run
//! continuing bit for bit, and a smoother's recording round-tripping.
//! Exits with failure on the first that does not hold.

use estim::nalgebra::Matrix1x2;
use estim::prelude::*;
use std::process::ExitCode;

/// A pendulum (angle, rate), for a nonlinear run.
#[derive(Clone, Debug)]
struct Pendulum;

impl Process for Pendulum {
    type State = Vector2<f64>;
    type Input = ();
    fn predict<T: Real>(&self, x: &Vector2<T>, _u: &(), dt: f64) -> Vector2<T> {
        Vector2::new(x[0] + x[1] * T::from(dt), x[1] - x[0].sin() * T::from(9.81 * dt))
    }
    fn noise(&self, _x: &Vector2<f64>, _u: &(), dt: f64) -> Cov<Vector2<f64>> {
        Matrix2::new(1e-6, 0.0, 0.0, 1e-4) * dt
    }
}

fn check(what: &str, ok: bool) -> Result<(), String> {
    if ok { Ok(()) } else { Err(format!("{what}: not bit for bit")) }
}

fn run() -> Result<(), String> {
    let mut rng = SplitMix64::new(7);
    // 2000 filters of varied numbers (17 significant digits, exponents
    // from 1e-12 to 1e12): each through the user's serde_json
    for i in 0..2000 {
        let scale = 10f64.powf(24.0 * rng.uniform() - 12.0);
        let x = Vector2::new(rng.normal() * scale, rng.normal() / 3.0);
        let a = rng.uniform() * scale + 1e-300;
        let b = rng.uniform() + 0.1;
        let c = (rng.uniform() - 0.5) * (a * b).sqrt();
        let f = Kf::new(x, Matrix2::new(a, c, c, b)).map_err(|e| e.to_string())?;
        let json = serde_json::to_string(&f).map_err(|e| e.to_string())?;
        let back: Kf<Vector2<f64>> = serde_json::from_str(&json).map_err(|e| e.to_string())?;
        let same = back.state().iter().zip(f.state().iter()).all(|(p, q)| p.to_bits() == q.to_bits())
            && back.covariance().iter().zip(f.covariance().iter()).all(|(p, q)| p.to_bits() == q.to_bits());
        check(&format!("Kf snapshot {i}"), same)?;
    }
    // an EKF restored mid-run continues as the one that ran on
    let sensor = LinearSensor::new(Matrix1x2::new(1.0, 0.0), Matrix1::new(0.01)).map_err(|e| e.to_string())?;
    let mut ekf = Ekf::new(Vector2::new(0.3, 0.0), Matrix2::identity() * 0.1).map_err(|e| e.to_string())?;
    let mut restored = None;
    for k in 0..200 {
        ekf.predict(&Pendulum, &(), 0.01).map_err(|e| e.to_string())?;
        ekf.update(&sensor, &Vector1::new(0.3 * (k as f64 * 0.031).cos())).map_err(|e| e.to_string())?;
        if k == 99 {
            restored = Some(serde_json::to_string(&ekf).map_err(|e| e.to_string())?);
        }
    }
    let mut again: Ekf<Vector2<f64>> =
        serde_json::from_str(&restored.ok_or("no snapshot")?).map_err(|e| e.to_string())?;
    for k in 100..200 {
        again.predict(&Pendulum, &(), 0.01).map_err(|e| e.to_string())?;
        again.update(&sensor, &Vector1::new(0.3 * (k as f64 * 0.031).cos())).map_err(|e| e.to_string())?;
    }
    check("restored EKF", again.state() == ekf.state() && again.covariance() == ekf.covariance())?;
    // a smoother's recording
    let mut f = Ekf::new(Vector2::new(0.3, 0.0), Matrix2::identity() * 0.1).map_err(|e| e.to_string())?;
    let mut rts = Rts::new();
    for k in 0..50 {
        rts.predict(&mut f, &Pendulum, &(), 0.01).map_err(|e| e.to_string())?;
        f.update(&sensor, &Vector1::new(0.3 * (k as f64 * 0.031).cos())).map_err(|e| e.to_string())?;
    }
    let json = serde_json::to_string(&rts).map_err(|e| e.to_string())?;
    let back: Rts<Vector2<f64>> = serde_json::from_str(&json).map_err(|e| e.to_string())?;
    check("Rts recording", back == rts)?;
    Ok(())
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => {
            println!("user crate: 2000 snapshots, a restored EKF and an Rts recording read back bit for bit");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("user crate: {e}");
            ExitCode::FAILURE
        }
    }
}
