//! The mission data shipped inside the binaries: the default heatmap and the default policy, so every
//! command works from a fresh clone with no file argument.

use crate::grid::Grid;
use crate::heatmap::{self, GridSpec, HeatmapError};
use crate::observation::Encoding;
use crate::policy::Policy;
use crate::qtable::{QTable, QTableError, QTableMeta};

/// Name the bundled heatmap goes by in reports.
pub const HEATMAP_NAME: &str = "bundled:seed-default-30x30.csv";
/// The thesis's default 30x30 world (weights 0-10), as CSV.
pub const HEATMAP_CSV: &str = include_str!("../../assets/heatmaps/seed-default-30x30.csv");
/// Name the bundled policy goes by in reports.
pub const POLICY_NAME: &str = "bundled:default.qtable";
/// The default policy (`swarm-train train --preset general`), in the Q-table file format.
pub const POLICY_BYTES: &[u8] = include_bytes!("../../assets/policy/default.qtable");

/// The bundled heatmap as a grid.
pub fn heatmap(spec: &GridSpec) -> Result<Grid, HeatmapError> {
    heatmap::parse_csv(HEATMAP_NAME, HEATMAP_CSV)?.to_grid(HEATMAP_NAME, spec)
}

/// Why a policy cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    /// The file is not a valid Q-table.
    #[error(transparent)]
    Table(#[from] QTableError),
    /// The table's keys use an encoding this build does not know.
    #[error(
        "{name}: unknown observation encoding {encoding:?} (this build reads seed-v1 and sym-v1)"
    )]
    UnknownEncoding {
        /// Source.
        name: String,
        /// Encoding found.
        encoding: String,
    },
}

/// Parses a policy from Q-table bytes, checking its encoding.
pub fn policy_from_bytes(name: &str, bytes: &[u8]) -> Result<(Policy, QTableMeta), PolicyError> {
    let (table, meta) = QTable::from_bytes(name, bytes)?;
    let encoding =
        Encoding::from_name(&meta.encoding).ok_or_else(|| PolicyError::UnknownEncoding {
            name: name.into(),
            encoding: meta.encoding.clone(),
        })?;
    Ok((Policy { table, encoding }, meta))
}

/// The bundled default policy.
pub fn policy() -> Result<(Policy, QTableMeta), PolicyError> {
    policy_from_bytes(POLICY_NAME, POLICY_BYTES)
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
}
