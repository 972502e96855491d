//! PNG figures for training runs, evaluations and maps, drawn with plotters and an embedded font.

mod axis;
mod curves;
mod map;
mod style;
mod training;

use std::error::Error;
use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use coordinator_free::grid::{Cell, Grid};
use plotters::coord::Shift;
use plotters::prelude::*;

pub use style::Line;
use style::{FONT, font_ready};

pub(super) type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
pub(super) type DrawResult = Result<(), Box<dyn Error>>;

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
    /// How the median is drawn.
    pub line: Line,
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
        curves::draw_curves(&left, curves, target)?;
        let map = map::MapSpec {
            grid: view.grid,
            paths: &view.paths,
            pois: &view.pois,
            title: &view.title,
        };
        map::draw_map(&right, &map, true)
    })
}

/// What the training figure shows: per-episode found share and reward, with captions that say what
/// they measure.
#[derive(Clone, Debug)]
pub struct TrainingCurves<'a> {
    /// Figure title (map, rules, swarm, episodes).
    pub title: String,
    /// What the found share is (at which point of the episode, under which policy).
    pub found_caption: String,
    /// What the reward is.
    pub reward_caption: String,
    /// Found share (0..=1) per episode.
    pub found: &'a [f64],
    /// Total reward per episode.
    pub reward: &'a [f64],
    /// Episodes per pass over the training maps (1 for one map): buckets span whole passes, so they
    /// average over every map instead of rising and falling with the map order.
    pub cycle: usize,
}

/// Training figure: found % and total reward per episode, each smoothed so a long run stays readable.
pub fn training_figure(path: &Path, curves: &TrainingCurves<'_>) -> Result<(), PlotError> {
    render(path, (1250, 720), |root| {
        let body = titled(root, &curves.title, 21)?;
        let (_, h) = body.dim_in_pixel();
        let (top, bottom) = body.split_vertically(h / 2);
        let found_pct: Vec<f64> = curves.found.iter().map(|f| f * 100.0).collect();
        let found_panel = training::SeriesPanel {
            caption: &curves.found_caption,
            y_desc: "found %",
            x_desc: "",
            values: &found_pct,
            y_range: Some((0.0, 100.0)),
            colour: RGBColor(31, 119, 180),
            cycle: curves.cycle,
        };
        training::draw_series_panel(&top, &found_panel)?;
        let reward_panel = training::SeriesPanel {
            caption: &curves.reward_caption,
            y_desc: "reward",
            x_desc: "episode",
            values: curves.reward,
            y_range: None,
            colour: RGBColor(214, 39, 40),
            cycle: curves.cycle,
        };
        training::draw_series_panel(&bottom, &reward_panel)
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
        let map = map::MapSpec {
            grid,
            paths: &[],
            pois,
            title,
        };
        map::draw_map(root, &map, true)
    })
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
pub(super) fn titled<'b>(
    area: &Area<'b>,
    title: &str,
    size: u32,
) -> Result<Area<'b>, Box<dyn Error>> {
    if title.is_empty() {
        return Ok(area.clone());
    }
    Ok(area.margin(size / 2, 0, 0, 0).titled(title, (FONT, size))?)
}

/// The height `titled` takes, so layouts can be planned before drawing.
pub(super) fn title_height(area: &Area<'_>, title: &str, size: u32) -> Result<u32, Box<dyn Error>> {
    if title.is_empty() {
        return Ok(0);
    }
    let (_, text_h) = area.estimate_text_size(title, &TextStyle::from((FONT, size).into_font()))?;
    Ok(size / 2 + text_h + 2 * (text_h / 2).min(5))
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
            line: Line::Solid,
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
            line: Line::Dashed,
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
        training_figure(&out, &training_curves(&found, &reward)).expect("drawn");
        assert_png(&out);
    }

    #[test]
    fn training_figure_survives_degenerate_input() {
        let dir = tempfile::tempdir().expect("temp dir");
        let long: Vec<f64> = (0..3001)
            .map(|i| {
                if i % 13 == 0 {
                    f64::NAN
                } else {
                    (i % 17) as f64
                }
            })
            .collect();
        let cases: [(&[f64], &[f64]); 6] = [
            (&[], &[]),
            (&[0.5], &[3.0]),
            (&[0.2, 0.4], &[7.0; 30]),
            (&[f64::NAN, 1.0, f64::NAN], &[f64::NEG_INFINITY, f64::NAN]),
            (&[1e-300; 3], &[1e300, -1e300]),
            (&long, &[f64::NAN; 900]),
        ];
        for (i, (found, reward)) in cases.into_iter().enumerate() {
            let out = dir.path().join(format!("train{i}.png"));
            training_figure(&out, &training_curves(found, reward)).expect("drawn");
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

    fn training_curves<'a>(found: &'a [f64], reward: &'a [f64]) -> TrainingCurves<'a> {
        TrainingCurves {
            title: "training".into(),
            found_caption: "found %".into(),
            reward_caption: "reward".into(),
            found,
            reward,
            cycle: 7,
        }
    }

    #[test]
    fn viridis_spans_its_anchors() {
        assert_eq!(style::viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(style::viridis(1.0), RGBColor(253, 231, 37));
        assert_eq!(style::viridis(f64::NAN), style::viridis(0.0));
    }
}
