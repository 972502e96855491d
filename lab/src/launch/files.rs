//! The launch's files: its scratch folder (removed however the launch ends) and the summary file
//! (checked before any drone flies, written after the summary is printed).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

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

/// Makes sure `path` can be written atomically later: creates its parent folders and checks that a file
/// can be created beside it (atomic writes rename a sibling into place), and that it is not a folder.
pub fn check_writable(path: &Path) -> Result<()> {
    if path.is_dir() {
        bail!("{} is a folder, not a file", path.display());
    }
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    std::fs::create_dir_all(parent).with_context(|| format!("creating {}", parent.display()))?;
    tempfile::NamedTempFile::new_in(parent)
        .with_context(|| format!("{} cannot be written", path.display()))?;
    Ok(())
}

/// Writes the summary JSON to `path`.
pub fn write_summary(path: &Path, s: &Summary) -> Result<()> {
    node::drone::write_json(path, s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn output_paths_get_their_folders_and_bad_ones_are_refused() {
        let t = tempfile::tempdir().expect("tempdir");
        let deep = t.path().join("out/a/mission.json");
        check_writable(&deep).expect("parents are created");
        assert!(t.path().join("out/a").is_dir());
        assert!(!deep.exists(), "the check leaves no file");
        let e = check_writable(t.path()).expect_err("a folder");
        assert!(e.to_string().contains("is a folder"), "{e}");
        let file = t.path().join("plain");
        std::fs::write(&file, b"x").expect("write");
        let e = check_writable(&file.join("mission.json")).expect_err("under a file");
        assert!(format!("{e:#}").contains("creating"), "{e:#}");
    }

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
