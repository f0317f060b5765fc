//! The crate's error type.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum LogError {
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    /// The MCAP writer or reader failed.
    #[error("{}: {msg}", path.display())]
    Mcap { path: PathBuf, msg: String },
    /// The file is an MCAP file but not a rexy log, or is damaged beyond reading.
    #[error("{}: {msg}", path.display())]
    Format { path: PathBuf, msg: String },
}
