//! PNG figures for training runs, evaluations and maps, drawn with plotters and an embedded font.

use std::error::Error;
use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::sync::atomic::{AtomicU64, Ordering};

use coordinator_free::grid::{Cell, Grid};
use plotters::coord::Shift;
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

// Embedded so figures render the same on every machine, with no system font lookup.
const FONT_BYTES: &[u8] = swarm_assets::FONT_BYTES;
const FONT: &str = "sans-serif";

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
type DrawResult = Result<(), Box<dyn Error>>;

/// Why a figure could not be written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The embedded font was rejected by the font engine.
    #[error("cannot draw {}: the embedded font failed to load", path.display())]
    Font {
        /// The figure being drawn.
        path: PathBuf,
    },
    /// Plotters failed while drawing or encoding the image.
    #[error("cannot draw {}: {message}", path.display())]
    Draw {
        /// The figure being drawn.
        path: PathBuf,
        /// Plotters' error, rendered as text because its type is tied to the backend.
        message: String,
    },
    /// The output file or its folder could not be created or moved into place.
    #[error("cannot write {}: {cause}", path.display())]
    Io {
        /// The figure being written.
        path: PathBuf,
        /// The underlying failure (in the message, not also a `source()`, so it prints once).
        cause: std::io::Error,
    },
}

/// Found fraction per round across episodes, for one planner.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FoundCurve {
    /// Planner name shown in the legend.
    pub label: String,
    /// Median found fraction (0..=1) per round; index 0 is before the first move.
    pub median: Vec<f64>,
    /// 10th percentile per round.
    pub low: Vec<f64>,
    /// 90th percentile per round.
    pub high: Vec<f64>,
}

/// One episode's drone paths over the map.
#[derive(Clone, Debug)]
pub struct TrajectoryView<'a> {
    /// The map the episode ran on.
    pub grid: &'a Grid,
    /// One path per drone, spawn first.
    pub paths: Vec<Vec<Cell>>,
    /// Points of interest to mark.
    pub pois: Vec<Cell>,
    /// Panel title.
    pub title: String,
}

/// Evaluation figure: found % per round per curve (left) and one episode's trajectories (right).
pub fn eval_figure(
    path: &Path,
    title: &str,
    curves: &[FoundCurve],
    target: f64,
    view: &TrajectoryView,
) -> Result<(), PlotError> {
    render(path, (1400, 650), |root| {
        let body = titled(root, title, 24)?;
        let (left, right) = body.split_horizontally(760);
        draw_curves(&left, curves, target)?;
        let map = MapSpec {
            grid: view.grid,
            paths: &view.paths,
            pois: &view.pois,
            title: &view.title,
        };
        draw_map(&right, &map, true)
    })
}

/// Training figure: found % at episode end and total reward per episode, raw and moving average.
pub fn training_figure(
    path: &Path,
    title: &str,
    found: &[f64],
    reward: &[f64],
    window: usize,
) -> Result<(), PlotError> {
    render(path, (1000, 700), |root| {
        let body = titled(root, title, 24)?;
        let (_, h) = body.dim_in_pixel();
        let (top, bottom) = body.split_vertically(h / 2);
        let episodes = found.len().max(reward.len());
        let window = window.max(1);
        let found_pct: Vec<f64> = found.iter().map(|f| f * 100.0).collect();
        let smoothing = if window == 1 {
            "bold: unsmoothed".to_string()
        } else {
            format!("bold: mean of last {window} episodes")
        };
        let found_panel = SeriesPanel {
            caption: format!("found % at episode end (faint: raw, {smoothing})"),
            y_desc: "found %",
            x_desc: "",
            values: &found_pct,
            y_range: Some((0.0, 100.0)),
            colour: RGBColor(31, 119, 180),
        };
        draw_series_panel(&top, &found_panel, episodes, window)?;
        let reward_panel = SeriesPanel {
            caption: format!("total reward per episode (faint: raw, {smoothing})"),
            y_desc: "reward",
            x_desc: "episode",
            values: reward,
            y_range: None,
            colour: RGBColor(214, 39, 40),
        };
        draw_series_panel(&bottom, &reward_panel, episodes, window)
    })
}

/// Heatmap alone, with optional POIs marked.
pub fn heatmap_figure(
    path: &Path,
    title: &str,
    grid: &Grid,
    pois: &[Cell],
) -> Result<(), PlotError> {
    render(path, (700, 700), |root| {
        let map = MapSpec {
            grid,
            paths: &[],
            pois,
            title,
        };
        draw_map(root, &map, true)
    })
}

fn font_ready() -> bool {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    *REGISTERED
        .get_or_init(|| plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES).is_ok())
}

/// A sibling of the target, so the final rename stays on one filesystem and is atomic.
fn temp_path(path: &Path) -> Option<PathBuf> {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let name = path.file_name()?.to_string_lossy();
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    // Ends in .png because the bitmap encoder picks the format from the extension.
    Some(path.with_file_name(format!(".{name}.{}-{n}.tmp.png", std::process::id())))
}

