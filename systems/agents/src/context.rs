//! The planner context of SPEC §4, built per episode in [`EpisodeSystems::BuildContext`] for
//! planners that see only observations (`belief`, `openai`), with the paper's memory switches.

use bevy_ecs::prelude::*;
use dynaplan_core::prelude::*;
use serde_json::{Value, json};

/// Memory switches (the paper's memory ablation) and image sizes.
#[derive(Resource, Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct MemoryConfig {
    pub semantic_map: bool,
    pub scene_graph: bool,
    pub episodic: bool,
    pub images: bool,
    /// Steps kept in `execution_history_tail`.
    pub k: usize,
    /// Longer side of the semantic map, in pixels.
    pub map_size: u32,
    /// First-person view size (56..=224 in the paper).
    pub view_size: (u32, u32),
}

impl Default for MemoryConfig {
    fn default() -> Self {
        Self {
            semantic_map: true,
            scene_graph: true,
            episodic: true,
            images: true,
            k: 5,
            map_size: 224,
            view_size: (224, 224),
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
}

/// Marks episodes whose planner needs a [`PlannerContext`].
#[derive(Component, Clone, Copy, Debug, Default)]
pub struct NeedsContext;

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

/// Build the context JSON (without images) for the current state and history.
pub fn build_context(
    es: &EpisodeStatic,
    st: &SimState,
    log: &[StepRecord],
    cfg: &MemoryConfig,
) -> Value {
    let side = &es.task.sidecar;
    let objects = object_list(es);
    let abilities: serde_json::Map<String, Value> = objects
        .iter()
        .map(|n| (n.clone(), json!(abilities_of(es, n))))
        .collect();
    let nearby: Vec<&String> = objects
        .iter()
        .filter(|n| {
            es.by_name
                .get(n.as_str())
                .is_some_and(|&o| st.is_held(o) || es.robot.reaches(&st.robot, &st.aabb(es, o)))
        })
        .collect();
    let held = st.robot.held.map(|h| es.objs[h as usize].name.clone());
    let (tail, full): (Vec<Value>, Vec<String>) = if cfg.episodic {
        (
            dynaplan_core::episode::last_steps(log, cfg.k)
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
    let scene_graph = if cfg.scene_graph {
        dynaplan_memory::scene_graph(es, st)
    } else {
        Value::Null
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
    })
}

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
        ),
        With<NeedsContext>,
    >,
    objects: Query<(&mut WorldPose, &mut ObjectState), Without<RobotLink>>,
) {
    for (ep, data, members, robot, mut kernel, log, mut ctx) in &mut episodes {
        if ep.phase != Phase::NeedsDecision || ctx.step == Some(ep.step) {
            continue;
        }
        let es = &data.0;
        let k = &mut kernel.0;
        dynaplan_core::episode::gather(members, robot, ep.ticks, &objects, es.objs.len(), k);
        ctx.json = build_context(es, k, &log.0, &cfg);
        let opts = dynaplan_memory::MemoryOptions {
            semantic_map: cfg.semantic_map && cfg.images,
            scene_graph: false,
            images: cfg.images,
            map_size: cfg.map_size,
            view_size: cfg.view_size,
        };
        let view = dynaplan_memory::build(es, k, &opts);
        ctx.semantic_map = view.semantic_map;
        ctx.egocentric = view.egocentric;
        ctx.step = Some(ep.step);
    }
}

/// A planner context as it was used for one step.
#[derive(Clone, Debug)]
pub struct SavedContext {
    pub step: u32,
    pub json: Value,
    pub semantic_map: Option<Vec<u8>>,
    pub egocentric: Option<Vec<u8>>,
}

/// Every context an episode's planner was given (kept when a run asks for it).
#[derive(Component, Clone, Debug, Default)]
pub struct ContextLog(pub Vec<SavedContext>);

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
