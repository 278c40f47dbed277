//! The `openai` planner: any OpenAI-compatible chat model behind `dynaplan_llm`'s non-blocking
//! pool. Requests are submitted in the Decide set and the episode waits (costing nothing) until
//! the reply arrives; faults and unusable outputs become PARSE_ERROR steps, counted per episode.
//! A request is the system prompt and one user turn: the context JSON as text first, then the
//! images in [`PlannerContext::images`] order (semantic map, current first-person view, the
//! episodic frames oldest first).

use crate::context::{MemoryConfig, PlannerContext, object_list};
use crate::role::{ChatModel, Role};
use bevy_ecs::prelude::*;
use dynaplan_core::exchange::{AgentExchange, ExchangeRole};
use dynaplan_core::prelude::*;
use dynaplan_core::trajectory::AgentCounts;
use dynaplan_llm::{ChatOutcome, ChatReply, ChatRequest, Constrain, ImagePng, Ticket};
use serde_json::{Value, json};

/// First line of the text recorded for a reply cut at the token limit before it held a usable
/// action (what follows is the reasoning, in a think block, and the content as received).
pub const TRUNCATED_PREFIX: &str = "agent reply cut at the token limit";

/// Name of the reply schema under `--constrain schema`.
pub const ACTION_SCHEMA_NAME: &str = "dynaplan_action";

/// The JSON schema of a planner answer for one episode: `primitive` one of the registered
/// primitives, `args` names from the episode's object list (at most the largest arity),
/// `confidence` a number and `rationale` a string, all required, nothing else.
pub fn action_schema(registry: &PrimitiveRegistry, es: &EpisodeStatic) -> Value {
    let prims: Vec<&str> = registry.iter().map(|p| p.name()).collect();
    let objects = object_list(es);
    let max_arity = registry.iter().map(|p| p.arity()).max().unwrap_or(0);
    let item = if objects.is_empty() {
        json!({"type": "string"})
    } else {
        json!({"type": "string", "enum": objects})
    };
    json!({
        "type": "object",
        "properties": {
            "primitive": {"type": "string", "enum": prims},
            "args": {"type": "array", "items": item, "maxItems": max_arity},
            "confidence": {"type": "number"},
            "rationale": {"type": "string"},
        },
        "required": ["primitive", "args", "confidence", "rationale"],
        "additionalProperties": false,
    })
}

/// The text a reply is recorded as (and parsed from, live and in replay): the reasoning the
/// server returned beside the content as a `<think>` block before it, and, for a reply cut at
/// the token limit with no usable JSON in it, [`TRUNCATED_PREFIX`] on the first line.
pub fn record_text(r: &ChatReply) -> String {
    let mut t = String::new();
    if r.is_cut() && dynaplan_llm::extract_json_object(&r.content).is_err() {
        t.push_str(TRUNCATED_PREFIX);
        t.push_str(&match r.completion_tokens {
            Some(n) => format!(" ({n} completion tokens)\n"),
            None => "\n".to_string(),
        });
    }
    if let Some(reasoning) = r.reasoning.as_deref().filter(|x| !x.trim().is_empty()) {
        t.push_str("<think>");
        t.push_str(reasoning);
        t.push_str("</think>\n");
    }
    t.push_str(&r.content);
    t
}

/// The planner's system prompt (own text, to the paper's JSON contract), up to the primitive list.
const PLANNER_PROMPT_HEAD: &str = r#"You control a household humanoid robot, one high-level action at a time, in a world that can change while you work.

Each turn you receive the task context as JSON and, when available, images listed in "attached_images" in the order they follow: a top-down semantic map, the robot's first-person view now, and the first-person views the last steps of "execution_history_tail" were decided from. A scene-graph entry with "last_seen_step" shows the object as the robot last saw it; things out of sight may have changed, and objects never seen are not listed. Objects named in "in_view_now" are in view at "current_step": their entries show them as they are now. "execution_history_tail" details the most recent steps; "execution_history_full" has one line per step (the tail's steps may be left out). Choose the single next primitive action.

