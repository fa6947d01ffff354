//! Victoria Park (`../shared/data/victoria_park/`, GTSAM's file) through
//! EKF-SLAM, scored against a second method: the batch maximum-likelihood
//! solution of the whole file (all 6,969 poses and 151 trees together),
//! computed here by Gauss-Newton with a sparse Cholesky factorisation
//! (faer), started from the EKF's estimate. The batch problem is GTSAM's:
//! between factors with the file's odometry covariances, bearing-range
//! factors with `σ_r = √c₁₁`, `σ_b = √(c₁₁ / 10)`, pose 0 fixed at the
//! origin.
//!
//! For scale (the figures, from GTSAM's iSAM2 on the same file):
//! dead reckoning is about 155 m RMS from the optimum; the target for the
//! EKF with known association is under 10 m RMS over poses and trees.
#![allow(clippy::needless_range_loop)] // Jacobian entries by index, as written in the math

use estim_robot::Pose;
use estim_slam::{Dataset, NoiseScale, Record, Run, RunOptions, dead_reckoning, read_dataset, reading, run_slam};
use faer::Mat;
use faer::linalg::solvers::Solve;
use faer::sparse::{SparseColMat, Triplet};
use std::collections::HashMap;
use std::path::PathBuf;

fn data() -> Dataset {
    let file = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/victoria_park/victoria_park.txt");
    read_dataset(file).expect("the Victoria Park file")
}

/// The data's own description (`../shared/data/README.md`): 6,969 poses,
/// 151 trees, 3,640 sightings.
#[test]
fn the_reader_sees_what_the_readme_describes() {
    let d = data();
    assert_eq!((d.odometry_count() + 1, d.sighting_count()), (6969, 3640));
    let trees: std::collections::HashSet<u64> = d
        .records
        .iter()
        .filter_map(|r| if let Record::Landmark { landmark, .. } = r { Some(*landmark) } else { None })
        .collect();
    assert_eq!(trees.len(), 151);
    let run = run_slam(&d, &RunOptions::default()).unwrap();
    // known association: every tree made once, every other sighting fused
    assert_eq!((run.made, run.fused, run.rejected, run.landmarks.len()), (151, 3640 - 151, 0, 151));
    assert_eq!(run.poses.len(), 6969);
    assert_eq!(dead_reckoning(&d).unwrap().len(), 6969);
}

/// The batch problem: variables are the poses after the first (3 each) and
/// the trees (2 each).
struct Batch {
    poses: HashMap<u64, usize>,
    trees: HashMap<u64, usize>,
    n: usize,
}

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
}

/// The whitened residuals of every factor at `x`, and (with `jacobian`)
/// their Jacobian's non-zeros.
fn residuals(
    d: &Dataset,
    b: &Batch,
    x: &[f64],
    first: u64,
    mut jacobian: Option<&mut Vec<(usize, usize, f64)>>,
) -> Vec<f64> {
    let pose = |id: u64| -> ([f64; 3], Option<usize>) {
        if id == first {
            ([0.0; 3], None)
        } else {
            let k = b.poses[&id];
            ([x[k], x[k + 1], x[k + 2]], Some(k))
        }
    };
    let mut r = Vec::new();
    for rec in &d.records {
        match rec {
            Record::Odometry { from, to, increment: u, .. } => {
                let ((pi, ki), (pj, kj)) = (pose(*from), pose(*to));
                let (s, c) = pi[2].sin_cos();
                let (dx, dy) = (pj[0] - pi[0], pj[1] - pi[1]);
                let e = [c * dx + s * dy - u.dx, -s * dx + c * dy - u.dy, wrap(pj[2] - pi[2] - u.dtheta)];
                // whiten by L⁻¹ with Σ = L Lᵀ
                let l = u.covariance.cholesky().expect("odometry covariance").l();
                let li = l.try_inverse().expect("invertible");
                let row0 = r.len();
                for a in 0..3 {
                    r.push((0..3).map(|k| li[(a, k)] * e[k]).sum());
                }
                if let Some(jac) = jacobian.as_deref_mut() {
                    // ∂e/∂pi and ∂e/∂pj
                    let dpi = [[-c, -s, -s * dx + c * dy], [s, -c, -c * dx - s * dy], [0.0, 0.0, -1.0]];
                    let dpj = [[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]];
                    for (k0, dp) in [(ki, dpi), (kj, dpj)] {
                        let Some(k0) = k0 else { continue };
                        for a in 0..3 {
                            for v in 0..3 {
                                let val: f64 = (0..3).map(|k| li[(a, k)] * dp[k][v]).sum();
                                jac.push((row0 + a, k0 + v, val));
                            }
                        }
                    }
                }
            }
            Record::Landmark { pose: from, landmark, at, covariance, .. } => {
                let (pi, ki) = pose(*from);
                let kl = b.trees[landmark];
                let z = reading(at);
                let (sr, sb) = (covariance[(0, 0)].sqrt(), (covariance[(0, 0)] / 10.0).sqrt());
                let (dx, dy) = (x[kl] - pi[0], x[kl + 1] - pi[1]);
                let q = dx * dx + dy * dy;
                let range = q.sqrt();
                let row0 = r.len();
                r.push((range - z.range) / sr);
                r.push(wrap(dy.atan2(dx) - pi[2] - z.bearing) / sb);
                if let Some(jac) = jacobian.as_deref_mut() {
                    let dr = [-dx / range, -dy / range, 0.0, dx / range, dy / range];
                    let db = [dy / q, -dx / q, -1.0, -dy / q, dx / q];
                    for (a, (row, s)) in [(dr, sr), (db, sb)].into_iter().enumerate() {
                        if let Some(ki) = ki {
                            for v in 0..3 {
                                jac.push((row0 + a, ki + v, row[v] / s));
                            }
                        }
                        for v in 0..2 {
                            jac.push((row0 + a, kl + v, row[3 + v] / s));
                        }
                    }
                }
            }
        }
    }
    r
}

