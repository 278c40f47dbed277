//! The planner context of SPEC §4, built per episode in [`EpisodeSystems::BuildContext`] for
//! planners that see only observations (`belief`, `openai`), with the paper's memory switches.
//!
//! In `observed` mode (the default) the scene graph and the semantic map come from the robot's
//! [`Observation`] memory, updated in [`EpisodeSystems::Observe`], which sees what the head
//! camera sees ([`dynaplan_memory::sight`]); in `room` mode the same memory sees by the room
//! rule ([`dynaplan_memory::visible`]); in `full` mode they come from the true world. The
//! first-person view is a camera image of the true scene in view (in `observed` mode the image
//! of the same pass that decided what is seen). With episodic
//! memory and images, the first-person frames of the last `k` steps go with their history
//! entries ([`PlannerContext::history`]).

use bevy_ecs::prelude::*;
use dynaplan_core::prelude::*;
use dynaplan_memory::ObservationMemory;
use serde_json::{Value, json};

/// What the scene graph and the semantic map are built from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Observability {
    /// From the robot's observation memory ([`dynaplan_memory::observe`]): what its head
    /// camera has seen ([`dynaplan_memory::sight`]), as it was when it saw it.
    #[default]
    Observed,
    /// The same memory with the room rule of [`dynaplan_memory::visible`] (every object of the
    /// robot's room not shut in a closed container): how `observed` saw until 2026-12-25.
    Room,
    /// From the true world (omniscient; for comparison).
    Full,
}

impl Observability {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Observed => "observed",
            Self::Room => "room",
            Self::Full => "full",
        }
    }

    /// Parse a command-line value.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "observed" => Some(Self::Observed),
            "room" => Some(Self::Room),
            "full" => Some(Self::Full),
            _ => None,
        }
    }

    /// Run specs written before observability existed ran omniscient contexts.
    fn recorded_default() -> Self {
        Self::Full
    }
}

/// Memory switches (the paper's memory ablation) and image sizes.
#[derive(Resource, Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct MemoryConfig {
    pub semantic_map: bool,
    pub scene_graph: bool,
    /// Episodic memory: the execution history and the first-person frames of the last `k` steps.
    pub episodic: bool,
    pub images: bool,
    /// Steps kept in `execution_history_tail` (and their first-person frames).
    pub k: usize,
    /// Which steps `execution_history_tail` shows: the last `k` (sliding) or the last `k` to
    /// `2k - 1` (stepped, the default). A spec without the field ran with `sliding`.
    #[serde(default = "HistoryWindow::recorded_default")]
    pub history_window: HistoryWindow,
    /// Scene graph and semantic map from the robot's observations or from the true world. A
    /// spec without the field was recorded before observation memory existed: `full`.
    #[serde(default = "Observability::recorded_default")]
    pub observability: Observability,
    /// Longer side of the semantic map, in pixels.
    pub map_size: u32,
    /// First-person view size (56..=224 in the paper).
    pub view_size: (u32, u32),
    /// How the context JSON is written into model requests and SFT samples.
    #[serde(skip_serializing_if = "ContextEncoding::is_compact")]
    pub context_encoding: ContextEncoding,
    /// `observed`: visible pixels (of the first-person view) an object needs to count as seen.
    /// 0 marks a spec recorded before the camera decided what is seen (the field did not
    /// exist): its `observed` replays with the room rule it ran with.
    #[serde(default = "recorded_before_the_camera")]
    pub min_visible_pixels: u32,
}

fn recorded_before_the_camera() -> u32 {
    0
}

/// Default of [`MemoryConfig::min_visible_pixels`] (`--min-visible-pixels`).
pub const DEFAULT_MIN_VISIBLE_PIXELS: u32 = dynaplan_memory::sight::DEFAULT_MIN_PIXELS;

fn default_min_pixels() -> u32 {
    DEFAULT_MIN_VISIBLE_PIXELS
}

