//! The training figure's stacked panels: one value per episode, raw while the points stay readable,
//! summarized per bucket of episodes once they would merge into a solid band.

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::axis::{TickedAxis, finite_runs, int_ticks, padded_range, span_decimals};
use super::style::FONT;
use super::{Area, DrawResult};

/// Up to this many episodes each one is drawn; beyond, episodes are summarized in buckets.
const MAX_RAW: usize = 500;
/// About this many buckets across a long run.
const BUCKETS: usize = 200;

/// One stacked panel of the training figure.
pub(super) struct SeriesPanel<'a> {
    /// What the values are; the smoothing is appended.
    pub(super) caption: &'a str,
    pub(super) y_desc: &'a str,
    pub(super) x_desc: &'a str,
    pub(super) values: &'a [f64],
    pub(super) y_range: Option<(f64, f64)>,
    pub(super) colour: RGBColor,
    /// Bucket sizes are rounded up to a multiple of this many episodes.
    pub(super) cycle: usize,
}

/// Mean of the finite values among the last `window` episodes, per episode.
pub(super) fn moving_average(values: &[f64], window: usize) -> Vec<f64> {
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

/// A bucket of consecutive episodes: its middle episode (1-based), mean, 10th and 90th percentiles.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Bucket {
    pub(super) x: f64,
    pub(super) mean: f64,
    pub(super) low: f64,
    pub(super) high: f64,
}

/// " = 2 passes over the 150 maps" when buckets span passes over several maps.
fn passes(size: usize, cycle: usize) -> String {
    match size / cycle.max(1) {
        _ if cycle <= 1 => String::new(),
        1 => format!(" = one pass over the {cycle} maps"),
        n => format!(" = {n} passes over the {cycle} maps"),
    }
}

/// Episodes per bucket: about [`BUCKETS`] of them, each a whole number of `cycle`s.
pub(super) fn bucket_size(episodes: usize, cycle: usize) -> usize {
    let cycle = cycle.max(1);
    episodes.div_ceil(BUCKETS).div_ceil(cycle) * cycle
}

/// Summarises `values` in buckets of `size` episodes (finite values only; NaN where none is).
pub(super) fn buckets(values: &[f64], size: usize) -> Vec<Bucket> {
    let size = size.max(1);
    values
        .chunks(size)
        .enumerate()
        .map(|(b, chunk)| {
            let mut v: Vec<f64> = chunk.iter().copied().filter(|x| x.is_finite()).collect();
            v.sort_by(f64::total_cmp);
            let at = |p: f64| match v.len() {
                0 => f64::NAN,
                n => v[((n - 1) as f64 * p).round() as usize],
            };
            let mean = if v.is_empty() {
                f64::NAN
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            };
            Bucket {
                x: (b * size) as f64 + (chunk.len() as f64 + 1.0) / 2.0,
                mean,
                low: at(0.1),
                high: at(0.9),
            }
        })
        .collect()
}

/// Draws one panel: raw episodes and a moving mean when few, per-bucket band and mean when many.
pub(super) fn draw_series_panel(area: &Area<'_>, panel: &SeriesPanel<'_>) -> DrawResult {
    let n = panel.values.len().max(1);
    let summary = (panel.values.len() > MAX_RAW).then(|| {
        let size = bucket_size(panel.values.len(), panel.cycle);
        (size, buckets(panel.values, size))
    });
    let window = (n / 50).clamp(1, 200);
    let (caption, y_auto) = match &summary {
        Some((size, b)) => {
            let drawn: Vec<f64> = b.iter().flat_map(|b| [b.low, b.high, b.mean]).collect();
            (
                format!(
                    "{} (band: p10\u{2013}p90, line: mean, per {size} episodes{})",
                    panel.caption,
                    passes(*size, panel.cycle)
                ),
                padded_range(&drawn),
            )
        }
        None => (
            format!(
                "{} (faint: each episode, bold: mean of last {window})",
                panel.caption
            ),
            padded_range(panel.values),
        ),
    };
    let (y_lo, y_hi) = panel.y_range.unwrap_or(y_auto);
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, 15))
        .margin(12)
        .x_label_area_size(if panel.x_desc.is_empty() { 28 } else { 45 })
        .y_label_area_size(80)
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
    let line: Vec<(f64, f64)> = match &summary {
        Some((_, b)) => {
            draw_band(&mut chart, b, colour, (y_lo, y_hi))?;
            b.iter().map(|b| (b.x, b.mean)).collect()
        }
        None => {
            let raw = panel
                .values
                .iter()
                .enumerate()
                .map(|(i, v)| ((i + 1) as f64, *v));
            for run in finite_runs(raw) {
                chart.draw_series(LineSeries::new(run, colour.mix(0.25).stroke_width(1)))?;
            }
            let avg = moving_average(panel.values, window);
            avg.iter()
                .enumerate()
                .map(|(i, v)| ((i + 1) as f64, *v))
                .collect()
        }
    };
    for run in finite_runs(line.into_iter()) {
        if run.len() == 1 {
            chart.draw_series(run.iter().map(|p| Circle::new(*p, 4, colour.filled())))?;
        }
        chart.draw_series(LineSeries::new(run, colour.stroke_width(3)))?;
    }
    Ok(())
}

type Chart<'a, 'b> = ChartContext<'a, BitMapBackend<'b>, Cartesian2d<TickedAxis, RangedCoordf64>>;

/// The p10-p90 band of the buckets, one polygon per stretch of buckets that have values.
fn draw_band(
    chart: &mut Chart<'_, '_>,
    buckets: &[Bucket],
    colour: RGBColor,
    (y_lo, y_hi): (f64, f64),
) -> DrawResult {
    let has_values = |b: &Bucket| b.low.is_finite() && b.high.is_finite();
    for run in buckets.split(|b| !has_values(b)).filter(|r| !r.is_empty()) {
        let mut outline: Vec<(f64, f64)> = run
            .iter()
            .map(|b| (b.x, b.high.clamp(y_lo, y_hi)))
            .collect();
        outline.extend(run.iter().rev().map(|b| (b.x, b.low.clamp(y_lo, y_hi))));
        chart.draw_series(std::iter::once(Polygon::new(
            outline,
            colour.mix(0.22).filled(),
        )))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moving_average_skips_gaps() {
        assert_eq!(
            moving_average(&[1.0, 3.0, f64::NAN, 5.0], 2),
            vec![1.0, 2.0, 3.0, 5.0]
        );
    }

    #[test]
    fn buckets_summarize_consecutive_episodes() {
        let values: Vec<f64> = (1..=20).map(f64::from).collect();
        let b = buckets(&values, 10);
        assert_eq!(b.len(), 2);
        assert_eq!(b[0].x, 5.5);
        assert_eq!(b[0].mean, 5.5);
        assert_eq!((b[0].low, b[0].high), (2.0, 9.0));
        assert_eq!(b[1].x, 15.5);
        assert_eq!(bucket_size(6000, 1), 30);
        assert_eq!(bucket_size(6000, 150), 150);
        assert_eq!(bucket_size(150_000, 150), 750);
        let gap = buckets(&[f64::NAN, f64::NAN, 1.0], 2);
        assert!(gap[0].mean.is_nan());
        assert_eq!(gap[1].mean, 1.0);
    }
}
