//! Load errors: every invalid input is reported as `FILE:LINE:COL: what is wrong`.

use std::fmt;
use std::path::PathBuf;

/// An invalid diagram (or a file it loads). Displays as `FILE:LINE:COL: message`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub struct LoadError {
    pub file: PathBuf,
    /// 1-based; 0 when the error concerns the whole file.
    pub line: usize,
    pub col: usize,
    pub msg: String,
}

impl fmt::Display for LoadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.line, self.col) {
            (0, _) => write!(f, "{}: {}", self.file.display(), self.msg),
            (l, 0) => write!(f, "{}:{l}: {}", self.file.display(), self.msg),
            (l, c) => write!(f, "{}:{l}:{c}: {}", self.file.display(), self.msg),
        }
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