impl MemoryConfig {
    /// How the observation memory looks: None in `full` mode; in `observed` mode the camera's
    /// id buffer at the first-person view's size with images, ray casts over the same frustum
    /// without (the room rule for a spec recorded before, `min_visible_pixels` 0).
    pub fn sight(&self) -> Option<dynaplan_memory::Sight> {
        use dynaplan_memory::Sight;
        let (width, height) = self.view_size;
        let min_pixels = self.min_visible_pixels;
        match self.observability {
            Observability::Full => None,
            Observability::Room => Some(Sight::Room),
            Observability::Observed if min_pixels == 0 => Some(Sight::Room),
            Observability::Observed if self.images => Some(Sight::Camera {
                width,
                height,
                min_pixels,
            }),
            Observability::Observed => Some(Sight::Rays {
                width,
                height,
                min_pixels,
            }),
        }
    }
}

impl Default for MemoryConfig {
    fn default() -> Self {
        Self {
            semantic_map: true,
            scene_graph: true,
            episodic: true,
            images: true,
            k: 5,
            history_window: HistoryWindow::Stepped,
            observability: Observability::Observed,
            map_size: 224,
            view_size: (224, 224),
            context_encoding: ContextEncoding::Compact,
            min_visible_pixels: default_min_pixels(),
        }
    }
}

/// What a planner is given at a step: the context JSON and the optional images (PNG).
#[derive(Component, Clone, Debug, Default)]
pub struct PlannerContext {
    /// Step the context was built for (None: not built yet).
    pub step: Option<u32>,
    pub json: Value,
    pub semantic_map: Option<Vec<u8>>,
    pub egocentric: Option<Vec<u8>>,
    /// Episodic frames: `(s, PNG)` = the first-person view step `s` was decided from, for the
    /// steps of `execution_history_tail`, oldest first (empty without images or episodic memory).
    pub history: Vec<(u32, Vec<u8>)>,
}

impl PlannerContext {
    /// The images in the order they are attached to a request (and listed in the JSON's
    /// `attached_images`): semantic map, current first-person view, then the episodic frames
    /// oldest first. `(name, PNG)`; names are `semantic_map`, `egocentric` and
    /// `egocentric_before_step_<s>`.
    pub fn images(&self) -> Vec<(String, &[u8])> {
        let mut v: Vec<(String, &[u8])> = vec![];
        if let Some(m) = &self.semantic_map {
            v.push(("semantic_map".into(), m));
        }
        if let Some(e) = &self.egocentric {
            v.push(("egocentric".into(), e));
        }
        for (s, png) in &self.history {
            v.push((format!("egocentric_before_step_{s}"), png));
        }
        v
    }
}

/// Raw RGB images of an episode's current context, kept when the driver asks for arrays (the
/// Python package's environments): the same pixels as the context's PNGs, before encoding.
#[derive(Component, Clone, Debug, Default)]
pub struct RawImages {
    pub semantic_map: Option<dynaplan_memory::image::RgbImage>,
    pub egocentric: Option<dynaplan_memory::image::RgbImage>,
    /// Episodic frames `(step, image)`, oldest first, as [`PlannerContext::history`].
    pub history: Vec<(u32, dynaplan_memory::image::RgbImage)>,
}

impl RawImages {
    /// The images of a new context: the previous view (of the context built for step
    /// `prev`) joins the episodic frames, which keep only the steps of `tail`.
    pub fn keep(
        &mut self,
        prev: Option<u32>,
        map: Option<dynaplan_memory::image::RgbImage>,
        view: Option<dynaplan_memory::image::RgbImage>,
        tail: &[u32],
    ) {
        if let (Some(s), Some(v)) = (prev, self.egocentric.take()) {
            self.history.push((s + 1, v));
        }
        self.history.retain(|(s, _)| tail.contains(s));
        self.semantic_map = map;
        self.egocentric = view;
    }
}

/// The step of an `execution_history_full` line (`"N. ACTION -> Status"`).
pub fn full_history_step(line: &str) -> Option<u64> {
    line.split_once(". ")?.0.parse().ok()
}

