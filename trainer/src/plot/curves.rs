//! The found-per-round panel of evaluation figures: one median line and p10-p90 band per planner.

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::axis::{TickedAxis, finite_runs, int_ticks};
use super::style::{FONT, Line, curve_colour};
use super::{Area, DrawResult, FoundCurve};

/// The axis is cut when the slowest curve runs this many times longer than the fastest one's median...
const CUT_WHEN: usize = 20;
/// ...and then ends at this multiple of the fastest median, so the planners that matter get the width.
const CUT_AT: usize = 10;

type Chart<'a, 'b> = ChartContext<'a, BitMapBackend<'b>, Cartesian2d<TickedAxis, RangedCoordf64>>;

/// Infinities are as meaningless as NaN here, so both become gaps rather than clamped points.
fn pct(v: f64) -> f64 {
    if v.is_finite() {
        v.clamp(0.0, 1.0) * 100.0
    } else {
        f64::NAN
    }
}

/// The first round at which a curve's median reaches `target`.
fn reached(curve: &FoundCurve, target: f64) -> Option<usize> {
    curve
        .median
        .iter()
        .position(|v| v.is_finite() && *v >= target)
}

/// The last round the x axis shows, and whether that cuts some curve short.
fn x_extent(curves: &[FoundCurve], target: f64) -> (usize, bool) {
    let rounds = curves
        .iter()
        .map(|c| c.median.len().max(c.low.len()).max(c.high.len()))
        .max()
        .unwrap_or(0);
    // A range needs min < max, so a single round still gets a unit-wide axis.
    let last = rounds.saturating_sub(1).max(1);
    let fastest = curves.iter().filter_map(|c| reached(c, target)).min();
    match fastest {
        Some(f) if last > CUT_WHEN * f.max(1) => (CUT_AT * f.max(1), true),
        _ => (last, false),
    }
}

/// Draws the found-per-round panel; when one planner is far slower the axis is cut, and both the
/// caption and that planner's legend entry say so.
pub(super) fn draw_curves(area: &Area<'_>, curves: &[FoundCurve], target: f64) -> DrawResult {
    let (last, cut) = x_extent(curves, target);
    let caption = if cut {
        format!(
            "found % per round (line: median, band: p10\u{2013}p90; axis cut at {CUT_AT}x the fastest median)"
        )
    } else {
        "found % per round (line: median, band: p10\u{2013}p90)".to_string()
    };
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, 17))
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

    let clip = |r: usize| r <= last;
    for (i, curve) in curves.iter().enumerate() {
        draw_band(&mut chart, curve, curve_colour(i), &clip)?;
    }
    // The bold curve over the plain ones, so a baseline that matches it cannot hide it, and the dashed
    // reference over both, so where the two coincide the bold line shows between the dashes.
    let mut order: Vec<usize> = (0..curves.len()).collect();
    order.sort_by_key(|&i| match curves[i].line {
        Line::Solid => 0,
        Line::Bold => 1,
        Line::Dashed => 2,
    });
    for &i in &order {
        draw_median(&mut chart, &curves[i], curve_colour(i), &clip)?;
    }
    let mut labelled = false;
    for (i, curve) in curves.iter().enumerate() {
        if !curve.label.is_empty() {
            legend_entry(
                &mut chart,
                curve,
                curve_colour(i),
                legend_label(curve, target, last),
            )?;
            labelled = true;
        }
    }
    labelled |= draw_target(&mut chart, target, last)?;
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

/// The legend text: the planner, and where it reaches the target when that is beyond the axis.
fn legend_label(curve: &FoundCurve, target: f64, last: usize) -> String {
    let len = curve.median.len();
    match reached(curve, target) {
        Some(r) if r > last => format!("{} (median hits the target at round {r})", curve.label),
        None if len > last + 1 => format!("{} (median never hits the target)", curve.label),
        _ => curve.label.clone(),
    }
}

/// The p10-p90 band of one curve, as filled polygons over its finite stretches.
fn draw_band(
    chart: &mut Chart<'_, '_>,
    curve: &FoundCurve,
    colour: RGBColor,
    clip: &dyn Fn(usize) -> bool,
) -> DrawResult {
    let band = curve
        .low
        .iter()
        .zip(&curve.high)
        .enumerate()
        .take_while(|(r, _)| clip(*r))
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
    Ok(())
}

/// The median line of one curve in its line style.
fn draw_median(
    chart: &mut Chart<'_, '_>,
    curve: &FoundCurve,
    colour: RGBColor,
    clip: &dyn Fn(usize) -> bool,
) -> DrawResult {
    let style = colour.stroke_width(curve.line.width());
    let median = curve
        .median
        .iter()
        .enumerate()
        .take_while(|(r, _)| clip(*r))
        .map(|(r, v)| (r as f64, pct(*v)));
    for run in finite_runs(median) {
        if run.len() == 1 {
            chart.draw_series(run.iter().map(|p| Circle::new(*p, 3, colour.filled())))?;
        } else if curve.line == Line::Dashed {
            chart.draw_series(DashedLineSeries::new(run, 9, 5, style))?;
        } else {
            chart.draw_series(LineSeries::new(run, style))?;
        }
    }
    Ok(())
}

/// An empty series that carries the legend entry, so it exists even for a curve with no data.
fn legend_entry<'a, 'b: 'a>(
    chart: &mut Chart<'a, 'b>,
    curve: &FoundCurve,
    colour: RGBColor,
    label: String,
) -> DrawResult {
    let style = colour.stroke_width(curve.line.width());
    let dashed = curve.line == Line::Dashed;
    chart
        .draw_series(LineSeries::new(std::iter::empty(), style))?
        .label(label)
        .legend(move |(x, y)| {
            let gap = if dashed { 5 } else { 0 };
            EmptyElement::at((x, y))
                + PathElement::new([(0, 0), (8, 0)], style)
                + PathElement::new([(8 + gap, 0), (20, 0)], style)
        });
    Ok(())
}

/// The dashed target line; true when it was drawn (and so has a legend entry).
fn draw_target<'a, 'b: 'a>(
    chart: &mut Chart<'a, 'b>,
    target: f64,
    last: usize,
) -> Result<bool, Box<dyn std::error::Error>> {
    if !target.is_finite() {
        return Ok(false);
    }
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
    Ok(true)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reaching(at: usize, len: usize) -> FoundCurve {
        let median: Vec<f64> = (0..len)
            .map(|r| (r as f64 / at as f64 * 0.8).min(0.8))
            .collect();
        FoundCurve {
            label: format!("at {at}"),
            low: median.clone(),
            high: median.clone(),
            median,
            line: Line::Solid,
        }
    }

    #[test]
    fn a_far_slower_planner_cuts_the_axis_and_says_where_it_ends() {
        let fast = reaching(100, 101);
        let slow = reaching(14_000, 14_001);
        assert_eq!(x_extent(&[fast.clone(), slow.clone()], 0.8), (1000, true));
        assert_eq!(
            legend_label(&slow, 0.8, 1000),
            "at 14000 (median hits the target at round 14000)"
        );
        assert_eq!(legend_label(&fast, 0.8, 1000), "at 100");
        // Within the cut-off ratio the whole run is shown.
        let medium = reaching(900, 901);
        assert_eq!(x_extent(&[reaching(60, 61), medium], 0.8), (900, false));
    }
}
