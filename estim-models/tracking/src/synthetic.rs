//! Synthetic scenes with known truth, for tests, examples and benchmarks.
//!
//! Deterministic: noise comes from a seeded SplitMix64 generator, so a scene
//! is the same on every run and every machine.

use crate::bbox::BBox;
use crate::track::Detection;

/// A scene: detections per frame and the truth behind them.
#[derive(Clone, Debug)]
pub struct Scene {
    /// Detections of frames 1, 2, ...
    pub frames: Vec<Vec<Detection>>,
    /// The true boxes of frames 1, 2, ... with their object ids (present
    /// whether or not they were detected).
    pub truth: Vec<Vec<(u64, BBox)>>,
    /// The region where objects are not detected (an empty box when none).
    pub occluder: BBox,
}

/// The seeded generator the scenes draw from (estim-core's, re-exported
/// here where the scenes first used it).
pub use estim_core::random::SplitMix64;

/// Two pedestrians-sized boxes (40 x 100 px) walking towards each other at
/// 4 px/frame on nearly the same line, crossing behind an occluder 120 px
/// wide in the middle of their path, where neither is detected. Detections
/// get 1 px of noise on each coordinate. 80 frames.
pub fn crossing_behind_occluder(seed: u64) -> Scene {
    let mut rng = SplitMix64::new(seed);
    let occluder = BBox { x: 340.0, y: 150.0, w: 120.0, h: 200.0 };
    let mut frames = Vec::new();
    let mut truth = Vec::new();
    for k in 0..80 {
        let t = f64::from(k);
        let a = BBox { x: 220.0 + 4.0 * t - 20.0, y: 190.0 + 0.3 * t, w: 40.0, h: 100.0 };
        let b = BBox { x: 580.0 - 4.0 * t - 20.0, y: 215.0 - 0.3 * t, w: 40.0, h: 100.0 };
        let mut dets = Vec::new();
        for tb in [a, b] {
            let (cx, _) = tb.centre();
            if cx > occluder.x && cx < occluder.right() {
                continue;
            }
            let noisy = BBox {
                x: tb.x + rng.normal(),
                y: tb.y + rng.normal(),
                w: (tb.w + rng.normal()).max(1.0),
                h: (tb.h + rng.normal()).max(1.0),
            };
            dets.push(Detection::new(noisy, 0.9));
        }
        frames.push(dets);
        truth.push(vec![(1, a), (2, b)]);
    }
    Scene { frames, truth, occluder }
}

/// `n` objects of pedestrian size moving at constant velocity (up to 3
/// px/frame) in an image sized so that density matches a busy MOT17 street
/// scene (about one object per 60 000 px², so 1000 objects fill about
/// 7750 x 7750 px), bouncing off the borders. 2 % of detections are missed,
/// noise is 1 px. `frames` frames.
pub fn crowd(n: usize, frames: usize, seed: u64) -> Scene {
    let mut rng = SplitMix64::new(seed);
    let side = (n as f64 * 60_000.0).sqrt().max(200.0);
    let mut objects: Vec<(f64, f64, f64, f64, f64, f64)> = (0..n)
        .map(|_| {
            let h = 60.0 + 80.0 * rng.uniform();
            let w = 0.4 * h;
            let (x, y) = (rng.uniform() * (side - w), rng.uniform() * (side - h));
            let (vx, vy) = (3.0 * (2.0 * rng.uniform() - 1.0), 1.0 * (2.0 * rng.uniform() - 1.0));
            (x, y, w, h, vx, vy)
        })
        .collect();
    let mut out = Scene {
        frames: Vec::with_capacity(frames),
        truth: Vec::with_capacity(frames),
        occluder: BBox { x: 0.0, y: 0.0, w: 0.0, h: 0.0 },
    };
    for _ in 0..frames {
        let mut dets = Vec::with_capacity(n);
        let mut truth = Vec::with_capacity(n);
        for (id, o) in objects.iter_mut().enumerate() {
            o.0 += o.4;
            o.1 += o.5;
            if o.0 < 0.0 || o.0 + o.2 > side {
                o.4 = -o.4;
            }
            if o.1 < 0.0 || o.1 + o.3 > side {
                o.5 = -o.5;
            }
            let b = BBox { x: o.0, y: o.1, w: o.2, h: o.3 };
            truth.push((id as u64 + 1, b));
            if rng.uniform() < 0.02 {
                continue;
            }
            let noisy =
                BBox { x: b.x + rng.normal(), y: b.y + rng.normal(), w: b.w + rng.normal(), h: b.h + rng.normal() };
            dets.push(Detection::new(noisy, 0.7 + 0.3 * rng.uniform()));
        }
        out.frames.push(dets);
        out.truth.push(truth);
    }
    out
}