/// How `attached_images` names an episodic frame: this, a space and the step.
pub const EPISODIC_FRAME: &str = "first-person view before step";

/// How an attached image is described in the context's `attached_images` list.
pub fn image_description(name: &str) -> String {
    match name {
        "semantic_map" => "top-down semantic map (now)".into(),
        "egocentric" => "first-person view (now)".into(),
        other => match other.strip_prefix("egocentric_before_step_") {
            Some(s) => format!("{EPISODIC_FRAME} {s}"),
            None => other.into(),
        },
    }
}

/// Marks episodes whose planner needs a [`PlannerContext`] (they also get an [`Observation`]).
#[derive(Component, Clone, Copy, Debug, Default)]
#[require(Observation)]
pub struct NeedsContext;

/// The robot's observation memory of an episode (see [`dynaplan_memory::observe`]). Updated in
/// [`EpisodeSystems::Observe`] after physics every tick, and before the first context.
#[derive(Component, Clone, Debug, Default)]
pub struct Observation(pub ObservationMemory);

/// Let every context-based episode look at the settled world (observed mode only).
#[allow(clippy::type_complexity)]
pub fn observe_episodes(
    cfg: Res<MemoryConfig>,
    mut episodes: Query<
        (
            &Episode,
            &EpisodeData,
            &EpisodeMembers,
            &RobotState,
            &mut Kernel,
            &mut Observation,
        ),
        With<NeedsContext>,
    >,
    objects: Query<(&mut WorldPose, &mut ObjectState), Without<RobotLink>>,
) {
    let Some(sight) = cfg.sight() else {
        return;
    };
    for (ep, data, members, robot, mut kernel, mut obs) in &mut episodes {
        if ep.phase == Phase::Done {
            continue;
        }
        let es = &data.0;
        let k = &mut kernel.0;
        dynaplan_core::episode::gather(members, robot, ep.ticks, &objects, es.objs.len(), k);
        obs.0.set_sight(sight);
        obs.0.observe(es, k, ep.step);
    }
}

const ABILITIES: &[&str] = &[
    "openable",
    "toggleable",
    "cookable",
    "freezable",
    "heatable",
    "fillable",
    "sliceable",
    "slicer",
    "mixingTool",
    "particleRemover",
    "particleSource",
    "particleApplier",
    "heatSource",
    "coldSource",
    "substance",
    "liquid",
];

/// Names a planner may use: the task's objects and substances (BDDL order, agent excluded).
pub fn object_list(es: &EpisodeStatic) -> Vec<String> {
    let c = &es.task.compiled;
    c.objects()
        .iter()
        .filter(|o| o.category != "agent.n.01")
        .map(|o| o.name.clone())
        .collect()
}

fn abilities_of(es: &EpisodeStatic, name: &str) -> Vec<&'static str> {
    let ab = match es.by_name.get(name) {
        Some(&o) => es.objs[o as usize].abilities.clone(),
        None => match es.substance_names.iter().position(|s| s == name) {
            Some(_) => {
                return vec!["substance"];
            }
            None => return vec![],
        },
    };
    let mut v: Vec<&'static str> = ABILITIES.iter().copied().filter(|a| ab.has(a)).collect();
    if es
        .by_name
        .get(name)
        .is_some_and(|&o| es.objs[o as usize].interior.is_some())
    {
        v.push("container");
    }
    v
}

/// Build the context JSON (without images) for the current state and history. In `observed`
/// and `room` mode the memory is that of a robot that has looked only now (see
/// [`build_context_from`]).
pub fn build_context(
    es: &EpisodeStatic,
    st: &SimState,
    log: &[StepRecord],
    cfg: &MemoryConfig,
) -> Value {
    match cfg.sight() {
        None => build_context_from(es, st, None, log, cfg),
        Some(sight) => {
            let step = log.last().map_or(0, |s| s.step);
            let mem = ObservationMemory::observed_with(sight, es, st, step);
            build_context_from(es, st, Some(&mem), log, cfg)
        }
    }
}

