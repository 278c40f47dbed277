//! The red agent: a chat model chooses which perturbation acts at a budget slot (SPEC §4
//! contract `{"noise_type", "applied_stage", "params"}`), from a menu of the applicable types and
//! their candidate parameters that the engine computed. The engine keeps the budget, the slot
//! timing and every guarantee: the answer must name a listed type, its stage and one of its
//! listed parameter sets (for a type acting after the step, the type alone), and a world change
//! must still be recoverable. Anything else (faults, garbage, an unlisted choice, `none` where
//! the budget requires a perturbation) falls back to the budgeted sampler and is counted.
//!
//! While the model thinks, the episode is in `Phase::Perturbing`: its physics, the settling
//! check of its last step and its recording wait, so trajectories do not depend on the
//! server's latency and a replay (which never waits) reproduces them.

use crate::{Params, PerturbPlan, Perturbation};
use dynaplan_agents::role::{ReplyMap, Role};
use dynaplan_core::exchange::AgentExchange;
use dynaplan_core::prelude::*;
use dynaplan_core::trajectory::AgentCounts;
use dynaplan_llm::{ChatRequest, Ticket};
use serde_json::{Value, json};
use std::sync::Arc;

/// Prefix of the text recorded for a transport fault (every chat-model role's).
pub use dynaplan_agents::role::FAULT_PREFIX;

/// Recorded replies (text, cached) by (episode, slot step, execution level?).
pub type RedReplies = ReplyMap<RedRole>;

/// Parameter sets shown (and accepted) per type on the menu.
pub const MENU_MAX: usize = 16;

/// The red agent as a chat-model role: who chooses at the budget's slots besides the seeded
/// sampler, in [`ChatModel<RedRole>`](dynaplan_agents::role::ChatModel) (none: the sampler alone; live or replayed: the red agent,
/// with the sampler as its fallback). The plugin starts with the sampler; the run's assembly
/// sets the red agent.
pub struct RedRole;

/// The menu a red-agent reply is read against.
pub struct RedMenu<'a> {
    pub options: &'a [(Arc<dyn Perturbation>, Vec<Params>)],
    pub none_allowed: bool,
}

impl Role for RedRole {
    const NAME: &'static str = "perturber";
    const WAITING: Phase = Phase::Perturbing;
    /// (episode, slot step, execution level?), see [`reply_key`].
    type Key = (u64, u32, bool);
    /// (reply text, served from the cache).
    type Recorded = (String, bool);
    type State = PerturbPlan;
    /// The slot's context ([`red_context`]).
    type Ask<'a> = Value;
    type Context<'a> = RedMenu<'a>;
    /// The choice, or why the answer cannot be used.
    type Output = Result<RedChoice, String>;

    fn request(system_prompt: &str, ctx: &Value) -> ChatRequest {
        ChatRequest::new(
            system_prompt.to_string(),
            format!(
                "Current disturbance slot JSON:\n{}",
                serde_json::to_string(ctx).expect("json")
            ),
        )
    }

    fn parse(text: &str, menu: &RedMenu) -> Self::Output {
        parse_choice(text, menu.options, menu.none_allowed)
    }

    fn counts(plan: &PerturbPlan) -> &AgentCounts {
        &plan.red_counts
    }

    fn outbox(plan: &mut PerturbPlan) -> &mut Vec<AgentExchange> {
        &mut plan.red_outbox
    }

    fn slot(traj: &mut Trajectory) -> &mut Option<AgentCounts> {
        &mut traj.red_agent
    }
}

/// The key of a slot in [`RedReplies`].
pub fn reply_key(episode: u64, step: u32, level: PerturbLevel) -> (u64, u32, bool) {
    (episode, step, level == PerturbLevel::Execution)
}

/// The red agent's system prompt (own text, to the SPEC §4 output contract).
pub const RED_SYSTEM_PROMPT: &str = r#"You stress-test a household robot that is carrying out a long task. At this moment one disturbance may happen to it. Pick the one that best tests whether the robot notices a changed world or a failed action and recovers, while staying realistic for a home: someone moves a needed object, a door or appliance is left in another state, the robot's drive or grasp fails.

You get the task, the robot's recent steps, and a menu: for each disturbance type that can happen now, its stage and the exact parameter sets that are possible. Choose only from the menu.

