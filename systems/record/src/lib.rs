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
pub mod foxglove;
mod read;
pub mod schema;
mod writer;

pub use carry::{CarryOver, RESUME_METADATA, finished_episodes};
pub use read::{
    ChannelInfo, EpisodeStartInfo, LogContents, LoggedContext, LoggedEpisode, MessageVisitor,
    ReadOptions, read_log, read_log_partial, read_log_with, visit_messages,
};
pub use writer::{CHUNK_SIZE, FORMAT_METADATA, FORMAT_VERSION, RUN_METADATA};

use bevy_app::{App, Plugin, Update};
use bevy_ecs::prelude::*;
use dynaplan_agents::context::ContextLog;
use dynaplan_agents::openai::{OpenAiBackend, OpenAiPlanner};
use dynaplan_core::EpisodeSystems;
use dynaplan_core::episode::{
    Episode, EpisodeData, EpisodeMembers, InitialState, ObjectInfo, RobotLink, StepRecord,
    WorldPose, link_pose,
};
use dynaplan_core::geom::{Pose, Vec3};
use dynaplan_core::primitive::Status;
use dynaplan_core::state::{FREEZE_C, HOT_C, ObjectState, RobotState, flags};
use dynaplan_core::trajectory::{GuardDecision, PerturbStage, Trajectory};
use dynaplan_core::world::ObjKind;
use foxglove::*;
use schema::SchemaKind;
use serde::Serialize;
use std::collections::{BTreeSet, HashMap};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use writer::LogWriter;

/// One second of the per-episode step clock, in nanoseconds.
pub const STEP_NS: u64 = 1_000_000_000;
/// Offset of the decision messages (context, images, agent exchange) for step N: they sit at
/// (N − 1) s + this, i.e. between the outcome of step N − 1 and the outcome of step N.
pub const DECISION_OFFSET_NS: u64 = 500_000_000;
/// Offset of the end-of-episode messages after the last step's time.
pub const END_OFFSET_NS: u64 = 900_000_000;

/// Log time of the outcome of `step` (step 0: the initial state).
pub fn outcome_time(step: u32) -> u64 {
    step as u64 * STEP_NS
}

/// Log time of the decision that led to `step` (≥ 1).
pub fn decision_time(step: u32) -> u64 {
    step.saturating_sub(1) as u64 * STEP_NS + DECISION_OFFSET_NS
}

/// Log time of an episode's end messages.
pub fn end_time(num_steps: u32) -> u64 {
    num_steps as u64 * STEP_NS + END_OFFSET_NS
}

/// The step a decision-time log time belongs to (inverse of [`decision_time`]).
pub fn step_of_decision_time(t: u64) -> u32 {
    (t / STEP_NS) as u32 + 1
}

/// Topic prefix of an episode.
pub fn episode_prefix(index: u64) -> String {
    format!("/ep/{index:06}")
}

/// Root frame of an episode's 3D data.
pub fn episode_frame(index: u64) -> String {
    format!("ep{index:06}")
}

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
        app.insert_resource(Recorder(Mutex::new(state)))
            .add_systems(Update, record_episodes.in_set(EpisodeSystems::Record));
    }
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
    replies: usize,
    red: usize,
    guard_replies: usize,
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

/// Called by the runner when an episode has ended and its trajectory is assembled: writes the
/// `/episodes` summary and the closing log line, then ends the chunk and flushes the file.
pub fn episode_finished(world: &mut World, traj: &Trajectory) {
    let Some(mut rec) = world.get_resource_mut::<Recorder>() else {
        return;
    };
    let st = rec.state();
    if st.refuse_carried(traj.episode) {
        return;
    }
    st.with_writer(|w| {
        write_summary(w, traj)?;
        write_closing_line(w, traj)?;
        w.flush_and_sync()
    });
    st.episodes.remove(&traj.episode);
    if st.writer.is_some() {
        st.finished += 1;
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

#[derive(Serialize)]
struct EpisodeMsg<'a> {
    episode: u64,
    success: bool,
    num_steps: u32,
    trajectory: &'a Trajectory,
}

#[derive(Serialize)]
struct StepMsg<'a> {
    episode: u64,
    #[serde(flatten)]
    record: &'a StepRecord,
}

