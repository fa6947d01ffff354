//! Two objects cross behind an occluder (`synthetic::crossing_behind_occluder`:
//! 29 frames undetected, both at once): every tracker with a coasting
//! lifecycle must give each object the same id before and after, and a
//! coasting track's gate (the innovation covariance of its centre) must grow
//! every frame it is unseen, because `P` grows with each predict.

use estim_tracking::BBox;
use estim_tracking::synthetic::crossing_behind_occluder;
use estim_tracking::track::TrackStatus;
use estim_tracking::tracker::{ByteTrack, OcSort, Tracker};

/// The reported id overlapping truth box `b` best, if any overlaps by 0.5.
fn id_of(out: &[estim_tracking::tracker::TrackedBox], b: &BBox) -> Option<u64> {
    out.iter().filter(|t| t.bbox.iou(b) >= 0.5).max_by(|p, q| p.bbox.iou(b).total_cmp(&q.bbox.iou(b))).map(|t| t.id)
}

fn check(name: &str, tracker: &mut dyn Tracker) {
    let scene = crossing_behind_occluder(3);
    let mut before = [None, None];
    let mut after = [None, None];
    let mut coasting_traces: Vec<f64> = Vec::new();
    for (k, dets) in scene.frames.iter().enumerate() {
        let out = tracker.update(dets).unwrap();
        for (slot, (_, b)) in scene.truth[k].iter().enumerate() {
            if k == 25 {
                before[slot] = id_of(&out, b);
            }
            if k == 70 {
                after[slot] = id_of(&out, b);
            }
        }
        // the gate of the track that was on object 1, while it coasts
        if (31..59).contains(&k)
            && let Some(v) = tracker.live().into_iter().find(|v| Some(v.id) == before[0])
        {
            assert!(v.time_since_update > 0 && v.status != TrackStatus::Deleted, "{name}: frame {k}");
            coasting_traces.push(v.centre_covariance.trace());
        }
    }
    println!("{name}: ids before {before:?} after {after:?}");
    assert!(before[0].is_some() && before[1].is_some() && before[0] != before[1], "{name}: {before:?}");
    assert_eq!(before, after, "{name}: ids changed across the occlusion");
    assert_eq!(coasting_traces.len(), 28, "{name}: the track must coast through the occlusion");
    assert!(coasting_traces.windows(2).all(|w| w[1] > w[0]), "{name}: gate must grow: {coasting_traces:?}");
    println!("{name}: gate trace {:.1} -> {:.1} px²", coasting_traces[0], coasting_traces[27]);
}

#[test]
fn both_ids_survive_and_the_gate_grows_while_coasting() {
    check("OC-SORT", &mut OcSort::original());
    check("ByteTrack", &mut ByteTrack::original());
}

/// The appearance hook: SORT's rules with a DeepSORT-style cost (cosine
/// distance between embeddings, allowed only inside the 95 % Mahalanobis
/// gate of the track's own `S`) on the constant-velocity box. Each
/// detection carries a noisy embedding of its object; the ids survive the
/// occlusion because appearance tells the two apart.
#[test]
fn deepsort_style_cost_in_a_few_lines() {
    use estim_tracking::CvBox;
    use estim_tracking::cost::{Cosine, Gated, Mahalanobis};
    use estim_tracking::synthetic::SplitMix64;
    use estim_tracking::tracker::{Sort, SortParams};
    let scene = crossing_behind_occluder(3);
    let mut rng = SplitMix64::new(9);
    let cost = Gated { cost: Cosine, gate: Mahalanobis::chi_square_95() };
    // a pair is kept at cost <= 1 - iou_threshold: cosine distance 0.2, DeepSORT's max_cosine_distance
    let params = SortParams { max_age: 40, min_hits: 3, iou_threshold: 0.8 };
    let mut t = Sort::new(CvBox::new(0.5, 0.5, 2.0).unwrap(), cost, params).unwrap();
    let mut before = [None, None];
    let mut after = [None, None];
    for (k, dets) in scene.frames.iter().enumerate() {
        let dets: Vec<_> = dets
            .iter()
            .map(|d| {
                let who = scene.truth[k].iter().max_by(|p, q| p.1.iou(&d.bbox).total_cmp(&q.1.iou(&d.bbox))).unwrap().0;
                let mut e = vec![0.05 * rng.normal() as f32, 0.05 * rng.normal() as f32];
                e[who as usize - 1] += 1.0;
                let mut d = d.clone();
                d.embedding = Some(e);
                d
            })
            .collect();
        let out = t.update(&dets).unwrap();
        for (slot, (_, b)) in scene.truth[k].iter().enumerate() {
            if k == 25 {
                before[slot] = id_of(&out, b);
            }
            if k == 70 {
                after[slot] = id_of(&out, b);
            }
        }
    }
    assert!(before[0].is_some() && before[1].is_some() && before[0] != before[1], "{before:?}");
    assert_eq!(before, after);
}