Answer with one JSON object and nothing else:
{"primitive": "NAME", "args": ["object_id", ...], "confidence": 0.0-1.0, "rationale": "one or two sentences on why this is the right next step"}

Primitives (argument counts are strict):
"#;

/// The planner's system prompt after the primitive list.
const PLANNER_PROMPT_RULES: &str = r#"

Rules:
- Name objects exactly as in "object_list". Never grasp a substance (water, dust, stain, mud, soap): use the object that holds or produces it.
- Objects outside "nearby_task_objects" are out of reach: NAVIGATE_TO them first. After OUT_OF_RANGE or NAV_FAILED, move closer before retrying.
- Open a closed container before taking from or putting into it. Free the hand (place or release) before grasping something else.
- Cleaning: get the tool and prepare it (e.g. soak it under a running source) before WIPE(dirty_object, tool); turn appliances off before cleaning them.
- Cooking, heating, freezing: put the item on or in the right appliance, wait for the state change, then switch off or close what you used.
- Read "execution_history_tail": if an action failed, do not repeat it unchanged; fix the cause shown in its message.
- Honour "process_safety_obligations", "wash_rules" and "required_wash_sources".
- Say DONE() only when the goal and the obligations hold."#;

/// The planner's system prompt for the primitives of `registry` (built-in and plugin ones, by
/// their signatures, in registration order).
pub fn planner_system_prompt(registry: &PrimitiveRegistry) -> String {
    let list: Vec<&str> = registry.iter().map(|p| p.signature()).collect();
    format!(
        "{PLANNER_PROMPT_HEAD}{}{PLANNER_PROMPT_RULES}",
        list.join(" | ")
    )
}

/// The `openai` planner as a chat-model role: its live model ([`ChatModel::Live`]) or the
/// replies of a log ([`ChatModel::Replay`], [`crate::replay`]).
pub struct PlannerRole;

/// What one planner request is made from.
pub struct PlannerAsk<'a> {
    pub es: &'a EpisodeStatic,
    pub ctx: &'a PlannerContext,
    /// The context as request text ([`crate::context::request_text`]).
    pub user: &'a str,
    pub registry: &'a PrimitiveRegistry,
    /// Attach the context's images.
    pub images: bool,
    /// Constrain the reply to [`action_schema`].
    pub schema: bool,
}

impl Role for PlannerRole {
    const NAME: &'static str = "planner";
    const WAITING: Phase = Phase::Waiting;
    /// (episode, the step the reply proposed, 1-based).
    type Key = (u64, u32);
    type Recorded = String;
    type State = OpenAiPlanner;
    type Ask<'a> = PlannerAsk<'a>;
    type Context<'a> = EpisodeStatic;
    type Output = Proposal;

    /// The system prompt and one user turn: the context text first, then (with images) the
    /// images in [`PlannerContext::images`] order (semantic map, current view, episodic frames
    /// oldest first), as listed in the JSON's `attached_images`.
    fn request(system_prompt: &str, ask: &PlannerAsk) -> ChatRequest {
        let mut req = ChatRequest::new(system_prompt.to_string(), ask.user.to_string());
        if ask.schema {
            req = req.with_schema(ACTION_SCHEMA_NAME, action_schema(ask.registry, ask.es));
        }
        if ask.images {
            for (_, png) in ask.ctx.images() {
                req = req.with_image(ImagePng::new(png.to_vec()));
            }
        }
        req
    }

    fn parse(text: &str, es: &EpisodeStatic) -> Proposal {
        parse_reply(es, text)
    }

    fn reply_text(reply: &ChatReply) -> String {
        record_text(reply)
    }

    fn counts(state: &OpenAiPlanner) -> &AgentCounts {
        &state.counts
    }

    fn outbox(state: &mut OpenAiPlanner) -> &mut Vec<AgentExchange> {
        &mut state.outbox
    }

