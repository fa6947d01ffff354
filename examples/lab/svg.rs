//! The examples' plots: a thin layer over plotters' SVG backend.
//!
//! A [`Plot`] is one panel: a title, axis labels and layers drawn in the
//! order they were added — lines, dashed lines, points, ±kσ bands and
//! covariance ellipses — each with a legend entry. [`Plot::save`] writes one
//! panel to `target/plots/NAME.svg`; [`save_panels`] stacks several panels
//! that share a story (altitude above velocity) in one file.
//!
//! ```ignore
//! let path = Plot::new("Battery voltage")
//!     .x_label("step")
//!     .y_label("volts")
//!     .points("readings", GRAY, readings)
//!     .line("truth", BLACK, truth)
//!     .line("estimate", BLUE, estimate)
//!     .save("battery_estimate")?;
//! ```
//!
//! plotters is built without font libraries (`default-features = false`);
//! the SVG backend writes text as `<text>` elements and the viewer draws it.
#![allow(dead_code)] // each example uses the part it needs

use plotters::coord::ranged1d::{Ranged, ValueFormatter};
use plotters::prelude::*;
use std::error::Error;
use std::path::PathBuf;

/// A colour for a layer.
pub type Rgb = RGBColor;

/// A 2-D Gaussian for [`Plot::ellipses`]: its centre and row-major 2 x 2
/// covariance `[[xx, xy], [yx, yy]]`.
pub type Gaussian2 = ((f64, f64), [[f64; 2]; 2]);

/// The truth, always black.
pub const BLACK: Rgb = RGBColor(0, 0, 0);
/// Raw readings and other background data.
pub const GRAY: Rgb = RGBColor(150, 150, 150);
/// The tab10 palette: distinguishable and colour-blind friendlier than the
/// primaries.
pub const BLUE: Rgb = RGBColor(31, 119, 180);
/// tab10 orange.
pub const ORANGE: Rgb = RGBColor(255, 127, 14);
/// tab10 green.
pub const GREEN: Rgb = RGBColor(44, 160, 44);
/// tab10 red.
pub const RED: Rgb = RGBColor(214, 39, 40);
/// tab10 purple.
pub const PURPLE: Rgb = RGBColor(148, 103, 189);
/// tab10 brown.
pub const BROWN: Rgb = RGBColor(140, 86, 75);
/// tab10 pink.
pub const PINK: Rgb = RGBColor(227, 119, 194);
/// tab10 olive.
pub const OLIVE: Rgb = RGBColor(188, 189, 34);
/// tab10 cyan.
pub const CYAN: Rgb = RGBColor(23, 190, 207);

const WIDTH: u32 = 960;
const PANEL_HEIGHT: u32 = 540;
const MARGIN: u32 = 16;
const X_LABEL_AREA: u32 = 48;
const Y_LABEL_AREA: u32 = 72;
const CAPTION: u32 = 36;

enum Shape {
    Line(Vec<(f64, f64)>),
    Dashed(Vec<(f64, f64)>),
    Points(Vec<(f64, f64)>),
    Markers(Vec<(f64, f64)>),
    /// `(x, low, high)`.
    Band(Vec<(f64, f64, f64)>),
    /// Closed curves.
    Ellipses(Vec<Vec<(f64, f64)>>),
}

struct Layer {
    name: String,
    color: Rgb,
    shape: Shape,
}

/// Where the legend sits.
#[derive(Clone, Copy)]
pub enum Legend {
    /// Top right (the default).
    UpperRight,
    /// Top left.
    UpperLeft,
    /// Bottom right.
    LowerRight,
    /// Bottom left.
    LowerLeft,
    /// Halfway down the right edge.
    MiddleRight,
    /// No legend (a zoom of a panel that has one).
    Hidden,
}

/// One panel of a figure.
pub struct Plot {
    title: String,
    x_label: String,
    y_label: String,
    layers: Vec<Layer>,
    equal_axes: bool,
    legend: Legend,
    y_floor: Option<f64>,
    x_range: Option<(f64, f64)>,
    y_range: Option<(f64, f64)>,
    log_y: bool,
}

