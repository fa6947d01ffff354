//! The occluded crossing, run by three trackers, scored and plotted.

use crate::report::{Report, Table};
use crate::svg::{BLACK, BLUE, GRAY, GREEN, ORANGE, PURPLE, Plot, RED};
use estim::tracking::metrics::evaluate;
use estim::tracking::mot::MotRow;
use estim::tracking::synthetic::crossing_behind_occluder;
use estim::tracking::track::TrackStatus;
use estim::tracking::tracker::{ByteTrack, OcSort, Sort, Tracker};
use std::collections::BTreeMap;
use std::error::Error;

/// The 95 % radius of a 2-D Gaussian: sqrt(chi-square 2 dof at 0.95).
const GATE_K: f64 = 2.447_746_830_680_816;

pub fn run(_quick: bool) -> Result<Report, Box<dyn Error>> {
    let scene = crossing_behind_occluder(3);
    let truth: Vec<MotRow> = scene
        .truth
        .iter()
        .enumerate()
        .flat_map(|(k, objs)| {
            objs.iter().map(move |(id, b)| MotRow { frame: k as u32 + 1, id: Some(*id), bbox: *b, conf: 1.0 })
        })
        .collect();
    let mut report = Report::new("tracking_lab");
    let mut table =
        Table::new(&["tracker", "ids reported", "id switches", "MOTA %", "IDF1 %", "HOTA %", "gate grew (px)"]);
    let mut plot = Plot::new("Crossing behind an occluder: OC-SORT tracks, coasting and gates")
        .x_label("x (px)")
        .y_label("y (px, image row)")
        .equal_axes();
    let o = scene.occluder;
    plot = plot.line(
        "occluder",
        GRAY,
        [(o.x, o.y), (o.right(), o.y), (o.right(), o.bottom()), (o.x, o.bottom()), (o.x, o.y)],
    );
    for id in [1u64, 2] {
        let path = scene.truth.iter().filter_map(|objs| objs.iter().find(|(i, _)| *i == id).map(|(_, b)| b.centre()));
        plot = plot.dashed(&format!("truth {id}"), BLACK, path.collect::<Vec<_>>());
    }
    let mut headline = String::new();
    let trackers: [(&str, Box<dyn Tracker>); 3] = [
        ("SORT", Box::new(Sort::original())),
        ("OC-SORT", Box::new(OcSort::original())),
        ("ByteTrack", Box::new(ByteTrack::original())),
    ];
    for (name, mut tracker) in trackers {
        let mut rows = Vec::new();
        let mut paths: BTreeMap<u64, Vec<(f64, f64)>> = BTreeMap::new();
        let mut coasting: Vec<(f64, f64)> = Vec::new();
        let mut gates = Vec::new();
        let mut gate_span = (f64::INFINITY, 0.0f64);
        for dets in &scene.frames {
            let out = tracker.update(dets)?;
            let frame = tracker.frame();
            rows.extend(out.iter().map(|t| MotRow { frame, id: Some(t.id), bbox: t.bbox, conf: 1.0 }));
            for v in tracker.live() {
                let Some(b) = v.bbox else { continue };
                if v.status == TrackStatus::Tentative {
                    continue;
                }
                let c = b.centre();
                paths.entry(v.id).or_default().push(c);
                if v.time_since_update > 0 {
                    coasting.push(c);
                    let s = v.centre_covariance;
                    let radius = GATE_K * s.trace().sqrt();
                    gate_span = (gate_span.0.min(radius), gate_span.1.max(radius));
                    if v.time_since_update % 4 == 1 {
                        gates.push((c, [[s[(0, 0)], s[(0, 1)]], [s[(1, 0)], s[(1, 1)]]]));
                    }
                }
            }
        }
        let s = evaluate(&truth, &rows)?;
        let ids = rows.iter().map(|r| r.id).collect::<std::collections::BTreeSet<_>>();
        let grew = if gate_span.0.is_finite() {
            format!("{:.0} -> {:.0}", gate_span.0, gate_span.1)
        } else {
            "no coasting".into()
        };
        table.row([
            name.to_string(),
            ids.len().to_string(),
            s.clear.id_switches.to_string(),
            format!("{:.1}", 100.0 * s.clear.mota),
            format!("{:.1}", 100.0 * s.identity.idf1),
            format!("{:.1}", 100.0 * s.hota.hota),
            grew,
        ]);
        if name == "OC-SORT" {
            headline = format!(
                "OC-SORT keeps {} ids through a 29-frame occlusion, IDF1 {:.0} %",
                ids.len(),
                100.0 * s.identity.idf1
            );
            let colours = [BLUE, ORANGE, GREEN, PURPLE, RED];
            for (k, (id, path)) in paths.into_iter().enumerate() {
                plot = plot.line(&format!("track {id}"), colours[k % colours.len()], path);
            }
            plot = plot.markers("coasting (prediction)", RED, coasting).ellipses("95 % gate", GRAY, GATE_K, gates);
        }
    }
    report.line("Two objects cross behind an occluder, 29 frames undetected (scene seed 3, 80 frames):");
    report.table(&table);
    report.line("SORT's max_age of 1 drops both tracks at the occluder; the coasting trackers keep them, and the");
    report.line("gate radius (2.45 sqrt(tr S) of the centre) widens while they coast.");
    report.headline = headline;
    report.plots.push(plot.save("tracking_lab")?);
    Ok(report)
}