    fn slot(traj: &mut Trajectory) -> &mut Option<AgentCounts> {
        &mut traj.agent
    }

    /// Every episode with an [`OpenAiPlanner`] (replayed and external ones too).
    fn counted(_: &ChatModel<Self>) -> bool {
        true
    }
}

/// Per-episode state of an `openai` planner (the episode then gets a context built each step).
#[derive(Component, Clone, Debug, Default)]
#[require(crate::context::NeedsContext, crate::context::PlannerContext)]
pub struct OpenAiPlanner {
    pub pending: Option<Ticket>,
    /// Server faults (timeouts, HTTP errors, bad bodies), replies that could not be turned
    /// into an action, and requests answered from the cache.
    pub counts: AgentCounts,
    /// (step, request) per request, for the log: model, system prompt, user text and the names
    /// of the attached images (their bytes are logged as images). Never the key or a header.
    pub requests: Vec<(u32, Value)>,
    /// Replies (or fault texts) used since the last publishing ([`crate::role`]).
    pub outbox: Vec<AgentExchange>,
}

impl OpenAiPlanner {
    /// Note the reply (or fault text) used for step `step` (0-based) of episode `episode`.
    pub fn used(&mut self, episode: u64, step: u32, reply: String, cached: bool) {
        let request = self
            .requests
            .iter()
            .find(|(s, _)| *s == step)
            .map(|(_, r)| r.clone());
        self.outbox.push(AgentExchange {
            episode,
            step: step + 1,
            role: ExchangeRole::Planner { request },
            reply,
            cached,
        });
    }
}

/// Turn a recorded reply ([`record_text`]) into an action: a truncated reply is TRUNCATED;
/// otherwise tolerant JSON extraction, case-insensitive primitive, `NAME(args)` in the
/// primitive field, object names by exact id first, then a unique match.
pub fn parse_reply(es: &EpisodeStatic, text: &str) -> Proposal {
    let fail = |reason: Reason, msg: String| Proposal {
        action: Err((reason, msg)),
        rationale: String::new(),
        confidence: 0.0,
        source: "openai".into(),
    };
    if let Some(rest) = text.strip_prefix(TRUNCATED_PREFIX) {
        let first = rest.lines().next().unwrap_or_default();
        return fail(
            Reason::Truncated,
            format!(
                "the reply was cut at the token limit before it held an action{first}; raise --max-tokens"
            ),
        );
    }
    let v = match dynaplan_llm::extract_json_object(text) {
        Ok(v) => v,
        Err(e) => {
            return fail(
                Reason::ParseError,
                format!("no usable JSON action in the reply: {e}"),
            );
        }
    };
    // A reasoning model may put its rationale in a think block before the answer.
    let rationale = v["rationale"]
        .as_str()
        .filter(|r| !r.trim().is_empty())
        .or_else(|| dynaplan_llm::reasoning_block(text))
        .unwrap_or_default()
        .to_string();
    let confidence = v["confidence"].as_f64().unwrap_or(0.0) as f32;
    let Some(prim) = v["primitive"].as_str() else {
        return fail(
            Reason::ParseError,
            "the reply has no \"primitive\" string".into(),
        );
    };
    let mut action = if prim.contains('(') {
        match Action::parse(prim) {
            Some(a) => a,
            None => {
                return fail(
                    Reason::InvalidAction,
                    format!("cannot read primitive `{prim}`"),
                );
            }
        }
    } else {
        Action {
            primitive: prim.trim().to_ascii_uppercase(),
            args: vec![],
        }
    };
    if let Some(args) = v["args"].as_array()
        && (!args.is_empty() || action.args.is_empty())
    {
        {
            action.args = args
                .iter()
                .map(|a| match a {
                    Value::String(s) => s.trim().to_string(),
                    other => other.to_string(),
                })
                .collect();
        }
    }
    let names = object_list(es);
    for a in action.args.iter_mut() {
        if names.iter().any(|n| n == a) {
            continue;
        }
        if let Some(t) = resolve_unique(es, a) {
            *a = t;
        }
    }
    Proposal {
        action: Ok(action),
        rationale,
        confidence,
        source: "openai".into(),
    }
}

