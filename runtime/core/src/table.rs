//! The CSV table reader every block file goes through (CSVTAB/CSVPLAY scripts, robot files):
//! a header row is required, a line whose first non-blank character is `#` is a comment, blank
//! lines are skipped, cells are trimmed, and every cell carries its 1-based line and column so
//! that an error can say `FILE:LINE:COL`. What the cells mean (numbers, flags, defaults) is the
//! caller's business; errors are [`FileError`]s.
//!
//! ```
//! use rexy_runtime::table::TableReader;
//! use std::path::Path;
//!
//! let text = "# a jog script\nt, dX\n0, 0.5\n\n1, abc\n";
//! let mut rd = TableReader::new(Path::new("s.csv"), text.as_bytes()).unwrap();
//! assert_eq!(rd.column("dX"), Some(1));
//! let first = rd.next_row().unwrap();
//! assert_eq!((first.line(), first.cell(1)), (3, "0.5"));
//! let second = rd.next_row().unwrap();
//! assert_eq!((second.cell(1), second.pos(1)), ("abc", (5, 4)));
//! assert!(rd.next_row().is_none());
//! ```
//!
//! **Speed.** One `csv_core` reader parses the whole file, record by record, straight from the
//! bytes (no per-row reader, no copy of the file); records are reused, so reading a row
//! allocates nothing once the buffers have grown. The csv crate reports only where a record
//! starts, not where its fields do, so positions are derived: in a record without quotes a
//! field's bytes are the file's, so its offset follows from the field ends; a record with
//! quotes is read again field by field. Lines and columns are tracked in one pass over the
//! text, never by rescanning it.

use crate::error::FileError;
use csv_core::{ReadFieldResult, ReadRecordResult};
use std::path::Path;

/// One record of a table: its cells (trimmed, unquoted) and where each starts.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Record {
    text: String,
    /// End of each cell in `text`.
    ends: Vec<usize>,
    /// 1-based (line, column) of each cell's first non-blank character.
    pos: Vec<(usize, usize)>,
    /// (line, column) just after the record's last character: where a missing cell would be.
    end: (usize, usize),
}

impl Record {
    /// 1-based line where the record starts.
    pub fn line(&self) -> usize {
        self.pos.first().map_or(self.end.0, |p| p.0)
    }
    /// Number of cells.
    pub fn len(&self) -> usize {
        self.ends.len()
    }
    pub fn is_empty(&self) -> bool {
        self.ends.is_empty()
    }
    /// Cell `i`, if the record has it.
    pub fn get(&self, i: usize) -> Option<&str> {
        let end = *self.ends.get(i)?;
        let start = if i == 0 { 0 } else { self.ends[i - 1] };
        self.text.get(start..end)
    }
    /// Cell `i`; empty if the record is shorter.
    pub fn cell(&self, i: usize) -> &str {
        self.get(i).unwrap_or("")
    }
    /// The cells in order.
    pub fn cells(&self) -> impl Iterator<Item = &str> + '_ {
        (0..self.len()).map(|i| self.cell(i))
    }
    /// 1-based (line, column) of cell `i`; past the record's end if it is shorter.
    pub fn pos(&self, i: usize) -> (usize, usize) {
        self.pos.get(i).copied().unwrap_or(self.end)
    }
    /// 1-based column of cell `i` (see [`Record::pos`]).
    pub fn col(&self, i: usize) -> usize {
        self.pos(i).1
    }
    /// (line, column) just after the record's last character.
    pub fn end(&self) -> (usize, usize) {
        self.end
    }

    fn clear(&mut self) {
        self.text.clear();
        self.ends.clear();
        self.pos.clear();
    }
    /// A blank line: one cell, empty after trimming.
    fn is_blank(&self) -> bool {
        self.len() == 1 && self.text.is_empty()
    }
}