/// Draws into a temp file and renames it over `path` only once the whole image is encoded.
fn render(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&Area<'_>) -> DrawResult,
) -> Result<(), PlotError> {
    let io_err = |cause| PlotError::Io {
        path: path.to_path_buf(),
        cause,
    };
    if !font_ready() {
        return Err(PlotError::Font {
            path: path.to_path_buf(),
        });
    }
    let tmp = temp_path(path).ok_or_else(|| {
        io_err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "the path names no file",
        ))
    })?;
    if let Some(dir) = tmp.parent()
        && !dir.as_os_str().is_empty()
    {
        std::fs::create_dir_all(dir).map_err(io_err)?;
    }
    // Plotters asserts on some degenerate geometry; a figure is never worth crashing a run for.
    let outcome = std::panic::catch_unwind(AssertUnwindSafe(|| -> DrawResult {
        let root = BitMapBackend::new(&tmp, size).into_drawing_area();
        root.fill(&WHITE)?;
        draw(&root)?;
        root.present()?;
        Ok(())
    }));
    let draw_err = |message| PlotError::Draw {
        path: path.to_path_buf(),
        message,
    };
    let result = match outcome {
        Ok(Ok(())) => std::fs::rename(&tmp, path).map_err(io_err),
        Ok(Err(e)) => Err(draw_err(e.to_string())),
        Err(panic) => {
            let why = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".to_string());
            Err(draw_err(format!("plotters panicked: {why}")))
        }
    };
    if result.is_err() {
        // The backend saves whatever it had when dropped, so a failed draw can leave a temp file.
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Titles an area; the font engine draws glyphs above their anchor, so a top gap keeps them whole.
fn titled<'b>(area: &Area<'b>, title: &str, size: u32) -> Result<Area<'b>, Box<dyn Error>> {
    if title.is_empty() {
        return Ok(area.clone());
    }
    Ok(area.margin(size / 2, 0, 0, 0).titled(title, (FONT, size))?)
}

/// The height `titled` takes, so layouts can be planned before drawing.
fn title_height(area: &Area<'_>, title: &str, size: u32) -> Result<u32, Box<dyn Error>> {
    if title.is_empty() {
        return Ok(0);
    }
    let (_, text_h) = area.estimate_text_size(title, &TextStyle::from((FONT, size).into_font()))?;
    Ok(size / 2 + text_h + 2 * (text_h / 2).min(5))
}

/// Viridis, interpolated between anchors so no colormap feature or table is needed.
fn viridis(t: f64) -> RGBColor {
    const ANCHORS: [(u8, u8, u8); 9] = [
        (68, 1, 84),
        (71, 44, 122),
        (59, 81, 139),
        (44, 113, 142),
        (33, 144, 141),
        (39, 173, 129),
        (92, 200, 99),
        (170, 220, 50),
        (253, 231, 37),
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let pos = t * (ANCHORS.len() - 1) as f64;
    let i = (pos.floor() as usize).min(ANCHORS.len() - 2);
    let f = pos - i as f64;
    let (a, b) = (ANCHORS[i], ANCHORS[i + 1]);
    let mix = |p: u8, q: u8| (p as f64 + (q as f64 - p as f64) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Bright colours that stay visible over every part of viridis (each is drawn on a black outline).
fn path_colour(i: usize) -> RGBColor {
    const COLOURS: [RGBColor; 8] = [
        RGBColor(255, 64, 64),
        RGBColor(255, 255, 255),
        RGBColor(255, 150, 0),
        RGBColor(255, 90, 255),
        RGBColor(0, 225, 255),
        RGBColor(255, 190, 215),
        RGBColor(190, 150, 255),
        RGBColor(160, 255, 80),
    ];
    COLOURS[i % COLOURS.len()]
}

fn curve_colour(i: usize) -> RGBColor {
    const COLOURS: [RGBColor; 10] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
    ];
    COLOURS[i % COLOURS.len()]
}

/// Integer tick positions in `lo..=hi` on a 1-2-5 step, about `target` of them.
fn int_ticks(lo: i64, hi: i64, target: usize) -> Vec<i64> {
    let hi = hi.max(lo);
    let raw = (hi - lo).max(1) as f64 / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor()).max(1.0);
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag)
        .max(1.0) as i64;
    let mut first = lo.div_euclid(step) * step;
    if first < lo {
        first += step;
    }
    (first..=hi).step_by(step as usize).collect()
}

/// Splits a series into runs of finite points, so gaps show as breaks instead of bogus lines.
fn finite_runs(points: impl Iterator<Item = (f64, f64)>) -> Vec<Vec<(f64, f64)>> {
    let mut runs = vec![Vec::new()];
    for (x, y) in points {
        if y.is_finite() {
            if let Some(run) = runs.last_mut() {
                run.push((x, y));
            }
        } else if runs.last().is_some_and(|r| !r.is_empty()) {
            runs.push(Vec::new());
        }
    }
    runs.retain(|r| !r.is_empty());
    runs
}

