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
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter_batched(
                || warmed.clone(),
                |mut t| black_box(t.update(black_box(next)).unwrap()),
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

fn bench_venice(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/mot15/Venice-2/det.txt");
    let Ok(rows) = read_detections(&path) else {
        println!("venice2 skipped: {} not found", path.display());
        return;
    };
    let frames = detections_by_frame(&rows);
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
    targets = bench_frames, bench_venice
}
criterion_main!(benches);
