//! Reading a dynaplan log back: a streaming pass over the file (memory bounded by one chunk
//! plus what is collected), strict for complete files, tolerant for truncated ones.

use crate::schema::SchemaKind;
use crate::writer::{FORMAT_METADATA, RUN_METADATA};
use crate::{RecordError, step_of_decision_time, topic};
use dynaplan_core::episode::StepRecord;
use dynaplan_core::trajectory::{PerturbLevel, Trajectory};
use mcap::records::{MessageHeader, Record};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use serde::Deserialize;
use serde_json::Value;
use serde_json::value::RawValue;
use std::collections::{BTreeMap, HashMap};
use std::io::Read;
use std::path::{Path, PathBuf};

/// How to read a log.
#[derive(Clone, Debug)]
pub struct ReadOptions {
    /// Accept a file that ends early (no footer, a cut record): return what the complete
    /// chunks before the cut hold and set [`LogContents::truncated`].
    pub tolerant: bool,
    /// Decode the context images (they are most of a log's bytes).
    pub images: bool,
}

impl Default for ReadOptions {
    fn default() -> Self {
        Self {
            tolerant: false,
            images: true,
        }
    }
}

/// A channel and how many messages were read from it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ChannelInfo {
    pub id: u16,
    pub topic: String,
    /// Schema name (`foxglove.SceneUpdate`, `dynaplan.Step`, ...).
    pub schema: String,
    pub message_encoding: String,
    /// The episode of a per-episode channel (from the channel metadata).
    pub episode: Option<u64>,
    pub messages: u64,
}

/// A finished episode as logged on `/episodes`.
#[derive(Clone, Debug, PartialEq)]
pub struct LoggedEpisode {
    pub trajectory: Trajectory,
    /// The trajectory's JSON exactly as it was written: one `trajectories.jsonl` line (without
    /// the newline).
    pub json: String,
}

/// What an episode's start message says.
#[derive(Clone, Debug, PartialEq, Eq, Deserialize)]
pub struct EpisodeStartInfo {
    pub episode: u64,
    pub seed: u64,
    pub combo: usize,
    pub task: String,
    pub scene: String,
    pub max_steps: u32,
    /// Digest of the grounded initial state.
    pub state_hash: String,
}

/// A planner context with its images.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LoggedContext {
    pub json: Value,
    pub semantic_map: Option<Vec<u8>>,
    pub egocentric: Option<Vec<u8>>,
}

/// Everything [`read_log`] collects.
#[derive(Clone, Debug, Default)]
pub struct LogContents {
    /// The run description written by the recorder (the `dynaplan.run` metadata's `json`).
    pub meta: Value,
    /// The `dynaplan.format` metadata (layout version, ...).
    pub format: BTreeMap<String, String>,
    /// Finished episodes (from `/episodes`), sorted by episode index.
    pub episodes: Vec<LoggedEpisode>,
    /// Every episode that started, by index (finished or not).
    pub starts: BTreeMap<u64, EpisodeStartInfo>,
    /// Step records per episode as written step by step (also for unfinished episodes).
    pub steps: BTreeMap<u64, Vec<StepRecord>>,
    /// Per episode: `(0, digest of the initial state)` then `(step, state_hash)` per step.
    pub state_hashes: BTreeMap<u64, Vec<(u32, String)>>,
    /// Planner contexts by (episode, step they led to).
    pub contexts: BTreeMap<(u64, u32), LoggedContext>,
    /// Raw agent replies by (episode, step they proposed).
    pub replies: BTreeMap<(u64, u32), String>,
    /// Agent requests (without image bytes) by (episode, step).
    pub requests: BTreeMap<(u64, u32), Value>,
    /// Red-agent replies (text, served from cache) by (episode, slot step, execution level?).
    pub red_replies: BTreeMap<(u64, u32, bool), (String, bool)>,
    /// LLM guard replies (text, served from cache) by (episode, step reviewed).
    pub guard_replies: BTreeMap<(u64, u32), (String, bool)>,
    /// Channels sorted by topic, with message counts.
    pub channels: Vec<ChannelInfo>,
    pub messages: u64,
    /// Complete chunks read.
    pub chunks: u64,
    /// The file ended early; only complete chunks before the cut were read.
    pub truncated: bool,
    /// Where and how the file is damaged, when reading stopped at a record that is all there
    /// but invalid (a chunk whose CRC or contents do not check out), rather than at the end of
    /// a file cut short. Only the complete chunks before it were read.
    pub damage: Option<String>,
    /// Bytes of the file covered by complete records.
    pub valid_bytes: u64,
}