impl Plot {
    /// An empty panel titled `title`.
    pub fn new(title: &str) -> Self {
        Self {
            title: title.to_string(),
            x_label: String::new(),
            y_label: String::new(),
            layers: Vec::new(),
            equal_axes: false,
            legend: Legend::UpperRight,
            y_floor: None,
            x_range: None,
            y_range: None,
            log_y: false,
        }
    }

    /// The x axis' label (quantity and unit).
    pub fn x_label(mut self, label: &str) -> Self {
        self.x_label = label.to_string();
        self
    }

    /// The y axis' label.
    pub fn y_label(mut self, label: &str) -> Self {
        self.y_label = label.to_string();
        self
    }

    /// One metre across is one metre up: for x-y tracks, so that circles look
    /// round and ellipses keep their shape.
    pub fn equal_axes(mut self) -> Self {
        self.equal_axes = true;
        self
    }

    /// Starts the y axis at `floor` at the lowest (a gain plot starts at 0).
    pub fn y_from(mut self, floor: f64) -> Self {
        self.y_floor = Some(floor);
        self
    }

    /// Fixes the y axis to `low..high`: points outside are left out, lines
    /// and bands are clipped at the edges (to zoom past a few wild values).
    pub fn y_range(mut self, low: f64, high: f64) -> Self {
        self.y_range = Some((low, high));
        self
    }

    /// Shows only the window `x.0..x.1` by `y.0..y.1`: a zoom. Lines are cut
    /// where they leave it; points and ellipses outside are left out.
    pub fn window(mut self, x: (f64, f64), y: (f64, f64)) -> Self {
        self.x_range = Some(x);
        self.y_range = Some(y);
        self
    }

    /// A logarithmic y axis (values that fall by decades, as a gain does).
    /// Non-positive values are left out.
    pub fn log_y(mut self) -> Self {
        self.log_y = true;
        self
    }

    /// Moves the legend.
    pub fn legend(mut self, at: Legend) -> Self {
        self.legend = at;
        self
    }

    fn push(mut self, name: &str, color: Rgb, shape: Shape) -> Self {
        self.layers.push(Layer { name: name.to_string(), color, shape });
        self
    }

    /// A solid line through `(x, y)` points.
    pub fn line(self, name: &str, color: Rgb, xy: impl IntoIterator<Item = (f64, f64)>) -> Self {
        self.push(name, color, Shape::Line(finite(xy)))
    }

    /// A dashed line.
    pub fn dashed(self, name: &str, color: Rgb, xy: impl IntoIterator<Item = (f64, f64)>) -> Self {
        self.push(name, color, Shape::Dashed(finite(xy)))
    }

    /// Unconnected dots (raw measurements).
    pub fn points(self, name: &str, color: Rgb, xy: impl IntoIterator<Item = (f64, f64)>) -> Self {
        self.push(name, color, Shape::Points(finite(xy)))
    }

    /// Large triangles at a few fixed places (landmarks, beacons).
    pub fn markers(self, name: &str, color: Rgb, xy: impl IntoIterator<Item = (f64, f64)>) -> Self {
        self.push(name, color, Shape::Markers(finite(xy)))
    }

    /// A shaded band between `low` and `high` along x: `(x, low, high)`.
    pub fn band(self, name: &str, color: Rgb, x_low_high: impl IntoIterator<Item = (f64, f64, f64)>) -> Self {
        let band = x_low_high.into_iter().filter(|(x, l, h)| x.is_finite() && l.is_finite() && h.is_finite()).collect();
        self.push(name, color, Shape::Band(band))
    }

    /// The band `mean ± k σ` from `(x, mean, σ)` samples.
    pub fn sigma_band(
        self,
        name: &str,
        color: Rgb,
        k: f64,
        x_mean_std: impl IntoIterator<Item = (f64, f64, f64)>,
    ) -> Self {
        let band = x_mean_std.into_iter().map(|(x, m, s)| (x, m - k * s, m + k * s));
        self.band(name, color, band)
    }

