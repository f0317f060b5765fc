//! Reading rexy logs back: channels with their counts and time ranges, messages in file order,
//! metadata records, and the recorded files (a [`FileSource`] for replaying the diagram).
//!
//! A log that was never finished (the process was killed) has no summary; it is read
//! linearly up to the last complete chunk, and [`LogFile::for_each_message`] says where
//! reading stopped.

use crate::error::LogError;
use crate::recorder::{META_DIAGRAM, META_RUN, META_STATS};
use mcap::read::{LinearReader, Options};
use mcap::records::Record;
use mcap::{MessageStream, Summary};
use rexy_runtime::block::FileSource;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A whole log file in memory.
pub struct LogFile {
    pub path: PathBuf,
    bytes: Vec<u8>,
}

/// One channel as `rexy replay info` shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelInfo {
    pub id: u16,
    pub topic: String,
    pub schema_name: String,
    pub schema_encoding: String,
    pub message_encoding: String,
    pub schema: Vec<u8>,
    pub count: u64,
    /// First and last log time (ns), when there are messages.
    pub first_ns: Option<u64>,
    pub last_ns: Option<u64>,
}

/// One message, borrowed for the duration of a [`LogFile::for_each_message`] callback.
pub struct Msg<'a> {
    pub channel_id: u16,
    pub topic: &'a str,
    pub log_time: u64,
    pub publish_time: u64,
    pub sequence: u32,
    pub data: &'a [u8],
}

/// A metadata record: its name and its key-value pairs.
pub type MetadataRecord = (String, BTreeMap<String, String>);

/// A recorded file.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedFile {
    pub name: String,
    pub media_type: String,
    pub data: Vec<u8>,
}

impl LogFile {
    pub fn open(path: &Path) -> Result<LogFile, LogError> {
        let bytes = std::fs::read(path).map_err(|e| LogError::Io { path: path.to_path_buf(), source: e })?;
        if bytes.len() < 8 || &bytes[..8] != mcap::MAGIC {
            return Err(LogError::Format {
                path: path.to_path_buf(),
                msg: "not an MCAP file (it does not start with the MCAP magic bytes)".into(),
            });
        }
        Ok(LogFile { path: path.to_path_buf(), bytes })
    }

    fn err(&self, e: impl std::fmt::Display) -> LogError {
        LogError::Mcap { path: self.path.clone(), msg: e.to_string() }
    }

    /// The summary section, present in a finished file.
    pub fn summary(&self) -> Option<Summary> {
        Summary::read(&self.bytes).ok().flatten()
    }

    /// True when the file has its summary (it was finished cleanly).
    pub fn finished(&self) -> bool {
        self.summary().is_some()
    }