impl LogContents {
    /// The finished episodes' trajectories, in episode order.
    pub fn trajectories(&self) -> Vec<&Trajectory> {
        self.episodes.iter().map(|e| &e.trajectory).collect()
    }

    /// `trajectories.jsonl` regenerated from the log: byte-identical to the run's own.
    pub fn trajectories_jsonl(&self) -> String {
        let mut s = String::new();
        for e in &self.episodes {
            s.push_str(&e.json);
            s.push('\n');
        }
        s
    }

    pub fn channel(&self, topic: &str) -> Option<&ChannelInfo> {
        self.channels.iter().find(|c| c.topic == topic)
    }

    /// Message count of a topic (0 if absent).
    pub fn count(&self, topic: &str) -> u64 {
        self.channel(topic).map_or(0, |c| c.messages)
    }

    /// Episodes that started but have no summary (cut off by a crash or truncation).
    pub fn unfinished(&self) -> Vec<u64> {
        self.starts
            .keys()
            .copied()
            .filter(|i| {
                self.episodes
                    .binary_search_by_key(i, |e| e.trajectory.episode)
                    .is_err()
            })
            .collect()
    }
}

/// Read a complete log (footer and summary present; counts checked against the statistics).
pub fn read_log(path: impl AsRef<Path>) -> Result<LogContents, RecordError> {
    read_log_with(path, &ReadOptions::default())
}

/// Read a log that may have been cut (a killed run): everything the complete chunks before the
/// cut hold. [`LogContents::truncated`] says whether it was.
pub fn read_log_partial(path: impl AsRef<Path>) -> Result<LogContents, RecordError> {
    read_log_with(
        path,
        &ReadOptions {
            tolerant: true,
            ..Default::default()
        },
    )
}

/// The run description of a log (its `dynaplan.run` metadata) without reading the rest: the
/// recorder writes it right after the header, so this stops at the first other record. `None`
/// when the log has no run description before its first chunk or message.
pub fn read_run_meta(path: impl AsRef<Path>) -> Result<Option<Value>, RecordError> {
    let path = path.as_ref();
    let mut file = std::fs::File::open(path).map_err(|e| RecordError::io(path, e))?;
    let len = file.metadata().map_err(|e| RecordError::io(path, e))?.len();
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_emit_chunks(true)
            .with_skip_end_magic(true)
            .with_record_length_limit(len as usize),
    );
    while let Some(ev) = reader.next_event() {
        match ev.map_err(|e| RecordError::mcap(path, e))? {
            LinearReadEvent::ReadRequest(n) => {
                let buf = reader.insert(n);
                let got = file.read(buf).map_err(|e| RecordError::io(path, e))?;
                reader.notify_read(got);
                if got == 0 {
                    return Ok(None);
                }
            }
            LinearReadEvent::Record { data, opcode } => {
                match mcap::parse_record(opcode, data).map_err(|e| RecordError::mcap(path, e))? {
                    Record::Header(_) => {}
                    Record::Metadata(m) if m.name == RUN_METADATA => {
                        let json = m.metadata.get("json").map(String::as_str).unwrap_or("null");
                        let v = serde_json::from_str(json)
                            .map_err(|e| RecordError::format(path, format!("run metadata: {e}")))?;
                        return Ok(Some(v));
                    }
                    Record::Metadata(_) => {}
                    _ => return Ok(None),
                }
            }
        }
    }
    Ok(None)
}

/// (semantic map, egocentric view) PNG bytes of one step.
type StepImages = (Option<Vec<u8>>, Option<Vec<u8>>);

struct ChannelEntry {
    info: ChannelInfo,
    kind: Option<SchemaKind>,
}

