//! The crate's error type. Each variant names the file; its cause, where there is one, is its
//! [`source`](std::error::Error::source), not repeated in its message.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// Reading or writing the file failed.
    #[error("{}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The MCAP writer failed.
    #[error("{}: writing the log failed", path.display())]
    Mcap {
        path: PathBuf,
        #[source]
        source: mcap::McapError,
    },
    /// The file is an MCAP file but not a rexy log, or is damaged beyond reading.
    #[error("{}: {msg}", path.display())]
    Format { path: PathBuf, msg: String },
    /// The logger could not keep up with real time: ticks were dropped (and the log says so).
    #[error(
        "{}: the logger fell behind and dropped {total} tick(s) ({tasks}); the log is finished and records the drops",
        path.display()
    )]
    Dropped { path: PathBuf, total: u64, tasks: String },
    #[error("{}: the logger thread panicked", path.display())]
    LoggerPanicked { path: PathBuf },
    /// A recorder records one run: it was started a second time.
    #[error("{}: the recorder was already started (one recorder records one run)", path.display())]
    Restarted { path: PathBuf },
}
