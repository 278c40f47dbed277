//! Crash resume: the episodes an interrupted log finished, and carrying them into a new log.
//!
//! A resumed run opens a new log and, before recording anything else, copies every message of
//! the old log's finished episodes into it (same topics, schemas, times, file order). Together
//! with the episodes the resumed run records, the new file is then a complete log of the run.

use crate::read::{self, ChannelInfo, LogContents, ReadOptions};
use crate::schema::SchemaKind;
use crate::writer::{FORMAT_VERSION, LogWriter};
use crate::{END_OFFSET_NS, EPISODES_TOPIC, RecordError, STEP_NS, topic};
use serde::Deserialize;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Name of the metadata record of a resumed log: `from` (the interrupted log, as given) and
/// `episodes` (the carried episode indexes, comma-separated).
pub const RESUME_METADATA: &str = "dynaplan.resume";

/// Finished episodes of an interrupted log to copy into a new one (see
/// [`RecordPlugin::carry`](crate::RecordPlugin::carry)).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct CarryOver {
    /// The interrupted log (complete or cut). Must not be the new log's path.
    pub from: PathBuf,
    /// Episodes to copy. Each must be finished in `from` (see [`finished_episodes`]).
    pub episodes: BTreeSet<u64>,
}

impl CarryOver {
    /// Carry every finished episode of `from`; also returns what [`finished_episodes`] read.
    pub fn finished_in(from: impl Into<PathBuf>) -> Result<(Self, LogContents), RecordError> {
        let from = from.into();
        let (contents, episodes) = finished_episodes(&from)?;
        Ok((Self { from, episodes }, contents))
    }
}

/// Read a possibly truncated log tolerantly and return it with the set of its finished
/// episodes: those whose `/episodes` summary and closing `log` line (both written by
/// `episode_finished`) are in complete chunks. Every other message of such an episode comes
/// before them in the file, so a finished episode is complete.
///
/// The contents are read without image bytes, and `contents.episodes` is narrowed to the
/// finished set (so `contents.unfinished()` lists every started episode that must run again).
/// Errors: the file cannot be read at all (for example cut inside its header), it holds two
/// summaries of one episode, or it has finished episodes but another layout version.
pub fn finished_episodes(
    path: impl AsRef<Path>,
) -> Result<(LogContents, BTreeSet<u64>), RecordError> {
    let path = path.as_ref();
    let mut ends = Ends::default();
    let mut contents = read::visit_raw(path, &lean(), |ch, h, data| {
        ends.see(ch, h.log_time, data);
    })?;
    let finished = ends.finished(path)?;
    if !finished.is_empty() {
        check_format(path, &contents)?;
    }
    contents
        .episodes
        .retain(|e| finished.contains(&e.trajectory.episode));
    Ok((contents, finished))
}

fn lean() -> ReadOptions {
    ReadOptions {
        tolerant: true,
        images: false,
    }
}

fn check_format(path: &Path, contents: &LogContents) -> Result<(), RecordError> {
    match contents.format.get("version").map(String::as_str) {
        Some(FORMAT_VERSION) => Ok(()),
        v => Err(RecordError::format(
            path,
            format!(
                "log layout version {v:?}, this build writes {FORMAT_VERSION:?}: its episodes \
                 cannot be carried over"
            ),
        )),
    }
}

/// The episode a per-episode topic (`/ep/<index>/...`) belongs to.
fn topic_episode(topic: &str) -> Option<u64> {
    let rest = topic.strip_prefix("/ep/")?;
    let (index, _) = rest.split_once('/')?;
    if index.is_empty() || !index.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    index.parse().ok()
}

#[derive(Deserialize)]
struct SummaryEpisode {
    episode: u64,
}

/// Tracks the end-of-episode messages seen in a log.
#[derive(Default)]
struct Ends {
    /// Log time of each episode's `/episodes` summary.
    summaries: BTreeMap<u64, u64>,
    /// An episode with a second summary.
    duplicate: Option<u64>,
    /// (episode, log time) of the per-episode `log` lines at an end-of-episode time.
    closing: BTreeSet<(u64, u64)>,
}

impl Ends {
    /// Note one message; returns the episode it belongs to (None: a run-level message).
    fn see(&mut self, ch: &ChannelInfo, log_time: u64, data: &[u8]) -> Option<u64> {
        if ch.topic == EPISODES_TOPIC {
            // A summary that does not parse fails the whole read right after this call.
            let ep = serde_json::from_slice::<SummaryEpisode>(data).ok()?.episode;
            if self.summaries.insert(ep, log_time).is_some() {
                self.duplicate.get_or_insert(ep);
            }
            return Some(ep);
        }
        let ep = ch.episode.or_else(|| topic_episode(&ch.topic))?;
        if ch.topic.ends_with(&format!("/{}", topic::LOG)) && log_time % STEP_NS == END_OFFSET_NS {
            self.closing.insert((ep, log_time));
        }
        Some(ep)
    }