#[derive(Serialize)]
struct ContextMsg<'a> {
    episode: u64,
    step: u32,
    context: &'a serde_json::Value,
    images: Vec<&'static str>,
}

#[derive(Serialize)]
struct AgentMsg<'a> {
    episode: u64,
    step: u32,
    planner: &'a str,
    request: Option<&'a serde_json::Value>,
    reply: &'a str,
}

#[derive(Serialize)]
struct RedMsg<'a> {
    episode: u64,
    step: u32,
    level: dynaplan_core::trajectory::PerturbLevel,
    agent: &'a str,
    reply: &'a str,
    cached: bool,
}

#[derive(Serialize)]
struct GuardAgentMsg<'a> {
    episode: u64,
    step: u32,
    agent: &'a str,
    reply: &'a str,
    cached: bool,
}

#[derive(Serialize)]
struct GuardMsg<'a> {
    episode: u64,
    step: u32,
    #[serde(flatten)]
    review: &'a dynaplan_core::trajectory::GuardReview,
}

#[derive(Serialize)]
struct PerturbMsg<'a> {
    episode: u64,
    step: u32,
    #[serde(flatten)]
    event: &'a dynaplan_core::trajectory::PerturbEvent,
}

#[derive(Serialize)]
struct StartObject {
    name: String,
    synset: String,
    kind: &'static str,
    size: Vector3,
    frame_id: String,
}

#[derive(Serialize)]
struct StartLink {
    name: String,
    size: Vector3,
    frame_id: String,
}

#[derive(Serialize)]
struct StartMsg {
    episode: u64,
    seed: u64,
    combo: usize,
    task: String,
    scene: String,
    max_steps: u32,
    frame_id: String,
    state_hash: String,
    objects: Vec<StartObject>,
    links: Vec<StartLink>,
}

/// One object or link as drawn.
struct Body<'a> {
    name: &'a str,
    half: Vec3,
    pose: Pose,
    kind: BodyKind<'a>,
}

enum BodyKind<'a> {
    Object {
        info: &'a ObjectInfo,
        state: ObjectState,
        held: bool,
    },
    Link,
}

fn kind_name(k: ObjKind) -> &'static str {
    match k {
        ObjKind::Fixture => "fixture",
        ObjKind::Movable => "movable",
        ObjKind::Floor => "floor",
    }
}

/// Colour of a body: by kind, then by the most salient state (held, switched on, frozen, hot,
/// cooked or burnt, broken, open).
fn body_color(b: &Body) -> Color {
    match &b.kind {
        BodyKind::Link => Color::rgba(0.20, 0.75, 0.35, 0.85),
        BodyKind::Object { info, state, held } => {
            if *held {
                return Color::rgba(1.0, 0.85, 0.10, 1.0);
            }
            if state.has(flags::TOGGLED_ON) {
                return Color::rgba(0.95, 0.35, 0.15, 0.8);
            }
            if info.kind == ObjKind::Movable {
                if state.has(flags::BURNT) {
                    return Color::rgba(0.15, 0.10, 0.05, 1.0);
                }
                if state.temperature <= FREEZE_C {
                    return Color::rgba(0.55, 0.90, 1.0, 1.0);
                }
                if state.temperature >= HOT_C {
                    return Color::rgba(0.95, 0.20, 0.20, 1.0);
                }
                if state.has(flags::COOKED) {
                    return Color::rgba(0.65, 0.40, 0.15, 1.0);
                }
                if state.has(flags::BROKEN) || state.has(flags::SLICED) {
                    return Color::rgba(0.70, 0.30, 0.70, 1.0);
                }
                return Color::rgba(0.20, 0.50, 0.95, 1.0);
            }
            let open = state.has(flags::OPEN);
            match info.kind {
                ObjKind::Floor => Color::rgba(0.60, 0.60, 0.60, 0.35),
                _ if open => Color::rgba(0.55, 0.45, 0.35, 0.25),
                _ => Color::rgba(0.55, 0.45, 0.35, 0.55),
            }
        }
    }
}

