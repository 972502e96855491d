//! The mission data shipped inside the binaries: the default heatmap and the default policy, so every
//! command works from a fresh clone with no file argument, and the font the trainer's figures are drawn in.
//!
//! The files stay at their long-standing paths in this folder (`heatmaps/`, `policy/`), which scripts and
//! the observer read directly; this crate only embeds them.

use coordinator_free::grid::Grid;
use coordinator_free::heatmap::{self, GridSpec, HeatmapError};
use coordinator_free::policy::{Policy, PolicyError};
use coordinator_free::qtable::QTableMeta;

/// Name the bundled heatmap goes by in reports.
pub const HEATMAP_NAME: &str = "bundled:seed-default-30x30.csv";
/// The thesis's default 30x30 world (weights 0-10), as CSV.
pub const HEATMAP_CSV: &str = include_str!("../heatmaps/seed-default-30x30.csv");
/// Name the bundled policy goes by in reports.
pub const POLICY_NAME: &str = "bundled:default.qtable";
/// The default policy (`swarm-train train --preset general`), in the Q-table file format.
pub const POLICY_BYTES: &[u8] = include_bytes!("../policy/default.qtable");
/// DejaVu Sans (licence in `DejaVuSans.LICENSE`), so figures render the same on machines without fonts.
pub const FONT_BYTES: &[u8] = include_bytes!("../DejaVuSans.ttf");

/// The bundled heatmap as a grid.
pub fn heatmap(spec: &GridSpec) -> Result<Grid, HeatmapError> {
    heatmap::parse_csv(HEATMAP_NAME, HEATMAP_CSV)?.to_grid(HEATMAP_NAME, spec)
}

/// The bundled default policy.
pub fn policy() -> Result<(Policy, QTableMeta), PolicyError> {
    Policy::from_bytes(POLICY_NAME, POLICY_BYTES)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bundled_data_loads() {
        let g = heatmap(&GridSpec::default()).unwrap();
        assert_eq!((g.width(), g.height()), (30, 30));
        assert_eq!(g.total_weight(), 691.0);
        let (p, meta) = policy().unwrap();
        assert!(!p.table.is_empty());
        assert_eq!(meta.training.guidance, "claims");
    }

    #[test]
    fn font_is_a_truetype_file() {
        // TrueType files start with the sfnt version 1.0.
        assert_eq!(FONT_BYTES.get(..4), Some(&[0u8, 1, 0, 0][..]));
    }
}
