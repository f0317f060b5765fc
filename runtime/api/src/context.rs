//! What a block sees besides its ports: the timing of a tick ([`StepCtx`]), the files it reads
//! at init ([`LoadedFile`]), and how `init` fails ([`InitError`], displayed through the one
//! `FILE:LINE:COL` formatter, [`Location`]).

use std::fmt;
use std::path::{Path, PathBuf};

/// Timing of the current tick, passed to every `step`. `#[repr(C)]`: plugins receive it as is.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepCtx {
    /// Index of the tick on the task's grid (0 for the first release).
    pub tick: u64,
    /// Nominal time of the tick in nanoseconds since the start of the run.
    pub t_ns: u64,
    /// The task's period in seconds (the block's sampling period `Ts`).
    pub period_s: f64,
}

/// A file read by a block at init. Its contents go into the log so a run can be replayed
/// without the original files.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadedFile {
    /// The path as written in the diagram (relative to the diagram's folder).
    pub name: String,
    /// The resolved path.
    pub path: PathBuf,
    pub contents: Vec<u8>,
}

/// `FILE:LINE:COL`, `FILE:LINE` when the column is unknown (0), or `FILE` when the line is (0):
/// the one place that text is formatted, for every error that points into a file.
#[derive(Debug, Clone, Copy)]
pub struct Location<'a> {
    pub path: &'a Path,
    /// 1-based; 0 when the error concerns the whole file.
    pub line: usize,
    /// 1-based; 0 when only the line is known.
    pub col: usize,
}

impl<'a> Location<'a> {
    pub fn new(path: &'a Path, line: usize, col: usize) -> Self {
        Location { path, line, col }
    }
}

impl fmt::Display for Location<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.line, self.col) {
            (0, _) => write!(f, "{}", self.path.display()),
            (l, 0) => write!(f, "{}:{l}", self.path.display()),
            (l, c) => write!(f, "{}:{l}:{c}", self.path.display()),
        }
    }
}

/// A block type's construction failed. The loader points at the cause in the diagram: the
/// parameter's value, the file's line, or the block.
#[derive(Debug, Clone, PartialEq)]
pub enum InitError {
    /// A parameter's value is unacceptable.
    Param { name: String, msg: String },
    /// A file the block loads is missing or malformed. `line` 0 means the whole file.
    File { path: PathBuf, line: usize, col: usize, msg: String },
    /// Anything else.
    Other(String),
}

impl InitError {
    pub fn param(name: &str, msg: impl Into<String>) -> Self {
        InitError::Param { name: name.to_string(), msg: msg.into() }
    }
}

impl fmt::Display for InitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            InitError::Param { name, msg } => write!(f, "parameter `{name}`: {msg}"),
            InitError::File { path, line, col, msg } => write!(f, "{}: {msg}", Location::new(path, *line, *col)),
            InitError::Other(msg) => f.write_str(msg),
        }
    }
}

impl std::error::Error for InitError {}
