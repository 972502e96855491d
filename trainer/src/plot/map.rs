//! The map panel: the heatmap in viridis, drone paths, POIs, a key underneath and a colour bar.

use std::error::Error;

use coordinator_free::grid::{Cell, Grid};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::axis::{TickedAxis, int_ticks, span_decimals};
use super::style::{FONT, end_marker, path_colour, poi_marker, spawn_marker, viridis};
use super::{Area, DrawResult, title_height, titled};

type MapChart<'a, 'b> = ChartContext<'a, BitMapBackend<'b>, Cartesian2d<TickedAxis, TickedAxis>>;

/// What a map panel shows.
pub(super) struct MapSpec<'a> {
    pub(super) grid: &'a Grid,
    pub(super) paths: &'a [Vec<Cell>],
    pub(super) pois: &'a [Cell],
    pub(super) title: &'a str,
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

pub(super) fn draw_map(area: &Area<'_>, spec: &MapSpec<'_>, colorbar: bool) -> DrawResult {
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

    draw_overlays(&mut chart, spec, cell_px)?;

    draw_key(
        &key_area,
        m_left + MAP_Y_LABEL,
        spec.paths.len(),
        !spec.pois.is_empty(),
    )?;

    if let Some(bar) = bar_area {
        draw_colour_bar(&bar, max_w, m_top, m_bottom)?;
    }
    Ok(())
}

/// The colour bar beside the map, labelled underneath where the map has its x-axis labels, so the
/// label is never clipped at the figure's edge.
fn draw_colour_bar(bar: &Area<'_>, max_w: f64, m_top: u32, m_bottom: u32) -> DrawResult {
    let top = max_w.max(f64::MIN_POSITIVE);
    let decimals = span_decimals(top);
    let mut cb = ChartBuilder::on(bar)
        .margin_top(m_top)
        .margin_bottom(m_bottom + MAP_X_LABEL)
        .margin_left(6)
        .margin_right(4)
        .right_y_label_area_size(50)
        .build_cartesian_2d(0.0..1.0, 0.0..top)?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(6)
        .set_all_tick_mark_size(4)
        .y_label_formatter(&|v| format!("{v:.decimals$}"))
        .label_style((FONT, 12))
        .draw()?;
    const STEPS: usize = 64;
    cb.draw_series((0..STEPS).map(|k| {
        let (a, b) = (k as f64 / STEPS as f64, (k + 1) as f64 / STEPS as f64);
        Rectangle::new(
            [(0.0, a * top), (1.0, b * top)],
            viridis((a + b) / 2.0).filled(),
        )
    }))?;
    let (_, h) = bar.dim_in_pixel();
    let at = (2, (h.saturating_sub(m_bottom + MAP_X_LABEL) + 10) as i32);
    let style = TextStyle::from((FONT, 14).into_font()).pos(Pos::new(HPos::Left, VPos::Top));
    bar.draw(&Text::new("weight", at, style))?;
    Ok(())
}

/// Drone paths, their spawn and end markers, and the POIs, over the heatmap.
fn draw_overlays(chart: &mut MapChart<'_, '_>, spec: &MapSpec<'_>, cell_px: f64) -> DrawResult {
    let grid = spec.grid;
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

    Ok(())
}

/// The map's key, drawn under the plot instead of over it so it never hides cells.
fn draw_key(area: &Area<'_>, x0: u32, drones: usize, pois: bool) -> DrawResult {
    const COLOURS: usize = super::style::PATH_COLOURS;
    let mut key = KeyRow {
        area,
        x: x0 as i32,
        style: TextStyle::from((FONT, if drones > 4 { 13 } else { 14 }).into_font())
            .pos(Pos::new(HPos::Left, VPos::Center)),
        // A crowded key packs its entries closer, so all eight colours fit on one row.
        gap: if drones > 4 { 11 } else { 18 },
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
    let swatch = |p: (i32, i32), d: usize| {
        EmptyElement::at(p)
            + PathElement::new([(-7, 0), (7, 0)], BLACK.stroke_width(6))
            + PathElement::new([(-6, 0), (6, 0)], path_colour(d).stroke_width(4))
    };
    if drones > COLOURS {
        // Colours repeat beyond eight drones, so the key names the ranges instead of each drone.
        for d in 0..COLOURS {
            let ids: Vec<String> = (d..drones)
                .step_by(COLOURS)
                .map(|i| i.to_string())
                .collect();
            // A slash, not a comma, so "0/8" never reads as a decimal.
            let label = if ids.len() > 2 {
                format!("{}/{}/..", ids[0], ids[1])
            } else {
                ids.join("/")
            };
            if let Some(p) = key.entry(&label, true)? {
                area.draw(&swatch(p, d))?;
            }
        }
        return Ok(());
    }
    // Drones are numbered from 0, as in every log, report and summary of the project.
    for d in 0..drones {
        let label = if drones <= 4 {
            format!("drone {d}")
        } else {
            d.to_string()
        };
        if let Some(p) = key.entry(&label, true)? {
            area.draw(&swatch(p, d))?;
        }
    }
    Ok(())
}

/// A left-to-right run of key entries that silently drops what no longer fits.
struct KeyRow<'r, 'b> {
    area: &'r Area<'b>,
    x: i32,
    style: TextStyle<'static>,
    gap: i32,
}

impl KeyRow<'_, '_> {
    /// Writes the label and returns where its marker goes, or None when the row is full.
    fn entry(&mut self, text: &str, marker: bool) -> Result<Option<(i32, i32)>, Box<dyn Error>> {
        const MARKER_W: i32 = 20;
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
        self.x += tw as i32 + self.gap;
        Ok(marker.then_some(at))
    }
}
