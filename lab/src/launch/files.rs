//! The launch's files: its scratch folder (removed however the launch ends) and the summary file
//! (checked before any drone flies, written after the summary is printed).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use crate::summary::Summary;

/// Where the drones write their reports: a temporary folder removed when this is dropped (on success,
/// error, interrupt or panic alike), or the folder the user chose with `--dir`, kept.
pub struct Scratch {
    /// The folder.
    pub dir: PathBuf,
    temporary: bool,
}

impl Scratch {
    /// `chosen` (created if missing), or a fresh temporary folder.
    pub fn create(chosen: Option<&Path>) -> Result<Self> {
        let (dir, temporary) = match chosen {
            Some(d) => (d.to_path_buf(), false),
            None => (
                std::env::temp_dir().join(format!(
                    "swarm-launch-{}-{}",
                    std::process::id(),
                    node::drone::clock::wall_us()
                )),
                true,
            ),
        };
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        Ok(Scratch { dir, temporary })
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if self.temporary {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

pub use node::drone::report::check_writable;

/// Writes the summary JSON to `path`.
pub fn write_summary(path: &Path, s: &Summary) -> Result<()> {
    node::drone::write_json(path, s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_temporary_scratch_folder_goes_and_a_chosen_one_stays() {
        let s = Scratch::create(None).expect("scratch");
        let d = s.dir.clone();
        assert!(d.is_dir());
        drop(s);
        assert!(!d.exists());
        let t = tempfile::tempdir().expect("tempdir");
        let chosen = t.path().join("keep");
        drop(Scratch::create(Some(&chosen)).expect("scratch"));
        assert!(chosen.is_dir());
    }
}