Answer with one JSON object and nothing else:
{"noise_type": "<a type from the menu, or none>", "applied_stage": "before"|"during"|"after"|"none", "params": {<one parameter set copied from that type's menu entry>}}

Prefer disturbances that touch what the robot needs next or has just achieved. Answer "none" only if the menu says none is allowed."#;

/// A request in flight for one slot.
#[derive(Clone, Debug)]
pub struct RedPending {
    pub ticket: Ticket,
    /// The step the slot belongs to (execution: the step about to run; environment: the step
    /// about to be decided).
    pub step: u32,
    pub level: PerturbLevel,
}

/// What the red agent decided for a slot.
#[derive(Clone, Debug, PartialEq)]
pub enum RedChoice {
    /// A listed type and (for types acting now) one of its listed parameter sets.
    Pick { noise_type: String, params: Params },
    /// No perturbation at this slot (only when the budget allows it).
    Skip,
    /// Unusable answer or fault: the sampler decides.
    Fallback,
}

fn stage_word(s: PerturbStage) -> &'static str {
    match s {
        PerturbStage::Before => "before",
        PerturbStage::During => "during",
        PerturbStage::After => "after",
    }
}

/// The request context for one slot.
pub fn red_context(
    es: &EpisodeStatic,
    level: PerturbLevel,
    options: &[(Arc<dyn Perturbation>, Vec<Params>)],
    history: &[StepRecord],
    action: Option<&Action>,
    none_allowed: bool,
) -> Value {
    let tail: Vec<Value> = dynaplan_core::episode::last_steps(history, 5)
        .iter()
        .map(|s| json!({"step": s.step, "action": s.action, "status": s.status}))
        .collect();
    let menu: Vec<Value> = options
        .iter()
        .map(|(t, cands)| {
            let sets: Vec<&Params> = cands.iter().take(MENU_MAX).collect();
            json!({
                "noise_type": t.name(),
                "applied_stage": stage_word(t.stage()),
                "params": if t.stage() == PerturbStage::After { json!([{}]) } else { json!(sets) },
            })
        })
        .collect();
    json!({
        "task_instruction": es.task.sidecar.instruction,
        "level": match level {
            PerturbLevel::Environment => "environment (before the robot's next decision)",
            PerturbLevel::Execution => "execution (the action about to run)",
        },
        "action_about_to_run": action.map(|a| a.to_string()),
        "recent_steps": tail,
        "menu": menu,
        "none_allowed": none_allowed,
    })
}

/// Submit the request of one slot (its context from [`red_context`]).
pub fn submit(
    red: &dynaplan_agents::role::LiveAgent<RedRole>,
    ctx: &Value,
    step: u32,
    level: PerturbLevel,
) -> RedPending {
    RedPending {
        ticket: red.submit(ctx),
        step,
        level,
    }
}

/// Validate an answer against the menu; Err says why it cannot be used.
pub fn parse_choice(
    text: &str,
    options: &[(Arc<dyn Perturbation>, Vec<Params>)],
    none_allowed: bool,
) -> Result<RedChoice, String> {
    let v = dynaplan_llm::extract_json_object(text).map_err(|e| e.to_string())?;
    let name = v["noise_type"]
        .as_str()
        .ok_or("no noise_type string")?
        .trim()
        .to_ascii_lowercase();
    if name == "none" {
        return if none_allowed {
            Ok(RedChoice::Skip)
        } else {
            Err("`none` is not allowed at this slot".into())
        };
    }
    let (t, cands) = options
        .iter()
        .find(|(t, _)| t.name() == name)
        .ok_or_else(|| format!("`{name}` is not on the menu"))?;
    if let Some(stage) = v["applied_stage"].as_str()
        && stage.trim().to_ascii_lowercase() != stage_word(t.stage())
    {
        return Err(format!(
            "`{name}` acts {}, not {stage}",
            stage_word(t.stage())
        ));
    }
    if t.stage() == PerturbStage::After {
        return Ok(RedChoice::Pick {
            noise_type: name,
            params: Params::new(),
        });
    }
    let params: Params = match &v["params"] {
        Value::Object(m) => m
            .iter()
            .map(|(k, v)| {
                let s = match v {
                    Value::String(s) => s.clone(),
                    other => other.to_string(),
                };
                (k.clone(), s)
            })
            .collect(),
        Value::Null if cands.len() == 1 => cands[0].clone(),
        _ => return Err("params must be an object".into()),
    };
    if params.is_empty() && cands.len() == 1 {
        return Ok(RedChoice::Pick {
            noise_type: name,
            params: cands[0].clone(),
        });
    }
    if !cands.iter().take(MENU_MAX).any(|c| *c == params) {
        return Err(format!("params {params:?} are not listed for `{name}`"));
    }
    Ok(RedChoice::Pick {
        noise_type: name,
        params,
    })
}

/// The choice a (live or recorded) reply makes, counted: faults and unusable answers fall back
/// to the sampler.
pub fn resolve(
    text: &str,
    cached: bool,
    options: &[(Arc<dyn Perturbation>, Vec<Params>)],
    none_allowed: bool,
    counts: &mut AgentCounts,
) -> RedChoice {
    if cached {
        counts.cached += 1;
    }
    if text.starts_with(FAULT_PREFIX) {
        counts.faults += 1;
        return RedChoice::Fallback;
    }
    match RedRole::parse(
        text,
        &RedMenu {
            options,
            none_allowed,
        },
    ) {
        Ok(c) => c,
        Err(_) => {
            counts.unusable += 1;
            RedChoice::Fallback
        }
    }
}