    fn finished(&self, path: &Path) -> Result<BTreeSet<u64>, RecordError> {
        if let Some(ep) = self.duplicate {
            return Err(RecordError::format(
                path,
                format!("two {EPISODES_TOPIC} summaries of episode {ep}"),
            ));
        }
        Ok(self
            .summaries
            .iter()
            .filter(|&(&ep, &t)| self.closing.contains(&(ep, t)))
            .map(|(&ep, _)| ep)
            .collect())
    }
}

/// Refuse a carry-over that cannot work, before the new log is created: `from` must exist and
/// must not be the file the new log would truncate.
pub(crate) fn check_paths(new: &Path, carry: &CarryOver) -> Result<(), RecordError> {
    let from = std::fs::metadata(&carry.from).map_err(|e| RecordError::io(&carry.from, e))?;
    if let Ok(to) = std::fs::metadata(new)
        && same_file(new, &carry.from, &to, &from)
    {
        return Err(RecordError::format(
            new,
            format!(
                "the new log is the log it resumes ({}): move the interrupted log aside first",
                carry.from.display()
            ),
        ));
    }
    Ok(())
}

#[cfg(unix)]
fn same_file(_: &Path, _: &Path, a: &std::fs::Metadata, b: &std::fs::Metadata) -> bool {
    use std::os::unix::fs::MetadataExt;
    (a.dev(), a.ino()) == (b.dev(), b.ino())
}

#[cfg(not(unix))]
fn same_file(a: &Path, b: &Path, _: &std::fs::Metadata, _: &std::fs::Metadata) -> bool {
    match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}

/// Copy the carried episodes of `carry.from` into the freshly created log `w` (in file order),
/// then end the chunk and sync. The channels created here are the writer's channels of those
/// topics, so nothing recorded later can collide with them.
pub(crate) fn carry_over(w: &mut LogWriter, carry: &CarryOver) -> Result<(), RecordError> {
    if carry.episodes.is_empty() {
        return Ok(());
    }
    let list: Vec<String> = carry.episodes.iter().map(u64::to_string).collect();
    w.metadata(
        RESUME_METADATA,
        BTreeMap::from([
            ("from".to_string(), carry.from.display().to_string()),
            ("episodes".to_string(), list.join(",")),
        ]),
    )?;
    let from = carry.from.as_path();
    let mut ends = Ends::default();
    let mut failed: Option<RecordError> = None;
    let contents = read::visit_raw(from, &lean(), |ch, h, data| {
        let Some(ep) = ends.see(ch, h.log_time, data) else {
            return;
        };
        if failed.is_some() || !carry.episodes.contains(&ep) {
            return;
        }
        let r = match SchemaKind::from_name(&ch.schema) {
            Some(kind) => {
                let episode = (ch.topic != EPISODES_TOPIC).then_some(ep);
                w.write_raw(&ch.topic, kind, episode, h.log_time, h.publish_time, data)
            }
            None => Err(RecordError::format(
                from,
                format!("{}: unknown schema {:?}", ch.topic, ch.schema),
            )),
        };
        if let Err(e) = r {
            failed = Some(e);
        }
    })?;
    if let Some(e) = failed {
        return Err(e);
    }
    check_format(from, &contents)?;
    let finished = ends.finished(from)?;
    let missing: Vec<String> = carry
        .episodes
        .difference(&finished)
        .map(u64::to_string)
        .collect();
    if !missing.is_empty() {
        return Err(RecordError::format(
            from,
            format!(
                "episode(s) {} not finished in this log: they cannot be carried over",
                missing.join(", ")
            ),
        ));
    }
    // The carried episodes sit in chunks of their own, complete on disk before anything new.
    w.flush_and_sync()
}

#[cfg(test)]
mod tests {
    use super::topic_episode;

    #[test]
    fn episode_topics_parse() {
        assert_eq!(topic_episode("/ep/000007/log"), Some(7));
        assert_eq!(topic_episode("/ep/1234567/image/egocentric"), Some(1234567));
        assert_eq!(topic_episode("/episodes"), None);
        assert_eq!(topic_episode("/ep/x1/log"), None);
        assert_eq!(topic_episode("/ep//log"), None);
        assert_eq!(topic_episode("/ep/000007"), None);
    }
}
