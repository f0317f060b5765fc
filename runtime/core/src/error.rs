//! Errors that point into a file: every invalid input is reported as `FILE:LINE:COL: what is
//! wrong`, and [`Location`] (rexy-api's) is the one place that text is formatted (for the diagram's
//! [`LoadError`], the block files' [`FileError`] and `InitError::File`).

use std::path::{Path, PathBuf};

pub use rexy_api::context::Location;

/// An invalid diagram (or a file it loads). Displays as `FILE:LINE:COL: message`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}: {msg}", Location::new(file, *line, *col))]
pub struct LoadError {
    pub file: PathBuf,
    /// 1-based; 0 when the error concerns the whole file.
    pub line: usize,
    pub col: usize,
    pub msg: String,
}

/// A malformed file read by a block (a CSV table, a robot file). Displays as
/// `FILE:LINE:COL: message`; becomes `InitError::File` with `?` in a block's `init`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}: {msg}", Location::new(path, *line, *col))]
pub struct FileError {
    pub path: PathBuf,
    /// 1-based; 0 when the error concerns the whole file.
    pub line: usize,
    /// 1-based; 0 when only the line is known.
    pub col: usize,
    pub msg: String,
}

impl FileError {
    pub fn new(path: &Path, line: usize, col: usize, msg: impl Into<String>) -> Self {
        FileError { path: path.to_path_buf(), line, col, msg: msg.into() }
    }
}

/// 1-based line and column of byte offset `pos` in `text`.
pub fn line_col(text: &str, pos: usize) -> (usize, usize) {
    let pos = pos.min(text.len());
    let before = &text[..text.floor_char_boundary(pos)];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}
