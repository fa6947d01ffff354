//! The RTS smoother against a second method: the batch solution of the whole
//! linear-Gaussian run. Stacking every state of a run into one vector, the
//! prior, the dynamics and the measurements are one linear least-squares
//! problem whose normal equations give the posterior of all states given all
//! measurements: its mean and covariance blocks are what a smoother must
//! produce (Särkkä 2013, ch. 8: RTS is the recursive solution of this
//! problem). The run has a control input, which filterpy's smoother leaves
//! out, so this also checks that the recorded prediction is used.

use estim_core::{Belief, Error, Estimator, Kf, LinearModel, LinearSensor, Rts, Step, Update};
use nalgebra::{DMatrix, DVector, Matrix1, Matrix1x2, Matrix2, Vector1, Vector2};

const N: usize = 25;

struct Run {
    f: Matrix2<f64>,
    b: Vector2<f64>,
    q: Matrix2<f64>,
    h: Matrix1x2<f64>,
    r: f64,
    x0: Vector2<f64>,
    p0: Matrix2<f64>,
    u: Vec<f64>,
    z: Vec<f64>,
}

fn run() -> Run {
    let dt = 0.5;
    // a deterministic, irregular input and measurement sequence
    let u: Vec<f64> = (0..N).map(|k| (0.7 * k as f64).sin()).collect();
    let z: Vec<f64> = (0..N).map(|k| 0.3 * k as f64 + (1.9 * k as f64).cos()).collect();
    Run {
        f: Matrix2::new(1.0, dt, 0.0, 1.0),
        b: Vector2::new(0.5 * dt * dt, dt),
        q: Matrix2::new(dt.powi(3) / 3.0, dt.powi(2) / 2.0, dt.powi(2) / 2.0, dt) * 0.2,
        h: Matrix1x2::new(1.0, 0.0),
        r: 0.8,
        x0: Vector2::new(0.5, -0.2),
        p0: Matrix2::new(2.0, 0.3, 0.3, 1.0),
        u,
        z,
    }
}

/// The posterior of all states x_0..x_N by the normal equations.
fn batch(r: &Run) -> (DVector<f64>, DMatrix<f64>) {
    let n = 2 * (N + 1);
    let mut info = DMatrix::<f64>::zeros(n, n);
    let mut rhs = DVector::<f64>::zeros(n);
    let mut add = |rows: &DMatrix<f64>, w: &DMatrix<f64>, y: &DVector<f64>| {
        info += rows.transpose() * w * rows;
        rhs += rows.transpose() * w * y;
    };
    // prior on x_0
    let mut a = DMatrix::<f64>::zeros(2, n);
    a.view_mut((0, 0), (2, 2)).fill_with_identity();
    let p0i = r.p0.try_inverse().unwrap();
    add(&a, &DMatrix::from_column_slice(2, 2, p0i.as_slice()), &DVector::from_column_slice(r.x0.as_slice()));
    let qi = r.q.try_inverse().unwrap();
    for k in 0..N {
        // x_{k+1} - F x_k = B u_k + w
        let mut a = DMatrix::<f64>::zeros(2, n);
        a.view_mut((0, 2 * k), (2, 2)).copy_from(&(-r.f));
        a.view_mut((0, 2 * k + 2), (2, 2)).fill_with_identity();
        let y = r.b * r.u[k];
        add(&a, &DMatrix::from_column_slice(2, 2, qi.as_slice()), &DVector::from_column_slice(y.as_slice()));
        // z_k = H x_{k+1} + v
        let mut a = DMatrix::<f64>::zeros(1, n);
        a.view_mut((0, 2 * k + 2), (1, 2)).copy_from(&r.h);
        add(&a, &DMatrix::from_element(1, 1, 1.0 / r.r), &DVector::from_element(1, r.z[k]));
    }
    let cov = info.clone().try_inverse().unwrap();
    (&cov * rhs, cov)
}

fn smoothed(r: &Run) -> Vec<Belief<Vector2<f64>>> {
    let model = LinearModel::new(r.f, r.b, r.q).unwrap();
    let sensor = LinearSensor::new(r.h, Matrix1::new(r.r)).unwrap();
    let mut kf = Kf::new(r.x0, r.p0).unwrap();
    let mut rts = Rts::new();
    for k in 0..N {
        rts.predict(&mut kf, &model, &Vector1::new(r.u[k]), 1.0).unwrap();
        kf.update(&sensor, &Vector1::new(r.z[k])).unwrap();
    }
    rts.smooth(kf.belief()).unwrap().into_vec()
}

#[test]
fn rts_equals_the_batch_solution() {
    let r = run();
    let (mean, cov) = batch(&r);
    let s = smoothed(&r);
    assert_eq!(s.len(), N + 1);
    for (k, b) in s.iter().enumerate() {
        let m = mean.rows(2 * k, 2);
        let c = cov.view((2 * k, 2 * k), (2, 2));
        assert!((b.state() - m).amax() < 1e-9, "step {k}: mean {} vs batch {}", b.state(), m);
        assert!((b.covariance() - c).amax() < 1e-9, "step {k}: covariance {} vs batch {}", b.covariance(), c);
    }
}

/// A recording edited into nonsense is refused with a typed error.
#[test]
fn a_corrupt_recording_is_an_error() {
    let b = Belief::new(Vector2::new(0.0, 0.0), Matrix2::identity()).unwrap();
    let mut rts = Rts::new();
    rts.push(Step { from: b.clone(), to: b.clone(), cross: Matrix2::new(f64::NAN, 0.0, 0.0, 1.0) });
    assert!(matches!(rts.smooth(&b), Err(Error::NonFinite { .. })));
    let empty: Rts<Vector2<f64>> = Rts::new();
    assert_eq!(empty.smooth(&b).unwrap().into_vec(), vec![b]);
}