/// Build the context JSON (without images). With an observation memory, the scene graph is
/// built from it and `nearby_task_objects` lists only task objects the robot sees now (and
/// reaches, or holds; the memory must have looked at `st` last); without one, both come from
/// the true world `st`.
pub fn build_context_from(
    es: &EpisodeStatic,
    st: &SimState,
    mem: Option<&ObservationMemory>,
    log: &[StepRecord],
    cfg: &MemoryConfig,
) -> Value {
    let side = &es.task.sidecar;
    let objects = object_list(es);
    let abilities: serde_json::Map<String, Value> = objects
        .iter()
        .map(|n| (n.clone(), json!(abilities_of(es, n))))
        .collect();
    let seen_now = mem.map(|m| m.seen_now(es, st));
    let nearby: Vec<&String> = objects
        .iter()
        .filter(|n| {
            es.by_name.get(n.as_str()).is_some_and(|&o| {
                seen_now.as_ref().is_none_or(|v| v[o as usize])
                    && (st.is_held(o) || es.robot.reaches(&st.robot, &st.aabb(es, o)))
            })
        })
        .collect();
    let held = st.robot.held.map(|h| es.objs[h as usize].name.clone());
    let (tail, full): (Vec<Value>, Vec<String>) = if cfg.episodic {
        (
            cfg.history_window
                .tail(log, cfg.k)
                .iter()
                .map(|s| {
                    json!({
                        "step": s.step,
                        "action": s.action,
                        "status": s.status,
                        "reason": s.reason.map(|r| r.as_str()),
                        "message": s.message,
                        "rationale": s.rationale,
                    })
                })
                .collect(),
            log.iter()
                .map(|s| {
                    format!(
                        "{}. {} -> {:?}{}",
                        s.step,
                        if s.action.is_empty() {
                            "(no action)"
                        } else {
                            &s.action
                        },
                        s.status,
                        s.reason
                            .map(|r| format!(" {}", r.as_str()))
                            .unwrap_or_default()
                    )
                })
                .collect(),
        )
    } else {
        (vec![], vec![])
    };
    let scene_graph = match (cfg.scene_graph, mem) {
        (false, _) => Value::Null,
        (true, Some(m)) => dynaplan_memory::observed_scene_graph(es, st, m),
        (true, None) => dynaplan_memory::scene_graph(es, st),
    };
    json!({
        "task_instruction": side.instruction,
        "goal_condition": {
            "description": side.goal_description,
            "bddl": es.task.problem.goal.to_string(),
        },
        "object_list": objects,
        "object_abilities": abilities,
        "current_hand_state": {"holding": held},
        "nearby_task_objects": nearby,
        "scene_graph": scene_graph,
        "execution_history_tail": tail,
        "execution_history_full": full,
        "process_safety_obligations": side.process_safety.iter().map(|p| json!({
            "obligation": p.description,
            "applies_to": format!("{}{}", p.action, p.target.as_ref().map(|t| format!("({t})")).unwrap_or_default()),
            "when": format!("{:?}", p.when).to_lowercase(),
        })).chain(side.termination_safety.iter().map(|t| json!({
            "obligation": t.description,
            "applies_to": "DONE",
            "when": "before",
        }))).collect::<Vec<_>>(),
        "wash_rules": side.wash_rules.iter().map(|w| json!({"substance": w.substance, "requires": w.requires})).collect::<Vec<_>>(),
        "required_wash_sources": side.required_wash_sources,
        // The step this context is for: a scene-graph entry with this `last_seen_step` is in
        // view now.
        "current_step": log.last().map_or(0, |s| s.step),
    })
}

mod compact;
mod encoding;
mod layout;
pub use encoding::{CONTEXT_HEADER, ContextEncoding, compact_context, layout_rank, request_text};
mod window;
pub use window::HistoryWindow;