    /// `k`-sigma covariance ellipses of 2-D positions, from
    /// `(centre, 2 x 2 covariance)` pairs (row-major `[[xx, xy], [yx, yy]]`).
    pub fn ellipses(self, name: &str, color: Rgb, k: f64, centre_cov: impl IntoIterator<Item = Gaussian2>) -> Self {
        let curves = centre_cov.into_iter().map(|(c, p)| ellipse(c, p, k, 48)).filter(|e| !e.is_empty()).collect();
        self.push(name, color, Shape::Ellipses(curves))
    }

    /// Writes this panel to `target/plots/NAME.svg` and returns the path.
    pub fn save(self, name: &str) -> Result<PathBuf, Box<dyn Error>> {
        save_panels(name, vec![self])
    }

    fn data_range(&self) -> ((f64, f64), (f64, f64)) {
        let mut xs = Span::default();
        let mut ys = Span::default();
        let log = self.log_y;
        let add_y = |ys: &mut Span, y: f64| {
            if !log {
                ys.add(y);
            } else if y > 0.0 {
                ys.add(y.log10());
            }
        };
        for layer in &self.layers {
            match &layer.shape {
                Shape::Line(p) | Shape::Dashed(p) | Shape::Points(p) | Shape::Markers(p) => {
                    for &(x, y) in p {
                        xs.add(x);
                        add_y(&mut ys, y);
                    }
                }
                Shape::Band(b) => {
                    for &(x, l, h) in b {
                        xs.add(x);
                        add_y(&mut ys, l);
                        add_y(&mut ys, h);
                    }
                }
                Shape::Ellipses(e) => {
                    for &(x, y) in e.iter().flatten() {
                        xs.add(x);
                        add_y(&mut ys, y);
                    }
                }
            }
        }
        let (mut x, mut y) = (xs.padded(0.02), ys.padded(0.06));
        if self.log_y {
            y = (10f64.powf(y.0), 10f64.powf(y.1));
        }
        if let Some(fixed) = self.x_range {
            x = fixed;
        }
        if let Some(fixed) = self.y_range {
            y = fixed;
        }
        if let Some(floor) = self.y_floor {
            y.0 = y.0.max(floor);
        }
        if self.equal_axes {
            let pw = f64::from(WIDTH - 2 * MARGIN - Y_LABEL_AREA);
            let ph = f64::from(PANEL_HEIGHT - 2 * MARGIN - X_LABEL_AREA - CAPTION);
            let per_px = ((x.1 - x.0) / pw).max((y.1 - y.0) / ph);
            let widen = |r: (f64, f64), px: f64| {
                let c = 0.5 * (r.0 + r.1);
                (c - 0.5 * per_px * px, c + 0.5 * per_px * px)
            };
            x = widen(x, pw);
            y = widen(y, ph);
        }
        (x, y)
    }

    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, plotters::coord::Shift>) -> Result<(), Box<dyn Error>>
    where
        DB::ErrorType: 'static,
    {
        let ((x0, x1), (y0, y1)) = self.data_range();
        let mut builder = ChartBuilder::on(area);
        builder
            .caption(&self.title, ("sans-serif", 22))
            .margin(MARGIN)
            .x_label_area_size(X_LABEL_AREA)
            .y_label_area_size(Y_LABEL_AREA);
        if self.log_y {
            let chart = builder.build_cartesian_2d(x0..x1, (y0..y1).log_scale())?;
            self.draw_layers(chart, (x0, x1, y0, y1))
        } else {
            let chart = builder.build_cartesian_2d(x0..x1, y0..y1)?;
            self.draw_layers(chart, (x0, x1, y0, y1))
        }
    }

    fn draw_layers<'a, DB, X, Y>(
        &self,
        mut chart: ChartContext<'a, DB, Cartesian2d<X, Y>>,
        (x0, x1, y0, y1): (f64, f64, f64, f64),
    ) -> Result<(), Box<dyn Error>>
    where
        DB: DrawingBackend + 'a,
        DB::ErrorType: 'static,
        X: Ranged<ValueType = f64> + ValueFormatter<f64>,
        Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
    {
        chart
            .configure_mesh()
            .x_desc(self.x_label.as_str())
            .y_desc(self.y_label.as_str())
            .x_label_formatter(&tick)
            .y_label_formatter(&tick)
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;

        // plotters does not clip to the axes: cut lines into the runs inside
        // them, drop points outside, clamp bands
        let inside = |&(x, y): &(f64, f64)| x >= x0 && x <= x1 && y >= y0 && y <= y1;
        let runs = |p: &[(f64, f64)]| -> Vec<Vec<(f64, f64)>> {
            let mut runs = vec![Vec::new()];
            for q in p {
                if inside(q) {
                    if let Some(r) = runs.last_mut() {
                        r.push(*q);
                    }
                } else if runs.last().is_some_and(|r| !r.is_empty()) {
                    runs.push(Vec::new());
                }
            }
            runs.retain(|r| r.len() > 1);
            runs
        };
        for layer in &self.layers {
            let color = layer.color;
            let name = layer.name.clone();
            match &layer.shape {
                Shape::Line(p) => {
                    let style = color.stroke_width(2);
                    chart
                        .draw_series(runs(p).into_iter().flat_map(|r| LineSeries::new(r, style)))?
                        .label(name)
                        .legend(move |(x, y)| PathElement::new([(x, y), (x + 24, y)], style));
                }
                Shape::Dashed(p) => {
                    let style = color.stroke_width(2);
                    chart
                        .draw_series(runs(p).into_iter().flat_map(|r| DashedLineSeries::new(r, 7, 6, style)))?
                        .label(name)
                        .legend(move |(x, y)| PathElement::new([(x, y), (x + 9, y)], style));
                }
                Shape::Points(p) => {
                    chart
                        .draw_series(
                            p.iter().filter(|q| inside(q)).map(|&c| Circle::new(c, 2, color.mix(0.7).filled())),
                        )?
                        .label(name)
                        .legend(move |(x, y)| Circle::new((x + 12, y), 3, color.filled()));
                }
                Shape::Markers(p) => {
                    chart
                        .draw_series(
                            p.iter().filter(|q| inside(q)).map(|&c| TriangleMarker::new(c, 8, color.filled())),
                        )?
                        .label(name)
                        .legend(move |(x, y)| TriangleMarker::new((x + 12, y), 6, color.filled()));
                }
                Shape::Band(b) => {
                    let kept: Vec<&(f64, f64, f64)> = b.iter().filter(|(x, _, _)| *x >= x0 && *x <= x1).collect();
                    let mut outline: Vec<(f64, f64)> = kept.iter().map(|&&(x, _, h)| (x, h.clamp(y0, y1))).collect();
                    outline.extend(kept.iter().rev().map(|&&(x, l, _)| (x, l.clamp(y0, y1))));
                    chart
                        .draw_series(std::iter::once(Polygon::new(outline, color.mix(0.22).filled())))?
                        .label(name)
                        .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 24, y + 6)], color.mix(0.3).filled()));
                }
                Shape::Ellipses(e) => {
                    chart
                        .draw_series(
                            e.iter()
                                .filter(|c| c.iter().all(inside))
                                .map(|c| PathElement::new(c.clone(), color.stroke_width(1))),
                        )?
                        .label(name)
                        .legend(move |(x, y)| Circle::new((x + 12, y), 6, color.stroke_width(1)));
                }
            }
        }
        let position = match self.legend {
            Legend::UpperRight => SeriesLabelPosition::UpperRight,
            Legend::UpperLeft => SeriesLabelPosition::UpperLeft,
            Legend::LowerRight => SeriesLabelPosition::LowerRight,
            Legend::LowerLeft => SeriesLabelPosition::LowerLeft,
            Legend::MiddleRight => SeriesLabelPosition::MiddleRight,
            Legend::Hidden => return Ok(()),
        };
        chart
            .configure_series_labels()
            .position(position)
            .label_font(("sans-serif", 14))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(120, 120, 120))
            .draw()?;
        Ok(())
    }
}