fn draw_curves(area: &Area<'_>, curves: &[FoundCurve], target: f64) -> DrawResult {
    let rounds = curves
        .iter()
        .map(|c| c.median.len().max(c.low.len()).max(c.high.len()))
        .max()
        .unwrap_or(0);
    // A range needs min < max, so a single round still gets a unit-wide axis.
    let last = rounds.saturating_sub(1).max(1);
    let mut chart = ChartBuilder::on(area)
        .caption(
            "found % per round (line: median, band: p10\u{2013}p90)",
            (FONT, 18),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(
            TickedAxis::new(0.0, last as f64, int_ticks(0, last as i64, 10), 0.0),
            0.0..100.0,
        )?;
    chart
        .configure_mesh()
        .x_desc("round")
        .y_desc("found %")
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| format!("{v:.0}"))
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 16))
        .light_line_style(WHITE)
        .bold_line_style(RGBColor(225, 225, 225))
        .draw()?;

    // Infinities are as meaningless as NaN here, so both become gaps rather than clamped points.
    let pct = |v: f64| {
        if v.is_finite() {
            v.clamp(0.0, 1.0) * 100.0
        } else {
            f64::NAN
        }
    };
    let mut labelled = false;
    for (i, curve) in curves.iter().enumerate() {
        let colour = curve_colour(i);
        let band = curve
            .low
            .iter()
            .zip(&curve.high)
            .enumerate()
            .map(|(r, (lo, hi))| {
                let y = if lo.is_finite() && hi.is_finite() {
                    0.0
                } else {
                    f64::NAN
                };
                (r as f64, y)
            });
        // Runs are found on a finiteness mask, then filled with the real low/high values.
        for run in finite_runs(band) {
            let rs: Vec<usize> = run.iter().map(|(x, _)| *x as usize).collect();
            let mut outline: Vec<(f64, f64)> =
                rs.iter().map(|&r| (r as f64, pct(curve.high[r]))).collect();
            outline.extend(rs.iter().rev().map(|&r| (r as f64, pct(curve.low[r]))));
            if rs.len() == 1 {
                chart.draw_series(std::iter::once(PathElement::new(
                    outline,
                    colour.mix(0.4).stroke_width(6),
                )))?;
            } else {
                chart.draw_series(std::iter::once(Polygon::new(
                    outline,
                    colour.mix(0.18).filled(),
                )))?;
            }
        }
        let median = curve
            .median
            .iter()
            .enumerate()
            .map(|(r, v)| (r as f64, pct(*v)));
        for run in finite_runs(median) {
            if run.len() == 1 {
                chart.draw_series(run.iter().map(|p| Circle::new(*p, 3, colour.filled())))?;
            }
            chart.draw_series(LineSeries::new(run, colour.stroke_width(2)))?;
        }
        // An empty series carries the legend entry, so it exists even for a curve with no data.
        if !curve.label.is_empty() {
            chart
                .draw_series(LineSeries::new(std::iter::empty(), colour.stroke_width(2)))?
                .label(curve.label.clone())
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(2))
                });
            labelled = true;
        }
    }

    if target.is_finite() {
        let y = pct(target);
        let style = RGBColor(40, 40, 40).stroke_width(2);
        chart
            .draw_series(DashedLineSeries::new(
                [(0.0, y), (last as f64, y)],
                8,
                6,
                style,
            ))?
            .label(format!("target {y:.0}%"))
            .legend(move |(x, y)| {
                EmptyElement::at((x, y))
                    + PathElement::new([(0, 0), (8, 0)], style)
                    + PathElement::new([(13, 0), (20, 0)], style)
            });
        labelled = true;
    }
    if curves.is_empty() {
        let mid = (last as f64 / 2.0, 50.0);
        chart.draw_series(std::iter::once(Text::new(
            "no curves",
            mid,
            (FONT, 20)
                .into_font()
                .color(&RGBColor(120, 120, 120))
                .pos(Pos::new(HPos::Center, VPos::Center)),
        )))?;
    }
    if labelled {
        // Found curves rise towards the top right, so the lower right is the emptiest corner.
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .margin(12)
            .label_font((FONT, 15))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(150, 150, 150))
            .draw()?;
    }
    Ok(())
}

/// One stacked panel of the training figure.
struct SeriesPanel<'a> {
    caption: String,
    y_desc: &'a str,
    x_desc: &'a str,
    values: &'a [f64],
    y_range: Option<(f64, f64)>,
    colour: RGBColor,
}

/// Mean of the finite values among the last `window` episodes, per episode.
fn moving_average(values: &[f64], window: usize) -> Vec<f64> {
    let window = window.max(1);
    (0..values.len())
        .map(|i| {
            let start = (i + 1).saturating_sub(window);
            let (sum, n) = values[start..=i]
                .iter()
                .filter(|v| v.is_finite())
                .fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
            if n == 0 { f64::NAN } else { sum / n as f64 }
        })
        .collect()
}

