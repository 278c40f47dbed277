//! The MCAP writer: lazily created channels with JSON schemas, per-channel sequence numbers,
//! zstd chunks, and chunk-closing flushes.

use crate::schema::{MESSAGE_ENCODING, SCHEMA_ENCODING, SchemaKind};
use crate::{RecordError, RecordStats};
use mcap::records::{MessageHeader, Metadata};
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// Name of the metadata record holding the run description.
pub const RUN_METADATA: &str = "dynaplan.run";
/// Name of the metadata record describing the log layout.
pub const FORMAT_METADATA: &str = "dynaplan.format";
/// Version of the layout documented in `docs/mcap.md`.
pub const FORMAT_VERSION: &str = "1";
/// MCAP header profile (none of the well-known ones applies).
pub const PROFILE: &str = "";
/// Target uncompressed chunk size. Chunks also end at every finished episode.
pub const CHUNK_SIZE: u64 = 1 << 20;

struct ChannelState {
    id: u16,
    sequence: u32,
}

pub(crate) struct LogWriter {
    path: PathBuf,
    w: mcap::Writer<BufWriter<File>>,
    /// A second handle on the same file, to sync it to disk after a flush.
    sync: File,
    schemas: HashMap<SchemaKind, u16>,
    channels: HashMap<String, ChannelState>,
    messages: u64,
    buf: Vec<u8>,
}