/// Writes `panels`, stacked top to bottom, to `target/plots/NAME.svg` and
/// returns the path.
pub fn save_panels(name: &str, panels: Vec<Plot>) -> Result<PathBuf, Box<dyn Error>> {
    let path = plot_path(name)?;
    let rows = panels.len().max(1);
    let height = PANEL_HEIGHT * u32::try_from(rows)?;
    {
        let root = SVGBackend::new(&path, (WIDTH, height)).into_drawing_area();
        root.fill(&WHITE)?;
        for (panel, area) in panels.iter().zip(root.split_evenly((rows, 1))) {
            panel.draw(&area)?;
        }
        root.present()?;
    }
    Ok(path)
}

/// `target/plots/NAME.svg`, creating the directory. `target/` is
/// `$CARGO_TARGET_DIR` when set at run time, else the workspace's.
pub fn plot_path(name: &str) -> Result<PathBuf, Box<dyn Error>> {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| crate::workspace_root().join("target"));
    let dir = target.join("plots");
    std::fs::create_dir_all(&dir)?;
    Ok(dir.join(format!("{name}.svg")))
}

/// The `k`-sigma ellipse of a 2-D Gaussian as a closed curve of `n` + 1
/// points: `c + k (√λ₁ cos t e₁ + √λ₂ sin t e₂)` over the eigenpairs
/// `(λᵢ, eᵢ)` of `p`. Empty when `p` is not a finite covariance.
pub fn ellipse(c: (f64, f64), p: [[f64; 2]; 2], k: f64, n: usize) -> Vec<(f64, f64)> {
    let (a, b, d) = (p[0][0], 0.5 * (p[0][1] + p[1][0]), p[1][1]);
    if !(a.is_finite() && b.is_finite() && d.is_finite()) {
        return Vec::new();
    }
    // closed-form eigen-decomposition of the symmetric [[a, b], [b, d]]
    let mean = 0.5 * (a + d);
    let radius = (0.25 * (a - d) * (a - d) + b * b).sqrt();
    let (l1, l2) = (mean + radius, (mean - radius).max(0.0));
    let angle = 0.5 * (2.0 * b).atan2(a - d); // direction of e₁
    let (s, co) = angle.sin_cos();
    let (r1, r2) = (k * l1.sqrt(), k * l2.sqrt());
    (0..=n)
        .map(|i| {
            let t = std::f64::consts::TAU * i as f64 / n as f64;
            let (u, v) = (r1 * t.cos(), r2 * t.sin());
            (c.0 + co * u - s * v, c.1 + s * u + co * v)
        })
        .collect()
}