/// Decimal places that keep about ten ticks across `span` distinct without clutter.
fn span_decimals(span: f64) -> usize {
    if !(span.is_finite() && span > 0.0) {
        return 1;
    }
    (1.0 - (span / 5.0).log10().floor()).clamp(0.0, 6.0) as usize
}

/// A y range that always has min < max, padded so extreme points do not sit on the frame.
fn padded_range(values: &[f64]) -> (f64, f64) {
    let (lo, hi) = values
        .iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() || !hi.is_finite() {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    if span <= f64::EPSILON * lo.abs().max(1.0) {
        let pad = (lo.abs() * 0.1).max(1.0);
        return (lo - pad, hi + pad);
    }
    (lo - span * 0.05, hi + span * 0.05)
}

fn draw_series_panel(
    area: &Area<'_>,
    panel: &SeriesPanel<'_>,
    episodes: usize,
    window: usize,
) -> DrawResult {
    let n = episodes.max(1);
    let (y_lo, y_hi) = panel.y_range.unwrap_or_else(|| padded_range(panel.values));
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.caption, (FONT, 16))
        .margin(12)
        .x_label_area_size(if panel.x_desc.is_empty() { 28 } else { 45 })
        .y_label_area_size(70)
        // Half an episode of padding each side keeps a lone episode off the frame.
        .build_cartesian_2d(
            TickedAxis::new(0.5, n as f64 + 0.5, int_ticks(1, n as i64, 10), 0.0),
            y_lo..y_hi,
        )?;
    let decimals = span_decimals(y_hi - y_lo);
    let y_fmt = |v: &f64| format!("{v:.decimals$}");
    let mut mesh = chart.configure_mesh();
    mesh.y_desc(panel.y_desc)
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&y_fmt)
        .label_style((FONT, 13))
        .axis_desc_style((FONT, 15))
        .light_line_style(WHITE)
        .bold_line_style(RGBColor(225, 225, 225));
    if !panel.x_desc.is_empty() {
        mesh.x_desc(panel.x_desc);
    }
    mesh.draw()?;

    let colour = panel.colour;
    let raw = panel
        .values
        .iter()
        .enumerate()
        .map(|(i, v)| ((i + 1) as f64, *v));
    let runs = finite_runs(raw);
    for run in &runs {
        chart.draw_series(LineSeries::new(
            run.iter().copied(),
            colour.mix(0.25).stroke_width(1),
        ))?;
    }
    // Dots only while they stay distinguishable; beyond that they just smear the line.
    if panel.values.len() <= 400 {
        for run in &runs {
            chart.draw_series(
                run.iter()
                    .map(|p| Circle::new(*p, 2, colour.mix(0.4).filled())),
            )?;
        }
    }
    let avg = moving_average(panel.values, window);
    for run in finite_runs(avg.iter().enumerate().map(|(i, v)| ((i + 1) as f64, *v))) {
        if run.len() == 1 {
            chart.draw_series(run.iter().map(|p| Circle::new(*p, 4, colour.filled())))?;
        }
        chart.draw_series(LineSeries::new(run, colour.stroke_width(3)))?;
    }
    Ok(())
}

// Markers are macros because plotters' composed elements have unnameable types, and its boxed
// `DynElement` only works with 'static backends.
macro_rules! spawn_marker {
    ($at:expr, $r:expr, $colour:expr) => {{
        let r: i32 = $r;
        EmptyElement::at($at)
            + Rectangle::new([(-r - 1, -r - 1), (r + 1, r + 1)], BLACK.filled())
            + Rectangle::new([(-r + 1, -r + 1), (r - 1, r - 1)], $colour.filled())
    }};
}

macro_rules! end_marker {
    ($at:expr, $r:expr, $colour:expr) => {{
        let r: i32 = $r;
        EmptyElement::at($at)
            + TriangleMarker::new((0, 0), r + 4, BLACK.filled())
            + TriangleMarker::new((0, 0), r + 1, $colour.filled())
    }};
}

macro_rules! poi_marker {
    ($at:expr, $r:expr) => {{
        let r: i32 = $r;
        EmptyElement::at($at)
            + Circle::new((0, 0), r + 2, BLACK.filled())
            + Circle::new((0, 0), r, WHITE.filled())
            + Circle::new((0, 0), (r / 3).max(1), BLACK.filled())
    }};
}

/// What a map panel shows.
struct MapSpec<'a> {
    grid: &'a Grid,
    paths: &'a [Vec<Cell>],
    pois: &'a [Cell],
    title: &'a str,
}

const MAP_X_LABEL: u32 = 42;
const MAP_Y_LABEL: u32 = 50;
const MAP_PAD: u32 = 12;
const MAP_KEY_H: u32 = 30;
const MAP_BAR_W: u32 = 95;
const MAP_TITLE_SIZE: u32 = 18;

fn centre(c: Cell) -> (f64, f64) {
    (c.x as f64 + 0.5, c.y as f64 + 0.5)
}