impl LogWriter {
    pub(crate) fn create(path: &Path, meta: &serde_json::Value) -> Result<Self, RecordError> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| RecordError::io(path, e))?;
        }
        let file = File::create(path).map_err(|e| RecordError::io(path, e))?;
        let sync = file.try_clone().map_err(|e| RecordError::io(path, e))?;
        let w = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(CHUNK_SIZE))
            .profile(PROFILE)
            .library(concat!("dynaplan_record ", env!("CARGO_PKG_VERSION")))
            // The engine already keeps both cores busy; one compressor thread per writer.
            .compression_threads(0)
            .create(BufWriter::with_capacity(1 << 16, file))
            .map_err(|e| RecordError::mcap(path, e))?;
        let mut lw = Self {
            path: path.to_path_buf(),
            w,
            sync,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            messages: 0,
            buf: Vec::with_capacity(1 << 16),
        };
        lw.metadata(RUN_METADATA, run_metadata(meta))?;
        lw.metadata(
            FORMAT_METADATA,
            BTreeMap::from([
                ("version".to_string(), FORMAT_VERSION.to_string()),
                (
                    "time".to_string(),
                    "per-episode step clock: log_time = step x 1 s (ns)".to_string(),
                ),
                (
                    "topics".to_string(),
                    "/episodes, /ep/<index:06>/{start,step,context,agent,guard,perturbation,log,tf,scene,image/semantic_map,image/egocentric}".to_string(),
                ),
            ]),
        )?;
        lw.flush()?;
        Ok(lw)
    }

    pub(crate) fn path(&self) -> &Path {
        &self.path
    }

    pub(crate) fn metadata(
        &mut self,
        name: &str,
        map: BTreeMap<String, String>,
    ) -> Result<(), RecordError> {
        self.w
            .write_metadata(&Metadata {
                name: name.into(),
                metadata: map,
            })
            .map_err(|e| RecordError::mcap(&self.path, e))
    }

    fn channel(
        &mut self,
        topic: &str,
        kind: SchemaKind,
        episode: Option<u64>,
    ) -> Result<&mut ChannelState, RecordError> {
        if !self.channels.contains_key(topic) {
            match crate::channels::channel_for(topic) {
                Some(c) if c.schema == kind => {}
                other => {
                    return Err(RecordError::Format {
                        path: self.path.clone(),
                        message: format!(
                            "channel {topic} with schema {}: {}",
                            kind.name(),
                            match other {
                                Some(c) => format!("the channel table has {}", c.schema.name()),
                                None => "not in the channel table (record/src/channels.rs)".into(),
                            }
                        ),
                    });
                }
            }
            let schema = match self.schemas.get(&kind) {
                Some(&id) => id,
                None => {
                    let id = self
                        .w
                        .add_schema(kind.name(), SCHEMA_ENCODING, &kind.bytes())
                        .map_err(|e| RecordError::mcap(&self.path, e))?;
                    self.schemas.insert(kind, id);
                    id
                }
            };
            let mut meta = BTreeMap::new();
            if let Some(ep) = episode {
                meta.insert("episode".to_string(), ep.to_string());
            }
            let id = self
                .w
                .add_channel(schema, topic, MESSAGE_ENCODING, &meta)
                .map_err(|e| RecordError::mcap(&self.path, e))?;
            self.channels
                .insert(topic.to_string(), ChannelState { id, sequence: 0 });
        }
        Ok(self.channels.get_mut(topic).expect("inserted above"))
    }

    /// Write one JSON message; the channel is created on first use.
    pub(crate) fn write(
        &mut self,
        topic: &str,
        kind: SchemaKind,
        episode: Option<u64>,
        log_time: u64,
        msg: &impl Serialize,
    ) -> Result<(), RecordError> {
        let mut buf = std::mem::take(&mut self.buf);
        buf.clear();
        serde_json::to_writer(&mut buf, msg).map_err(|e| RecordError::Format {
            path: self.path.clone(),
            message: format!("serialising a {} message: {e}", kind.name()),
        })?;
        let r = self.write_raw(topic, kind, episode, log_time, log_time, &buf);
        self.buf = buf;
        r
    }

    /// Write an already serialised message (a message carried over from another log): same
    /// channel handling and sequence numbering as [`write`](Self::write), the given times.
    pub(crate) fn write_raw(
        &mut self,
        topic: &str,
        kind: SchemaKind,
        episode: Option<u64>,
        log_time: u64,
        publish_time: u64,
        data: &[u8],
    ) -> Result<(), RecordError> {
        let ch = self.channel(topic, kind, episode)?;
        let header = MessageHeader {
            channel_id: ch.id,
            sequence: ch.sequence,
            log_time,
            publish_time,
        };
        ch.sequence += 1;
        self.w
            .write_to_known_channel(&header, data)
            .map_err(|e| RecordError::mcap(&self.path, e))?;
        self.messages += 1;
        Ok(())
    }

    /// End the open chunk and flush it to the file: everything written so far is readable by a
    /// streaming reader even if the process dies right after.
    pub(crate) fn flush(&mut self) -> Result<(), RecordError> {
        self.w.flush().map_err(|e| RecordError::mcap(&self.path, e))
    }

    /// [`flush`](Self::flush), then sync the file's data to disk (survives a machine crash,
    /// not only a killed process).
    pub(crate) fn flush_and_sync(&mut self) -> Result<(), RecordError> {
        self.flush()?;
        self.sync
            .sync_data()
            .map_err(|e| RecordError::io(&self.path, e))
    }

    /// Write the summary section and footer, close the file.
    pub(crate) fn finish(mut self, episodes: u64) -> Result<RecordStats, RecordError> {
        self.w
            .finish()
            .map_err(|e| RecordError::mcap(&self.path, e))?;
        let path = self.path.clone();
        let channels = self.channels.len() as u64;
        let messages = self.messages;
        let schemas = self.schemas.len() as u64;
        let inner = self.w.into_inner();
        let file = inner
            .into_inner()
            .map_err(|e| RecordError::io(&path, e.error()))?;
        file.sync_all().map_err(|e| RecordError::io(&path, e))?;
        let bytes = file
            .metadata()
            .map_err(|e| RecordError::io(&path, e))?
            .len();
        Ok(RecordStats {
            messages,
            channels,
            episodes,
            schemas,
            bytes,
        })
    }
}

/// The run description as MCAP metadata: `json` holds the whole value; each top-level field
/// of an object is also given on its own (strings as they are, anything else as JSON) so
/// viewers that list metadata show it.
fn run_metadata(meta: &serde_json::Value) -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    m.insert(
        "json".to_string(),
        serde_json::to_string(meta).expect("JSON value serialises"),
    );
    if let Some(o) = meta.as_object() {
        for (k, v) in o {
            if k == "json" {
                continue;
            }
            let s = match v {
                serde_json::Value::String(s) => s.clone(),
                other => other.to_string(),
            };
            m.insert(k.clone(), s);
        }
    }
    m
}