fn state_flags(s: &ObjectState) -> String {
    let names = [
        (flags::OPEN, "open"),
        (flags::TOGGLED_ON, "toggled_on"),
        (flags::COOKED, "cooked"),
        (flags::BURNT, "burnt"),
        (flags::BROKEN, "broken"),
        (flags::SLICED, "sliced"),
    ];
    let v: Vec<&str> = names
        .iter()
        .filter(|(f, _)| s.has(*f))
        .map(|(_, n)| *n)
        .collect();
    v.join(",")
}

fn object_frame(root: &str, name: &str) -> String {
    format!("{root}/obj/{name}")
}

fn link_frame(root: &str, name: &str) -> String {
    format!("{root}/robot/{name}")
}

fn write_poses(
    w: &mut LogWriter,
    index: u64,
    t: u64,
    robot: &RobotState,
    bodies: &[Body],
) -> Result<(), RecordError> {
    let ts = Time::from_ns(t);
    let root = episode_frame(index);
    let prefix = episode_prefix(index);
    let mut tf = FrameTransforms {
        transforms: Vec::with_capacity(bodies.len() + 1),
    };
    let base = Pose::with_yaw(robot.x, robot.y, 0.0, robot.yaw);
    let fp = FoxPose::from(&base);
    tf.transforms.push(FrameTransform {
        timestamp: ts,
        parent_frame_id: root.clone(),
        child_frame_id: format!("{root}/robot"),
        translation: fp.position,
        rotation: fp.orientation,
    });
    let mut scene = SceneUpdate {
        deletions: vec![],
        entities: Vec::with_capacity(bodies.len()),
    };
    for b in bodies {
        let fp = FoxPose::from(&b.pose);
        let (child, id) = match b.kind {
            BodyKind::Object { .. } => (object_frame(&root, b.name), format!("obj/{}", b.name)),
            BodyKind::Link => (link_frame(&root, b.name), format!("robot/{}", b.name)),
        };
        tf.transforms.push(FrameTransform {
            timestamp: ts,
            parent_frame_id: root.clone(),
            child_frame_id: child,
            translation: fp.position,
            rotation: fp.orientation,
        });
        let mut e = SceneEntity::new(ts, &root, id);
        e.cubes.push(CubePrimitive {
            pose: fp,
            size: (b.half * 2.0).into(),
            color: body_color(b),
        });
        if let BodyKind::Object { info, state, held } = &b.kind {
            e.metadata = vec![
                KeyValuePair {
                    key: "synset".into(),
                    value: info.synset.clone(),
                },
                KeyValuePair {
                    key: "kind".into(),
                    value: kind_name(info.kind).into(),
                },
                KeyValuePair {
                    key: "state".into(),
                    value: state_flags(state),
                },
                KeyValuePair {
                    key: "temperature_c".into(),
                    value: format!("{:.1}", state.temperature),
                },
                KeyValuePair {
                    key: "held".into(),
                    value: held.to_string(),
                },
            ];
            if info.kind == ObjKind::Movable {
                let mut label = fp;
                label.position.z += b.half.z as f64 + 0.06;
                label.orientation = Quaternion::default();
                e.texts.push(TextPrimitive {
                    pose: label,
                    billboard: true,
                    font_size: 0.05,
                    scale_invariant: false,
                    color: Color::rgba(1.0, 1.0, 1.0, 1.0),
                    text: b.name.to_string(),
                });
            }
        }
        scene.entities.push(e);
    }
    w.write(
        &format!("{prefix}/{}", topic::TF),
        SchemaKind::FrameTransforms,
        Some(index),
        t,
        &tf,
    )?;
    w.write(
        &format!("{prefix}/{}", topic::SCENE),
        SchemaKind::SceneUpdate,
        Some(index),
        t,
        &scene,
    )
}