fn draw_map(area: &Area<'_>, spec: &MapSpec<'_>, colorbar: bool) -> DrawResult {
    let grid = spec.grid;
    let (w, h) = area.dim_in_pixel();
    let bar_w = if colorbar && w > 2 * MAP_BAR_W {
        MAP_BAR_W
    } else {
        0
    };
    let title_h = title_height(area, spec.title, MAP_TITLE_SIZE)?;

    // Margins are sized so cells come out square whatever the grid's aspect ratio.
    let (gw, gh) = (grid.width() as f64, grid.height() as f64);
    let avail_w = w.saturating_sub(bar_w + MAP_Y_LABEL + 2 * MAP_PAD).max(1) as f64;
    let avail_h = h
        .saturating_sub(title_h + MAP_KEY_H + MAP_X_LABEL + 2 * MAP_PAD)
        .max(1) as f64;
    let cell_px = (avail_w / gw).min(avail_h / gh);
    let extra_w = (avail_w - cell_px * gw).max(0.0) as u32;
    let extra_h = (avail_h - cell_px * gh).max(0.0) as u32;
    let (m_left, m_right) = (MAP_PAD + extra_w / 2, MAP_PAD + extra_w - extra_w / 2);
    // Spare height goes outside the title and the key, so they stay next to a wide map.
    let area = area.margin(extra_h / 2, extra_h - extra_h / 2, 0, 0);
    let area = titled(&area, spec.title, MAP_TITLE_SIZE)?;
    let (_, h) = area.dim_in_pixel();
    let (area, key_area) = area.split_vertically(h.saturating_sub(MAP_KEY_H));
    let (w, _) = area.dim_in_pixel();
    let (map_area, bar_area) = if bar_w > 0 {
        let (m, b) = area.split_horizontally(w.saturating_sub(bar_w));
        (m, Some(b))
    } else {
        (area, None)
    };
    let (m_top, m_bottom) = (MAP_PAD, MAP_PAD);

    // Ticks sit on cell centres, so the label under a column is that column's x.
    let axis = |n: usize| TickedAxis::new(0.0, n as f64, int_ticks(0, n as i64 - 1, 8), 0.5);
    let mut chart = ChartBuilder::on(&map_area)
        .margin_left(m_left)
        .margin_right(m_right)
        .margin_top(m_top)
        .margin_bottom(m_bottom)
        .x_label_area_size(MAP_X_LABEL)
        .y_label_area_size(MAP_Y_LABEL)
        .build_cartesian_2d(axis(grid.width()), axis(grid.height()))?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x (east)")
        .y_desc("y (north)")
        .x_label_formatter(&|v| format!("{:.0}", v - 0.5))
        .y_label_formatter(&|v| format!("{:.0}", v - 0.5))
        .label_style((FONT, 13))
        .axis_desc_style((FONT, 15))
        .draw()?;

    let max_w = grid.weights().iter().copied().fold(0.0f32, f32::max) as f64;
    let norm = if max_w > 0.0 { max_w } else { 1.0 };
    // Plotters' y axis grows upward, so north (larger y) lands at the top with no flipping.
    chart.draw_series(grid.weights().iter().enumerate().map(|(i, &wt)| {
        let c = grid.cell(i);
        let (x, y) = (c.x as f64, c.y as f64);
        Rectangle::new(
            [(x, y), (x + 1.0, y + 1.0)],
            viridis(wt as f64 / norm).filled(),
        )
    }))?;

    let line_w = (cell_px * 0.2).clamp(1.5, 3.5) as u32;
    let marker = (cell_px * 0.35).clamp(3.0, 8.0) as i32;
    // Off-grid cells cannot come from a valid episode and would spill across the axes.
    let on_grid: Vec<Vec<(f64, f64)>> = spec
        .paths
        .iter()
        .map(|p| {
            p.iter()
                .filter(|c| grid.contains(**c))
                .map(|c| centre(*c))
                .collect()
        })
        .collect();
    for (i, pts) in on_grid.iter().enumerate() {
        if pts.len() < 2 {
            continue;
        }
        let colour = path_colour(i);
        chart.draw_series(std::iter::once(PathElement::new(
            pts.clone(),
            BLACK.stroke_width(line_w + 2),
        )))?;
        chart.draw_series(std::iter::once(PathElement::new(
            pts.clone(),
            colour.stroke_width(line_w),
        )))?;
    }
    // Markers go on after every line so a later drone's path never hides a spawn or an end.
    for (i, pts) in on_grid.iter().enumerate() {
        let (Some(&start), Some(&end)) = (pts.first(), pts.last()) else {
            continue;
        };
        let colour = path_colour(i);
        chart.draw_series(std::iter::once(end_marker!(end, marker, colour)))?;
        chart.draw_series(std::iter::once(spawn_marker!(start, marker, colour)))?;
    }
    for poi in spec.pois.iter().filter(|c| grid.contains(**c)) {
        chart.draw_series(std::iter::once(poi_marker!(centre(*poi), marker)))?;
    }

    draw_key(
        &key_area,
        m_left + MAP_Y_LABEL,
        spec.paths.len(),
        !spec.pois.is_empty(),
    )?;

    if let Some(bar) = bar_area {
        let top = max_w.max(f64::MIN_POSITIVE);
        let decimals = span_decimals(top);
        let mut cb = ChartBuilder::on(&bar)
            .margin_top(m_top)
            .margin_bottom(m_bottom + MAP_X_LABEL)
            .margin_left(6)
            .margin_right(4)
            .right_y_label_area_size(62)
            .build_cartesian_2d(0.0..1.0, 0.0..top)?;
        cb.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_desc("weight")
            .y_labels(6)
            .set_all_tick_mark_size(4)
            .y_label_formatter(&|v| format!("{v:.decimals$}"))
            .label_style((FONT, 12))
            .axis_desc_style((FONT, 14))
            .draw()?;
        const STEPS: usize = 64;
        cb.draw_series((0..STEPS).map(|k| {
            let (a, b) = (k as f64 / STEPS as f64, (k + 1) as f64 / STEPS as f64);
            Rectangle::new(
                [(0.0, a * top), (1.0, b * top)],
                viridis((a + b) / 2.0).filled(),
            )
        }))?;
    }
    Ok(())
}

