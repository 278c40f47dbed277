//! MCAP recording and reading of episodes (Foxglove conventions).

//!
//! One run is one MCAP file: zstd-compressed chunks, JSON messages with JSON Schemas, a
//! per-episode topic tree (`/ep/000007/...`) on a per-episode step clock, and one
//! `/episodes` message per finished episode carrying its full trajectory. `docs/mcap.md`
//! describes the layout.
//!
//! Integration contract used by the runner:
//! - [`RecordPlugin`] opens the file and adds the recording system to the `Record` set.
//! - [`episode_finished`] is called by the runner with each finished episode's trajectory; it
//!   writes the summary and closes the chunk, so a run killed afterwards still leaves that
//!   episode complete in the file.
//! - [`finish`] closes the file (writes the summary section and footer).
//!
//! Reading: [`read_log`] (a complete file) and [`read_log_partial`] (whatever complete chunks a
//! truncated file holds).
//!
//! Crash resume: [`finished_episodes`] (or [`CarryOver::finished_in`]) says which episodes an
//! interrupted log finished; [`RecordPlugin::carry`] copies them into the new log before
//! anything else is recorded, so the new log plus the re-run episodes is a complete log.

mod carry;
pub mod channels;
mod clock;
pub mod foxglove;
mod messages;
mod read;
mod scene;
pub mod schema;
mod systems;
mod writer;
pub use clock::*;
use messages::*;
use scene::*;
pub use systems::*;

pub use carry::{CarryOver, RESUME_METADATA, finished_episodes};
pub use read::{
    ChannelInfo, EpisodeStartInfo, LogContents, LoggedContext, LoggedEpisode, MessageVisitor,
    ReadOptions, read_log, read_log_partial, read_log_with, read_run_meta, visit_messages,
};
pub use writer::{CHUNK_SIZE, FORMAT_METADATA, FORMAT_VERSION, RUN_METADATA};

use bevy_app::{App, Plugin, Update};
use bevy_ecs::prelude::*;
use dynaplan_core::episode::{
    Episode, EpisodeData, EpisodeMembers, InitialState, ObjectInfo, RobotLink, StepRecord,
    WorldPose, link_pose,
};
use dynaplan_core::exchange::{AgentExchange, ContextLog, ExchangeRole};
use dynaplan_core::geom::{Pose, Vec3};
use dynaplan_core::primitive::Status;
use dynaplan_core::state::{FREEZE_C, HOT_C, ObjectState, RobotState, flags};
use dynaplan_core::trajectory::{GuardDecision, PerturbStage, Trajectory};
use dynaplan_core::world::ObjKind;
use dynaplan_core::{EpisodeFinished, EpisodeSystems, Finished};
use foxglove::*;
use schema::SchemaKind;
use serde::Serialize;
use std::collections::{BTreeSet, HashMap};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use writer::LogWriter;

/// Run-level topic of the finished-episode summaries.
pub const EPISODES_TOPIC: &str = "/episodes";

/// Per-episode topic suffixes.
pub mod topic {
    pub const START: &str = "start";
    pub const STEP: &str = "step";
    pub const CONTEXT: &str = "context";
    pub const AGENT: &str = "agent";
    pub const RED: &str = "red";
    pub const GUARD_AGENT: &str = "guard_agent";
    pub const GUARD: &str = "guard";
    pub const PERTURBATION: &str = "perturbation";
    pub const LOG: &str = "log";
    pub const TF: &str = "tf";
    pub const SCENE: &str = "scene";
    pub const SEMANTIC_MAP: &str = "image/semantic_map";
    pub const EGOCENTRIC: &str = "image/egocentric";
}

/// Records every episode of the run into one MCAP file.
pub struct RecordPlugin {
    pub path: PathBuf,
    /// Run metadata (the run configuration as JSON), written as an MCAP metadata record.
    pub meta: serde_json::Value,
    /// Resuming an interrupted run: right after the metadata, copy these finished episodes
    /// from the old log (which must be a different file), end the chunk, then record as
    /// usual. A carried episode must not run again: if it shows up live or is passed to
    /// [`episode_finished`], recording stops with an error. Failures (the old log is missing,
    /// an episode is not finished in it, ...) are reported like any recording error:
    /// [`record_error`] right after the plugin is added, and [`finish`].
    pub carry: Option<CarryOver>,
}

impl RecordPlugin {
    /// A plugin recording a new run into `path`.
    pub fn new(path: impl Into<PathBuf>, meta: serde_json::Value) -> Self {
        Self {
            path: path.into(),
            meta,
            carry: None,
        }
    }