fn cost(r: &[f64]) -> f64 {
    0.5 * r.iter().map(|v| v * v).sum::<f64>()
}

/// The batch optimum by Gauss-Newton from `x0`: `(JᵀJ) δ = -Jᵀ r` by sparse
/// Cholesky, until the step is below 1e-6 m (at most 30 iterations).
fn gauss_newton(d: &Dataset, b: &Batch, first: u64, x0: Vec<f64>) -> (Vec<f64>, usize) {
    let mut x = x0;
    for iteration in 1..=30 {
        let mut jac = Vec::new();
        let r = residuals(d, b, &x, first, Some(&mut jac));
        // JᵀJ's lower triangle and Jᵀr, row by row of J
        let mut rows: Vec<Vec<(usize, f64)>> = vec![Vec::new(); r.len()];
        for (i, j, v) in jac {
            rows[i].push((j, v));
        }
        let mut normal: HashMap<(usize, usize), f64> = HashMap::new();
        let mut g = vec![0.0; b.n];
        for (i, row) in rows.iter().enumerate() {
            for &(j, vj) in row {
                g[j] -= vj * r[i];
                for &(k, vk) in row {
                    if k >= j {
                        *normal.entry((k, j)).or_default() += vj * vk;
                    }
                }
            }
        }
        let triplets: Vec<Triplet<usize, usize, f64>> =
            normal.into_iter().map(|((k, j), v)| Triplet::new(k, j, v)).collect();
        let a = SparseColMat::<usize, f64>::try_new_from_triplets(b.n, b.n, &triplets).expect("the normal matrix");
        let llt = a.sp_cholesky(faer::Side::Lower).expect("JᵀJ positive definite");
        let rhs = Mat::<f64>::from_fn(b.n, 1, |i, _| g[i]);
        let step = llt.solve(&rhs);
        let mut largest: f64 = 0.0;
        for (i, xi) in x.iter_mut().enumerate() {
            *xi += step[(i, 0)];
            largest = largest.max(step[(i, 0)].abs());
        }
        if largest < 1e-6 {
            return (x, iteration);
        }
    }
    (x, 30)
}

/// The EKF's estimate as the batch problem's variables.
fn variables(b: &Batch, poses: &[(u64, Pose<f64>)], trees: &[(u64, nalgebra::Vector2<f64>)]) -> Vec<f64> {
    let mut x = vec![0.0; b.n];
    for (id, p) in poses {
        if let Some(&k) = b.poses.get(id) {
            x[k..k + 3].copy_from_slice(&[p.x, p.y, p.heading]);
        }
    }
    for (id, l) in trees {
        let k = b.trees[id];
        x[k..k + 2].copy_from_slice(&[l.x, l.y]);
    }
    x
}

fn rms(a: &[f64], b: &[f64], stride: usize, range: std::ops::Range<usize>) -> f64 {
    let mut sum = 0.0;
    let mut n = 0;
    for k in range.step_by(stride) {
        sum += (a[k] - b[k]).powi(2) + (a[k + 1] - b[k + 1]).powi(2);
        n += 1;
    }
    (sum / n as f64).sqrt()
}