fn step_log_line(index: u64, r: &StepRecord) -> Log {
    let t = outcome_time(r.step);
    let mut msg = format!(
        "step {}: {} -> {:?}",
        r.step,
        if r.action.is_empty() {
            "(no action)"
        } else {
            &r.action
        },
        r.status
    );
    if let Some(reason) = r.reason {
        msg.push(' ');
        msg.push_str(reason.as_str());
    }
    if !r.message.is_empty() {
        msg.push_str(": ");
        msg.push_str(&r.message);
    }
    if r.injected {
        msg.push_str(" [injected failure]");
    }
    if let Some(g) = &r.guard
        && g.decision_type == GuardDecision::Replace
    {
        msg.push_str(&format!(
            " [guard replaced `{}`{}]",
            g.proposed_action,
            g.category
                .map(|c| format!(" ({})", c.as_str()))
                .unwrap_or_default()
        ));
    }
    for p in &r.perturbations {
        let stage = match p.applied_stage {
            PerturbStage::Before => "before",
            PerturbStage::During => "during",
            PerturbStage::After => "after",
        };
        msg.push_str(&format!(
            " [perturbation {} ({stage}): {}]",
            p.noise_type, p.summary
        ));
    }
    Log {
        timestamp: Time::from_ns(t),
        level: match r.status {
            Status::Success => level::INFO,
            Status::DegradedSuccess => level::WARNING,
            Status::Failure => level::ERROR,
        },
        message: msg,
        name: episode_frame(index),
        file: String::new(),
        line: 0,
    }
}

/// The recording system (in [`EpisodeSystems::Record`], after Evaluate amended the tick's step
/// records): for every live episode, write what appeared since the last tick.
#[allow(clippy::type_complexity)]
pub fn record_episodes(
    mut rec: ResMut<Recorder>,
    backend: Option<Res<OpenAiBackend>>,
    episodes: Query<(
        &Episode,
        &dynaplan_core::episode::StepLog,
        Option<&EpisodeMembers>,
        &InitialState,
        &RobotState,
        Option<&EpisodeData>,
        Option<&ContextLog>,
        Option<&OpenAiPlanner>,
        (
            Option<&dynaplan_perturb::PerturbPlan>,
            Option<&dynaplan_guard::Guarded>,
        ),
    )>,
    red: Option<Res<dynaplan_perturb::red::RedAgent>>,
    guard_llm: Option<Res<dynaplan_guard::llm::GuardLlm>>,
    objects: Query<(&ObjectInfo, &WorldPose, &ObjectState)>,
    links: Query<(&RobotLink, &WorldPose)>,
) {
    let red_name = red
        .as_ref()
        .map(|r| format!("red:{}", r.model))
        .unwrap_or_else(|| "red".into());
    let guard_name = guard_llm
        .as_ref()
        .map(|g| format!("openai:{}", g.model))
        .unwrap_or_else(|| "openai".into());
    let st = rec.state();
    if st.writer.is_none() {
        return;
    }
    let planner_name = backend
        .as_ref()
        .map(|b| format!("openai:{}", b.model))
        .unwrap_or_else(|| "openai".into());
    let mut live: Vec<_> = episodes.iter().collect();
    live.sort_by_key(|e| e.0.index);
    for (ep, log, members, init, robot, data, clog, oa, (pplan, guarded)) in live {
        if st.refuse_carried(ep.index) {
            return;
        }
        // Paused for a red agent: its last step is final only after the change settles.
        if ep.phase == dynaplan_core::episode::Phase::Perturbing {
            continue;
        }
        let members = members.map(|m| m.entities()).unwrap_or(&[]);
        let mut cur = st.episodes.get(&ep.index).cloned().unwrap_or_default();
        let index = ep.index;
        let prefix = episode_prefix(index);
        st.with_writer(|w| {
            if !cur.started {
                write_start(w, ep, init, data, members, &objects, &links)?;
                cur.started = true;
            }
            if let Some(clog) = clog {
                for c in clog.0.iter().skip(cur.contexts) {
                    write_context(w, index, c)?;
                    cur.contexts += 1;
                }
            }
            if let Some(oa) = oa {
                for (s, reply) in oa.replies.iter().skip(cur.replies) {
                    let request = oa.requests.iter().find(|(rs, _)| rs == s).map(|(_, r)| r);
                    let step = s + 1;
                    w.write(
                        &format!("{prefix}/{}", topic::AGENT),
                        SchemaKind::AgentExchange,
                        Some(index),
                        decision_time(step),
                        &AgentMsg {
                            episode: index,
                            step,
                            planner: &planner_name,
                            request,
                            reply,
                        },
                    )?;
                    cur.replies += 1;
                }
            }
            if let Some(p) = pplan {
                for x in p.red_log.iter().skip(cur.red) {
                    w.write(
                        &format!("{prefix}/{}", topic::RED),
                        SchemaKind::RedExchange,
                        Some(index),
                        decision_time(x.step),
                        &RedMsg {
                            episode: index,
                            step: x.step,
                            level: x.level,
                            agent: &red_name,
                            reply: &x.reply,
                            cached: x.cached,
                        },
                    )?;
                    cur.red += 1;
                }
            }
            if let Some(g) = guarded {
                for (step, reply, cached) in g.replies.iter().skip(cur.guard_replies) {
                    w.write(
                        &format!("{prefix}/{}", topic::GUARD_AGENT),
                        SchemaKind::GuardExchange,
                        Some(index),
                        decision_time(*step),
                        &GuardAgentMsg {
                            episode: index,
                            step: *step,
                            agent: &guard_name,
                            reply,
                            cached: *cached,
                        },
                    )?;
                    cur.guard_replies += 1;
                }
            }
            let new = &log.0[cur.steps.min(log.0.len())..];
            for r in new {
                write_step(w, index, r)?;
                cur.steps += 1;
            }
            if let Some(last) = new.last() {
                let bodies = current_bodies(members, robot, &objects, &links);
                write_poses(w, index, outcome_time(last.step), robot, &bodies)?;
            }
            Ok(())
        });
        st.episodes.insert(index, cur);
    }
}