/// The map's key, drawn under the plot instead of over it so it never hides cells.
fn draw_key(area: &Area<'_>, x0: u32, drones: usize, pois: bool) -> DrawResult {
    const MAX_LISTED: usize = 8;
    let mut key = KeyRow {
        area,
        x: x0 as i32,
        style: TextStyle::from((FONT, 14).into_font()).pos(Pos::new(HPos::Left, VPos::Center)),
    };
    let grey = RGBColor(200, 200, 200);
    if drones > 0 {
        if let Some(p) = key.entry("spawn", true)? {
            area.draw(&spawn_marker!(p, 5, grey))?;
        }
        if let Some(p) = key.entry("end", true)? {
            area.draw(&end_marker!(p, 5, grey))?;
        }
    }
    if pois && let Some(p) = key.entry("POI", true)? {
        area.draw(&poi_marker!(p, 5))?;
    }
    for d in 0..drones.min(MAX_LISTED) {
        // Bare numbers once there are many drones, so all of them fit on one row.
        let label = if drones <= 4 {
            format!("drone {}", d + 1)
        } else {
            (d + 1).to_string()
        };
        if let Some(p) = key.entry(&label, true)? {
            area.draw(
                &(EmptyElement::at(p)
                    + PathElement::new([(-7, 0), (7, 0)], BLACK.stroke_width(6))
                    + PathElement::new([(-6, 0), (6, 0)], path_colour(d).stroke_width(4))),
            )?;
        }
    }
    if drones > MAX_LISTED {
        key.entry("\u{2026}", false)?;
    }
    Ok(())
}

/// A left-to-right run of key entries that silently drops what no longer fits.
struct KeyRow<'r, 'b> {
    area: &'r Area<'b>,
    x: i32,
    style: TextStyle<'static>,
}

impl KeyRow<'_, '_> {
    /// Writes the label and returns where its marker goes, or None when the row is full.
    fn entry(&mut self, text: &str, marker: bool) -> Result<Option<(i32, i32)>, Box<dyn Error>> {
        const MARKER_W: i32 = 20;
        const GAP: i32 = 18;
        let (w, h) = self.area.dim_in_pixel();
        let y = h as i32 / 2;
        let (tw, _) = self.area.estimate_text_size(text, &self.style)?;
        let marker_w = if marker { MARKER_W } else { 0 };
        if self.x + marker_w + tw as i32 > w as i32 {
            self.x = w as i32;
            return Ok(None);
        }
        let at = (self.x + 7, y);
        self.x += marker_w;
        self.area.draw(&Text::new(
            text.to_string(),
            (self.x, y),
            self.style.clone(),
        ))?;
        self.x += tw as i32 + GAP;
        Ok(marker.then_some(at))
    }
}

/// An f64 axis with explicit ticks: plotters' `WithKeyPoints` cannot take a label formatter.
struct TickedAxis {
    inner: RangedCoordf64,
    ticks: Vec<f64>,
}

impl TickedAxis {
    fn new(lo: f64, hi: f64, ticks: impl IntoIterator<Item = i64>, offset: f64) -> Self {
        TickedAxis {
            inner: (lo..hi).into(),
            ticks: ticks.into_iter().map(|t| t as f64 + offset).collect(),
        }
    }
}

