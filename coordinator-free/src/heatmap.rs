//! Heatmaps (CSV, NPY, PNG bytes) and their conversion into search grids.
//!
//! Reading them from disk is `swarm-files`' job; this module only parses bytes. Parsing keeps the file's
//! values untouched (first row = northern edge); [`RawHeatmap::to_grid`] then applies the thesis pipeline:
//! optional resize, min-max rescale to [0, 10], optional half-to-even rounding. Every error names the file
//! and, where it applies, the line/column, array index or header field.

use std::fmt;
use std::io::Cursor;

use image::codecs::png::PngDecoder;
use image::{ColorType, DynamicImage, ImageDecoder, Limits};
use npyz::{DType, NpyFile, NpyHeader, Order, TypeChar};

use crate::grid::{Grid, GridError, MAX_SIDE};

/// A heatmap as read from a file: values in file order (first row = northern edge), row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct RawHeatmap {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// `height` rows of `width` values, northern row first.
    pub values: Vec<f64>,
}

/// How to resize a heatmap to the requested grid size.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Resample {
    /// Bilinear interpolation with half-pixel centres (OpenCV `INTER_LINEAR`).
    Bilinear,
    /// Mean of the source area each destination cell covers (OpenCV `INTER_AREA`).
    Area,
    /// Area averaging when shrinking by >= 2x on an axis, else bilinear.
    #[default]
    Auto,
}

/// How to turn a [`RawHeatmap`] into a [`Grid`].
#[derive(Clone, Debug, PartialEq, Default)]
pub struct GridSpec {
    /// Target `(width, height)`; `None` keeps the file's size.
    pub size: Option<(usize, usize)>,
    /// Resize method, used only when `size` differs from the file's.
    pub resample: Resample,
    /// Round the [0, 10] weights half-to-even, as the thesis's `np.round` did.
    pub round: bool,
}

/// Where a bad value sits in its file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Position {
    /// A text cell: 1-based line and comma-separated field.
    Line {
        /// 1-based line number.
        line: usize,
        /// 1-based field number within the line.
        column: usize,
    },
    /// An array element: 0-based (row, column) index, as numpy would print it.
    Index {
        /// 0-based row, northern row first.
        row: usize,
        /// 0-based column.
        column: usize,
    },
}

impl fmt::Display for Position {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Position::Line { line, column } => write!(f, "line {line}, column {column}"),
            Position::Index { row, column } => write!(f, "index ({row}, {column})"),
        }
    }
}

/// The file formats a heatmap can come in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// One grid row per line, comma-separated.
    Csv,
    /// A numpy float array.
    Npy,
    /// A grayscale image.
    Png,
}

impl Format {
    /// Every format, in the order error messages list them.
    pub const ALL: [Format; 3] = [Format::Csv, Format::Npy, Format::Png];

    /// The format a file extension names (case-insensitive, without the dot).
    pub fn from_extension(extension: &str) -> Option<Format> {
        Format::ALL
            .into_iter()
            .find(|f| f.extension().eq_ignore_ascii_case(extension))
    }

    /// The file extension, without the dot.
    pub fn extension(self) -> &'static str {
        match self {
            Format::Csv => "csv",
            Format::Npy => "npy",
            Format::Png => "png",
        }
    }
}

/// Why heatmap bytes could not be parsed or turned into a grid.
///
/// Each message is complete on its own (it names the source and embeds the cause's text), so no variant
/// also hands its cause out as `source()`: a printed error chain shows every cause once.
#[derive(Debug, thiserror::Error)]
pub enum HeatmapError {
    /// The heatmap has no rows or no columns.
    #[error("{path}: heatmap is empty ({height} rows x {width} columns)")]
    Empty {
        /// The file.
        path: String,
        /// Columns found.
        width: usize,
        /// Rows found.
        height: usize,
    },
    /// A CSV line has a different number of fields than the first row.
    #[error("{path}: line {line} has {got} columns, expected {expected} from line {first_line}")]
    Ragged {
        /// The file.
        path: String,
        /// 1-based offending line.
        line: usize,
        /// Fields on that line.
        got: usize,
        /// Fields on the first row.
        expected: usize,
        /// 1-based line of the first row.
        first_line: usize,
    },
    /// A CSV field is not a number.
    #[error("{path}: {at}: {text:?} is not a number")]
    NotANumber {
        /// The file.
        path: String,
        /// Where.
        at: Position,
        /// The field, trimmed (and shortened if very long).
        text: String,
    },
    /// A value is NaN or infinite.
    #[error("{path}: {at}: value is {value}: values must be finite")]
    NotFinite {
        /// The file.
        path: String,
        /// Where.
        at: Position,
        /// The offending value.
        value: f64,
    },
    /// A value is below zero.
    #[error("{path}: {at}: value {value} is negative: values must be >= 0")]
    Negative {
        /// The file.
        path: String,
        /// Where.
        at: Position,
        /// The offending value.
        value: f64,
    },
    /// Every value is zero.
    #[error("{path}: every value is zero: nothing to search for")]
    AllZero {
        /// The file.
        path: String,
    },
    /// The `.npy` file is malformed or truncated.
    #[error("{path}: not a valid .npy file: {message}")]
    Npy {
        /// The file.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// The `.npy` array's `descr` is not a float type we read.
    #[error("{path}: unsupported dtype (descr) {dtype}: only float32 and float64 are supported")]
    UnsupportedDtype {
        /// The file.
        path: String,
        /// The dtype descriptor string, e.g. `<i8`.
        dtype: String,
    },
    /// The `.npy` array's `shape` is not 2-D after squeezing length-1 axes.
    #[error(
        "{path}: unsupported shape {shape:?}: expected a 2-D array (rows, columns), optionally with extra axes of length 1"
    )]
    BadShape {
        /// The file.
        path: String,
        /// The shape in the header.
        shape: Vec<u64>,
    },
    /// The PNG is not grayscale.
    #[error("{path}: unsupported colour type {colour}: convert the image to grayscale")]
    UnsupportedColour {
        /// The file.
        path: String,
        /// The PNG colour type found.
        colour: String,
    },
    /// The PNG could not be decoded.
    #[error("{path}: cannot decode PNG: {cause}")]
    Png {
        /// The file.
        path: String,
        /// The decoder's error (its text already includes its own causes).
        cause: image::ImageError,
    },
    /// The resized weights do not make a valid grid.
    #[error("{path}: {cause}")]
    Grid {
        /// The file.
        path: String,
        /// Why the grid was rejected.
        cause: GridError,
    },
}

