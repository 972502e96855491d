//! Q-table files: saving a table with its header, loading it back, and loading it as a policy.

use std::path::Path;

use coordinator_free::policy::Policy;
use coordinator_free::qtable::{QTable, QTableMeta};

use crate::FileError;
use crate::whole_file;

/// Writes the table to a file atomically (temp file + rename), so a failure never leaves half a table.
pub fn save(table: &QTable, meta: &QTableMeta, path: &Path) -> Result<(), FileError> {
    whole_file::write(path, &table.to_bytes(meta))
}

/// Reads a table and its header from a file.
pub fn load(path: &Path) -> Result<(QTable, QTableMeta), FileError> {
    let bytes = whole_file::read(path)?;
    Ok(QTable::from_bytes(&path.display().to_string(), &bytes)?)
}

/// Reads a table from a file as a policy, checking its observation encoding is one this build knows.
pub fn load_policy(path: &Path) -> Result<(Policy, QTableMeta), FileError> {
    let bytes = whole_file::read(path)?;
    Ok(Policy::from_bytes(&path.display().to_string(), &bytes)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use coordinator_free::observation::ENCODING;
    use coordinator_free::qtable::{Hyperparameters, TrainingInfo};

    fn meta(encoding: &str) -> QTableMeta {
        QTableMeta {
            encoding: encoding.into(),
            hyperparameters: Hyperparameters {
                alpha: 0.1,
                gamma: 0.9,
                beta: 0.6,
            },
            training: TrainingInfo {
                episodes: 3,
                agents: 4,
                seed: 1,
                heatmaps: vec!["a.csv".into()],
                guidance: "claims".into(),
                spawn: "together".into(),
                writer: "test".into(),
                notes: serde_json::Value::Null,
            },
        }
    }

    fn table() -> QTable {
        let mut t = QTable::new();
        *t.row_mut(42) = [1.0, -2.0, 0.5, 0.0, 3.25, -1.0, 7.0, 0.125];
        t
    }

    fn printed<T: std::fmt::Debug>(r: Result<T, FileError>) -> String {
        format!("{:#}", anyhow::Error::from(r.expect_err("an error")))
    }

    #[test]
    fn save_and_load_round_trip() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("p.qtable");
        save(&table(), &meta(ENCODING), &path).expect("save");
        let (t, m) = load(&path).expect("load");
        assert_eq!((t, m), (table(), meta(ENCODING)));
        let (policy, _) = load_policy(&path).expect("policy");
        assert_eq!(policy.table, table());
        assert_eq!(std::fs::read_dir(dir.path()).expect("dir").count(), 1);
    }

    #[test]
    fn missing_table_names_the_file_and_cause_once() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("nope.qtable");
        let msg = printed(load(&path));
        assert!(
            msg.starts_with(&format!("{}: cannot read file: ", path.display())),
            "{msg}"
        );
        assert_eq!(msg.matches("os error").count(), 1, "{msg}");
    }

    #[test]
    fn corrupt_table_names_the_file() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("bad.qtable");
        std::fs::write(&path, b"SWARMQT").expect("write");
        let msg = printed(load(&path));
        assert!(msg.starts_with(&format!("{}: ", path.display())), "{msg}");
        assert!(msg.contains("truncated"), "{msg}");
    }

    #[test]
    fn unknown_encoding_is_not_a_policy() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("future.qtable");
        save(&table(), &meta("future-v9"), &path).expect("save");
        assert!(load(&path).is_ok(), "still a valid table");
        assert_eq!(
            printed(load_policy(&path)),
            format!(
                "{}: unknown observation encoding \"future-v9\" (this build reads seed-v1 and sym-v1)",
                path.display()
            )
        );
    }
}
