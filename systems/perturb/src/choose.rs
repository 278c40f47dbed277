//! The red agent's choice among the candidates (live, replayed or the sampler's fallback).

use super::*;
use dynaplan_agents::role::{ChatModel, LiveAgent, Replies, outcome_text};
use dynaplan_core::exchange::{AgentExchange, ExchangeRole};

/// Collect red-agent replies: the episode resumes where it stopped (execution slots before the
/// step runs, environment slots before the next decision) and the slot's system uses the reply.
pub fn collect_red(
    backend: Res<ChatModel<red::RedRole>>,
    mut episodes: Query<(&mut Episode, &mut PerturbPlan)>,
) {
    let Some(red) = backend.live() else { return };
    for (mut ep, mut plan) in &mut episodes {
        if ep.phase != Phase::Perturbing {
            continue;
        }
        let Some(p) = plan.red_pending.clone() else {
            ep.phase = Phase::NeedsDecision;
            continue;
        };
        let Some(outcome) = red.pool.try_take(p.ticket) else {
            continue;
        };
        plan.red_pending = None;
        plan.red_reply = Some((p.step, p.level, outcome));
        ep.phase = match p.level {
            PerturbLevel::Execution => Phase::Proposed,
            PerturbLevel::Environment => Phase::NeedsDecision,
        };
    }
}

/// How a slot is decided.
pub(crate) enum Decision {
    /// Ask the red agent first (its request was just submitted).
    Asked,
    /// The red agent chose this (type, params).
    Red(String, Params),
    /// The red agent chose no perturbation.
    Skip,
    /// The sampler decides.
    Sample,
}

/// Red-agent backends of the world: live, or replayed from a log.
#[derive(Clone, Copy)]
pub(crate) struct RedBackends<'a> {
    pub(crate) live: Option<&'a LiveAgent<red::RedRole>>,
    pub(crate) replay: Option<&'a Replies<red::RedRole>>,
}

impl RedBackends<'_> {
    pub(crate) fn label(&self) -> String {
        match (self.live, self.replay) {
            (Some(r), _) => format!("red:{}", r.model),
            (None, Some(r)) => format!("red:{}", r.model),
            (None, None) => "sampler".into(),
        }
    }
}

/// Decide a slot with the red agent if there is one: use its reply for this slot (live, or
/// recorded when replaying), or submit a request (the caller then pauses the episode).
#[allow(clippy::too_many_arguments)]
pub(crate) fn red_decision(
    red: RedBackends,
    plan: &mut PerturbPlan,
    es: &EpisodeStatic,
    episode: u64,
    level: PerturbLevel,
    step: u32,
    options: &[(Arc<dyn Perturbation>, Vec<Params>)],
    history: &[StepRecord],
    action: Option<&Action>,
) -> Decision {
    let none_allowed = plan.strict_slots;
    let decide = |plan: &mut PerturbPlan, text: String, cached: bool| {
        let choice = red::resolve(&text, cached, options, none_allowed, &mut plan.red_counts);
        plan.red_outbox.push(AgentExchange {
            episode,
            step,
            role: ExchangeRole::Perturber { level },
            reply: text,
            cached,
        });
        match choice {
            red::RedChoice::Pick { noise_type, params } => Decision::Red(noise_type, params),
            red::RedChoice::Skip => Decision::Skip,
            red::RedChoice::Fallback => Decision::Sample,
        }
    };
    if let Some(rp) = red.replay {
        return match rp.get(&red::reply_key(episode, step, level)) {
            Some((text, cached)) => decide(plan, text.clone(), *cached),
            None => Decision::Sample,
        };
    }
    let Some(live) = red.live else {
        return Decision::Sample;
    };
    match plan.red_reply.take() {
        Some((s, l, outcome)) if s == step && l == level => {
            let cached = matches!(&outcome, dynaplan_llm::ChatOutcome::Ok(r) if r.cached);
            decide(plan, outcome_text::<red::RedRole>(&outcome), cached)
        }
        _ => {
            let ctx = red::red_context(es, level, options, history, action, none_allowed);
            plan.red_pending = Some(red::submit(live, &ctx, step, level));
            Decision::Asked
        }
    }
}
