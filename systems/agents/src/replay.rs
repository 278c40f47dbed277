//! Replaying recorded model replies: the `openai` planner's parser fed from a log instead of a
//! server, so a recorded run re-simulates exactly without any agent server.

use crate::context::PlannerContext;
use crate::openai::{OpenAiPlanner, parse_reply};
use bevy_ecs::prelude::*;
use dynaplan_core::prelude::*;
use std::collections::BTreeMap;
use std::sync::Arc;

/// Recorded raw replies by (episode index, step number the reply proposed, 1-based).
pub type Replies = BTreeMap<(u64, u32), String>;

/// Prefix of the text the `openai` planner records for a transport fault.
pub const FAULT_PREFIX: &str = "agent fault after";

/// The recorded replies of a run.
#[derive(Resource, Clone)]
pub struct ReplayBackend {
    pub model: String,
    pub replies: Arc<Replies>,
}

/// Marks an episode whose `openai` planner is replayed from recorded replies. The episode also
/// carries an [`OpenAiPlanner`] (so counters and the reply log look like the original run's).
#[derive(Component, Clone, Debug, Default)]
#[require(OpenAiPlanner)]
pub struct ReplayPlanner {
    /// Steps with no recorded reply (the log and the replay diverged).
    pub missing: u32,
}

/// Propose from the recorded reply of each step.
#[allow(clippy::type_complexity)]
pub fn decide_replay(
    backend: Res<ReplayBackend>,
    mut episodes: Query<(
        &mut Episode,
        &EpisodeData,
        &PlannerContext,
        &mut PendingProposal,
        &mut OpenAiPlanner,
        &mut ReplayPlanner,
    )>,
) {
    for (mut ep, data, ctx, mut prop, mut oa, mut rp) in &mut episodes {
        if ep.phase != Phase::NeedsDecision || ctx.step != Some(ep.step) {
            continue;
        }
        let source = format!("openai:{}", backend.model);
        let reply = backend.replies.get(&(ep.index, ep.step + 1));
        if let Some(text) = reply {
            oa.replies.push((ep.step, text.clone()));
        }
        let p = match reply {
            Some(text) if text.starts_with(FAULT_PREFIX) => {
                oa.faults += 1;
                Proposal {
                    action: Err((Reason::ParseError, text.clone())),
                    rationale: String::new(),
                    confidence: 0.0,
                    source,
                }
            }
            Some(text) => {
                let p = parse_reply(&data.0, text);
                if p.action.is_err() {
                    oa.unusable += 1;
                }
                Proposal { source, ..p }
            }
            None => {
                rp.missing += 1;
                Proposal {
                    action: Err((Reason::ParseError, "no recorded reply for this step".into())),
                    rationale: String::new(),
                    confidence: 0.0,
                    source,
                }
            }
        };
        prop.0 = Some(p);
        ep.phase = Phase::Proposed;
    }
}