    /// Calls `f` for every message in file order (log time increases per channel). Returns
    /// `None` after the whole file, or `Some(why)` when reading stopped early (a truncated
    /// file: everything before is delivered).
    pub fn for_each_message(
        &self,
        mut f: impl FnMut(&Msg<'_>) -> Result<(), LogError>,
    ) -> Result<Option<String>, LogError> {
        let stream =
            MessageStream::new_with_options(&self.bytes, Options::IgnoreEndMagic.into()).map_err(|e| self.err(e))?;
        for m in stream {
            match m {
                Ok(m) => f(&Msg {
                    channel_id: m.channel.id,
                    topic: &m.channel.topic,
                    log_time: m.log_time,
                    publish_time: m.publish_time,
                    sequence: m.sequence,
                    data: &m.data,
                })?,
                Err(e) => return Ok(Some(e.to_string())),
            }
        }
        Ok(None)
    }

    /// Every channel with its message count and time range (from reading every message).
    pub fn channels(&self) -> Result<(Vec<ChannelInfo>, Option<String>), LogError> {
        let mut by_id: BTreeMap<u16, ChannelInfo> = BTreeMap::new();
        fn add(by_id: &mut BTreeMap<u16, ChannelInfo>, c: &mcap::Channel<'_>) {
            by_id.entry(c.id).or_insert_with(|| ChannelInfo {
                id: c.id,
                topic: c.topic.clone(),
                schema_name: c.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default(),
                schema_encoding: c.schema.as_ref().map(|s| s.encoding.clone()).unwrap_or_default(),
                message_encoding: c.message_encoding.clone(),
                schema: c.schema.as_ref().map(|s| s.data.to_vec()).unwrap_or_default(),
                count: 0,
                first_ns: None,
                last_ns: None,
            });
        }
        if let Some(s) = self.summary() {
            for c in s.channels.values() {
                add(&mut by_id, c);
            }
        }
        let stream =
            MessageStream::new_with_options(&self.bytes, Options::IgnoreEndMagic.into()).map_err(|e| self.err(e))?;
        let mut stop = None;
        for m in stream {
            match m {
                Ok(m) => {
                    add(&mut by_id, &m.channel);
                    if let Some(c) = by_id.get_mut(&m.channel.id) {
                        c.count += 1;
                        c.first_ns = Some(c.first_ns.map_or(m.log_time, |t| t.min(m.log_time)));
                        c.last_ns = Some(c.last_ns.map_or(m.log_time, |t| t.max(m.log_time)));
                    }
                }
                Err(e) => {
                    stop = Some(e.to_string());
                    break;
                }
            }
        }
        let mut v: Vec<ChannelInfo> = by_id.into_values().collect();
        v.sort_by(|a, b| a.topic.cmp(&b.topic));
        Ok((v, stop))
    }

    /// Metadata records and attachments, read linearly (works on unfinished files).
    fn scan(&self) -> (Vec<MetadataRecord>, Vec<RecordedFile>) {
        let mut meta = Vec::new();
        let mut files = Vec::new();
        let Ok(reader) = LinearReader::new_with_options(&self.bytes, Options::IgnoreEndMagic.into()) else {
            return (meta, files);
        };
        for r in reader {
            match r {
                Ok(Record::Metadata(m)) => meta.push((m.name, m.metadata)),
                Ok(Record::Attachment { header, data, .. }) => files.push(RecordedFile {
                    name: header.name,
                    media_type: header.media_type,
                    data: data.into_owned(),
                }),
                Ok(_) => {}
                Err(_) => break,
            }
        }
        (meta, files)
    }

    /// All metadata records, in file order.
    pub fn metadata(&self) -> Vec<MetadataRecord> {
        self.scan().0
    }

    /// The last metadata record named `name`.
    pub fn meta(&self, name: &str) -> Option<BTreeMap<String, String>> {
        self.metadata().into_iter().rev().find(|(n, _)| n == name).map(|(_, m)| m)
    }

    /// The recorded diagram: its path as run, and its TOML text.
    pub fn diagram(&self) -> Result<(PathBuf, String), LogError> {
        let m = self.meta(META_DIAGRAM).ok_or_else(|| LogError::Format {
            path: self.path.clone(),
            msg: format!("no `{META_DIAGRAM}` metadata record: not a rexy log"),
        })?;
        let toml = m.get("toml").cloned().ok_or_else(|| LogError::Format {
            path: self.path.clone(),
            msg: format!("the `{META_DIAGRAM}` record has no `toml` entry"),
        })?;
        Ok((PathBuf::from(m.get("path").cloned().unwrap_or_default()), toml))
    }

    /// `"sim"` or `"realtime"`, and the log time of nominal time 0.
    pub fn run_mode(&self) -> Option<(String, u64)> {
        let m = self.meta(META_RUN)?;
        Some((m.get("mode")?.clone(), m.get("start_ns")?.parse().ok()?))
    }

    /// The run statistics recorded at the end (absent in an unfinished log).
    pub fn stats(&self) -> Option<serde_json::Value> {
        let m = self.meta(META_STATS)?;
        serde_json::from_str(m.get("json")?).ok()
    }

    /// The files the diagram loaded, as recorded.
    pub fn files(&self) -> Vec<RecordedFile> {
        self.scan().1
    }

    /// A [`FileSource`] serving the recorded files by the name the diagram used.
    pub fn recorded_files(&self) -> RecordedFiles {
        RecordedFiles { files: self.files().into_iter().map(|f| (f.name, f.data)).collect() }
    }
}

/// The files recorded in a log, served to a diagram being reloaded for replay.
#[derive(Debug, Clone, Default)]
pub struct RecordedFiles {
    pub files: BTreeMap<String, Vec<u8>>,
}

impl FileSource for RecordedFiles {
    fn read(&self, name: &str, _resolved: &Path) -> std::io::Result<Vec<u8>> {
        self.files.get(name).cloned().ok_or_else(|| {
            std::io::Error::new(
                std::io::ErrorKind::NotFound,
                format!("`{name}` is not recorded in the log (a replayed diagram can only load the files the original run loaded)"),
            )
        })
    }
}