/// Reads a CSV table row by row; the header row is read by [`TableReader::new`].
pub struct TableReader<'t> {
    bytes: &'t [u8],
    rdr: csv_core::Reader,
    /// Bytes consumed by `rdr`.
    pos: usize,
    /// Line and column (1-based) of byte `at`: positions only move forward.
    at: usize,
    line: usize,
    col: usize,
    /// `rdr`'s output: the record's fields, unquoted, one after the other, and where each ends.
    out: Vec<u8>,
    ends: Vec<usize>,
    /// Reads a record with quotes again, field by field, for the fields' offsets.
    fields: csv_core::Reader,
    /// Byte offset of each field (then cell) of the record being read.
    offs: Vec<usize>,
    record: Record,
    header: Record,
}

impl<'t> TableReader<'t> {
    /// Checks that `bytes` are UTF-8 text (a byte-order mark is skipped), reads the header row
    /// and checks that no column name appears twice.
    pub fn new(path: &Path, bytes: &'t [u8]) -> Result<Self, FileError> {
        let text = std::str::from_utf8(bytes).map_err(|e| {
            let before = &bytes[..e.valid_up_to()];
            let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
            let col = before.iter().rev().take_while(|&&b| b != b'\n').count() + 1;
            FileError::new(path, line, col, "the file is not valid UTF-8 text")
        })?;
        // A byte-order mark (spreadsheets write one) is not part of the first column's name.
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let mut rd = TableReader {
            bytes: text.as_bytes(),
            rdr: csv_core::ReaderBuilder::new().comment(Some(b'#')).build(),
            pos: 0,
            at: 0,
            line: 1,
            col: 1,
            out: vec![0; 1024],
            ends: vec![0; 64],
            fields: csv_core::Reader::new(),
            offs: Vec::new(),
            record: Record::default(),
            header: Record::default(),
        };
        if !rd.read_record() {
            return Err(FileError::new(
                path,
                0,
                0,
                "the file has no header row: a header row is required; the first line that is not a `#` comment must name the columns",
            ));
        }
        std::mem::swap(&mut rd.header, &mut rd.record);
        let h = &rd.header;
        for k in 0..h.len() {
            let name = h.cell(k);
            if !name.is_empty() && h.cells().take(k).any(|other| other == name) {
                let (line, col) = h.pos(k);
                return Err(FileError::new(
                    path,
                    line,
                    col,
                    format!("column `{name}` appears twice in the header row: rename or remove one"),
                ));
            }
        }
        Ok(rd)
    }

