//! The `model` planner: a trained checkpoint deciding in-process in the Decide set.
//!
//! It reads only the episode's [`PlannerContext`] (the context JSON; images are not used), asks
//! the policy for a reply exactly as the server would answer the `openai` planner's request, and
//! turns that reply into a proposal with the `openai` planner's parser.

use crate::model::Policy;
use bevy_app::{App, Plugin, Update};
use bevy_ecs::prelude::*;
use dynaplan_agents::context::PlannerContext;
use dynaplan_agents::openai::parse_reply;
use dynaplan_core::prelude::*;
use std::sync::Arc;

/// The checkpoint shared by every `model` episode of a run.
#[derive(Resource, Clone)]
pub struct ModelBackend {
    pub policy: Arc<Policy>,
}

/// Per-episode state of a `model` planner (the episode then gets a context built each step).
#[derive(Component, Clone, Debug, Default)]
#[require(
    dynaplan_agents::context::NeedsContext,
    dynaplan_agents::context::PlannerContext
)]
pub struct ModelPlanner {
    /// (step, reply text) per decision.
    pub replies: Vec<(u32, String)>,
}

/// Adds [`decide_model`] to the Decide set.
pub struct LearnPlugin;

impl Plugin for LearnPlugin {
    fn build(&self, app: &mut App) {
        // The model planner decides only for episodes with a `ModelPlanner`, which no other
        // planner's system touches.
        app.add_systems(
            Update,
            decide_model
                .in_set(EpisodeSystems::Decide)
                .ambiguous_with(EpisodeSystems::Decide),
        );
    }
}

/// The user turn the `openai` planner sends for a context.
pub fn user_text(ctx: &serde_json::Value) -> String {
    format!(
        "Current task context JSON:\n{}",
        serde_json::to_string(ctx).expect("json")
    )
}

/// Decide for every `model` episode whose context is ready.
#[allow(clippy::type_complexity)]
pub fn decide_model(
    backend: Option<Res<ModelBackend>>,
    mut episodes: Query<(
        &mut Episode,
        &EpisodeData,
        &PlannerContext,
        &mut PendingProposal,
        &mut ModelPlanner,
    )>,
) {
    let Some(backend) = backend else { return };
    let source = format!("model:{}", backend.policy.name);
    for (mut ep, data, ctx, mut prop, mut mp) in &mut episodes {
        if ep.phase != Phase::NeedsDecision || ctx.step != Some(ep.step) {
            continue;
        }
        let p = match backend.policy.reply_to_user_text(&user_text(&ctx.json)) {
            Ok(reply) => {
                let p = parse_reply(&data.0, &reply);
                mp.replies.push((ep.step, reply));
                p
            }
            Err(e) => Proposal {
                action: Err((Reason::ParseError, format!("model fault: {e}"))),
                rationale: String::new(),
                confidence: 0.0,
                source: String::new(),
            },
        };
        prop.0 = Some(Proposal {
            source: source.clone(),
            ..p
        });
        ep.phase = Phase::Proposed;
    }
}
