//! The framework's speed proof on a state of realistic size: a 15-DOF
//! strapdown INS with a 6-D GPS position + velocity fix
//! (`estim-core/tests/suite/support/ins.rs`), one EKF step (predict + update) with
//! the model's analytic Jacobians against the same step with derived ones, in
//! one run; and each Jacobian alone.
//!
//! `cargo bench --bench ins`. Every benchmark checks that its filter stayed
//! finite.
//!
//! The derived side is the framework's generic path, nothing special to this
//! model: a tracer pass for the pattern, then one forward pass on `Jet`, packed,
//! with the manifold ends written down
//! (`docs/performance.md` explains the choice and what was rejected).

#[path = "../estim-core/tests/suite/support/ins.rs"]
mod ins;

use criterion::{Criterion, criterion_group, criterion_main};
use estim::jacobian::{Derived, measurement_jacobian, process_jacobian};
use estim::prelude::*;
use ins::{Gps, Strapdown, cruising, prior, turning};
use std::hint::black_box;

fn bench_ins(c: &mut Criterion) {
    let (model, u, dt) = (Strapdown::new(), turning(), 0.01);
    let gps = Gps::new(u.gyro);
    let x0 = cruising();
    // a fix one step ahead of the prior, slightly off
    let mut z = gps.measure::<f64>(&model.predict::<f64>(&x0, &u, dt));
    z.position.x += 0.3;
    z.velocity.y -= 0.05;

    let mut g = c.benchmark_group("step");
    macro_rules! step {
        ($name:expr, $process:expr, $sensor:expr) => {{
            let start = Ekf::new(x0, prior()).unwrap();
            let (process, sensor) = ($process, $sensor);
            let mut f = start.clone();
            g.bench_function($name, |b| {
                b.iter(|| {
                    // the same prior every step: the time of one step
                    f.clone_from(&start);
                    f.predict(black_box(&process), black_box(&u), dt).unwrap();
                    let r = f.update(black_box(&sensor), black_box(&z)).unwrap();
                    black_box(r.nis)
                })
            });
            assert!(f.covariance().iter().all(|v| v.is_finite()) && f.state().is_finite());
        }};
    }
    step!("ins-15/analytic", model.clone(), gps.clone());
    step!("ins-15/derived", Derived(model.clone()), Derived(gps.clone()));
    g.finish();

    let mut g = c.benchmark_group("jacobian");
    macro_rules! jac {
        ($name:expr, $process:expr, $sensor:expr) => {{
            let (process, sensor) = ($process, $sensor);
            g.bench_function(format!("ins-15/process/{}", $name), |b| {
                b.iter(|| {
                    let (fx, f) = process_jacobian(black_box(&process), black_box(&x0), black_box(&u), dt);
                    assert!(fx.is_finite() && f[(0, 0)].is_finite());
                    black_box(f)
                })
            });
            g.bench_function(format!("ins-15/gps/{}", $name), |b| {
                b.iter(|| {
                    let (hx, h) = measurement_jacobian(black_box(&sensor), black_box(&x0));
                    assert!(hx.is_finite() && h[(0, 0)].is_finite());
                    black_box(h)
                })
            });
        }};
    }
    jac!("analytic", model.clone(), gps.clone());
    jac!("derived", Derived(model.clone()), Derived(gps.clone()));
    g.finish();
}

criterion_group!(benches, bench_ins);
criterion_main!(benches);