/// A visitor of every message: its channel, log time and raw (decompressed) payload.
pub type MessageVisitor<'v> = dyn FnMut(&ChannelInfo, u64, &[u8]) + 'v;

/// The crate's own visitor: the whole message header (log and publish time, sequence).
pub(crate) type RawVisitor<'v> = dyn FnMut(&ChannelInfo, &MessageHeader, &[u8]) + 'v;

struct Collector<'v> {
    path: PathBuf,
    visitor: Option<&'v mut RawVisitor<'v>>,
    images: bool,
    out: LogContents,
    schemas: HashMap<u16, String>,
    channels: HashMap<u16, ChannelEntry>,
    episodes: BTreeMap<u64, LoggedEpisode>,
    images_by_step: BTreeMap<(u64, u32), StepImages>,
    in_summary: bool,
    saw_footer: bool,
    statistics: Option<u64>,
}

#[derive(Deserialize)]
struct EpisodeIn<'a> {
    episode: u64,
    #[serde(borrow)]
    trajectory: &'a RawValue,
}

#[derive(Deserialize)]
struct StepIn {
    episode: u64,
    #[serde(flatten)]
    record: StepRecord,
}

#[derive(Deserialize)]
struct ContextIn {
    episode: u64,
    step: u32,
    context: Value,
}

#[derive(Deserialize)]
struct AgentIn {
    episode: u64,
    step: u32,
    request: Option<Value>,
    reply: String,
}

#[derive(Deserialize)]
struct RedIn {
    episode: u64,
    step: u32,
    level: PerturbLevel,
    reply: String,
    #[serde(default)]
    cached: bool,
}

#[derive(Deserialize)]
struct GuardAgentIn {
    episode: u64,
    step: u32,
    reply: String,
    #[serde(default)]
    cached: bool,
}

#[derive(Deserialize)]
struct ImageIn<'a> {
    #[serde(borrow)]
    data: std::borrow::Cow<'a, str>,
}

