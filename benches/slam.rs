//! EKF-SLAM on the growing state: one update (a range-bearing sighting of
//! one landmark) and one prediction (a pose increment) against the number
//! of landmarks, 100 to 2000; the floor under the update (one read and write
//! pass over the stored covariance triangle, which the update cannot beat);
//! adding and removing a landmark at 1000; the compressed filter's reading
//! in a local area and its leaving, against the full update, at 1000 and
//! 5000; and the whole Victoria Park file (one run, compressed, and the
//! default's nine that choose the odometry noise).
//!
//! `cargo bench --bench slam`. The update and prediction run on the same
//! filter again and again (the readings are the predicted ones, so the
//! estimate stays put; the cost does not depend on the values). The growth
//! exponents are fitted from these medians in `docs/performance.md`.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use estim::Measurement;
use estim::growing::GrowingEkf;
use estim::robot::{Compounding, Increment, Pose};
use estim::slam::{NoiseScale, Point, PoseAndPoint, RangeBearingSensor, RunOptions, read_dataset, run_slam};
use nalgebra::{Matrix2, Matrix3, Vector2};
use std::hint::black_box;
use std::time::Duration;

const COUNTS: [usize; 5] = [100, 250, 500, 1000, 2000];

/// A filter with `n` landmarks on a ring, correlated with the pose by one
/// round of sightings.
fn map(n: usize) -> GrowingEkf<Pose<f64>, Point> {
    let mut f = GrowingEkf::<Pose<f64>, Point>::new(Pose::new(0.0, 0.0, 0.0), Matrix3::identity() * 0.01).unwrap();
    for i in 0..n {
        let a = i as f64 * 2.399;
        let r = 5.0 + (i % 40) as f64;
        f.push(Vector2::new(r * a.cos(), r * a.sin()), Matrix2::identity() * 0.5).unwrap();
    }
    let sensor = RangeBearingSensor::new(0.1, 0.01).unwrap();
    for i in (0..n).step_by((n / 50).max(1)) {
        let z = sensor.measure::<f64>(&f.joint::<5>(i).unwrap());
        f.update(i, &sensor, &z).unwrap();
    }
    f
}

fn bench_growing(c: &mut Criterion) {
    let sensor = RangeBearingSensor::new(0.1, 0.01).unwrap();
    let analytic = sensor.analytic();
    let step = Increment {
        dx: 0.5,
        dy: 0.0,
        dtheta: 0.01,
        covariance: Matrix3::from_diagonal(&nalgebra::Vector3::new(1e-4, 4e-6, 4e-6)),
    };
    let mut g = c.benchmark_group("slam");
    g.warm_up_time(Duration::from_millis(500));
    for n in COUNTS {
        let mut f = map(n);
        let i = n / 2;
        let at: PoseAndPoint = f.joint::<5>(i).unwrap();
        let z = sensor.measure::<f64>(&at);
        g.bench_with_input(BenchmarkId::new("update", n), &n, |b, _| {
            b.iter(|| black_box(f.update(i, black_box(&sensor), black_box(&z)).unwrap().nis))
        });
        g.bench_with_input(BenchmarkId::new("update-analytic", n), &n, |b, _| {
            b.iter(|| black_box(f.update(i, black_box(&analytic), black_box(&z)).unwrap().nis))
        });
        g.bench_with_input(BenchmarkId::new("predict", n), &n, |b, _| {
            b.iter(|| f.predict(black_box(&Compounding), black_box(&step), 0.0).unwrap())
        });
        // the floor: every stored entry read and written once (P ← 1.0 · P)
        let mut m = f.covariance_matrix();
        g.bench_with_input(BenchmarkId::new("triangle-pass", n), &n, |b, _| {
            b.iter(|| {
                for j in 0..m.ncols() {
                    for v in &mut m.col_as_slice_mut(j)[j..] {
                        *v *= black_box(1.0);
                    }
                }
            })
        });
        if n == 1000 {
            g.bench_function("augment-and-remove/1000", |b| {
                let z = estim::robot::RangeBearing { range: 7.0, bearing: 0.3 };
                b.iter(|| {
                    let k = f.augment(black_box(&sensor), black_box(&z)).unwrap();
                    black_box(f.remove(k).unwrap())
                })
            });
        }
    }
    g.finish();
}