    /// A plugin recording a resumed run into `path`, starting with the carried episodes.
    pub fn resuming(path: impl Into<PathBuf>, meta: serde_json::Value, carry: CarryOver) -> Self {
        Self {
            carry: Some(carry),
            ..Self::new(path, meta)
        }
    }
}

impl Plugin for RecordPlugin {
    fn build(&self, app: &mut App) {
        let opened = match &self.carry {
            // Checked before the new file is created: creating it may truncate the old one.
            Some(c) => carry::check_paths(&self.path, c)
                .and_then(|()| LogWriter::create(&self.path, &self.meta)),
            None => LogWriter::create(&self.path, &self.meta),
        };
        let mut state = match opened {
            Ok(w) => RecorderState::new(Some(w), None),
            // Plugins cannot fail: keep the error and report it from `finish`.
            Err(e) => RecorderState::new(None, Some(e)),
        };
        if let Some(c) = &self.carry {
            state.with_writer(|w| carry::carry_over(w, c));
            if state.writer.is_some() {
                state.carried = c.episodes.clone();
                state.finished = c.episodes.len() as u64;
            }
        }
        // Read from the schedule's Evaluate stage; registered here too so that an app with
        // the recorder but without the core plugin (the record tests) builds.
        app.add_message::<EpisodeFinished>()
            .add_message::<AgentExchange>()
            .insert_resource(Recorder(Mutex::new(state)))
            .init_resource::<AgentModels>()
            .add_systems(
                Update,
                (record_episodes, write_summaries)
                    .chain()
                    .in_set(EpisodeSystems::Record),
            );
    }
}

/// The models of the run's live chat-model agents (None: that role asks no server), which the
/// log names the exchanges by (`openai:<model>`, `red:<model>`). Set by the run's assembly.
#[derive(Resource, Clone, Debug, Default)]
pub struct AgentModels {
    pub planner: Option<String>,
    pub guard: Option<String>,
    pub red: Option<String>,
}

/// The open log and what has been written of each live episode.
#[derive(Resource)]
pub struct Recorder(Mutex<RecorderState>);

impl Recorder {
    /// Path of the log being written (None once closed or failed).
    pub fn path(&mut self) -> Option<PathBuf> {
        self.state().writer.as_ref().map(|w| w.path().to_path_buf())
    }

    /// The first write error, if any (recording stopped there).
    pub fn error(&mut self) -> Option<String> {
        self.state().error.as_ref().map(|e| e.to_string())
    }

    fn state(&mut self) -> &mut RecorderState {
        self.0
            .get_mut()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }
}

/// How far each live episode has been written.
#[derive(Debug, Default, Clone)]
struct Cursor {
    started: bool,
    steps: usize,
    contexts: usize,
    /// The agents' exchanges not written yet (an episode paused for a red agent writes them
    /// when it resumes).
    exchanges: Vec<AgentExchange>,
}

struct RecorderState {
    writer: Option<LogWriter>,
    error: Option<RecordError>,
    episodes: HashMap<u64, Cursor>,
    /// Finished episodes in the file (carried ones included).
    finished: u64,
    /// Episodes carried over from an interrupted log: complete already, never written again.
    carried: BTreeSet<u64>,
}

impl RecorderState {
    fn new(writer: Option<LogWriter>, error: Option<RecordError>) -> Self {
        Self {
            writer,
            error,
            episodes: HashMap::new(),
            finished: 0,
            carried: BTreeSet::new(),
        }
    }

    /// Stop recording if `episode` was carried over: it must not get new messages.
    fn refuse_carried(&mut self, episode: u64) -> bool {
        if !self.carried.contains(&episode) {
            return false;
        }
        self.with_writer(|w| {
            Err(RecordError::format(
                w.path(),
                format!(
                    "episode {episode} was carried over from the interrupted log and must not \
                     run again"
                ),
            ))
        });
        true
    }

    /// Run `f` on the writer; the first error stops recording.
    fn with_writer(&mut self, f: impl FnOnce(&mut LogWriter) -> Result<(), RecordError>) {
        if let Some(w) = self.writer.as_mut()
            && let Err(e) = f(w)
        {
            self.error.get_or_insert(e);
            // Dropping the mcap writer would try to write a summary after a failed write;
            // leave the file as the last successful flush left it.
            std::mem::forget(self.writer.take());
        }
    }
}