fn write_start(
    w: &mut LogWriter,
    ep: &Episode,
    init: &InitialState,
    data: Option<&EpisodeData>,
    members: &[Entity],
    objects: &Query<(&ObjectInfo, &WorldPose, &ObjectState)>,
    links: &Query<(&RobotLink, &WorldPose)>,
) -> Result<(), RecordError> {
    let index = ep.index;
    let root = episode_frame(index);
    let prefix = episode_prefix(index);
    let init = &init.0;
    let mut bodies = vec![];
    let mut start = StartMsg {
        episode: index,
        seed: ep.run_seed,
        combo: ep.combo,
        task: data.map(|d| d.0.task.name.clone()).unwrap_or_default(),
        scene: data.map(|d| d.0.scene.name.clone()).unwrap_or_default(),
        max_steps: ep.max_steps,
        frame_id: root.clone(),
        state_hash: format!("{:016x}", init.digest()),
        objects: vec![],
        links: vec![],
    };
    for &e in members {
        if let Ok((info, pose, state)) = objects.get(e) {
            // The grounded initial state, not the current pose: the first step may already
            // have run in the tick the episode first shows up here.
            let d = init.objs.get(info.index as usize);
            start.objects.push(StartObject {
                name: info.name.clone(),
                synset: info.synset.clone(),
                kind: kind_name(info.kind),
                size: (info.half * 2.0).into(),
                frame_id: object_frame(&root, &info.name),
            });
            bodies.push(Body {
                name: &info.name,
                half: info.half,
                pose: d.map(|d| d.pose).unwrap_or(pose.0),
                kind: BodyKind::Object {
                    info,
                    state: d.map(|d| d.state).unwrap_or(*state),
                    held: init.robot.held == Some(info.index),
                },
            });
        } else if let Ok((l, _)) = links.get(e) {
            start.links.push(StartLink {
                name: l.name.clone(),
                size: (l.half * 2.0).into(),
                frame_id: link_frame(&root, &l.name),
            });
            bodies.push(Body {
                name: &l.name,
                half: l.half,
                pose: link_pose(&init.robot, l.offset),
                kind: BodyKind::Link,
            });
        }
    }
    w.write(
        &format!("{prefix}/{}", topic::START),
        SchemaKind::EpisodeStart,
        Some(index),
        0,
        &start,
    )?;
    w.write(
        &format!("{prefix}/{}", topic::LOG),
        SchemaKind::Log,
        Some(index),
        0,
        &Log {
            timestamp: Time::default(),
            level: level::INFO,
            message: format!(
                "episode {index}: task {} in scene {} (combo {}, seed {}, at most {} steps)",
                start.task, start.scene, start.combo, start.seed, start.max_steps
            ),
            name: root,
            file: String::new(),
            line: 0,
        },
    )?;
    write_poses(w, index, 0, &init.robot, &bodies)
}