    /// The header row: the column names and where they are.
    pub fn header(&self) -> &Record {
        &self.header
    }
    /// Index of the column named `name`.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.header.cells().position(|c| c == name)
    }

    /// The next data row (comment and blank lines skipped), `None` at the end of the file.
    pub fn next_row(&mut self) -> Option<&Record> {
        self.read_record().then_some(&self.record)
    }

    /// Reads the next record that is neither blank nor a comment into `self.record`.
    fn read_record(&mut self) -> bool {
        loop {
            self.record.clear();
            self.offs.clear();
            // `rdr` skips blank lines and `#` lines before a record: step over them too.
            let start = self.skip_ignored(self.pos);
            let Some((nout, nends)) = self.read_raw() else { return false };
            let blanks = |b: &[u8]| b.iter().take_while(|b| matches!(b, b' ' | b'\t')).count();
            if self.bytes.get(start + blanks(&self.bytes[start..])) == Some(&b'#') {
                continue; // an indented comment
            }
            let mut end = self.pos.max(start);
            while end > start && matches!(self.bytes[end - 1], b'\n' | b'\r') {
                end -= 1;
            }
            // The usual record: one line of ASCII without quotes (one pass to tell).
            let plain = self.bytes[start..end].iter().all(|&b| b.is_ascii() && b != b'"' && b != b'\n');
            let quoted = !plain && self.bytes[start..end].contains(&b'"');
            if quoted {
                self.field_offsets(start);
            }
            let text = std::str::from_utf8(&self.out[..nout]).unwrap_or_default();
            let mut from = 0;
            for k in 0..nends {
                let field = text.get(from..self.ends[k]).unwrap_or_default();
                let cell = field.trim();
                let at = match self.offs.get(k) {
                    Some(&o) if quoted => o + blanks(&self.bytes[o..]),
                    // The field's bytes are the file's, after `k` one-byte delimiters.
                    _ => start + from + k + (field.len() - field.trim_start().len()),
                };
                self.record.text.push_str(cell);
                self.record.ends.push(self.record.text.len());
                match self.offs.get_mut(k) {
                    Some(o) => *o = at,
                    None => self.offs.push(at),
                }
                from = self.ends[k];
            }
            self.offs.truncate(nends);
            self.locate(end, plain);
            if !self.record.is_blank() {
                return true;
            }
        }
    }

    /// One record into `self.out` and `self.ends`: `(bytes, fields)`, `None` at the end.
    fn read_raw(&mut self) -> Option<(usize, usize)> {
        let (mut nout, mut nends) = (0, 0);
        loop {
            let input = &self.bytes[self.pos..];
            let (res, nin, o, e) = self.rdr.read_record(input, &mut self.out[nout..], &mut self.ends[nends..]);
            self.pos += nin;
            nout += o;
            nends += e;
            match res {
                ReadRecordResult::Record => return Some((nout, nends)),
                ReadRecordResult::End => return None,
                ReadRecordResult::OutputFull => self.out.resize(2 * self.out.len(), 0),
                ReadRecordResult::OutputEndsFull => self.ends.resize(2 * self.ends.len(), 0),
                // The whole input was consumed: the next call, with no input, ends the record.
                ReadRecordResult::InputEmpty if !input.is_empty() => {}
                ReadRecordResult::InputEmpty => return None,
            }
        }
    }

    /// The offset where each field of the record starting at `start` (and read up to
    /// `self.pos`) begins, into `self.offs`: the record read again, field by field.
    fn field_offsets(&mut self, start: usize) {
        self.fields.reset();
        let mut p = start;
        let mut scratch = [0u8; 256];
        self.offs.push(p);
        loop {
            let input = &self.bytes[p..self.pos];
            let (res, nin, _) = self.fields.read_field(input, &mut scratch);
            p += nin;
            match res {
                ReadFieldResult::Field { record_end: false } => self.offs.push(p),
                ReadFieldResult::OutputFull => {}
                ReadFieldResult::InputEmpty if !input.is_empty() => {}
                _ => return,
            }
        }
    }

    /// The positions of the record's cells (at `self.offs`) and of its `end`; `plain`: the
    /// record is one line of ASCII.
    fn locate(&mut self, end: usize, plain: bool) {
        let Some(&first) = self.offs.first() else { return };
        let (line, col) = self.track(first);
        let len = end.saturating_sub(first);
        if plain {
            // Columns are byte distances.
            self.record.pos.extend(self.offs.iter().map(|&o| (line, col + (o - first))));
            self.record.end = (line, col + len);
            self.at = first + len;
            self.col = col + len;
        } else {
            for k in 0..self.offs.len() {
                let p = self.track(self.offs[k]);
                self.record.pos.push(p);
            }
            self.record.end = self.track(end);
        }
    }

    /// The first byte at or after `p` that does not start a blank or `#` line.
    fn skip_ignored(&self, mut p: usize) -> usize {
        loop {
            match self.bytes.get(p) {
                Some(b'\r' | b'\n') => p += 1,
                Some(b'#') => {
                    p += self.bytes[p..].iter().position(|&b| b == b'\n').map_or(self.bytes.len() - p, |k| k + 1)
                }
                _ => return p,
            }
        }
    }

    /// Line and column of byte `off` (at or after the last position asked for).
    fn track(&mut self, off: usize) -> (usize, usize) {
        let off = off.clamp(self.at, self.bytes.len());
        let span = &self.bytes[self.at..off];
        // Characters, not the continuation bytes of a UTF-8 sequence.
        let chars = |s: &[u8]| if s.is_ascii() { s.len() } else { s.iter().filter(|&&b| b & 0xC0 != 0x80).count() };
        match span.iter().rposition(|&b| b == b'\n') {
            Some(last) => {
                self.line += span.iter().filter(|&&b| b == b'\n').count();
                self.col = 1 + chars(&span[last + 1..]);
            }
            None => self.col += chars(span),
        }
        self.at = off;
        (self.line, self.col)
    }
}

