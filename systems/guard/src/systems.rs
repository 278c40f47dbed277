//! The guard's system: every fresh proposal of a guarded episode is reviewed by the built-in
//! privileged backend ([`crate::builtin`]) or handed to the chat-model backend ([`crate::llm`]).

use crate::Guarded;
use crate::builtin::{ReviewInput, apply, review};
use crate::llm::{GuardReply, GuardRole, ReviewAsk};
use bevy_ecs::prelude::*;
use dynaplan_agents::context::PlannerContext;
use dynaplan_agents::role::{ChatModel, FAULT_PREFIX};
use dynaplan_core::episode::gather;
use dynaplan_core::prelude::*;
use rayon::prelude::*;

type ObjQuery<'w, 's> =
    Query<'w, 's, (&'static mut WorldPose, &'static mut ObjectState), Without<RobotLink>>;

/// Review every fresh proposal of a guarded episode (built-in backend), or hand it to the LLM
/// backend.
#[allow(clippy::type_complexity)]
pub fn review_proposals(
    registry: Res<PrimitiveRegistry>,
    model: Res<ChatModel<GuardRole>>,
    mut episodes: Query<(
        &mut Episode,
        &EpisodeData,
        &EpisodeMembers,
        &RobotState,
        &mut Kernel,
        &mut PendingProposal,
        &mut PendingReview,
        &StepLog,
        &mut Guarded,
        Option<&PlannerContext>,
    )>,
    objects: ObjQuery,
) {
    // The snapshots are gathered in query order, the built-in reviews (each reads and writes
    // only its own episode: snapshot, history, guard memory and search memo) run in parallel on
    // the ambient rayon pool, and what follows a review (the chat-model backend's requests,
    // committing the verdict) runs serially in query order again: the same result for any
    // number of threads.
    let mut work: Vec<_> = episodes
        .iter_mut()
        .filter(|(ep, _, _, _, _, prop, _, _, g, _)| {
            ep.phase == Phase::Proposed && g.reviewed != ep.step + 1 && prop.0.is_some()
        })
        .map(
            |(ep, data, members, robot, mut kernel, prop, rev, log, g, ctx)| {
                let es = &data.0;
                gather(
                    members,
                    robot,
                    ep.ticks,
                    &objects,
                    es.objs.len(),
                    &mut kernel.0,
                );
                // What the planner's context shows now (built for this step).
                let seen = ctx
                    .filter(|c| c.step == Some(ep.step))
                    .map(|c| crate::observe::seen_objects(es, &c.json));
                (ep, es, kernel, prop, rev, log, g, seen)
            },
        )
        .collect();
    let reg: &PrimitiveRegistry = &registry;
    let verdicts: Vec<_> = work
        .par_iter_mut()
        .map(|(ep, es, kernel, prop, _, log, g, seen)| {
            let (k, p) = (&kernel.0, prop.0.as_ref().expect("filtered"));
            let verdict = review(
                g,
                &ReviewInput {
                    es,
                    st: k,
                    registry: reg,
                    proposal: p,
                    history: &log.0,
                    seen: seen.as_ref(),
                },
            );
            let key = dynaplan_agents::oracle::abstract_key(es, k);
            g.recent.push_back(key);
            if g.recent.len() > 6 {
                g.recent.pop_front();
            }
            g.reviewed = ep.step + 1;
            verdict
        })
        .collect();
    for ((ep, es, kernel, prop, rev, log, g, _), verdict) in work.iter_mut().zip(verdicts) {
        let k = &kernel.0;
        if let Some(rp) = model.replay() {
            // Replay: the recorded reply of this review, concluded at once.
            let step = ep.step + 1;
            let (text, cached) = rp.get(&(ep.index, step)).cloned().unwrap_or_else(|| {
                (
                    format!("{FAULT_PREFIX} 0 attempt(s): not in the log"),
                    false,
                )
            });
            let reply = GuardReply {
                episode: ep.index,
                step,
                text,
                cached,
            };
            crate::llm::conclude(
                g,
                prop,
                rev,
                es,
                &registry,
                k,
                &rp.model,
                reply,
                verdict.review,
                verdict.replacement,
            );
            continue;
        }
        if let Some(llm) = model.live() {
            let ask = ReviewAsk {
                es,
                st: k,
                proposal: prop.0.as_ref().expect("filtered"),
                history: &log.0,
                builtin: &verdict,
            };
            let ticket = llm.submit(&ask);
            g.pending = Some((ticket, verdict.review, verdict.replacement));
            ep.phase = Phase::Reviewing;
            continue;
        }
        apply(
            g,
            prop,
            rev,
            verdict.review,
            verdict.replacement,
            verdict.rationale,
        );
    }
}
