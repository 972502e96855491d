//! Axes and ranges that stay valid for any data: explicit ticks, finite runs, padded ranges.

use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

/// Integer tick positions in `lo..=hi` on a 1-2-5 step, about `target` of them.
pub(super) fn int_ticks(lo: i64, hi: i64, target: usize) -> Vec<i64> {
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
pub(super) fn finite_runs(points: impl Iterator<Item = (f64, f64)>) -> Vec<Vec<(f64, f64)>> {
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

/// Decimal places that keep about ten ticks across `span` distinct without clutter.
pub(super) fn span_decimals(span: f64) -> usize {
    if !(span.is_finite() && span > 0.0) {
        return 1;
    }
    (1.0 - (span / 5.0).log10().floor()).clamp(0.0, 6.0) as usize
}

/// A y range that always has min < max, padded so extreme points do not sit on the frame.
pub(super) fn padded_range(values: &[f64]) -> (f64, f64) {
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

/// An f64 axis with explicit ticks: plotters' `WithKeyPoints` cannot take a label formatter.
pub(super) struct TickedAxis {
    inner: RangedCoordf64,
    ticks: Vec<f64>,
}

impl TickedAxis {
    pub(super) fn new(lo: f64, hi: f64, ticks: impl IntoIterator<Item = i64>, offset: f64) -> Self {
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
    }
}