/// A whole table in memory: for small files (robot files) that are looked at more than once.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    pub header: Record,
    pub rows: Vec<Record>,
}

impl Table {
    /// Reads every row of `bytes` (see [`TableReader::new`] for the errors).
    pub fn read(path: &Path, bytes: &[u8]) -> Result<Table, FileError> {
        let mut rd = TableReader::new(path, bytes)?;
        let mut rows = Vec::new();
        while let Some(r) = rd.next_row() {
            rows.push(r.clone());
        }
        Ok(Table { header: rd.header, rows })
    }
    /// Index of the column named `name`.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.header.cells().position(|c| c == name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows(text: &str) -> Vec<Vec<(String, (usize, usize))>> {
        let t = Table::read(Path::new("t.csv"), text.as_bytes()).unwrap();
        std::iter::once(&t.header)
            .chain(&t.rows)
            .map(|r| (0..r.len()).map(|i| (r.cell(i).to_string(), r.pos(i))).collect())
            .collect()
    }

    fn cell(s: &str, line: usize, col: usize) -> (String, (usize, usize)) {
        (s.to_string(), (line, col))
    }

    #[test]
    fn cells_are_trimmed_with_their_positions() {
        let r = rows("# c\n\n a , b\n#x\n  # indented comment, two cells\n1,  2 \n   \n3,\n");
        assert_eq!(
            r,
            [
                vec![cell("a", 3, 2), cell("b", 3, 6)],
                vec![cell("1", 6, 1), cell("2", 6, 5)],
                vec![cell("3", 8, 1), cell("", 8, 3)]
            ]
        );
    }

    #[test]
    fn quotes_crlf_utf8_bom_and_no_final_newline() {
        let r = rows("\u{feff}\"a, b\",é\r\n\"x\"\"y\",\"é\",z\r\n\r\nq,\"multi\nline\",w");
        assert_eq!(r[0], [cell("a, b", 1, 1), cell("é", 1, 8)]);
        assert_eq!(r[1], [cell("x\"y", 2, 1), cell("é", 2, 8), cell("z", 2, 12)]);
        assert_eq!(r[2], [cell("q", 4, 1), cell("multi\nline", 4, 3), cell("w", 5, 7)]);
    }

    #[test]
    fn quoted_fields_anywhere_keep_every_cell_position() {
        let r = rows("a,b,c\n  \"x\" , y,\"\"\"q\"\"\"\n1,\"2\n2\",\" 3\"\n");
        assert_eq!(r[1], [cell("\"x\"", 2, 3), cell("y", 2, 9), cell("\"q\"", 2, 11)]);
        assert_eq!(r[2], [cell("1", 3, 1), cell("2\n2", 3, 3), cell("3", 4, 4)]);
    }

    #[test]
    fn missing_cells_point_past_the_end_of_the_record() {
        let t = Table::read(Path::new("t.csv"), b"a,b,c\n1,2  \r\n3").unwrap();
        assert_eq!((t.rows[0].pos(2), t.rows[0].cell(2)), ((2, 6), ""));
        assert_eq!(t.rows[1].pos(1), (3, 2));
        assert_eq!(t.rows[1].line(), 3);
    }

    #[test]
    fn header_errors() {
        let e = |text: &[u8]| Table::read(Path::new("t.csv"), text).unwrap_err();
        let d = e(b"# c\nd,a,,,alpha,d\n");
        assert_eq!((d.line, d.col, d.to_string().starts_with("t.csv:2:13: column `d` appears twice")), (2, 13, true));
        assert!(e(b"# only a comment\n\n").msg.contains("no header row"));
        assert!(e(b"").msg.contains("a header row is required"));
        let u = e(b"a\n\xff");
        assert_eq!((u.line, u.col), (2, 1));
    }

    #[test]
    fn long_cells_grow_the_buffer() {
        let long = "x".repeat(10_000);
        let t = Table::read(Path::new("t.csv"), format!("a,b\n{long},1\n").as_bytes()).unwrap();
        assert_eq!((t.rows[0].cell(0).len(), t.rows[0].pos(1)), (10_000, (2, 10_002)));
    }
}