impl Ranged for TickedAxis {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        self.inner.map(value, limit)
    }

    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            Vec::new()
        } else {
            self.ticks.clone()
        }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.inner.range()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a];

    fn assert_png(path: &Path) {
        let bytes = std::fs::read(path).expect("figure was written");
        assert!(
            bytes.len() > 2000,
            "{} is only {} bytes",
            path.display(),
            bytes.len()
        );
        assert_eq!(bytes[..8], PNG_SIGNATURE, "{} is not a PNG", path.display());
    }

    /// A map with its hot spot in the north-east, so a flipped render is easy to spot.
    fn blob_grid(w: usize, h: usize) -> Grid {
        let (cx, cy) = (w as f64 * 0.8, h as f64 * 0.8);
        let sigma = (w.min(h) as f64 / 6.0).max(0.5);
        let weights = (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f64 + 0.5, (i / w) as f64 + 0.5);
                let d2 = (x - cx).powi(2) + (y - cy).powi(2);
                let hot = (-d2 / (2.0 * sigma * sigma)).exp();
                // A faint west-to-east ramp, with a dead zero band along the south edge.
                if i / w == 0 {
                    0.0
                } else {
                    (hot + 0.1 * x / w as f64) as f32
                }
            })
            .collect();
        Grid::new(w, h, weights).expect("valid grid")
    }

    fn walk(start: Cell, steps: &[(i32, i32)]) -> Vec<Cell> {
        let mut c = start;
        let mut path = vec![c];
        for &(dx, dy) in steps {
            c = Cell::new(c.x + dx, c.y + dy);
            path.push(c);
        }
        path
    }

    fn sample_paths() -> Vec<Vec<Cell>> {
        let spawn = Cell::new(2, 2);
        vec![
            walk(spawn, &[(1, 1); 20]),
            walk(spawn, &[(1, 0); 25]),
            walk(spawn, &[(0, 1); 25]),
            walk(
                spawn,
                &[
                    (1, 0),
                    (1, 0),
                    (1, 1),
                    (0, 1),
                    (0, 1),
                    (-1, 1),
                    (0, 1),
                    (0, 1),
                    (1, 1),
                ],
            ),
        ]
    }

    fn rising(rounds: usize, speed: f64) -> FoundCurve {
        let f = |r: usize, s: f64| 1.0 - (-(r as f64) * s).exp();
        FoundCurve {
            label: format!("planner {speed}"),
            median: (0..rounds).map(|r| f(r, speed)).collect(),
            low: (0..rounds).map(|r| f(r, speed * 0.6)).collect(),
            high: (0..rounds).map(|r| f(r, speed * 1.5).min(1.0)).collect(),
        }
    }

    #[test]
    fn eval_figure_is_a_png() {
        let dir = tempfile::tempdir().expect("temp dir");
        let grid = blob_grid(30, 30);
        let view = TrajectoryView {
            grid: &grid,
            paths: sample_paths(),
            pois: vec![Cell::new(24, 24), Cell::new(10, 20)],
            title: "episode 0".into(),
        };
        let out = dir.path().join("eval.png");
        let curves = [rising(60, 0.05), rising(60, 0.1)];
        eval_figure(&out, "eval", &curves, 0.8, &view).expect("drawn");
        assert_png(&out);
        // Only the figure is left behind: the temp file was renamed, not copied.
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .expect("listing")
            .map(|e| e.expect("entry").file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("eval.png")]);
    }

    #[test]
    fn eval_figure_survives_degenerate_input() {
        let dir = tempfile::tempdir().expect("temp dir");
        let tiny = Grid::new(1, 1, vec![1.0]).expect("grid");
        let huge = blob_grid(128, 128);
        let wide = blob_grid(40, 6);
        let nan_curve = FoundCurve {
            label: String::new(),
            median: vec![0.0, f64::NAN, 0.5, f64::INFINITY, 2.0],
            low: vec![f64::NAN, 0.1],
            high: vec![0.2],
        };
        let uneven = [rising(3, 0.5), rising(80, 0.05), FoundCurve::default()];
        // Grid, paths, curves and target for each case.
        type Case<'g> = (&'g Grid, Vec<Vec<Cell>>, Vec<FoundCurve>, f64);
        let cases: Vec<Case<'_>> = vec![
            (&tiny, vec![], vec![], 0.8),
            (
                &tiny,
                vec![vec![], vec![Cell::new(0, 0)]],
                vec![rising(1, 1.0)],
                f64::NAN,
            ),
            (
                &tiny,
                vec![vec![Cell::new(0, 0), Cell::new(5, -3)]],
                uneven.to_vec(),
                2.0,
            ),
            (
                &huge,
                vec![walk(Cell::new(0, 0), &[(1, 1); 127])],
                vec![nan_curve],
                -1.0,
            ),
            (&wide, sample_paths(), uneven.to_vec(), 0.8),
        ];
        for (i, (grid, paths, curves, target)) in cases.into_iter().enumerate() {
            let view = TrajectoryView {
                grid,
                paths,
                pois: vec![Cell::new(0, 0), Cell::new(-1, 99)],
                title: String::new(),
            };
            let out = dir.path().join(format!("case{i}.png"));
            eval_figure(&out, "", &curves, target, &view).expect("drawn");
            assert_png(&out);
        }
    }

    #[test]
    fn training_figure_is_a_png() {
        let dir = tempfile::tempdir().expect("temp dir");
        let found: Vec<f64> = (0..500)
            .map(|i| (i as f64 / 500.0) * ((i % 7) as f64 / 7.0))
            .collect();
        let reward: Vec<f64> = (0..500)
            .map(|i| -50.0 + i as f64 * 0.3 + (i % 11) as f64)
            .collect();
        let out = dir.path().join("train.png");
        training_figure(&out, "training", &found, &reward, 25).expect("drawn");
        assert_png(&out);
    }

    #[test]
    fn training_figure_survives_degenerate_input() {
        let dir = tempfile::tempdir().expect("temp dir");
        let cases: [(&[f64], &[f64], usize); 5] = [
            (&[], &[], 10),
            (&[0.5], &[3.0], 0),
            (&[0.2, 0.4], &[7.0; 30], 1000),
            (
                &[f64::NAN, 1.0, f64::NAN],
                &[f64::NEG_INFINITY, f64::NAN],
                2,
            ),
            (&[1e-300; 3], &[1e300, -1e300], 1),
        ];
        for (i, (found, reward, window)) in cases.into_iter().enumerate() {
            let out = dir.path().join(format!("train{i}.png"));
            training_figure(&out, "t", found, reward, window).expect("drawn");
            assert_png(&out);
        }
    }

    #[test]
    fn heatmap_figure_is_a_png_for_any_shape() {
        let dir = tempfile::tempdir().expect("temp dir");
        let grids = [
            blob_grid(30, 30),
            Grid::new(1, 1, vec![0.5]).expect("grid"),
            blob_grid(128, 128),
            blob_grid(3, 50),
            Grid::new(2, 1, vec![0.0, 1e-9]).expect("grid"),
        ];
        for (i, grid) in grids.iter().enumerate() {
            let out = dir.path().join("nested").join(format!("map{i}.png"));
            heatmap_figure(&out, "map", grid, &[Cell::new(0, 0), Cell::new(2, 2)]).expect("drawn");
            assert_png(&out);
        }
    }

    #[test]
    fn unwritable_path_is_an_error_naming_it() {
        let grid = blob_grid(4, 4);
        let err = heatmap_figure(Path::new("/"), "map", &grid, &[]).expect_err("no file name");
        assert!(err.to_string().contains('/'), "{err}");

        let dir = tempfile::tempdir().expect("temp dir");
        // A directory where the PNG should go makes the final rename fail.
        let blocked = dir.path().join("taken.png");
        std::fs::create_dir(&blocked).expect("dir");
        std::fs::write(blocked.join("keep"), b"x").expect("file");
        let err = heatmap_figure(&blocked, "map", &grid, &[]).expect_err("rename onto a dir");
        assert!(err.to_string().contains("taken.png"), "{err}");
        let left: Vec<_> = std::fs::read_dir(dir.path()).expect("listing").collect();
        assert_eq!(left.len(), 1, "the temp file was cleaned up");
    }

    #[test]
    fn helpers_keep_ranges_valid() {
        assert_eq!(int_ticks(0, 0, 8), vec![0]);
        assert_eq!(int_ticks(0, 29, 8), vec![0, 5, 10, 15, 20, 25]);
        assert_eq!(int_ticks(1, 3, 10), vec![1, 2, 3]);
        assert_eq!(
            int_ticks(1, 500, 10),
            vec![50, 100, 150, 200, 250, 300, 350, 400, 450, 500]
        );
        for values in [&[][..], &[3.0], &[f64::NAN], &[1.0, 2.0], &[-1e300, 1e300]] {
            let (lo, hi) = padded_range(values);
            assert!(lo < hi, "{values:?} gave {lo}..{hi}");
        }
        assert_eq!(
            moving_average(&[1.0, 3.0, f64::NAN, 5.0], 2),
            vec![1.0, 2.0, 3.0, 5.0]
        );
        assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), RGBColor(253, 231, 37));
        assert_eq!(viridis(f64::NAN), viridis(0.0));
    }

    /// Renders the figure a person should look at: `cargo test -p trainer plot -- --ignored`.
    #[test]
    #[ignore = "writes /tmp/plot_check.png for a visual check"]
    fn visual_check() {
        let grid = blob_grid(30, 30);
        let view = TrajectoryView {
            grid: &grid,
            paths: sample_paths(),
            pois: vec![Cell::new(24, 24), Cell::new(10, 20), Cell::new(27, 3)],
            title: "episode 7: 4 drones, spawn (2, 2)".into(),
        };
        let curves = [rising(60, 0.04), rising(45, 0.09), rising(60, 0.15)];
        eval_figure(
            Path::new("/tmp/plot_check.png"),
            "evaluation check",
            &curves,
            0.8,
            &view,
        )
        .expect("drawn");
        let found: Vec<f64> = (0..300)
            .map(|i| (i as f64 / 300.0) * ((i % 7) as f64 / 7.0))
            .collect();
        let reward: Vec<f64> = (0..300)
            .map(|i| -50.0 + i as f64 * 0.3 + (i % 11) as f64)
            .collect();
        training_figure(
            Path::new("/tmp/plot_check_train.png"),
            "training check",
            &found,
            &reward,
            20,
        )
        .expect("drawn");
        heatmap_figure(
            Path::new("/tmp/plot_check_map.png"),
            "map check",
            &blob_grid(40, 25),
            &view.pois,
        )
        .expect("drawn");
    }
}