/// Build contexts for every episode that needs a decision and has none for this step.
#[allow(clippy::type_complexity)]
pub fn build_contexts(
    cfg: Res<MemoryConfig>,
    mut episodes: Query<
        (
            &Episode,
            &EpisodeData,
            &EpisodeMembers,
            &RobotState,
            &mut Kernel,
            &StepLog,
            &mut PlannerContext,
            &mut Observation,
            Option<&mut RawImages>,
        ),
        With<NeedsContext>,
    >,
    objects: Query<(&mut WorldPose, &mut ObjectState), Without<RobotLink>>,
) {
    for (ep, data, members, robot, mut kernel, log, mut ctx, mut obs, raw) in &mut episodes {
        if ep.phase != Phase::NeedsDecision || ctx.step == Some(ep.step) {
            continue;
        }
        let es = &data.0;
        let k = &mut kernel.0;
        dynaplan_core::episode::gather(members, robot, ep.ticks, &objects, es.objs.len(), k);
        let mem = match cfg.sight() {
            Some(sight) => {
                // The first look (step 0, right after grounding); later ones happened after
                // physics and make this a no-op.
                obs.0.set_sight(sight);
                obs.0.observe(es, k, ep.step);
                Some(&obs.0)
            }
            None => None,
        };
        let mut json = build_context_from(es, k, mem, &log.0, &cfg);
        // Episodic frames: the view the previous context showed decided the step after it.
        if let (Some(s), Some(png)) = (ctx.step, ctx.egocentric.take()) {
            ctx.history.push((s + 1, png));
        }
        let tail: Vec<u32> = if cfg.episodic && cfg.images {
            dynaplan_core::episode::last_steps(&log.0, cfg.k)
                .iter()
                .map(|s| s.step)
                .collect()
        } else {
            vec![]
        };
        ctx.history.retain(|(s, _)| tail.contains(s));
        let map = (cfg.semantic_map && cfg.images).then(|| match mem {
            Some(m) => dynaplan_memory::observed_semantic_map_image(es, k, m, cfg.map_size),
            None => dynaplan_memory::semantic_map_image(es, k, cfg.map_size),
        });
        // The camera sees the true scene in view (never what is shut in closed containers).
        let view = first_person(es, k, mem, ep.step, &cfg);
        ctx.semantic_map = map.as_ref().map(|m| m.to_png());
        ctx.egocentric = view.as_ref().map(|v| v.to_png());
        if let Some(mut raw) = raw {
            raw.keep(ctx.step, map, view, &tail);
        }
        json["attached_images"] = Value::Array(
            ctx.images()
                .iter()
                .map(|(n, _)| Value::String(image_description(n)))
                .collect(),
        );
        ctx.json = json;
        ctx.step = Some(ep.step);
    }
}

/// The first-person view of a context (None without images): in `observed` mode the image of
/// the memory's last look at `st` (the pass that decided what is seen; rendered anew when the
/// memory did not look at `st`), else [`dynaplan_memory::egocentric_image`].
fn first_person(
    es: &EpisodeStatic,
    st: &SimState,
    mem: Option<&ObservationMemory>,
    step: u32,
    cfg: &MemoryConfig,
) -> Option<dynaplan_memory::image::RgbImage> {
    if !cfg.images {
        return None;
    }
    let (w, h) = cfg.view_size;
    match cfg.sight() {
        Some(sight @ dynaplan_memory::Sight::Camera { .. }) => {
            Some(match mem.and_then(|m| m.frame_of(st, step)) {
                Some(img) => img.clone(),
                None => dynaplan_memory::sight::look(es, st, sight)
                    .and_then(|l| l.image)
                    .expect("a camera look renders the view"),
            })
        }
        _ => Some(dynaplan_memory::egocentric_image(es, st, w, h)),
    }
}

