//! Heatmap files: loading one by its extension, and writing a grid as CSV.

use std::path::Path;

use coordinator_free::grid::Grid;
use coordinator_free::heatmap::{self, Format, GridSpec, RawHeatmap};

use crate::FileError;
use crate::whole_file;

/// Reads a heatmap, choosing the parser by extension (.csv, .npy, .png, .tif; case-insensitive); a
/// GeoTIFF's geo-reference is dropped here (`crate::geomap` keeps it).
pub fn load(path: &Path) -> Result<RawHeatmap, FileError> {
    if crate::geomap::is_geotiff(path) {
        let name = path.display().to_string();
        return Ok(crate::geotiff::parse(&name, &whole_file::read(path)?)?.0);
    }
    let extension = path
        .extension()
        .map(|e| e.to_string_lossy().into_owned())
        .unwrap_or_default();
    // Checked before reading so a wrong file type fails fast, even if the file is huge.
    let Some(format) = Format::from_extension(&extension) else {
        return Err(FileError::UnknownFormat {
            path: path.display().to_string(),
            extension: extension.to_ascii_lowercase(),
        });
    };
    let bytes = whole_file::read(path)?;
    Ok(heatmap::parse(&path.display().to_string(), format, &bytes)?)
}

/// Loads a heatmap file and converts it into a grid in one call.
pub fn load_grid(path: &Path, spec: &GridSpec) -> Result<Grid, FileError> {
    Ok(load(path)?.to_grid(&path.display().to_string(), spec)?)
}

/// Writes a grid as CSV (see [`heatmap::to_csv`]) atomically, so a failure leaves no half-written map.
pub fn write_csv(grid: &Grid, path: &Path) -> Result<(), FileError> {
    whole_file::write(path, heatmap::to_csv(grid).as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fs;
    use std::path::PathBuf;

    fn err_text<T: std::fmt::Debug>(r: Result<T, FileError>) -> String {
        match r {
            Ok(v) => panic!("expected an error, got {v:?}"),
            Err(e) => format!("{:#}", anyhow::Error::from(e)),
        }
    }

    /// A thesis map kept in the repository's held-out benchmark set (the same files the thesis used).
    fn heldout(name: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../benchmarks/heldout")
            .join(name)
    }

    #[test]
    fn unknown_extension_names_supported_formats() {
        let msg = err_text(load(Path::new("maps/area.shp")));
        assert_eq!(
            msg,
            r#"maps/area.shp: unsupported file extension "shp": supported formats are .csv, .npy, .png and .tif"#
        );
        assert!(err_text(load(Path::new("maps/noext"))).contains(r#"extension """#));
    }

    #[test]
    fn missing_file_names_path_and_cause_once() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("gone.CSV");
        let msg = err_text(load(&path));
        assert!(
            msg.starts_with(&format!("{}: cannot read file: ", path.display())),
            "{msg}"
        );
        assert_eq!(msg.matches("os error").count(), 1, "{msg}");
    }

    #[test]
    fn corrupt_png_file_prints_each_cause_once() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("junk.png");
        fs::write(&path, b"not a png at all").expect("write");
        let msg = err_text(load(&path));
        assert_eq!(
            msg,
            format!(
                "{}: cannot decode PNG: Format error decoding Png: Invalid PNG signature.",
                path.display()
            )
        );
    }

    #[test]
    fn bad_cell_names_file_line_and_column() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("bad.csv");
        fs::write(&path, "1,2\n3,x\n").expect("write");
        let msg = err_text(load_grid(&path, &GridSpec::default()));
        assert_eq!(
            msg,
            format!(
                "{}: line 2, column 2: \"x\" is not a number",
                path.display()
            )
        );
    }

    #[test]
    fn load_dispatches_on_case_insensitive_extension() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("MAP.CSV");
        fs::write(&path, "1,2\n").expect("write");
        let map = load(&path).expect("csv");
        assert_eq!((map.width, map.height, map.values), (2, 1, vec![1.0, 2.0]));
    }

    #[test]
    fn csv_round_trips_and_leaves_no_temp_file() {
        let rows = [0.0f32, 1.0, 10.0, 2.5, 0.125, 3.333_333_5];
        let grid = Grid::from_rows_north_first(3, 2, &rows).expect("grid");
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("map.csv");
        write_csv(&grid, &path).expect("write");
        let text = fs::read_to_string(&path).expect("read back");
        assert_eq!(text, "0,1,10\n2.5,0.125,3.33333\n");
        let back = load(&path).expect("load");
        assert_eq!(back.values, vec![0.0, 1.0, 10.0, 2.5, 0.125, 3.33333]);
        let names: Vec<_> = fs::read_dir(dir.path()).expect("dir").collect();
        assert_eq!(names.len(), 1, "temp file left behind");
    }

    #[test]
    fn write_csv_failure_leaves_no_file() {
        let dir = tempfile::tempdir().expect("tempdir");
        let grid = Grid::from_rows_north_first(1, 1, &[1.0]).expect("grid");
        let missing = dir.path().join("no/such/dir/map.csv");
        let msg = err_text(write_csv(&grid, &missing));
        assert!(
            msg.contains("no/such/dir/map.csv: cannot write file: "),
            "{msg}"
        );
        assert_eq!(fs::read_dir(dir.path()).expect("dir").count(), 0);
    }

    #[test]
    fn thesis_default_map_loads_with_total_691() {
        let spec = GridSpec {
            round: true,
            ..GridSpec::default()
        };
        let path = heldout("seed-default-30x30.csv");
        let grid = load_grid(&path, &spec).expect("the held-out copy of the thesis default map");
        assert_eq!(grid.len(), 900);
        assert_eq!(grid.total_weight(), 691.0);
        // The bundled map is the same file.
        assert_eq!(
            fs::read_to_string(&path).expect("read"),
            swarm_assets::HEATMAP_CSV
        );
    }

    #[test]
    fn thesis_early_map_loads_with_total_446() {
        let spec = GridSpec {
            round: true,
            ..GridSpec::default()
        };
        let grid = load_grid(&heldout("seed-early-30x30.csv"), &spec)
            .expect("the held-out copy of the thesis early map");
        assert_eq!((grid.width(), grid.height()), (30, 30));
        assert_eq!(grid.total_weight(), 446.0);
        let max = grid.weights().iter().copied().fold(0.0f32, f32::max);
        assert_eq!(max, 10.0);
    }
}
