//! The one error type of this crate: what went wrong, and with which file.

use std::io;

use coordinator_free::heatmap::HeatmapError;
use coordinator_free::policy::PolicyError;
use coordinator_free::qtable::QTableError;

/// Why one of the project's files could not be read, parsed or written.
///
/// Messages embed their cause's text instead of also returning it from `source()`, so a printed error
/// chain (`{:#}`) shows every cause once.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    /// The file could not be read.
    #[error("{path}: cannot read file: {cause}")]
    Read {
        /// The file.
        path: String,
        /// The operating system's error.
        cause: io::Error,
    },
    /// The file could not be written (or its temporary file moved into place).
    #[error("{path}: cannot write file: {cause}")]
    Write {
        /// The file.
        path: String,
        /// The operating system's error.
        cause: io::Error,
    },
    /// The file extension names no heatmap format.
    #[error(
        "{path}: unsupported file extension {extension:?}: supported formats are .csv, .npy, .png and .tif"
    )]
    UnknownFormat {
        /// The file.
        path: String,
        /// The extension found (empty if none).
        extension: String,
    },
    /// The file is not what it must be; the message names the field, tag or line.
    #[error("{path}: {message}")]
    Invalid {
        /// The file.
        path: String,
        /// What is wrong, and where in the file.
        message: String,
    },
    /// The file was read but is not a valid heatmap.
    #[error(transparent)]
    Heatmap(#[from] HeatmapError),
    /// The file was read but is not a valid Q-table.
    #[error(transparent)]
    QTable(#[from] QTableError),
    /// The file is a Q-table this build cannot use as a policy.
    #[error(transparent)]
    Policy(#[from] PolicyError),
}
