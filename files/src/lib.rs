//! Reading and writing the project's files: atomic writes, heatmap files, Q-table and policy files.
//!
//! `coordinator-free` parses and encodes bytes and never touches a disk; this crate is the thin layer that
//! turns paths into those bytes and back. Every error names the file it is about.

pub mod area;
pub mod atomic_file;
pub mod error;
pub mod export;
pub mod geomap;
pub mod geotiff;
pub mod heatmap;
pub mod qtable;
pub mod whole_file;

pub use error::FileError;
pub use whole_file::{read, write};