impl Collector<'_> {
    fn bad(&self, what: impl std::fmt::Display) -> RecordError {
        RecordError::format(&self.path, what.to_string())
    }

    fn record(&mut self, rec: Record<'_>) -> Result<(), RecordError> {
        match rec {
            Record::Schema { header, .. } => {
                self.schemas.insert(header.id, header.name);
            }
            Record::Channel(c) => {
                if self.channels.contains_key(&c.id) {
                    return Ok(());
                }
                let schema = self.schemas.get(&c.schema_id).cloned().unwrap_or_default();
                let kind = SchemaKind::from_name(&schema);
                if let Some(expected) = crate::channels::channel_for(&c.topic)
                    && expected.schema.name() != schema
                {
                    return Err(self.bad(format!(
                        "channel {} has schema `{schema}`, expected `{}`",
                        c.topic,
                        expected.schema.name()
                    )));
                }
                let episode = c.metadata.get("episode").and_then(|e| e.parse().ok());
                self.channels.insert(
                    c.id,
                    ChannelEntry {
                        info: ChannelInfo {
                            id: c.id,
                            topic: c.topic,
                            schema,
                            message_encoding: c.message_encoding,
                            episode,
                            messages: 0,
                        },
                        kind,
                    },
                );
            }
            Record::Message { header, data } => {
                if self.in_summary {
                    return Err(self.bad("message after the data section"));
                }
                self.message(&header, &data)?;
            }
            Record::Metadata(m) => {
                if m.name == RUN_METADATA {
                    let json = m.metadata.get("json").map(String::as_str).unwrap_or("null");
                    self.out.meta = serde_json::from_str(json)
                        .map_err(|e| self.bad(format!("run metadata: {e}")))?;
                } else if m.name == FORMAT_METADATA {
                    self.out.format = m.metadata;
                }
            }
            Record::DataEnd(_) => self.in_summary = true,
            Record::Statistics(s) => self.statistics = Some(s.message_count),
            Record::Footer(_) => self.saw_footer = true,
            _ => {}
        }
        Ok(())
    }

    fn message(&mut self, header: &MessageHeader, data: &[u8]) -> Result<(), RecordError> {
        let (channel, log_time) = (header.channel_id, header.log_time);
        let Some(ch) = self.channels.get_mut(&channel) else {
            return Err(self.bad(format!("message on unknown channel {channel}")));
        };
        ch.info.messages += 1;
        self.out.messages += 1;
        if let Some(v) = self.visitor.as_mut() {
            v(&ch.info, header, data);
        }
        let kind = ch.kind;
        let ch_episode = ch.info.episode;
        let topic = ch.info.topic.clone();
        let parse_err = |e: serde_json::Error| {
            RecordError::format(
                &self.path,
                format!("{topic}: bad message at {log_time}: {e}"),
            )
        };
        match kind {
            Some(SchemaKind::Episode) => {
                let m: EpisodeIn = serde_json::from_slice(data).map_err(parse_err)?;
                let json = m.trajectory.get().to_string();
                let trajectory: Trajectory = serde_json::from_str(&json).map_err(parse_err)?;
                if trajectory.episode != m.episode {
                    return Err(self.bad(format!(
                        "{topic}: summary of episode {} holds episode {}",
                        m.episode, trajectory.episode
                    )));
                }
                self.episodes
                    .insert(m.episode, LoggedEpisode { trajectory, json });
            }
            Some(SchemaKind::EpisodeStart) => {
                let m: EpisodeStartInfo = serde_json::from_slice(data).map_err(parse_err)?;
                self.out.starts.insert(m.episode, m);
            }
            Some(SchemaKind::Step) => {
                let m: StepIn = serde_json::from_slice(data).map_err(parse_err)?;
                self.out.steps.entry(m.episode).or_default().push(m.record);
            }
            Some(SchemaKind::Context) => {
                let m: ContextIn = serde_json::from_slice(data).map_err(parse_err)?;
                self.out.contexts.insert(
                    (m.episode, m.step),
                    LoggedContext {
                        json: m.context,
                        ..Default::default()
                    },
                );
            }
            Some(SchemaKind::AgentExchange) => {
                let m: AgentIn = serde_json::from_slice(data).map_err(parse_err)?;
                self.out.replies.insert((m.episode, m.step), m.reply);
                if let Some(r) = m.request {
                    self.out.requests.insert((m.episode, m.step), r);
                }
            }
            Some(SchemaKind::GuardExchange) => {
                let m: GuardAgentIn = serde_json::from_slice(data).map_err(parse_err)?;
                self.out
                    .guard_replies
                    .insert((m.episode, m.step), (m.reply, m.cached));
            }
            Some(SchemaKind::RedExchange) => {
                let m: RedIn = serde_json::from_slice(data).map_err(parse_err)?;
                self.out.red_replies.insert(
                    (m.episode, m.step, m.level == PerturbLevel::Execution),
                    (m.reply, m.cached),
                );
            }
            Some(SchemaKind::CompressedImage) if self.images => {
                let Some(ep) = ch_episode else {
                    return Ok(());
                };
                let m: ImageIn = serde_json::from_slice(data).map_err(parse_err)?;
                let bytes = crate::foxglove::CompressedImage {
                    timestamp: Default::default(),
                    frame_id: String::new(),
                    data: m.data.into_owned(),
                    format: String::new(),
                }
                .bytes()
                .map_err(|e| self.bad(format!("{topic}: image data: {e}")))?;
                let slot = self
                    .images_by_step
                    .entry((ep, step_of_decision_time(log_time)))
                    .or_default();
                if topic.ends_with(topic::SEMANTIC_MAP) {
                    slot.0 = Some(bytes);
                } else if topic.ends_with(topic::EGOCENTRIC) {
                    slot.1 = Some(bytes);
                }
            }
            _ => {}
        }
        Ok(())
    }

    fn finish(mut self) -> LogContents {
        for (k, (map, ego)) in std::mem::take(&mut self.images_by_step) {
            let c = self.out.contexts.entry(k).or_default();
            c.semantic_map = map;
            c.egocentric = ego;
        }
        let mut out = self.out;
        out.episodes = self.episodes.into_values().collect();
        let mut channels: Vec<ChannelInfo> = self.channels.into_values().map(|c| c.info).collect();
        channels.sort_by(|a, b| a.topic.cmp(&b.topic));
        out.channels = channels;
        for steps in out.steps.values_mut() {
            steps.sort_by_key(|s| s.step);
        }
        let eps: std::collections::BTreeSet<u64> =
            out.starts.keys().chain(out.steps.keys()).copied().collect();
        for ep in eps {
            let mut v = vec![];
            if let Some(s) = out.starts.get(&ep) {
                v.push((0, s.state_hash.clone()));
            }
            for s in out.steps.get(&ep).into_iter().flatten() {
                v.push((s.step, s.state_hash.clone()));
            }
            out.state_hashes.insert(ep, v);
        }
        out
    }
}

