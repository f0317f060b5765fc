//! Reading rexy logs back: channels with their counts and time ranges, messages in file order,
//! metadata records, and the recorded files (a [`FileSource`] for replaying the diagram).
//!
//! A log that was never finished (the process was killed) has no summary; it is read
//! linearly up to the last complete chunk, and [`LogFile::for_each_message`] says where
//! reading stopped.

use crate::error::LogError;
use crate::recorder::{META_DIAGRAM, META_PLUGINS, META_RUN, META_STATS};
use mcap::Summary;
use mcap::parse_record;
use mcap::read::{LinearReader as RecordReader, Options};
use mcap::records::Record;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use rexy_runtime::block::FileSource;
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

/// The largest record accepted inside a chunk (or the file's size, if larger): a damaged
/// length field beyond it ends reading instead of allocating.
const RECORD_LIMIT: usize = 64 << 20;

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

    /// The summary section, present in a finished file.
    pub fn summary(&self) -> Option<Summary> {
        Summary::read(&self.bytes).ok().flatten()
    }

    /// True when the file has its summary (it was finished cleanly).
    pub fn finished(&self) -> bool {
        self.summary().is_some()
    }

    /// Walks every record in file order (chunks decompressed), calling `on_channel` for each
    /// new channel and `on_msg` for each message. Returns `Some(why)` when reading stopped
    /// early (a truncated or damaged file: everything before is delivered).
    ///
    /// Built on the sans-IO reader with a record length limit, so a damaged length field
    /// cannot make the reader allocate without bound.
    fn walk(
        &self,
        on_channel: &mut dyn FnMut(&ChannelInfo),
        on_msg: &mut dyn FnMut(&Msg<'_>) -> Result<(), LogError>,
    ) -> Result<Option<String>, LogError> {
        let limit = self.bytes.len().max(RECORD_LIMIT);
        let mut reader = LinearReader::new_with_options(
            LinearReaderOptions::default().with_skip_end_magic(true).with_record_length_limit(limit),
        );
        let mut rest: &[u8] = &self.bytes;
        let mut schemas: HashMap<u16, (String, String, Vec<u8>)> = HashMap::new();
        let mut channels: HashMap<u16, ChannelInfo> = HashMap::new();
        while let Some(event) = reader.next_event() {
            match event {
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    let n = need.min(rest.len());
                    if n == 0 {
                        return Ok(Some("the file ends in the middle of a record".into()));
                    }
                    reader.insert(n).copy_from_slice(&rest[..n]);
                    reader.notify_read(n);
                    rest = &rest[n..];
                }
                Ok(LinearReadEvent::Record { data, opcode }) => match parse_record(opcode, data) {
                    Ok(Record::Schema { header, data }) => {
                        schemas.entry(header.id).or_insert((header.name, header.encoding, data.into_owned()));
                    }
                    Ok(Record::Channel(c)) => {
                        if channels.contains_key(&c.id) {
                            continue;
                        }
                        let (name, encoding, schema) = schemas.get(&c.schema_id).cloned().unwrap_or_default();
                        let info = ChannelInfo {
                            id: c.id,
                            topic: c.topic,
                            schema_name: name,
                            schema_encoding: encoding,
                            message_encoding: c.message_encoding,
                            schema,
                            count: 0,
                            first_ns: None,
                            last_ns: None,
                        };
                        on_channel(&info);
                        channels.insert(c.id, info);
                    }
                    Ok(Record::Message { header, data }) => {
                        let Some(c) = channels.get(&header.channel_id) else {
                            return Ok(Some(format!("a message on unknown channel {}", header.channel_id)));
                        };
                        on_msg(&Msg {
                            channel_id: header.channel_id,
                            topic: &c.topic,
                            log_time: header.log_time,
                            publish_time: header.publish_time,
                            sequence: header.sequence,
                            data: &data,
                        })?;
                    }
                    Ok(Record::DataEnd(_)) | Ok(Record::Footer(_)) => return Ok(None),
                    Ok(_) => {}
                    Err(e) => return Ok(Some(e.to_string())),
                },
                Err(e) => return Ok(Some(e.to_string())),
            }
        }
        Ok(None)
    }

    /// Calls `f` for every message in file order (log time increases per channel). Returns
    /// `None` after the whole file, or `Some(why)` when reading stopped early (a truncated
    /// file: everything before is delivered).
    pub fn for_each_message(
        &self,
        mut f: impl FnMut(&Msg<'_>) -> Result<(), LogError>,
    ) -> Result<Option<String>, LogError> {
        self.walk(&mut |_| {}, &mut f)
    }

    /// Every channel with its message count and time range (from reading every message).
    pub fn channels(&self) -> Result<(Vec<ChannelInfo>, Option<String>), LogError> {
        let mut by_id: BTreeMap<u16, ChannelInfo> = BTreeMap::new();
        let mut seen: Vec<ChannelInfo> = Vec::new();
        let mut counts: BTreeMap<u16, (u64, u64, u64)> = BTreeMap::new();
        let stop = self.walk(&mut |c| seen.push(c.clone()), &mut |m| {
            let e = counts.entry(m.channel_id).or_insert((0, u64::MAX, 0));
            e.0 += 1;
            e.1 = e.1.min(m.log_time);
            e.2 = e.2.max(m.log_time);
            Ok(())
        })?;
        for c in seen {
            by_id.entry(c.id).or_insert(c);
        }
        // Channels only in the summary (none in practice: rexy writes channels before messages).
        if let Some(s) = self.summary() {
            for c in s.channels.values() {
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
        }
        for (id, (n, first, last)) in counts {
            if let Some(c) = by_id.get_mut(&id) {
                c.count = n;
                c.first_ns = Some(first);
                c.last_ns = Some(last);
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
        let Ok(reader) = RecordReader::new_with_options(&self.bytes, Options::IgnoreEndMagic.into()) else {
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

    /// The plugin libraries the run loaded, in load order (empty when none).
    pub fn plugins(&self) -> Vec<RecordedPlugin> {
        let Some(m) = self.meta(META_PLUGINS) else { return Vec::new() };
        let mut v: Vec<(usize, RecordedPlugin)> = m
            .iter()
            .filter_map(|(k, json)| {
                let j: serde_json::Value = serde_json::from_str(json).ok()?;
                let s = |key: &str| j.get(key).and_then(|x| x.as_str()).unwrap_or_default().to_string();
                let p = RecordedPlugin {
                    path: PathBuf::from(s("path")),
                    source: s("source"),
                    from_diagram: j.get("from_diagram").and_then(|x| x.as_bool()).unwrap_or(false),
                    name: s("name"),
                    sha256: s("sha256"),
                };
                Some((k.parse().ok()?, p))
            })
            .collect();
        v.sort_by_key(|(i, _)| *i);
        v.into_iter().map(|(_, p)| p).collect()
    }

    /// A [`FileSource`] serving the recorded files by the name the diagram used, and the
    /// diagram's plugins from the paths the run loaded them from.
    pub fn recorded_files(&self) -> RecordedFiles {
        RecordedFiles {
            files: self.files().into_iter().map(|f| (f.name, f.data)).collect(),
            plugins: self.plugins().into_iter().filter(|p| p.from_diagram).map(|p| (p.source, p.path)).collect(),
        }
    }
}

/// A plugin library as a log records it.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedPlugin {
    /// The library's absolute path when the run loaded it.
    pub path: PathBuf,
    /// How it was named: the `--plugin` argument or the diagram's `plugins` entry.
    pub source: String,
    pub from_diagram: bool,
    pub name: String,
    /// SHA-256 of the library when the run loaded it, in hex.
    pub sha256: String,
}

/// The files recorded in a log, served to a diagram being reloaded for replay.
#[derive(Debug, Clone, Default)]
pub struct RecordedFiles {
    pub files: BTreeMap<String, Vec<u8>>,
    /// The diagram's plugin entries and the libraries the run loaded for them.
    pub plugins: BTreeMap<String, PathBuf>,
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

    fn plugin_path(&self, name: &str, resolved: &Path) -> PathBuf {
        self.plugins.get(name).cloned().unwrap_or_else(|| resolved.to_path_buf())
    }
}
