//! Colours, line styles, markers and the font every figure shares.

use plotters::prelude::*;

// Embedded so figures render the same on every machine, with no system font lookup.
const FONT_BYTES: &[u8] = swarm_assets::FONT_BYTES;
/// The family name the embedded font is registered under.
pub(super) const FONT: &str = "sans-serif";

/// Registers the embedded font once; false when the font engine rejects it.
pub(super) fn font_ready() -> bool {
    static REGISTERED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *REGISTERED
        .get_or_init(|| plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES).is_ok())
}

/// How a found curve is drawn, so the curve that matters stands out from the baselines.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Line {
    /// A plain 2 px line.
    #[default]
    Solid,
    /// A thicker line drawn over every other curve (the learned policy).
    Bold,
    /// A dashed line (a reference the others are compared with).
    Dashed,
}

impl Line {
    /// Stroke width in pixels.
    pub(super) fn width(self) -> u32 {
        match self {
            Line::Bold => 4,
            Line::Solid | Line::Dashed => 2,
        }
    }
}

/// Viridis, interpolated between anchors so no colormap feature or table is needed.
pub(super) fn viridis(t: f64) -> RGBColor {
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

/// How many distinct path colours there are before they repeat.
pub(super) const PATH_COLOURS: usize = 8;

/// Bright colours that stay visible over every part of viridis (each is drawn on a black outline).
pub(super) fn path_colour(i: usize) -> RGBColor {
    const COLOURS: [RGBColor; PATH_COLOURS] = [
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

/// Distinct colours for found curves (matplotlib's tab10).
pub(super) fn curve_colour(i: usize) -> RGBColor {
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

// Markers are macros because plotters' composed elements have unnameable types, and its boxed
// `DynElement` only works with 'static backends.
/// A drone's spawn: a square in its colour on a black outline.
macro_rules! spawn_marker {
    ($at:expr, $r:expr, $colour:expr) => {{
        let r: i32 = $r;
        EmptyElement::at($at)
            + Rectangle::new([(-r - 1, -r - 1), (r + 1, r + 1)], BLACK.filled())
            + Rectangle::new([(-r + 1, -r + 1), (r - 1, r - 1)], $colour.filled())
    }};
}

/// A drone's last position: a triangle in its colour on a black outline.
macro_rules! end_marker {
    ($at:expr, $r:expr, $colour:expr) => {{
        let r: i32 = $r;
        EmptyElement::at($at)
            + TriangleMarker::new((0, 0), r + 4, BLACK.filled())
            + TriangleMarker::new((0, 0), r + 1, $colour.filled())
    }};
}

/// A point of interest: a white disc with a black centre.
macro_rules! poi_marker {
    ($at:expr, $r:expr) => {{
        let r: i32 = $r;
        EmptyElement::at($at)
            + Circle::new((0, 0), r + 2, BLACK.filled())
            + Circle::new((0, 0), r, WHITE.filled())
            + Circle::new((0, 0), (r / 3).max(1), BLACK.filled())
    }};
}

pub(super) use {end_marker, poi_marker, spawn_marker};
