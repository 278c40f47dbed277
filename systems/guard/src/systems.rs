//! The guard's system: every fresh proposal of a guarded episode is reviewed by the built-in
//! privileged backend ([`crate::builtin`]) or handed to the chat-model backend ([`crate::llm`]).

use crate::builtin::{ReviewInput, apply, review};
use crate::{GuardBackend, Guarded};
use bevy_ecs::prelude::*;
use dynaplan_core::episode::gather;
use dynaplan_core::prelude::*;

type ObjQuery<'w, 's> =
    Query<'w, 's, (&'static mut WorldPose, &'static mut ObjectState), Without<RobotLink>>;

/// Review every fresh proposal of a guarded episode (built-in backend), or hand it to the LLM
/// backend.
#[allow(clippy::type_complexity)]
pub fn review_proposals(
    registry: Res<PrimitiveRegistry>,
    backend: Res<GuardBackend>,
    llm: Option<Res<crate::llm::GuardLlm>>,
    replay: Option<Res<crate::llm::GuardReplay>>,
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
    )>,
    objects: ObjQuery,
) {
    for (mut ep, data, members, robot, mut kernel, mut prop, mut rev, log, mut g) in &mut episodes {
        if ep.phase != Phase::Proposed || g.reviewed == ep.step + 1 {
            continue;
        }
        let Some(p) = prop.0.as_ref() else { continue };
        let es = &data.0;
        let k = &mut kernel.0;
        gather(members, robot, ep.ticks, &objects, es.objs.len(), k);
        let verdict = review(
            &mut g,
            &ReviewInput {
                es,
                st: k,
                registry: &registry,
                proposal: p,
                history: &log.0,
            },
        );
        let key = dynaplan_agents::oracle::abstract_key(es, k);
        g.recent.push_back(key);
        if g.recent.len() > 6 {
            g.recent.pop_front();
        }
        g.reviewed = ep.step + 1;
        if *backend == GuardBackend::OpenAi
            && let Some(rp) = &replay
        {
            // Replay: the recorded reply of this review, concluded at once.
            let step = ep.step + 1;
            let (text, cached) = rp
                .replies
                .get(&(ep.index, step))
                .cloned()
                .unwrap_or_else(|| {
                    (
                        format!(
                            "{} 0 attempt(s): not in the log",
                            dynaplan_agents::replay::FAULT_PREFIX
                        ),
                        false,
                    )
                });
            crate::llm::conclude(
                &mut g,
                &mut prop,
                &mut rev,
                es,
                &registry,
                k,
                &rp.model,
                step,
                text,
                cached,
                verdict.review,
                verdict.replacement,
            );
            continue;
        }
        if *backend == GuardBackend::OpenAi
            && let Some(llm) = &llm
        {
            let ticket = crate::llm::submit(llm, es, k, p, &log.0, &verdict);
            g.pending = Some((ticket, verdict.review, verdict.replacement));
            ep.phase = Phase::Reviewing;
            continue;
        }
        apply(
            &mut g,
            &mut prop,
            &mut rev,
            verdict.review,
            verdict.replacement,
            verdict.rationale,
        );
    }
}