/// Parses heatmap bytes in the given format; `source` names the file in error messages.
pub fn parse(source: &str, format: Format, bytes: &[u8]) -> Result<RawHeatmap, HeatmapError> {
    match format {
        // Lossy so stray non-UTF-8 bytes surface as a located "not a number" error.
        Format::Csv => parse_csv(source, &String::from_utf8_lossy(bytes)),
        Format::Npy => parse_npy(source, bytes),
        Format::Png => parse_png(source, bytes),
    }
}

// ---------------------------------------------------------------------------------------------------------
// CSV

/// Parses CSV text: one grid row per line, `source` names the file in error messages.
pub fn parse_csv(source: &str, text: &str) -> Result<RawHeatmap, HeatmapError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let lines: Vec<&str> = text.lines().collect();
    let Some(last) = lines.iter().rposition(|l| !l.trim().is_empty()) else {
        return Err(empty(source, 0, 0));
    };
    let lines = &lines[..=last];
    // `last` is a non-blank line, so a first non-blank line exists.
    let first = lines.iter().position(|l| !l.trim().is_empty()).unwrap_or(0);
    let width = field_count(lines[first]);

    let mut values = Vec::with_capacity(lines.len().saturating_mul(width));
    for (i, line) in lines.iter().enumerate() {
        let got = field_count(line);
        if got != width {
            return Err(HeatmapError::Ragged {
                path: source.to_string(),
                line: i + 1,
                got,
                expected: width,
                first_line: first + 1,
            });
        }
        for (j, field) in line.split(',').enumerate() {
            let at = Position::Line {
                line: i + 1,
                column: j + 1,
            };
            values.push(parse_field(source, field, at)?);
        }
    }
    finish(source, width, lines.len(), values)
}

/// A blank line counts as zero fields, so it is reported as ragged rather than as an empty number.
fn field_count(line: &str) -> usize {
    if line.trim().is_empty() {
        0
    } else {
        line.split(',').count()
    }
}

fn parse_field(source: &str, field: &str, at: Position) -> Result<f64, HeatmapError> {
    let text = field.trim();
    let value = text.parse::<f64>().map_err(|_| HeatmapError::NotANumber {
        path: source.to_string(),
        at,
        text: shorten(text),
    })?;
    check_value(source, value, at)?;
    Ok(value)
}

/// Keeps messages readable when a "number" is a whole paragraph of garbage.
fn shorten(text: &str) -> String {
    const LIMIT: usize = 40;
    match text.char_indices().nth(LIMIT) {
        Some((cut, _)) => format!("{}...", &text[..cut]),
        None => text.to_string(),
    }
}

