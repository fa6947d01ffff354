//! Tracker frame time against the number of live objects, and a whole real
//! sequence in frames per second.
//!
//! `cargo bench --bench tracking`.
//!
//! - `frame/TRACKER/N`: one frame of `estim::tracking::synthetic::crowd(N)`
//!   (pedestrian-sized boxes at a busy street's density, 2 % missed
//!   detections), from a tracker warmed up on the 30 frames before it; each
//!   iteration starts from a clone of that tracker, so iterations are the
//!   same frame. The clone is outside the timing.
//! - `venice2/TRACKER`: every frame of MOT15 Venice-2's public detections
//!   (600 frames), read from `../shared/data/mot15/Venice-2` (skipped with a
//!   message when absent); criterion's throughput is frames per second.
//!
//! Every benchmark checks that the tracker reported finite boxes for most
//! objects, so a tracker that lost everything cannot pass for a fast one.

use criterion::{BatchSize, BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use estim::tracking::mot::{detections_by_frame, read_detections};
use estim::tracking::synthetic::crowd;
use estim::tracking::track::Detection;
use estim::tracking::tracker::{ByteTrack, OcSort, Sort, TrackedBox, Tracker, run};
use std::hint::black_box;
use std::path::Path;
use std::time::Duration;

const WARM_UP_FRAMES: usize = 30;

fn check(out: &[TrackedBox], expected: usize) {
    let finite = out.iter().filter(|t| [t.bbox.x, t.bbox.y, t.bbox.w, t.bbox.h].iter().all(|v| v.is_finite())).count();
    assert!(finite * 10 >= expected * 8, "only {finite} of {expected} objects reported");
}

fn frame_bench<T: Tracker + Clone>(c: &mut Criterion, name: &str, make: impl Fn() -> T) {
    let mut g = c.benchmark_group(format!("frame/{name}"));
    for n in [10usize, 100, 1000, 10000] {
        let scene = crowd(n, WARM_UP_FRAMES + 1, 11);
        let mut warmed = make();
        for dets in &scene.frames[..WARM_UP_FRAMES] {
            warmed.update(dets).unwrap();
        }
        let next: &Vec<Detection> = &scene.frames[WARM_UP_FRAMES];
        check(&warmed.clone().update(next).unwrap(), n);
        if n >= 1000 {
            g.sample_size(10);
        }
        // the tracker is handed back with the frame's output, so that
        // criterion drops it outside the timed part: a frame's cost, not
        // that of freeing a whole tracker (10000 boxed filters)
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter_batched(
                || warmed.clone(),
                |mut t| {
                    let out = t.update(black_box(next)).unwrap();
                    black_box((t, out))
                },
                BatchSize::LargeInput,
            )
        });
    }
    g.finish();
}

fn bench_frames(c: &mut Criterion) {
    frame_bench(c, "sort", Sort::original);
    frame_bench(c, "bytetrack", ByteTrack::original);
    frame_bench(c, "ocsort", OcSort::original);
}

/// One track's filter step (predict + update) on each box model: the box
/// model's `advance` and `update` on its `Kf`, what the trackers pay per
/// object.
fn bench_filters(c: &mut Criterion) {
    use estim::tracking::{BBox, BoxModel, CvBox, SortBox, XyahBox};
    fn step<M: BoxModel>(c: &mut Criterion, name: &str, m: M) {
        let b0 = BBox::new(100.0, 50.0, 40.0, 100.0).unwrap();
        let z = BBox::new(101.0, 50.5, 40.5, 100.5).unwrap();
        let f0 = m.initiate(&b0).unwrap();
        c.bench_function(&format!("filter/{name}"), |b| {
            b.iter(|| {
                let mut f = f0.clone();
                m.advance(&mut f).unwrap();
                m.update(&mut f, black_box(&z)).unwrap();
                let out = m.bbox(&f).unwrap();
                assert!(out.w.is_finite());
                black_box(out)
            })
        });
    }
    {
        // the predict alone, to split the step's cost
        let m = SortBox::original();
        let f0 = m.initiate(&BBox::new(100.0, 50.0, 40.0, 100.0).unwrap()).unwrap();
        c.bench_function("filter/sort-7/predict", |b| {
            b.iter(|| {
                let mut f = f0.clone();
                m.advance(&mut f).unwrap();
                assert!(m.bbox(&f).is_some());
                black_box(f)
            })
        });
    }
    step(c, "sort-7", SortBox::original());
    step(c, "xyah-8", XyahBox::bytetrack());
    step(c, "cv-6", CvBox::new(1.0, 1.0, 2.0).unwrap());
}