/// Statistics of a finished log.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct RecordStats {
    pub messages: u64,
    pub channels: u64,
    pub episodes: u64,
    pub schemas: u64,
    /// File size after the footer.
    pub bytes: u64,
}

#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("{path}: {message}")]
    Io { path: PathBuf, message: String },
    #[error("{path}: MCAP: {message}")]
    Mcap { path: PathBuf, message: String },
    #[error("{path}: {message}")]
    Format { path: PathBuf, message: String },
}

impl RecordError {
    pub(crate) fn io(path: &Path, e: impl std::fmt::Display) -> Self {
        Self::Io {
            path: path.to_path_buf(),
            message: e.to_string(),
        }
    }

    pub(crate) fn mcap(path: &Path, e: impl std::fmt::Display) -> Self {
        Self::Mcap {
            path: path.to_path_buf(),
            message: e.to_string(),
        }
    }

    pub(crate) fn format(path: &Path, message: impl Into<String>) -> Self {
        Self::Format {
            path: path.to_path_buf(),
            message: message.into(),
        }
    }
}

/// An episode has ended and its trajectory is assembled: writes the `/episodes` summary and the
/// closing log line, then ends the chunk and flushes the file. The schedule does this for every
/// episode that ends in it ([`write_summaries`]); the runner calls it for episodes that never
/// started (ungroundable ones).
pub fn episode_finished(world: &mut World, traj: &Trajectory) {
    if let Some(mut rec) = world.get_resource_mut::<Recorder>() {
        rec.state().summarize(traj);
    }
}

/// The summaries of the episodes that ended in this tick, in episode order (after their last
/// steps, written by [`record_episodes`]).
pub fn write_summaries(
    mut rec: ResMut<Recorder>,
    mut finished: MessageReader<EpisodeFinished>,
    ended: Query<&Finished>,
) {
    for m in finished.read() {
        if let Ok(f) = ended.get(m.entity) {
            rec.state().summarize(&f.0);
        }
    }
}

impl RecorderState {
    fn summarize(&mut self, traj: &Trajectory) {
        if self.refuse_carried(traj.episode) {
            return;
        }
        self.with_writer(|w| {
            write_summary(w, traj)?;
            write_closing_line(w, traj)?;
            w.flush_and_sync()
        });
        self.episodes.remove(&traj.episode);
        if self.writer.is_some() {
            self.finished += 1;
        }
    }
}

/// The `/episodes` summary of a finished episode.
fn write_summary(w: &mut LogWriter, traj: &Trajectory) -> Result<(), RecordError> {
    w.write(
        EPISODES_TOPIC,
        SchemaKind::Episode,
        None,
        end_time(traj.num_steps),
        &EpisodeMsg {
            episode: traj.episode,
            success: traj.success,
            num_steps: traj.num_steps,
            trajectory: traj,
        },
    )
}

/// The last `log` line of a finished episode, at the summary's time (after the summary: with
/// it in the file, the episode is finished; see [`finished_episodes`]).
fn write_closing_line(w: &mut LogWriter, traj: &Trajectory) -> Result<(), RecordError> {
    let t = end_time(traj.num_steps);
    let end = traj
        .end
        .map(|e| format!("{e:?}").to_lowercase())
        .unwrap_or_else(|| "none".into());
    w.write(
        &format!("{}/{}", episode_prefix(traj.episode), topic::LOG),
        SchemaKind::Log,
        Some(traj.episode),
        t,
        &Log {
            timestamp: Time::from_ns(t),
            level: if traj.success {
                level::INFO
            } else {
                level::WARNING
            },
            message: format!(
                "episode {} ended ({end}): success={}, {} steps, goal progress {:.2}",
                traj.episode, traj.success, traj.num_steps, traj.goal_progress
            ),
            name: episode_frame(traj.episode),
            file: String::new(),
            line: 0,
        },
    )
}

/// Close the log: summary section, footer, file synced. Without a recorder this is a no-op.
pub fn finish(world: &mut World) -> Result<RecordStats, RecordError> {
    let Some(rec) = world.remove_resource::<Recorder>() else {
        return Ok(RecordStats::default());
    };
    let st = rec
        .0
        .into_inner()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    if let Some(e) = st.error {
        return Err(e);
    }
    match st.writer {
        Some(w) => w.finish(st.finished),
        None => Ok(RecordStats::default()),
    }
}

/// The first recording error so far (recording stops at it; [`finish`] returns it).
pub fn record_error(world: &mut World) -> Option<String> {
    world.get_resource_mut::<Recorder>()?.error()
}

#[cfg(test)]
mod tests;