/// JCBB on one dense scan: 12 readings of a 15 x 15 grid of landmarks 1 m
/// apart, the robot 0.45 m uncertain, several candidates per reading (the
/// search is bounded; see `estim_slam::association::JCBB_BUDGET`).
fn bench_jcbb(c: &mut Criterion) {
    use estim::slam::{Association, Gates, Slam};
    let precise = RangeBearingSensor::new(0.05, 0.005).unwrap();
    let sensor = RangeBearingSensor::new(0.3, 0.03).unwrap();
    let start = GrowingEkf::<Pose<f64>, Point>::new(Pose::new(0.0, 0.0, 0.0), Matrix3::zeros()).unwrap();
    let mut slam = Slam::new(start).unwrap();
    let grid: Vec<Vector2<f64>> =
        (0..225).map(|k| Vector2::new(3.0 + (k % 15) as f64, (k / 15) as f64 - 7.0)).collect();
    for (id, p) in grid.iter().enumerate() {
        let z = precise.measure::<f64>(&PoseAndPoint::new(Pose::new(0.0, 0.0, 0.0), *p));
        slam.observe(id as u64, &precise, &z).unwrap();
    }
    let blur = Increment {
        dx: 0.0,
        dy: 0.0,
        dtheta: 0.0,
        covariance: Matrix3::from_diagonal(&nalgebra::Vector3::new(0.2, 0.2, 1e-4)),
    };
    slam.predict(&Compounding, &blur, 0.0).unwrap();
    let readings: Vec<_> = grid[100..112]
        .iter()
        .map(|p| sensor.measure::<f64>(&PoseAndPoint::new(Pose::new(0.0, 0.0, 0.0), *p)))
        .collect();
    let mut g = c.benchmark_group("slam");
    g.sample_size(10);
    g.bench_function("jcbb/12-readings-225-landmarks", |b| {
        b.iter(|| {
            let mut s = slam.clone();
            black_box(s.scan(&sensor, black_box(&readings), Association::Jcbb, &Gates::default()).unwrap().len())
        })
    });
    g.finish();
}

fn bench_victoria_park(c: &mut Criterion) {
    let file = std::path::Path::new("../shared/data/victoria_park/victoria_park.txt");
    let Ok(data) = read_dataset(file) else {
        eprintln!("victoria park skipped: no file at {}", file.display());
        return;
    };
    let mut g = c.benchmark_group("victoria-park");
    g.sample_size(10);
    // one run, and the default: nine runs to choose the odometry noise factor
    let once = RunOptions { odometry_scale: NoiseScale::Given(1.0), ..RunOptions::default() };
    g.bench_function("whole-file/known-fej", |b| b.iter(|| black_box(run_slam(&data, &once).unwrap().fused)));
    let compressed = RunOptions { compressed: true, ..once };
    g.bench_function("whole-file/known-fej-compressed", |b| {
        b.iter(|| black_box(run_slam(&data, &compressed).unwrap().fused))
    });
    g.bench_function("whole-file/known-fej-tuned", |b| {
        b.iter(|| black_box(run_slam(&data, &RunOptions::default()).unwrap().fused))
    });
    g.finish();
}

/// The compressed filter (Guivant and Nebot 2001) at 1000 and 5000
/// landmarks, against the full filter's update on the same map: one
/// reading in a local area of 40 landmarks (83 states), and the leaving
/// that carries the area to the whole map (measured after one reading of
/// each area landmark; the cost does not depend on how many were fused).
fn bench_compressed(c: &mut Criterion) {
    use criterion::BatchSize;
    use estim::growing::CompressedEkf;
    let sensor = RangeBearingSensor::new(0.1, 0.01).unwrap();
    let mut g = c.benchmark_group("slam-compressed");
    g.sample_size(10);
    for n in [1000, 5000] {
        let mut full = map(n);
        let z = sensor.measure::<f64>(&full.joint::<5>(0).unwrap());
        g.bench_with_input(BenchmarkId::new("full-update", n), &n, |b, _| {
            b.iter(|| black_box(full.update(0, black_box(&sensor), black_box(&z)).unwrap().nis))
        });
        let area: Vec<usize> = (0..40).map(|k| k * n / 40).collect();
        let mut compressed = CompressedEkf::new(full);
        compressed.enter(&area).unwrap();
        for k in 0..area.len() {
            let z = sensor.measure::<f64>(&compressed.local().joint::<5>(k).unwrap());
            compressed.update(k, &sensor, &z).unwrap();
        }
        let ready = compressed.clone();
        let z = sensor.measure::<f64>(&compressed.local().joint::<5>(0).unwrap());
        g.bench_with_input(BenchmarkId::new("update-in-area", n), &n, |b, _| {
            b.iter(|| black_box(compressed.update(0, black_box(&sensor), black_box(&z)).unwrap().nis))
        });
        g.bench_with_input(BenchmarkId::new("leave", n), &n, |b, _| {
            b.iter_batched(|| ready.clone(), |mut c| c.leave().unwrap(), BatchSize::LargeInput)
        });
    }
    g.finish();
}

criterion_group!(benches, bench_growing, bench_jcbb, bench_compressed, bench_victoria_park);
criterion_main!(benches);