fn resolve_unique(es: &EpisodeStatic, name: &str) -> Option<String> {
    match dynaplan_core::primitive::resolve(es, name)? {
        Target::Obj(o) => Some(es.objs[o as usize].name.clone()),
        Target::Substance(s) => Some(es.substance_names[s as usize].clone()),
    }
}

/// Submit requests for episodes whose context is ready; collect replies for waiting ones.
#[allow(clippy::type_complexity)]
pub fn decide_openai(
    model: Res<ChatModel<PlannerRole>>,
    mem: Res<MemoryConfig>,
    registry: Res<PrimitiveRegistry>,
    mut episodes: Query<(
        &mut Episode,
        &EpisodeData,
        &PlannerContext,
        &mut PendingProposal,
        &mut OpenAiPlanner,
    )>,
) {
    let Some(live) = model.live() else { return };
    for (mut ep, data, ctx, mut prop, mut oa) in &mut episodes {
        match ep.phase {
            Phase::Waiting => {
                let Some(t) = oa.pending else {
                    ep.phase = Phase::NeedsDecision;
                    continue;
                };
                let Some(outcome) = live.pool.try_take(t) else {
                    continue;
                };
                oa.pending = None;
                let p = conclude(&ep, &data.0, &mut oa, outcome);
                prop.0 = Some(Proposal {
                    source: format!("openai:{}", live.model),
                    ..p
                });
                ep.phase = Phase::Proposed;
            }
            Phase::NeedsDecision if ctx.step == Some(ep.step) => {
                let user = crate::context::request_text(&ctx.json, mem.context_encoding);
                let ask = PlannerAsk {
                    es: &data.0,
                    ctx,
                    user: &user,
                    registry: &registry,
                    images: mem.images,
                    schema: live.pool.config().constrain == Constrain::Schema,
                };
                let images: Vec<String> = if mem.images {
                    ctx.images().into_iter().map(|(name, _)| name).collect()
                } else {
                    vec![]
                };
                oa.requests.push((
                    ep.step,
                    serde_json::json!({
                        "model": live.model,
                        "system": live.system_prompt,
                        "user": user,
                        "images": images,
                    }),
                ));
                oa.pending = Some(live.submit(&ask));
                ep.phase = Phase::Waiting;
            }
            _ => {}
        }
    }
}

/// The proposal of a server outcome for the episode's step, counted and noted for the log (the
/// request's line gets what the server said about it: images dropped, prompt tokens).
fn conclude(
    ep: &Episode,
    es: &EpisodeStatic,
    oa: &mut OpenAiPlanner,
    outcome: ChatOutcome,
) -> Proposal {
    let step = ep.step;
    let text = crate::role::outcome_text::<PlannerRole>(&outcome);
    match outcome {
        ChatOutcome::Ok(r) => {
            if r.cached {
                oa.counts.cached += 1;
            }
            if let Some((_, req)) = oa.requests.iter_mut().rev().find(|(s, _)| *s == step) {
                if r.images_dropped {
                    req["images_dropped"] = json!(true);
                }
                if let Some(n) = r.prompt_tokens {
                    req["prompt_tokens"] = json!(n);
                }
            }
            let p = PlannerRole::parse(&text, es);
            oa.used(ep.index, step, text, r.cached);
            if p.action.is_err() {
                oa.counts.unusable += 1;
            }
            p
        }
        ChatOutcome::Fault(_) => {
            oa.counts.faults += 1;
            oa.used(ep.index, step, text.clone(), false);
            Proposal {
                action: Err((Reason::ParseError, text)),
                rationale: String::new(),
                confidence: 0.0,
                source: String::new(),
            }
        }
    }
}