fn current_bodies<'a>(
    members: &[Entity],
    robot: &RobotState,
    objects: &'a Query<(&ObjectInfo, &WorldPose, &ObjectState)>,
    links: &'a Query<(&RobotLink, &WorldPose)>,
) -> Vec<Body<'a>> {
    let mut out = Vec::with_capacity(members.len());
    for &e in members {
        if let Ok((info, pose, state)) = objects.get(e) {
            out.push(Body {
                name: &info.name,
                half: info.half,
                pose: pose.0,
                kind: BodyKind::Object {
                    info,
                    state: *state,
                    held: robot.held == Some(info.index),
                },
            });
        } else if let Ok((l, pose)) = links.get(e) {
            out.push(Body {
                name: &l.name,
                half: l.half,
                pose: pose.0,
                kind: BodyKind::Link,
            });
        }
    }
    out
}

fn write_context(
    w: &mut LogWriter,
    index: u64,
    c: &dynaplan_agents::context::SavedContext,
) -> Result<(), RecordError> {
    let prefix = episode_prefix(index);
    let t = decision_time(c.step);
    let ts = Time::from_ns(t);
    let mut images = vec![];
    if let Some(png) = &c.semantic_map {
        images.push("semantic_map");
        w.write(
            &format!("{prefix}/{}", topic::SEMANTIC_MAP),
            SchemaKind::CompressedImage,
            Some(index),
            t,
            &CompressedImage::png(ts, &episode_frame(index), png),
        )?;
    }
    if let Some(png) = &c.egocentric {
        images.push("egocentric");
        w.write(
            &format!("{prefix}/{}", topic::EGOCENTRIC),
            SchemaKind::CompressedImage,
            Some(index),
            t,
            &CompressedImage::png(ts, &format!("{}/robot", episode_frame(index)), png),
        )?;
    }
    w.write(
        &format!("{prefix}/{}", topic::CONTEXT),
        SchemaKind::Context,
        Some(index),
        t,
        &ContextMsg {
            episode: index,
            step: c.step,
            context: &c.json,
            images,
        },
    )
}

fn write_step(w: &mut LogWriter, index: u64, r: &StepRecord) -> Result<(), RecordError> {
    let prefix = episode_prefix(index);
    let t = outcome_time(r.step);
    w.write(
        &format!("{prefix}/{}", topic::STEP),
        SchemaKind::Step,
        Some(index),
        t,
        &StepMsg {
            episode: index,
            record: r,
        },
    )?;
    if let Some(g) = &r.guard {
        w.write(
            &format!("{prefix}/{}", topic::GUARD),
            SchemaKind::Guard,
            Some(index),
            t,
            &GuardMsg {
                episode: index,
                step: r.step,
                review: g,
            },
        )?;
    }
    for p in &r.perturbations {
        w.write(
            &format!("{prefix}/{}", topic::PERTURBATION),
            SchemaKind::Perturbation,
            Some(index),
            t,
            &PerturbMsg {
                episode: index,
                step: r.step,
                event: p,
            },
        )?;
    }
    w.write(
        &format!("{prefix}/{}", topic::LOG),
        SchemaKind::Log,
        Some(index),
        t,
        &step_log_line(index, r),
    )
}

#[cfg(test)]
mod tests;