/// Read a log with explicit options.
pub fn read_log_with(
    path: impl AsRef<Path>,
    opts: &ReadOptions,
) -> Result<LogContents, RecordError> {
    read(path.as_ref(), opts, None)
}

/// Read a log and also hand every message's raw JSON payload to `visit` (in file order) —
/// for checks and tools that need more than [`LogContents`] keeps.
pub fn visit_messages(
    path: impl AsRef<Path>,
    opts: &ReadOptions,
    mut visit: impl FnMut(&ChannelInfo, u64, &[u8]),
) -> Result<LogContents, RecordError> {
    let mut raw = |c: &ChannelInfo, h: &MessageHeader, d: &[u8]| visit(c, h.log_time, d);
    read(path.as_ref(), opts, Some(&mut raw))
}

/// [`visit_messages`] with the whole message header.
pub(crate) fn visit_raw(
    path: &Path,
    opts: &ReadOptions,
    mut visit: impl FnMut(&ChannelInfo, &MessageHeader, &[u8]),
) -> Result<LogContents, RecordError> {
    read(path, opts, Some(&mut visit))
}

/// Largest uncompressed size a chunk of `compressed` bytes may declare: 1024 times its
/// compressed size (zstd reaches that only on degenerate input; the writer's chunks are
/// [`CHUNK_SIZE`](crate::CHUNK_SIZE) of JSON and PNG), and never less than 64 MiB.
pub(crate) fn chunk_size_limit(compressed: u64) -> u64 {
    compressed.saturating_mul(1024).max(64 << 20)
}

/// The records of one chunk record (`body`: the chunk record without opcode and length), read
/// by a linear reader whose record length limit is `limit`: the declared uncompressed size and
/// every record inside must fit, so no damaged length field can make it allocate more.
fn decode_chunk(body: &[u8], limit: u64) -> Result<Vec<Record<'static>>, mcap::McapError> {
    let mut stream = Vec::with_capacity(9 + body.len());
    stream.push(mcap::records::op::CHUNK);
    stream.extend_from_slice(&(body.len() as u64).to_le_bytes());
    stream.extend_from_slice(body);
    let limit = usize::try_from(limit)
        .unwrap_or(usize::MAX)
        .max(stream.len());
    // The CRC is checked before any record is handed out (zstd alone misses some flips).
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_start_magic(true)
            .with_skip_end_magic(true)
            .with_validate_chunk_crcs(true)
            .with_prevalidate_chunk_crcs(true)
            .with_record_length_limit(limit),
    );
    let mut rest = &stream[..];
    let mut out = vec![];
    while let Some(ev) = reader.next_event() {
        match ev? {
            LinearReadEvent::ReadRequest(n) => {
                let k = n.min(rest.len());
                reader.insert(k).copy_from_slice(&rest[..k]);
                reader.notify_read(k);
                rest = &rest[k..];
            }
            LinearReadEvent::Record { data, opcode } => {
                out.push(mcap::parse_record(opcode, data)?.into_owned());
            }
        }
    }
    Ok(out)
}