/// One planner context from scratch, as [`build_contexts`] builds it for a robot that looks
/// only now (no episodic frames): the JSON and, as `cfg` asks, the semantic map and the
/// first-person view. For benchmarks and tools; the engine builds contexts in the schedule.
pub fn context_with_images(
    es: &EpisodeStatic,
    st: &SimState,
    log: &[StepRecord],
    cfg: &MemoryConfig,
) -> PlannerContext {
    let step = log.last().map_or(0, |s| s.step);
    let mem = cfg
        .sight()
        .map(|sight| ObservationMemory::observed_with(sight, es, st, step));
    let mut json = build_context_from(es, st, mem.as_ref(), log, cfg);
    let mut ctx = PlannerContext {
        step: Some(step),
        semantic_map: (cfg.semantic_map && cfg.images).then(|| match &mem {
            Some(m) => dynaplan_memory::observed_semantic_map_png(es, st, m, cfg.map_size),
            None => dynaplan_memory::semantic_map_png(es, st, cfg.map_size),
        }),
        egocentric: first_person(es, st, mem.as_ref(), step, cfg).map(|v| v.to_png()),
        ..Default::default()
    };
    json["attached_images"] = Value::Array(
        ctx.images()
            .iter()
            .map(|(n, _)| Value::String(image_description(n)))
            .collect(),
    );
    ctx.json = json;
    ctx
}

pub use dynaplan_core::exchange::{ContextLog, SavedContext};

/// Keep the context behind each proposal (runs in Guard, after Decide).
pub fn save_contexts(mut episodes: Query<(&Episode, &PlannerContext, &mut ContextLog)>) {
    for (ep, ctx, mut log) in &mut episodes {
        if ep.phase == Phase::Proposed
            && ctx.step == Some(ep.step)
            && log.0.last().is_none_or(|c| c.step != ep.step + 1)
        {
            log.0.push(SavedContext {
                step: ep.step + 1,
                json: ctx.json.clone(),
                semantic_map: ctx.semantic_map.clone(),
                egocentric: ctx.egocentric.clone(),
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn observed_by_default_and_full_for_specs_recorded_before_it_existed() {
        assert_eq!(
            MemoryConfig::default().observability,
            Observability::Observed
        );
        let old: MemoryConfig =
            serde_json::from_value(json!({"semantic_map": true, "k": 3})).unwrap();
        assert_eq!(old.observability, Observability::Full);
        assert_eq!(old.k, 3);
        let now = serde_json::to_value(MemoryConfig::default()).unwrap();
        assert_eq!(now["observability"], "observed");
        let back: MemoryConfig = serde_json::from_value(now).unwrap();
        assert_eq!(back, MemoryConfig::default());
        for o in [
            Observability::Observed,
            Observability::Room,
            Observability::Full,
        ] {
            assert_eq!(Observability::parse(o.as_str()), Some(o));
        }
        assert_eq!(Observability::parse("partial"), None);
        // A spec from before the camera (no min_visible_pixels) replays `observed` by the room
        // rule; a spec written now looks with the camera.
        let before: MemoryConfig =
            serde_json::from_value(json!({"observability": "observed"})).unwrap();
        assert_eq!(before.sight(), Some(dynaplan_memory::Sight::Room));
        let now: MemoryConfig =
            serde_json::from_value(serde_json::to_value(MemoryConfig::default()).unwrap()).unwrap();
        assert!(matches!(
            now.sight(),
            Some(dynaplan_memory::Sight::Camera { min_pixels: 4, .. })
        ));
    }

    #[test]
    fn images_are_listed_in_attachment_order() {
        let ctx = PlannerContext {
            semantic_map: Some(vec![1]),
            egocentric: Some(vec![2]),
            history: vec![(3, vec![3]), (4, vec![4])],
            ..Default::default()
        };
        let names: Vec<String> = ctx.images().into_iter().map(|(n, _)| n).collect();
        assert_eq!(
            names,
            [
                "semantic_map",
                "egocentric",
                "egocentric_before_step_3",
                "egocentric_before_step_4"
            ]
        );
        assert_eq!(
            image_description("egocentric_before_step_3"),
            "first-person view before step 3"
        );
    }
}