/// The assignment on SORT-like cost matrices of n tracks by n detections,
/// where gating leaves each track 2 or 3 candidate detections among its
/// neighbours (groups of 4, as objects near each other in a scene): dense
/// Jonker-Volgenant on the full matrix (non-candidates cost 1) against the
/// sparse solver, which splits the candidates into independent groups, and
/// the classical Munkres method (and JV's plain `solve`) on the same full
/// matrix.
fn bench_assignment(c: &mut Criterion) {
    use estim::tracking::assignment::{CostMatrix, assign, assign_sparse, solve, solve_munkres};
    use estim::tracking::synthetic::SplitMix64;
    let mut g = c.benchmark_group("assignment");
    for n in [10usize, 100, 1000] {
        let mut rng = SplitMix64::new(5);
        let mut edges = Vec::new();
        for i in 0..n {
            let group = i / 4 * 4;
            for d in 0..4 {
                let j = group + d;
                if j < n && (j == i || rng.uniform() < 0.5) {
                    edges.push((i, j, 0.7 * rng.uniform()));
                }
            }
        }
        let mut dense = vec![1.0; n * n];
        for &(i, j, cst) in &edges {
            dense[i * n + j] = cst;
        }
        let m = CostMatrix::new(n, n, dense).unwrap();
        if n <= 1000 {
            g.sample_size(10);
            g.bench_with_input(BenchmarkId::new("dense", n), &n, |b, _| b.iter(|| black_box(assign(&m, 0.7).unwrap())));
        }
        g.bench_with_input(BenchmarkId::new("dense-solve", n), &n, |b, _| b.iter(|| black_box(solve(&m).unwrap())));
        if n <= 100 {
            // the classical Hungarian method on the same (complete) matrix
            g.bench_with_input(BenchmarkId::new("munkres", n), &n, |b, _| {
                b.iter(|| black_box(solve_munkres(&m).unwrap()))
            });
        }
        g.bench_with_input(BenchmarkId::new("sparse", n), &n, |b, _| {
            b.iter(|| black_box(assign_sparse(n, n, black_box(&edges), 0.7).unwrap()))
        });
    }
    g.finish();
}

fn bench_venice(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/mot15/Venice-2/det.txt");
    let Ok(rows) = read_detections(&path) else {
        println!("venice2 skipped: {} not found", path.display());
        return;
    };
    let frames = detections_by_frame(&rows).unwrap();
    let mut g = c.benchmark_group("venice2");
    g.throughput(Throughput::Elements(frames.len() as u64));
    g.sample_size(20);
    fn one<T: Tracker>(
        g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
        name: &str,
        frames: &[Vec<Detection>],
        make: impl Fn() -> T,
    ) {
        let rows = run(&mut make(), frames).unwrap();
        assert!(rows.len() > frames.len(), "{name} reported almost nothing");
        g.bench_function(name, |b| b.iter(|| black_box(run(&mut make(), black_box(frames)).unwrap())));
    }
    one(&mut g, "sort", &frames, Sort::original);
    one(&mut g, "bytetrack", &frames, ByteTrack::original);
    one(&mut g, "ocsort", &frames, OcSort::original);
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(2));
    targets = bench_filters, bench_assignment, bench_frames, bench_venice
}
criterion_main!(benches);
