//! Replaying recorded model replies: the `openai` planner's parser fed from a log instead of a
//! server ([`ChatModel::Replay`] of the [`PlannerRole`]), so a recorded run re-simulates exactly
//! without any agent server.

use crate::context::PlannerContext;
use crate::openai::{OpenAiPlanner, PlannerRole};
use crate::role::{ChatModel, ReplyMap, Role};
use bevy_ecs::prelude::*;
use dynaplan_core::prelude::*;

/// Recorded raw replies by (episode index, step number the reply proposed, 1-based).
pub type Replies = ReplyMap<PlannerRole>;

/// Prefix of the text the chat-model roles record for a transport fault.
pub use crate::role::FAULT_PREFIX;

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
    model: Res<ChatModel<PlannerRole>>,
    mut episodes: Query<(
        &mut Episode,
        &EpisodeData,
        &PlannerContext,
        &mut PendingProposal,
        &mut OpenAiPlanner,
        &mut ReplayPlanner,
    )>,
) {
    let Some(recorded) = model.replay() else {
        return;
    };
    for (mut ep, data, ctx, mut prop, mut oa, mut rp) in &mut episodes {
        if ep.phase != Phase::NeedsDecision || ctx.step != Some(ep.step) {
            continue;
        }
        let source = format!("openai:{}", recorded.model);
        let reply = recorded.get(&(ep.index, ep.step + 1));
        if let Some(text) = reply {
            oa.used(ep.index, ep.step, text.clone(), false);
        }
        let p = match reply {
            Some(text) if text.starts_with(FAULT_PREFIX) => {
                oa.counts.faults += 1;
                Proposal {
                    action: Err((Reason::ParseError, text.clone())),
                    rationale: String::new(),
                    confidence: 0.0,
                    source,
                }
            }
            Some(text) => {
                let p = PlannerRole::parse(text, &data.0);
                if p.action.is_err() {
                    oa.counts.unusable += 1;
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