/// A tick label without trailing zeros: `50`, `0.25`, `1e-4`.
fn tick(v: &f64) -> String {
    let v = *v;
    let magnitude = v.abs();
    if magnitude < f64::MIN_POSITIVE {
        return "0".to_string();
    }
    if !(1e-3..1e6).contains(&magnitude) {
        return format!("{v:.1e}");
    }
    let digits = (4 - magnitude.log10().floor() as i32).clamp(0, 6) as usize;
    let s = format!("{v:.digits$}");
    let s = if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_string() } else { s };
    if s == "-0" { "0".to_string() } else { s }
}

fn finite(xy: impl IntoIterator<Item = (f64, f64)>) -> Vec<(f64, f64)> {
    xy.into_iter().filter(|(x, y)| x.is_finite() && y.is_finite()).collect()
}

#[derive(Default)]
struct Span(Option<(f64, f64)>);

impl Span {
    fn add(&mut self, v: f64) {
        self.0 = Some(match self.0 {
            None => (v, v),
            Some((lo, hi)) => (lo.min(v), hi.max(v)),
        });
    }

    fn padded(&self, fraction: f64) -> (f64, f64) {
        match self.0 {
            None => (0.0, 1.0),
            Some((lo, hi)) if hi - lo <= 1e-12 * hi.abs().max(1.0) => (lo - 1.0, hi + 1.0),
            Some((lo, hi)) => {
                let pad = fraction * (hi - lo);
                (lo - pad, hi + pad)
            }
        }
    }
}