fn check_value(source: &str, value: f64, at: Position) -> Result<(), HeatmapError> {
    if !value.is_finite() {
        return Err(HeatmapError::NotFinite {
            path: source.to_string(),
            at,
            value,
        });
    }
    if value < 0.0 {
        return Err(HeatmapError::Negative {
            path: source.to_string(),
            at,
            value,
        });
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------------------
// NPY

/// Parses a `.npy` array of float32/float64, 2-D or 2-D plus length-1 axes, C or Fortran order.
pub fn parse_npy(source: &str, bytes: &[u8]) -> Result<RawHeatmap, HeatmapError> {
    precheck_npy_header(source, bytes)?;
    let mut data = bytes;
    let header = NpyHeader::from_reader(&mut data).map_err(|e| npy_error(source, e))?;
    let item_size = float_item_size(source, &header.dtype())?;
    let (rows, cols) = squeeze_shape(source, header.shape())?;
    let order = header.order();

    let count = rows
        .checked_mul(cols)
        .ok_or_else(|| bad_shape(source, header.shape()))?;
    // Checked up front so a lying header cannot make the reader chase data that is not there.
    let needed = count
        .checked_mul(item_size)
        .ok_or_else(|| bad_shape(source, header.shape()))?;
    if data.len() < needed {
        return Err(npy_error(
            source,
            format!(
                "data is truncated: the header promises {needed} bytes, the file has {}",
                data.len()
            ),
        ));
    }

    let file = NpyFile::with_header(header, data);
    let stored: Vec<f64> = if item_size == 4 {
        let v: Vec<f32> = file.into_vec().map_err(|e| npy_error(source, e))?;
        v.into_iter().map(f64::from).collect()
    } else {
        file.into_vec().map_err(|e| npy_error(source, e))?
    };
    let values = to_row_major(stored, rows, cols, order);

    for (i, &v) in values.iter().enumerate() {
        let at = Position::Index {
            row: i / cols.max(1),
            column: i % cols.max(1),
        };
        check_value(source, v, at)?;
    }
    finish(source, cols, rows, values)
}

/// Guards npyz against inputs that would make it allocate wildly or overflow while computing strides.
fn precheck_npy_header(source: &str, bytes: &[u8]) -> Result<(), HeatmapError> {
    const MAGIC: &[u8] = b"\x93NUMPY";
    if !bytes.starts_with(MAGIC) {
        return Err(npy_error(source, "missing the \\x93NUMPY magic"));
    }
    let (len, start) = match (bytes.get(6), bytes.get(8..12)) {
        (Some(1), Some(b)) => (usize::from(u16::from_le_bytes([b[0], b[1]])), 10usize),
        (Some(2 | 3), Some(b)) => (u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize, 12),
        (Some(v), Some(_)) => return Err(npy_error(source, format!("unknown format version {v}"))),
        _ => return Err(npy_error(source, "header is truncated")),
    };
    let text = start
        .checked_add(len)
        .and_then(|end| bytes.get(start..end))
        .ok_or_else(|| npy_error(source, "header is truncated"))?;

    // The header is parsed recursively; absurd nesting could exhaust the stack.
    let mut depth = 0usize;
    for &b in text {
        match b {
            b'(' | b'[' | b'{' => depth += 1,
            b')' | b']' | b'}' => depth = depth.saturating_sub(1),
            _ => {}
        }
        if depth > 16 {
            return Err(npy_error(source, "header is nested too deeply"));
        }
    }
    let shape = header_shape(text);
    let fits = shape
        .iter()
        .filter(|&&d| d != 0)
        .try_fold(1u64, |acc, &d| acc.checked_mul(d))
        .is_some();
    if fits {
        Ok(())
    } else {
        Err(bad_shape(source, &shape))
    }
}

/// Best-effort scan of the `'shape': (..)` entry; npyz does the real parse, this only feeds the overflow check.
fn header_shape(text: &[u8]) -> Vec<u64> {
    let text = String::from_utf8_lossy(text);
    let Some(key) = text.find("shape") else {
        return Vec::new();
    };
    let rest = &text[key..];
    let (Some(open), Some(close)) = (rest.find(['(', '[']), rest.find([')', ']'])) else {
        return Vec::new();
    };
    if close < open {
        return Vec::new();
    }
    rest[open + 1..close]
        .split(',')
        .filter_map(|d| d.trim().trim_end_matches(['L', 'l']).parse().ok())
        .collect()
}

fn float_item_size(source: &str, dtype: &DType) -> Result<usize, HeatmapError> {
    match dtype {
        DType::Plain(t) if t.type_char() == TypeChar::Float && matches!(t.size_field(), 4 | 8) => {
            Ok(t.size_field() as usize)
        }
        DType::Plain(t) => Err(unsupported_dtype(source, t.to_string())),
        other => Err(unsupported_dtype(source, other.descr())),
    }
}

/// Drops length-1 axes (first ones first) until two remain, so (1, H, W) and (H, W, 1) both read as H x W.
fn squeeze_shape(source: &str, shape: &[u64]) -> Result<(usize, usize), HeatmapError> {
    let mut dims = shape.to_vec();
    while dims.len() > 2 {
        let Some(unit) = dims.iter().position(|&d| d == 1) else {
            return Err(bad_shape(source, shape));
        };
        dims.remove(unit);
    }
    match dims[..] {
        [rows, cols] => match (usize::try_from(rows), usize::try_from(cols)) {
            (Ok(r), Ok(c)) => Ok((r, c)),
            _ => Err(bad_shape(source, shape)),
        },
        _ => Err(bad_shape(source, shape)),
    }
}

/// Squeezed length-1 axes do not change the storage order, so a 2-D transpose is enough for Fortran data.
fn to_row_major(stored: Vec<f64>, rows: usize, cols: usize, order: Order) -> Vec<f64> {
    match order {
        Order::C => stored,
        Order::Fortran => (0..rows * cols)
            .map(|i| stored[(i % cols) * rows + i / cols])
            .collect(),
    }
}

fn npy_error(source: &str, message: impl fmt::Display) -> HeatmapError {
    HeatmapError::Npy {
        path: source.to_string(),
        message: message.to_string(),
    }
}

fn unsupported_dtype(source: &str, dtype: String) -> HeatmapError {
    HeatmapError::UnsupportedDtype {
        path: source.to_string(),
        dtype,
    }
}

fn bad_shape(source: &str, shape: &[u64]) -> HeatmapError {
    HeatmapError::BadShape {
        path: source.to_string(),
        shape: shape.to_vec(),
    }
}

// ---------------------------------------------------------------------------------------------------------
// PNG

/// Parses a grayscale PNG (8/16-bit, alpha ignored); brighter pixels are likelier.
pub fn parse_png(source: &str, bytes: &[u8]) -> Result<RawHeatmap, HeatmapError> {
    let png_error = |cause| HeatmapError::Png {
        path: source.to_string(),
        cause,
    };
    let decoder =
        PngDecoder::with_limits(Cursor::new(bytes), Limits::default()).map_err(png_error)?;
    let colour = decoder.color_type();
    let palette = png_header_colour_type(bytes) == Some(PNG_PALETTE);
    if !is_gray(colour) && !palette {
        return Err(unsupported_colour(source, colour_name(colour)));
    }
    let (width, height) = decoder.dimensions();
    let image = DynamicImage::from_decoder(decoder).map_err(png_error)?;
    // A palette decodes to RGB; it is usable only if every entry it uses is a shade of grey.
    let values = luma_values(image)
        .ok_or_else(|| unsupported_colour(source, "palette (indexed colour)".to_string()))?;
    finish(source, width as usize, height as usize, values)
}

const PNG_PALETTE: u8 = 3;

/// The colour type byte of IHDR, which tells palette images apart from true RGB after decoding.
fn png_header_colour_type(bytes: &[u8]) -> Option<u8> {
    (bytes.get(12..16)? == b"IHDR").then_some(())?;
    bytes.get(25).copied()
}

fn is_gray(colour: ColorType) -> bool {
    matches!(
        colour,
        ColorType::L8 | ColorType::La8 | ColorType::L16 | ColorType::La16
    )
}

fn colour_name(colour: ColorType) -> String {
    match colour {
        ColorType::Rgb8 => "RGB (8-bit)".to_string(),
        ColorType::Rgba8 => "RGBA (8-bit)".to_string(),
        ColorType::Rgb16 => "RGB (16-bit)".to_string(),
        ColorType::Rgba16 => "RGBA (16-bit)".to_string(),
        other => format!("{other:?}"),
    }
}

fn luma_values(image: DynamicImage) -> Option<Vec<f64>> {
    match image {
        DynamicImage::ImageLuma8(b) => Some(b.into_raw().into_iter().map(f64::from).collect()),
        DynamicImage::ImageLumaA8(b) => Some(
            b.into_raw()
                .chunks_exact(2)
                .map(|p| f64::from(p[0]))
                .collect(),
        ),
        DynamicImage::ImageLuma16(b) => Some(b.into_raw().into_iter().map(f64::from).collect()),
        DynamicImage::ImageLumaA16(b) => Some(
            b.into_raw()
                .chunks_exact(2)
                .map(|p| f64::from(p[0]))
                .collect(),
        ),
        DynamicImage::ImageRgb8(b) => grey_channel(&b.into_raw(), 3),
        DynamicImage::ImageRgba8(b) => grey_channel(&b.into_raw(), 4),
        _ => None,
    }
}

fn grey_channel(samples: &[u8], stride: usize) -> Option<Vec<f64>> {
    samples
        .chunks_exact(stride)
        .map(|p| (p[0] == p[1] && p[1] == p[2]).then_some(f64::from(p[0])))
        .collect()
}

fn unsupported_colour(source: &str, colour: String) -> HeatmapError {
    HeatmapError::UnsupportedColour {
        path: source.to_string(),
        colour,
    }
}

// ---------------------------------------------------------------------------------------------------------
// Shared validation and grid conversion

fn empty(source: &str, width: usize, height: usize) -> HeatmapError {
    HeatmapError::Empty {
        path: source.to_string(),
        width,
        height,
    }
}

fn finish(
    source: &str,
    width: usize,
    height: usize,
    values: Vec<f64>,
) -> Result<RawHeatmap, HeatmapError> {
    let raw = RawHeatmap {
        width,
        height,
        values,
    };
    raw.validate(source)?;
    Ok(raw)
}

fn grid_error(source: &str, error: GridError) -> HeatmapError {
    match error {
        GridError::AllZero => HeatmapError::AllZero {
            path: source.to_string(),
        },
        cause => HeatmapError::Grid {
            path: source.to_string(),
            cause,
        },
    }
}

impl RawHeatmap {
    /// Resizes, rescales to [0, 10] and optionally rounds, as the thesis pipeline did; `source` names the file.
    pub fn to_grid(&self, source: &str, spec: &GridSpec) -> Result<Grid, HeatmapError> {
        self.validate(source)?;
        let (width, height) = spec.size.unwrap_or((self.width, self.height));
        // Checked before resizing so an absurd target size fails instead of allocating.
        if width == 0 || height == 0 {
            return Err(grid_error(source, GridError::Empty { width, height }));
        }
        if width > MAX_SIDE || height > MAX_SIDE {
            return Err(grid_error(source, GridError::TooLarge { width, height }));
        }
        let mut values = if (width, height) == (self.width, self.height) {
            self.values.clone()
        } else {
            let method = choose_method(spec.resample, (self.width, self.height), (width, height));
            resize(self, width, height, method)
        };
        rescale_to_ten(&mut values);
        if spec.round {
            values.iter_mut().for_each(|v| *v = v.round_ties_even());
        }
        let weights: Vec<f32> = values.iter().map(|&v| v as f32).collect();
        Grid::from_rows_north_first(width, height, &weights).map_err(|e| grid_error(source, e))
    }

    /// Checks what every format shares; the fields are public, so hand-built maps pass through here too.
    fn validate(&self, source: &str) -> Result<(), HeatmapError> {
        if self.width == 0 || self.height == 0 {
            return Err(empty(source, self.width, self.height));
        }
        let expected = self.width.saturating_mul(self.height);
        if self.values.len() != expected {
            let got = self.values.len();
            return Err(grid_error(source, GridError::WrongLength { expected, got }));
        }
        for (i, &v) in self.values.iter().enumerate() {
            let at = Position::Index {
                row: i / self.width,
                column: i % self.width,
            };
            check_value(source, v, at)?;
        }
        if self.values.iter().all(|&v| v == 0.0) {
            return Err(HeatmapError::AllZero {
                path: source.to_string(),
            });
        }
        Ok(())
    }
}

/// The concrete method once `Auto` is decided.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Method {
    Bilinear,
    Area,
}

/// Bilinear skips source cells when shrinking a lot, so area averaging takes over from 2x down.
fn choose_method(resample: Resample, src: (usize, usize), dst: (usize, usize)) -> Method {
    match resample {
        Resample::Bilinear => Method::Bilinear,
        Resample::Area => Method::Area,
        Resample::Auto if src.0 >= 2 * dst.0 || src.1 >= 2 * dst.1 => Method::Area,
        Resample::Auto => Method::Bilinear,
    }
}

/// The source cells (and their weights) that make up one destination cell along one axis.
type Taps = Vec<(usize, f64)>;

fn axis_taps(src: usize, dst: usize, method: Method) -> Vec<Taps> {
    match method {
        Method::Bilinear => bilinear_taps(src, dst),
        Method::Area => area_taps(src, dst),
    }
}

/// Half-pixel centres, clamped at the edges, exactly as OpenCV's `INTER_LINEAR`.
fn bilinear_taps(src: usize, dst: usize) -> Vec<Taps> {
    let scale = src as f64 / dst as f64;
    let last = src - 1;
    (0..dst)
        .map(|d| {
            let pos = ((d as f64 + 0.5) * scale - 0.5).clamp(0.0, last as f64);
            let i0 = (pos.floor() as usize).min(last);
            let t = pos - i0 as f64;
            vec![(i0, 1.0 - t), ((i0 + 1).min(last), t)]
        })
        .collect()
}

/// Each destination cell averages the source interval it covers, weighting partly covered cells by overlap.
fn area_taps(src: usize, dst: usize) -> Vec<Taps> {
    let edge = |d: usize| (d as f64 * src as f64) / dst as f64;
    (0..dst)
        .map(|d| {
            let (start, end) = (edge(d), edge(d + 1));
            let span = end - start;
            let first = start.floor() as usize;
            let stop = (end.ceil() as usize).min(src);
            (first..stop)
                .filter_map(|i| {
                    let overlap = end.min(i as f64 + 1.0) - start.max(i as f64);
                    (overlap > 0.0).then_some((i, overlap / span))
                })
                .collect()
        })
        .collect()
}

/// Separable resize: columns first, then rows, on values in file order.
fn resize(raw: &RawHeatmap, width: usize, height: usize, method: Method) -> Vec<f64> {
    let x_taps = axis_taps(raw.width, width, method);
    let y_taps = axis_taps(raw.height, height, method);

    let mut across = Vec::with_capacity(raw.height * width);
    for row in raw.values.chunks_exact(raw.width) {
        across.extend(
            x_taps
                .iter()
                .map(|taps| taps.iter().map(|&(i, w)| row[i] * w).sum::<f64>()),
        );
    }
    let mut out = Vec::with_capacity(height * width);
    for taps in &y_taps {
        out.extend((0..width).map(|x| {
            taps.iter()
                .map(|&(j, w)| across[j * width + x] * w)
                .sum::<f64>()
        }));
    }
    out
}

/// Min-max rescale to [0, 10] in the thesis's order of operations; a flat map is uniformly 10.
fn rescale_to_ten(values: &mut [f64]) {
    let min = values.iter().copied().fold(f64::INFINITY, f64::min);
    let max = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if max > min {
        values
            .iter_mut()
            .for_each(|v| *v = (*v - min) / (max - min) * 10.0);
    } else {
        values.iter_mut().for_each(|v| *v = 10.0);
    }
}

// ---------------------------------------------------------------------------------------------------------
// CSV text out

/// A grid as CSV text, north row first; integers without a decimal point, others to 6 significant digits.
pub fn to_csv(grid: &Grid) -> String {
    let mut text = String::with_capacity(grid.len() * 3);
    for row in grid.rows_north_first() {
        for (i, &w) in row.iter().enumerate() {
            if i > 0 {
                text.push(',');
            }
            text.push_str(&format_weight(w));
        }
        text.push('\n');
    }
    text
}

fn format_weight(w: f32) -> String {
    let v = f64::from(w);
    if v == 0.0 {
        // Also turns -0 into 0.
        return "0".to_string();
    }
    if v.fract() == 0.0 {
        return format!("{v}");
    }
    let magnitude = v.abs().log10().floor() as i32;
    let decimals = (5 - magnitude).max(0) as usize;
    let text = format!("{v:.decimals$}");
    if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        text
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::{ImageBuffer, ImageFormat, Luma, LumaA, Rgb};
    use npyz::WriterBuilder;
    use proptest::prelude::*;

    fn err_text<T: fmt::Debug>(r: Result<T, HeatmapError>) -> String {
        match r {
            Ok(v) => panic!("expected an error, got {v:?}"),
            Err(e) => e.to_string(),
        }
    }

    fn assert_close(got: &[f64], want: &[f64]) {
        assert_eq!(got.len(), want.len(), "{got:?} vs {want:?}");
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-9, "{got:?} vs {want:?}");
        }
    }

    fn raw(width: usize, height: usize, values: &[f64]) -> RawHeatmap {
        RawHeatmap {
            width,
            height,
            values: values.to_vec(),
        }
    }

    /// Weights back in file order, for comparing against what was parsed.
    fn file_order(grid: &Grid) -> Vec<f64> {
        grid.rows_north_first()
            .flatten()
            .map(|&w| f64::from(w))
            .collect()
    }

    fn npy<T: npyz::Serialize + Copy>(
        descr: &str,
        shape: &[u64],
        order: Order,
        data: &[T],
    ) -> Vec<u8> {
        let mut buf = Vec::new();
        let dtype = DType::Plain(descr.parse().expect("valid descr"));
        let mut writer = npyz::WriteOptions::<T>::new()
            .dtype(dtype)
            .shape(shape)
            .order(order)
            .writer(&mut buf)
            .begin_nd()
            .expect("npy header");
        writer.extend(data.iter().copied()).expect("npy data");
        writer.finish().expect("npy finish");
        buf
    }

    fn relabel(mut bytes: Vec<u8>, written: &str, claimed: &str) -> Vec<u8> {
        let at = bytes
            .windows(written.len())
            .position(|w| w == written.as_bytes())
            .expect("descr in header");
        bytes[at..at + written.len()].copy_from_slice(claimed.as_bytes());
        bytes
    }

    fn png(image: DynamicImage) -> Vec<u8> {
        let mut buf = Vec::new();
        image
            .write_to(&mut Cursor::new(&mut buf), ImageFormat::Png)
            .expect("encode png");
        buf
    }

    /// A palette PNG by hand (the image crate cannot write one): 1 row, one index byte per pixel.
    fn palette_png(palette: &[[u8; 3]], indices: &[u8]) -> Vec<u8> {
        fn chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
            out.extend((data.len() as u32).to_be_bytes());
            let mut crc = crc32fast::Hasher::new();
            crc.update(kind);
            crc.update(data);
            out.extend(kind);
            out.extend(data);
            out.extend(crc.finalize().to_be_bytes());
        }
        let mut scanline = vec![0u8]; // filter type: none
        scanline.extend(indices);
        let (mut a, mut b) = (1u32, 0u32);
        for &byte in &scanline {
            a = (a + u32::from(byte)) % 65521;
            b = (b + a) % 65521;
        }
        let len = scanline.len() as u16;
        let mut zlib = vec![0x78, 0x01, 0x01];
        zlib.extend(len.to_le_bytes());
        zlib.extend((!len).to_le_bytes());
        zlib.extend(&scanline);
        zlib.extend(((b << 16) | a).to_be_bytes());

        let mut ihdr = (indices.len() as u32).to_be_bytes().to_vec();
        ihdr.extend(1u32.to_be_bytes());
        ihdr.extend([8, PNG_PALETTE, 0, 0, 0]);
        let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
        chunk(&mut out, b"IHDR", &ihdr);
        chunk(&mut out, b"PLTE", &palette.concat());
        chunk(&mut out, b"IDAT", &zlib);
        chunk(&mut out, b"IEND", &[]);
        out
    }

    // --- errors -------------------------------------------------------------------------------------------

    #[test]
    fn csv_ragged_row_names_line_and_counts() {
        let msg = err_text(parse_csv("heatmaps/x.csv", "1,2,3\n4,5,6\n7,8\n"));
        assert_eq!(
            msg,
            "heatmaps/x.csv: line 3 has 2 columns, expected 3 from line 1"
        );
    }

    #[test]
    fn csv_blank_interior_line_is_ragged() {
        let msg = err_text(parse_csv("x.csv", "1,2\n\n3,4\n"));
        assert_eq!(msg, "x.csv: line 2 has 0 columns, expected 2 from line 1");
    }

    #[test]
    fn csv_non_numeric_names_line_column_and_text() {
        let text = "1,1,1,1,1,1,1\n1,1,1,1,1,1,1\n1,1,1,1,1,1,1\n1,1,1,1,1,1, abc \n";
        let msg = err_text(parse_csv("heatmaps/x.csv", text));
        assert_eq!(
            msg,
            r#"heatmaps/x.csv: line 4, column 7: "abc" is not a number"#
        );
    }

    #[test]
    fn csv_nan_names_line_and_column() {
        let msg = err_text(parse_csv("x.csv", "1,2\n3,NaN\n"));
        assert_eq!(
            msg,
            "x.csv: line 2, column 2: value is NaN: values must be finite"
        );
    }

    #[test]
    fn csv_infinite_names_line_and_column() {
        let msg = err_text(parse_csv("x.csv", "1,inf\n3,4\n"));
        assert_eq!(
            msg,
            "x.csv: line 1, column 2: value is inf: values must be finite"
        );
    }

    #[test]
    fn csv_negative_names_line_column_and_value() {
        let msg = err_text(parse_csv("x.csv", "1,2\n-0.5,4\n"));
        assert_eq!(
            msg,
            "x.csv: line 2, column 1: value -0.5 is negative: values must be >= 0"
        );
    }

    #[test]
    fn csv_empty_file_is_rejected() {
        for text in ["", "\n\n", "\u{feff}  \r\n"] {
            let msg = err_text(parse_csv("x.csv", text));
            assert_eq!(msg, "x.csv: heatmap is empty (0 rows x 0 columns)");
        }
    }

    #[test]
    fn all_zero_map_is_rejected() {
        let msg = err_text(parse_csv("x.csv", "0,0\n0,0.0\n"));
        assert_eq!(msg, "x.csv: every value is zero: nothing to search for");
        let bytes = npy("<f8", &[1, 2], Order::C, &[0.0f64, 0.0]);
        assert!(err_text(parse_npy("z.npy", &bytes)).starts_with("z.npy: every value is zero"));
    }

    #[test]
    fn npy_unsupported_dtype_names_descriptor() {
        let ints = npy("<i8", &[2, 2], Order::C, &[1i64, 2, 3, 4]);
        let msg = err_text(parse_npy("m.npy", &ints));
        assert_eq!(
            msg,
            "m.npy: unsupported dtype (descr) <i8: only float32 and float64 are supported"
        );
        let bools = npy("|b1", &[1, 2], Order::C, &[true, false]);
        assert!(err_text(parse_npy("m.npy", &bools)).contains("dtype (descr) |b1"));
        // npyz cannot write these, so relabel a same-sized dtype in the header.
        let halves = relabel(npy("<u2", &[1, 1], Order::C, &[0u16]), "<u2", "<f2");
        assert!(err_text(parse_npy("m.npy", &halves)).contains("dtype (descr) <f2"));
        let complex = relabel(npy("<f8", &[1, 1], Order::C, &[0f64]), "<f8", "<c8");
        assert!(err_text(parse_npy("m.npy", &complex)).contains("dtype (descr) <c8"));
    }

    #[test]
    fn npy_bad_shape_names_shape() {
        let flat = npy("<f8", &[3], Order::C, &[1.0f64, 2.0, 3.0]);
        let msg = err_text(parse_npy("m.npy", &flat));
        assert!(
            msg.starts_with("m.npy: unsupported shape [3]: expected a 2-D array"),
            "{msg}"
        );
        let cube = npy("<f8", &[2, 2, 2], Order::C, &[1.0f64; 8]);
        assert!(err_text(parse_npy("m.npy", &cube)).contains("shape [2, 2, 2]"));
    }

    #[test]
    fn npy_bad_values_name_the_index() {
        let nan = npy(
            "<f4",
            &[2, 3],
            Order::C,
            &[1.0f32, 2.0, 3.0, 4.0, f32::NAN, 6.0],
        );
        let msg = err_text(parse_npy("m.npy", &nan));
        assert_eq!(
            msg,
            "m.npy: index (1, 1): value is NaN: values must be finite"
        );
        let neg = npy("<f8", &[2, 2], Order::Fortran, &[1.0f64, -2.0, 3.0, 4.0]);
        // Fortran storage: the second stored value is row 1, column 0.
        let msg = err_text(parse_npy("m.npy", &neg));
        assert_eq!(
            msg,
            "m.npy: index (1, 0): value -2 is negative: values must be >= 0"
        );
    }

    #[test]
    fn npy_truncated_or_garbage_is_an_error() {
        let full = npy("<f8", &[2, 2], Order::C, &[1.0f64, 2.0, 3.0, 4.0]);
        let msg = err_text(parse_npy("m.npy", &full[..full.len() - 3]));
        assert!(
            msg.starts_with("m.npy: not a valid .npy file: data is truncated"),
            "{msg}"
        );
        assert!(err_text(parse_npy("m.npy", b"hello")).contains("\\x93NUMPY magic"));
        // Header length far beyond the file.
        let msg = err_text(parse_npy("m.npy", b"\x93NUMPY\x02\x00\xff\xff\xff\xff{}"));
        assert!(msg.contains("header is truncated"), "{msg}");
    }

    #[test]
    fn npy_overflowing_shape_is_rejected() {
        let header =
            "{'descr': '<f8', 'fortran_order': False, 'shape': (0, 4294967296, 4294967296), }\n";
        let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
        bytes.extend((header.len() as u16).to_le_bytes());
        bytes.extend(header.as_bytes());
        let msg = err_text(parse_npy("m.npy", &bytes));
        assert!(msg.contains("shape [0, 4294967296, 4294967296]"), "{msg}");
    }

    #[test]
    fn png_colour_type_is_rejected() {
        let rgb = ImageBuffer::from_pixel(2, 2, Rgb([10u8, 20, 30]));
        let msg = err_text(parse_png("maps/c.png", &png(DynamicImage::ImageRgb8(rgb))));
        assert_eq!(
            msg,
            "maps/c.png: unsupported colour type RGB (8-bit): convert the image to grayscale"
        );
        let rgba = DynamicImage::new_rgba16(2, 2);
        assert!(err_text(parse_png("c.png", &png(rgba))).contains("RGBA (16-bit)"));
    }

    #[test]
    fn png_palette_with_colour_is_rejected() {
        let bytes = palette_png(&[[0, 0, 0], [255, 0, 0]], &[0, 1, 1]);
        let msg = err_text(parse_png("p.png", &bytes));
        assert_eq!(
            msg,
            "p.png: unsupported colour type palette (indexed colour): convert the image to grayscale"
        );
    }

    #[test]
    fn png_palette_of_greys_loads() {
        let bytes = palette_png(&[[0, 0, 0], [200, 200, 200]], &[0, 1, 1]);
        let map = parse_png("p.png", &bytes).expect("grey palette");
        assert_eq!(map, raw(3, 1, &[0.0, 200.0, 200.0]));
    }

    #[test]
    fn corrupt_png_names_file() {
        let mut bytes = png(DynamicImage::ImageLuma8(ImageBuffer::from_pixel(
            4,
            4,
            Luma([9u8]),
        )));
        bytes.truncate(bytes.len() / 2);
        let msg = err_text(parse_png("maps/broken.png", &bytes));
        assert!(
            msg.starts_with("maps/broken.png: cannot decode PNG: "),
            "{msg}"
        );
        let msg = err_text(parse_png("maps/junk.png", b"not a png at all"));
        assert!(
            msg.starts_with("maps/junk.png: cannot decode PNG: "),
            "{msg}"
        );
    }

    #[test]
    fn resize_to_zero_or_huge_is_a_grid_error() {
        let map = raw(2, 1, &[1.0, 2.0]);
        let spec = |size| GridSpec {
            size: Some(size),
            ..GridSpec::default()
        };
        assert_eq!(
            err_text(map.to_grid("g.csv", &spec((0, 3)))),
            "g.csv: grid is empty (0x3)"
        );
        assert!(
            err_text(map.to_grid("g.csv", &spec((5000, 2))))
                .starts_with("g.csv: grid 5000x2 is too large")
        );
        let short = raw(2, 2, &[1.0]);
        assert!(
            err_text(short.to_grid("g.csv", &GridSpec::default()))
                .starts_with("g.csv: expected 4 weights")
        );
    }

    // --- parsing ------------------------------------------------------------------------------------------

    #[test]
    fn csv_tolerates_bom_whitespace_crlf_and_trailing_blank_lines() {
        let map =
            parse_csv("x.csv", "\u{feff} 1 ,\t2.5\r\n3e0, 0 \r\n\r\n  \n").expect("valid csv");
        assert_eq!(map, raw(2, 2, &[1.0, 2.5, 3.0, 0.0]));
    }

    #[test]
    fn csv_text_round_trips_through_the_parser() {
        let rows = [0.0f32, 1.0, 10.0, 2.5, 0.125, 3.333_333_5];
        let grid = Grid::from_rows_north_first(3, 2, &rows).expect("grid");
        let text = to_csv(&grid);
        assert_eq!(text, "0,1,10\n2.5,0.125,3.33333\n");
        let back = parse_csv("map.csv", &text).expect("parse");
        assert_close(&back.values, &[0.0, 1.0, 10.0, 2.5, 0.125, 3.33333]);
    }

    #[test]
    fn to_csv_keeps_six_significant_digits_of_tiny_values() {
        assert_eq!(format_weight(1.0e-7), "0.0000001");
        assert_eq!(format_weight(1_234.567_9), "1234.57");
        assert_eq!(format_weight(-0.0), "0");
        assert_eq!(format_weight(42.0), "42");
    }

    #[test]
    fn npy_f32_little_endian_loads() {
        let bytes = npy("<f4", &[2, 3], Order::C, &[1.0f32, 2.0, 3.0, 4.0, 5.0, 6.5]);
        assert_eq!(
            parse_npy("m.npy", &bytes).expect("f32"),
            raw(3, 2, &[1.0, 2.0, 3.0, 4.0, 5.0, 6.5])
        );
    }

    #[test]
    fn npy_f64_big_endian_loads() {
        let bytes = npy(">f8", &[2, 2], Order::C, &[0.1f64, 0.2, 0.3, 0.4]);
        assert_eq!(
            parse_npy("m.npy", &bytes).expect("f64"),
            raw(2, 2, &[0.1, 0.2, 0.3, 0.4])
        );
    }

    #[test]
    fn npy_fortran_order_is_transposed_to_rows() {
        // Column-major storage of [[1, 2, 3], [4, 5, 6]].
        let bytes = npy(
            "<f8",
            &[2, 3],
            Order::Fortran,
            &[1.0f64, 4.0, 2.0, 5.0, 3.0, 6.0],
        );
        assert_eq!(
            parse_npy("m.npy", &bytes).expect("fortran"),
            raw(3, 2, &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
        );
    }

    #[test]
    fn npy_length_one_axes_are_squeezed() {
        let data = [1.0f32, 2.0, 3.0, 4.0, 5.0, 6.0];
        let expected = raw(3, 2, &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        for shape in [[1u64, 2, 3], [2, 3, 1], [2, 1, 3]] {
            let bytes = npy("<f4", &shape, Order::C, &data);
            assert_eq!(
                parse_npy("m.npy", &bytes).expect("squeeze"),
                expected,
                "{shape:?}"
            );
        }
        let bytes = npy("<f4", &[1, 1, 6], Order::C, &data);
        assert_eq!(parse_npy("m.npy", &bytes).expect("row").width, 6);
    }

    #[test]
    fn npy_tiny_probabilities_load() {
        let n = 227 * 316;
        let p = 1.0 / n as f64;
        let mut data = vec![p; n];
        data[7] = 3.0 * p;
        let bytes = npy("<f8", &[227, 316], Order::C, &data);
        let map = parse_npy("probs.npy", &bytes).expect("probabilities");
        let grid = map
            .to_grid(
                "probs.npy",
                &GridSpec {
                    size: Some((30, 30)),
                    round: true,
                    ..GridSpec::default()
                },
            )
            .expect("grid");
        assert_eq!(grid.len(), 900);
        assert!(grid.total_weight() > 0.0);
    }

    #[test]
    fn csv_of_tiny_probabilities_resizes_to_30x30_with_max_10() {
        // The shape and notation of the thesis's raw early map: 227 rows x 316 columns of `%e` floats.
        let (rows, cols) = (227usize, 316usize);
        let text: String = (0..rows)
            .map(|y| {
                let row: Vec<String> = (0..cols)
                    .map(|x| format!("{:e}", ((x * y) % 17) as f64 * 1e-7))
                    .collect();
                row.join(",") + "\n"
            })
            .collect();
        let map = parse_csv("early-raw.csv", &text).expect("raw probabilities");
        assert_eq!((map.width, map.height), (cols, rows));
        let spec = GridSpec {
            size: Some((30, 30)),
            round: true,
            ..GridSpec::default()
        };
        let grid = map.to_grid("early-raw.csv", &spec).expect("grid");
        assert_eq!((grid.width(), grid.height()), (30, 30));
        let max = grid.weights().iter().copied().fold(0.0f32, f32::max);
        assert_eq!(max, 10.0);
    }

    #[test]
    fn png_8_bit_loads_as_luma() {
        let img = ImageBuffer::from_fn(3, 2, |x, y| Luma([(x + 3 * y) as u8 * 40]));
        let map = parse_png("m.png", &png(DynamicImage::ImageLuma8(img))).expect("8-bit");
        assert_eq!(map, raw(3, 2, &[0.0, 40.0, 80.0, 120.0, 160.0, 200.0]));
    }

    #[test]
    fn png_16_bit_keeps_full_depth() {
        let img = ImageBuffer::from_fn(2, 2, |x, y| Luma([(x + 2 * y) as u16 * 1000 + 1]));
        let map = parse_png("m.png", &png(DynamicImage::ImageLuma16(img))).expect("16-bit");
        assert_eq!(map, raw(2, 2, &[1.0, 1001.0, 2001.0, 3001.0]));
    }

    #[test]
    fn png_gray_alpha_ignores_alpha() {
        let img = ImageBuffer::from_fn(2, 1, |x, _| LumaA([(x as u8 + 1) * 50, 0]));
        let map = parse_png("m.png", &png(DynamicImage::ImageLumaA8(img))).expect("gray+alpha");
        assert_eq!(map, raw(2, 1, &[50.0, 100.0]));
    }

    #[test]
    fn format_from_extension_is_case_insensitive() {
        assert_eq!(Format::from_extension("CSV"), Some(Format::Csv));
        assert_eq!(Format::from_extension("Npy"), Some(Format::Npy));
        assert_eq!(Format::from_extension("png"), Some(Format::Png));
        assert_eq!(Format::from_extension("tif"), None);
        assert_eq!(Format::from_extension(""), None);
    }

    #[test]
    fn parse_dispatches_on_format() {
        let bytes = npy("<f8", &[1, 2], Order::C, &[1.0f64, 2.0]);
        assert_eq!(
            parse("MAP.NPY", Format::Npy, &bytes).expect("npy"),
            raw(2, 1, &[1.0, 2.0])
        );
        assert_eq!(
            parse("m.csv", Format::Csv, b"1,2\n").expect("csv"),
            raw(2, 1, &[1.0, 2.0])
        );
        // Not UTF-8: still a located error, not a decoding failure.
        let msg = err_text(parse("m.csv", Format::Csv, b"1,\xff\n"));
        assert!(msg.starts_with("m.csv: line 1, column 2: "), "{msg}");
    }

    // --- each cause printed once --------------------------------------------------------------------------

    /// The error as a binary's `{:#}` prints it: every message of the source chain, joined by ": ".
    fn printed_chain(e: HeatmapError) -> String {
        format!("{:#}", anyhow::Error::from(e))
    }

    #[test]
    fn png_decode_error_prints_its_cause_once() {
        let chain =
            printed_chain(parse_png("maps/junk.png", b"not a png at all").expect_err("not a png"));
        assert_eq!(
            chain,
            "maps/junk.png: cannot decode PNG: Format error decoding Png: Invalid PNG signature."
        );
    }

    #[test]
    fn grid_error_prints_its_cause_once() {
        let map = raw(2, 1, &[1.0, 2.0]);
        let spec = GridSpec {
            size: Some((0, 3)),
            ..GridSpec::default()
        };
        let chain = printed_chain(map.to_grid("g.csv", &spec).expect_err("empty size"));
        assert_eq!(chain, "g.csv: grid is empty (0x3)");
    }

    // --- grid conversion ----------------------------------------------------------------------------------

    #[test]
    fn bilinear_resize_matches_hand_computed_values() {
        // 2x2 -> 4x4: sample points at -0.25 (clamped), 0.25, 0.75 and 1.25 (clamped) along each axis.
        let up = resize(&raw(2, 2, &[0.0, 10.0, 20.0, 30.0]), 4, 4, Method::Bilinear);
        #[rustfmt::skip]
        let want = [
            0.0, 2.5, 7.5, 10.0,
            5.0, 7.5, 12.5, 15.0,
            15.0, 17.5, 22.5, 25.0,
            20.0, 22.5, 27.5, 30.0,
        ];
        assert_close(&up, &want);
        // 3 -> 2: sample points at 0.25 and 1.75.
        let down = resize(&raw(3, 1, &[0.0, 10.0, 20.0]), 2, 1, Method::Bilinear);
        assert_close(&down, &[2.5, 17.5]);
    }

    #[test]
    fn area_resize_averages_4x4_to_2x2() {
        let values: Vec<f64> = (1..=16).map(f64::from).collect();
        let out = resize(&raw(4, 4, &values), 2, 2, Method::Area);
        assert_close(&out, &[3.5, 5.5, 11.5, 13.5]);
        // 3 -> 2 splits the middle cell: (0 + 0.5 * 3) / 1.5 and (0.5 * 3 + 6) / 1.5.
        let fractional = resize(&raw(3, 1, &[0.0, 3.0, 6.0]), 2, 1, Method::Area);
        assert_close(&fractional, &[1.0, 5.0]);
    }

    #[test]
    fn auto_picks_area_from_a_2x_shrink() {
        assert_eq!(
            choose_method(Resample::Auto, (60, 30), (30, 30)),
            Method::Area
        );
        assert_eq!(
            choose_method(Resample::Auto, (30, 59), (30, 30)),
            Method::Bilinear
        );
        assert_eq!(
            choose_method(Resample::Auto, (10, 10), (30, 30)),
            Method::Bilinear
        );
        assert_eq!(
            choose_method(Resample::Bilinear, (90, 90), (30, 30)),
            Method::Bilinear
        );
        assert_eq!(
            choose_method(Resample::Area, (10, 10), (30, 30)),
            Method::Area
        );
    }

    #[test]
    fn rescales_to_zero_ten_and_flips_to_south_first() {
        let grid = raw(2, 2, &[2.0, 4.0, 6.0, 10.0])
            .to_grid("m.csv", &GridSpec::default())
            .expect("grid");
        assert_close(&file_order(&grid), &[0.0, 2.5, 5.0, 10.0]);
        // South-west corner is the first value of the last file row.
        assert_eq!(grid.weights()[0], 5.0);
        let flat = raw(3, 1, &[0.2, 0.2, 0.2])
            .to_grid("m.csv", &GridSpec::default())
            .expect("flat");
        assert_close(&file_order(&flat), &[10.0, 10.0, 10.0]);
    }

    #[test]
    fn rounding_is_half_to_even() {
        let spec = GridSpec {
            round: true,
            ..GridSpec::default()
        };
        // Rescaled: 0, 1.25, 2.5, 7.5, 10 (a range of 16 keeps the halves exact).
        let grid = raw(5, 1, &[0.0, 2.0, 4.0, 12.0, 16.0])
            .to_grid("m.csv", &spec)
            .expect("grid");
        assert_close(&file_order(&grid), &[0.0, 1.0, 2.0, 8.0, 10.0]);
        let halves: Vec<f64> = [0.5f64, 1.5, 2.5, 3.5]
            .iter()
            .map(|v| v.round_ties_even())
            .collect();
        assert_close(&halves, &[0.0, 2.0, 2.0, 4.0]);
    }

    proptest! {
        #[test]
        fn csv_parser_never_panics(text in "[0-9eE.,+\\- \\n\\tnaifNAIF\u{feff}x]{0,64}") {
            let _ = parse_csv("fuzz.csv", &text);
        }

        #[test]
        fn npy_and_png_parsers_never_panic(tail in proptest::collection::vec(any::<u8>(), 0..96)) {
            let mut npy_bytes = b"\x93NUMPY\x01\x00".to_vec();
            npy_bytes.extend(&tail);
            let _ = parse_npy("fuzz.npy", &npy_bytes);
            let mut png_bytes = b"\x89PNG\r\n\x1a\n".to_vec();
            png_bytes.extend(&tail);
            let _ = parse_png("fuzz.png", &png_bytes);
        }

        #[test]
        fn to_grid_weights_stay_in_zero_ten(
            (w, h, values) in (1usize..8, 1usize..8).prop_flat_map(|(w, h)| {
                (Just(w), Just(h), proptest::collection::vec(0.0f64..1e-3, w * h))
            }),
            size in (1usize..12, 1usize..12),
            resample in prop_oneof![Just(Resample::Bilinear), Just(Resample::Area), Just(Resample::Auto)],
        ) {
            let map = raw(w, h, &values);
            let spec = GridSpec { size: Some(size), resample, round: false };
            match map.to_grid("fuzz.csv", &spec) {
                Ok(grid) => {
                    prop_assert!(grid.weights().iter().all(|&v| (0.0..=10.0).contains(&v)));
                }
                Err(e) => prop_assert!(matches!(e, HeatmapError::AllZero { .. }), "{e}"),
            }
        }
    }
}
