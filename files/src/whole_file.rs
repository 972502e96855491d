//! Whole files in and out, each error naming the file.

use std::path::Path;

use crate::error::FileError;

/// Reads a whole file, naming it in the error.
pub fn read(path: &Path) -> Result<Vec<u8>, FileError> {
    std::fs::read(path).map_err(|cause| FileError::Read {
        path: path.display().to_string(),
        cause,
    })
}

/// Writes a whole file atomically, naming it in the error.
pub fn write(path: &Path, bytes: &[u8]) -> Result<(), FileError> {
    crate::atomic_file::write(path, bytes).map_err(|cause| FileError::Write {
        path: path.display().to_string(),
        cause,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_file_prints_its_cause_once() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("gone.csv");
        let err = read(&path).expect_err("missing");
        let chain = format!("{:#}", anyhow::Error::from(err));
        let os_text = std::fs::read(&path)
            .map(drop)
            .expect_err("missing")
            .to_string();
        assert_eq!(
            chain,
            format!("{}: cannot read file: {os_text}", path.display())
        );
        assert_eq!(chain.matches(&os_text).count(), 1, "{chain}");
    }

    #[test]
    fn failed_write_names_the_file_once() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("no/such/dir/out.bin");
        let err = write(&path, b"x").expect_err("no folder");
        let chain = format!("{:#}", anyhow::Error::from(err));
        let shown = path.display().to_string();
        assert!(
            chain.starts_with(&format!("{shown}: cannot write file: ")),
            "{chain}"
        );
        assert_eq!(chain.matches(&shown).count(), 1, "{chain}");
    }
}