/// The records of the chunk at byte `at` (raw record body `raw`), or why it is damaged. The
/// declared size is bounded before decompressing, and the whole chunk is decoded and its CRC
/// checked before any of it is used: a damaged chunk is the cut, never half an episode.
fn chunk_records(
    uncompressed: u64,
    compressed: usize,
    raw: &[u8],
    at: u64,
) -> Result<Vec<Record<'static>>, String> {
    let limit = chunk_size_limit(compressed as u64);
    if uncompressed > limit {
        return Err(format!(
            "bad chunk at byte {at}: it declares {uncompressed} bytes uncompressed from \
             {compressed} compressed (at most {limit} expected; damaged chunk header?)"
        ));
    }
    decode_chunk(raw, limit).map_err(|e| format!("bad chunk at byte {at}: {e}"))
}

fn read<'v>(
    path: &Path,
    opts: &ReadOptions,
    visitor: Option<&'v mut RawVisitor<'v>>,
) -> Result<LogContents, RecordError> {
    let mut file = std::fs::File::open(path).map_err(|e| RecordError::io(path, e))?;
    let len = file.metadata().map_err(|e| RecordError::io(path, e))?.len();
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_emit_chunks(true)
            .with_skip_end_magic(opts.tolerant)
            .with_record_length_limit(len as usize),
    );
    let mut c = Collector {
        path: path.to_path_buf(),
        visitor,
        images: opts.images,
        out: LogContents::default(),
        schemas: HashMap::new(),
        channels: HashMap::new(),
        episodes: BTreeMap::new(),
        images_by_step: BTreeMap::new(),
        in_summary: false,
        saw_footer: false,
        statistics: None,
    };
    // The 8 magic bytes precede the first record.
    let mut valid = 8u64;
    let mut cut: Option<String> = None;
    // Reading stopped at a complete but invalid record (see `LogContents::damage`).
    let mut damaged = false;
    while let Some(ev) = reader.next_event() {
        match ev {
            Ok(LinearReadEvent::ReadRequest(n)) => {
                let buf = reader.insert(n);
                let got = file.read(buf).map_err(|e| RecordError::io(path, e))?;
                reader.notify_read(got);
            }
            Ok(LinearReadEvent::Record { data, opcode }) => {
                let size = 9 + data.len() as u64;
                let raw_chunk = (opcode == mcap::records::op::CHUNK).then(|| data.to_vec());
                let rec = match mcap::parse_record(opcode, data) {
                    Ok(r) => r,
                    Err(e) => {
                        cut = Some(format!("bad record at byte {valid}: {e}"));
                        damaged = true;
                        break;
                    }
                };
                if let Record::Chunk { header, data } = rec {
                    let raw = raw_chunk.as_deref().unwrap_or_default();
                    match chunk_records(header.uncompressed_size, data.len(), raw, valid) {
                        Ok(records) => {
                            for r in records {
                                c.record(r)?;
                            }
                            if !c.in_summary {
                                c.out.chunks += 1;
                            }
                        }
                        Err(why) => {
                            cut = Some(why);
                            damaged = true;
                            break;
                        }
                    }
                } else {
                    c.record(rec)?;
                }
                valid += size;
                if c.saw_footer {
                    break;
                }
            }
            Err(e) => {
                cut = Some(format!("{e} after byte {valid}"));
                break;
            }
        }
    }
    // The closing magic (8 bytes) must follow the footer too: a file cut inside it is cut.
    let complete = cut.is_none() && c.saw_footer && len >= valid + 8;
    if !opts.tolerant {
        if let Some(why) = cut {
            return Err(RecordError::format(
                path,
                format!("not a complete log: {why}"),
            ));
        }
        if !c.saw_footer {
            return Err(RecordError::format(path, "not a complete log: no footer"));
        }
        if !complete {
            return Err(RecordError::format(
                path,
                "not a complete log: cut inside the closing magic bytes",
            ));
        }
        if let Some(n) = c.statistics
            && n != c.out.messages
        {
            return Err(RecordError::format(
                path,
                format!(
                    "statistics count {n} messages, the data section holds {}",
                    c.out.messages
                ),
            ));
        }
    }
    let mut out = c.finish();
    out.truncated = !complete;
    out.damage = if damaged { cut } else { None };
    out.valid_bytes = valid.min(len);
    Ok(out)
}
