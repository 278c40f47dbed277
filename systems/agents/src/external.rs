//! The `external` planner: decisions made outside the engine (a Python callable, a Gymnasium
//! agent) and handed in through the [`ExternalAnswers`] resource. An episode whose context is
//! ready and has no answer waits (costing nothing, like an `openai` episode waiting on its
//! server) and is listed in [`ExternalAnswers::waiting`]; the driver (the batch runner or a
//! step-by-step environment) answers the waiting episodes and ticks again.
//!
//! An answer is read like a chat model's reply, by the `openai` parser: a JSON object
//! (`{"primitive", "args", ...}`) or the primitive call as text (`GRASP(apple.n.01_1)`, stored
//! as `{"primitive": "GRASP(apple.n.01_1)"}`). What cannot be read is an invalid step with its
//! reason, never an error; a fault of the agent itself (it raised, it returned no answer) is a
//! PARSE_ERROR step counted in the episode's `agent.faults`. The answer texts are kept in the
//! episode's [`OpenAiPlanner`] exchanges and recorded, so a recorded run replays from its log.

use crate::context::PlannerContext;
use crate::openai::{OpenAiPlanner, parse_reply};
use crate::replay::FAULT_PREFIX;
use bevy_ecs::prelude::*;
use dynaplan_core::prelude::*;
use std::collections::HashMap;

/// What the agent answered for one waiting episode.
#[derive(Clone, Debug, PartialEq)]
pub enum Answer {
    /// A reply: a JSON action object or a primitive call as text.
    Text(String),
    /// The agent failed to answer (it raised, or returned no answer for this episode).
    Fault(String),
}

/// Marks an episode decided outside the engine. The episode also carries an
/// [`OpenAiPlanner`] for its counters and its reply log.
#[derive(Component, Clone, Debug, Default)]
#[require(OpenAiPlanner)]
pub struct ExternalPlanner;

/// Answers handed in by the driver, and the episodes waiting for one.
#[derive(Resource, Default, Debug)]
pub struct ExternalAnswers {
    pub answers: HashMap<Entity, Answer>,
    /// Episodes that wait for an answer, in the order they started waiting.
    pub waiting: Vec<Entity>,
}

/// The text an answer is recorded as (and replayed from): JSON stays as it is, a primitive
/// call becomes `{"primitive": CALL}`, a fault is prefixed with [`FAULT_PREFIX`].
pub fn recorded_text(answer: &Answer) -> String {
    match answer {
        Answer::Text(t) if t.trim_start().starts_with('{') => t.clone(),
        Answer::Text(t) => serde_json::json!({"primitive": t.trim()}).to_string(),
        Answer::Fault(m) => format!("{FAULT_PREFIX} 1 attempt(s): {m}"),
    }
}

/// Propose from the answers of the episodes that have one; the others wait.
#[allow(clippy::type_complexity)]
pub fn decide_external(
    mut answers: ResMut<ExternalAnswers>,
    mut episodes: Query<
        (
            Entity,
            &mut Episode,
            &EpisodeData,
            &PlannerContext,
            &mut PendingProposal,
            &mut OpenAiPlanner,
        ),
        With<ExternalPlanner>,
    >,
) {
    for (e, mut ep, data, ctx, mut prop, mut oa) in &mut episodes {
        let ready = match ep.phase {
            Phase::NeedsDecision => ctx.step == Some(ep.step),
            Phase::Waiting => true,
            _ => false,
        };
        if !ready {
            continue;
        }
        let Some(answer) = answers.answers.remove(&e) else {
            if ep.phase != Phase::Waiting {
                ep.phase = Phase::Waiting;
                answers.waiting.push(e);
            }
            continue;
        };
        answers.waiting.retain(|w| *w != e);
        let text = recorded_text(&answer);
        oa.used(ep.index, ep.step, text.clone(), false);
        let p = match answer {
            Answer::Fault(_) => {
                oa.counts.faults += 1;
                Proposal {
                    action: Err((Reason::ParseError, text)),
                    rationale: String::new(),
                    confidence: 0.0,
                    source: String::new(),
                }
            }
            Answer::Text(_) => {
                let p = parse_reply(&data.0, &text);
                if p.action.is_err() {
                    oa.counts.unusable += 1;
                }
                p
            }
        };
        prop.0 = Some(Proposal {
            source: "external".into(),
            ..p
        });
        ep.phase = Phase::Proposed;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn answers_are_recorded_as_replies_the_openai_parser_reads() {
        assert_eq!(
            recorded_text(&Answer::Text(" GRASP(apple.n.01_1) ".into())),
            r#"{"primitive":"GRASP(apple.n.01_1)"}"#
        );
        let j = r#"{"primitive": "DONE", "args": []}"#;
        assert_eq!(recorded_text(&Answer::Text(j.into())), j);
        assert!(recorded_text(&Answer::Fault("boom".into())).starts_with(FAULT_PREFIX));
    }
}