/// The batch variables' layout from a run's ids.
fn batch(run: &Run) -> (Batch, usize) {
    let mut b = Batch { poses: HashMap::new(), trees: HashMap::new(), n: 0 };
    for (id, _) in &run.poses[1..] {
        b.poses.insert(*id, b.n);
        b.n += 3;
    }
    let tree_start = b.n;
    for (id, _, _) in &run.landmarks {
        b.trees.insert(*id, b.n);
        b.n += 2;
    }
    (b, tree_start)
}

fn estimate(b: &Batch, run: &Run) -> Vec<f64> {
    let trees: Vec<(u64, nalgebra::Vector2<f64>)> = run.landmarks.iter().map(|l| (l.0, l.1)).collect();
    variables(b, &run.poses, &trees)
}

#[test]
#[ignore = "a batch Gauss-Newton over 21,000 unknowns: run in release by .ci/run"]
fn known_association_is_within_10_m_of_the_batch_optimum() {
    let d = data();
    let tuned = run_slam(&d, &RunOptions::default()).unwrap();
    let as_given = RunOptions { odometry_scale: NoiseScale::Given(1.0), ..RunOptions::default() };
    let fej = run_slam(&d, &as_given).unwrap();
    let standard = run_slam(&d, &RunOptions { first_estimates: false, ..as_given }).unwrap();
    let first = fej.poses[0].0;
    let (b, tree_start) = batch(&fej);
    let (x_tuned, x_fej, x_standard) = (estimate(&b, &tuned), estimate(&b, &fej), estimate(&b, &standard));
    let (optimum, iterations) = gauss_newton(&d, &b, first, x_fej.clone());
    // the same optimum from the other start: the oracle does not depend on it
    let (again, _) = gauss_newton(&d, &b, first, x_standard.clone());
    let c_opt = cost(&residuals(&d, &b, &optimum, first, None));
    let c_again = cost(&residuals(&d, &b, &again, first, None));
    assert!((c_opt - c_again).abs() < 1e-6 * c_opt, "two starts, two optima: {c_opt} and {c_again}");
    // dead reckoning, its trees placed from their first sighting
    let dr = dead_reckoning(&d).unwrap();
    let dr_pose: HashMap<u64, Pose<f64>> = dr.iter().copied().collect();
    let mut dr_trees: HashMap<u64, nalgebra::Vector2<f64>> = HashMap::new();
    for rec in &d.records {
        if let Record::Landmark { pose, landmark, at, .. } = rec {
            let p = dr_pose[pose];
            let (s, c) = p.heading.sin_cos();
            dr_trees
                .entry(*landmark)
                .or_insert(nalgebra::Vector2::new(p.x + c * at.x - s * at.y, p.y + s * at.x + c * at.y));
        }
    }
    let x_dr = variables(&b, &dr, &dr_trees.into_iter().collect::<Vec<_>>());
    let pose_rms = |x: &[f64]| rms(x, &optimum, 3, 0..tree_start);
    let tree_rms = |x: &[f64]| rms(x, &optimum, 2, tree_start..b.n);
    let cost_at = |x: &[f64]| cost(&residuals(&d, &b, x, first, None));
    println!("Gauss-Newton: {iterations} iterations, cost at the optimum {c_opt:.1}");
    let tuned_name = format!("EKF, FEJ, odometry noise x{:.1} (most likely)", tuned.odometry_scale);
    for (name, x) in [
        (tuned_name.as_str(), &x_tuned),
        ("EKF, FEJ, the file's noise", &x_fej),
        ("EKF, standard, the file's noise", &x_standard),
        ("dead reckoning", &x_dr),
    ] {
        println!(
            "{name:>44}: poses {:7.2} m RMS, trees {:7.2} m RMS from the optimum; cost {:.3e} ({:.0}x the optimum's)",
            pose_rms(x),
            tree_rms(x),
            cost_at(x),
            cost_at(x) / c_opt
        );
    }
    assert!(iterations < 30, "Gauss-Newton did not converge");
    assert!([&x_tuned, &x_fej, &x_standard].iter().all(|x| c_opt <= cost_at(x)), "the optimum costs least");
    // the target, for the default run and for FEJ with the file's noise:
    // under 10 m RMS over poses and over trees
    assert!(pose_rms(&x_tuned) < 10.0 && tree_rms(&x_tuned) < 10.0);
    assert!(pose_rms(&x_fej) < 10.0 && tree_rms(&x_fej) < 10.0);
    // first estimates keep the map consistent: closer than the standard EKF's
    assert!(tree_rms(&x_fej) < tree_rms(&x_standard));
    // the figure the issue gives for dead reckoning: about 155 m
    assert!((100.0..250.0).contains(&pose_rms(&x_dr)), "dead reckoning {:.1} m", pose_rms(&x_dr));
}
