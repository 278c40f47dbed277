//! Serving the `external` planner from the batch runner: after each tick, the episodes that
//! wait for a decision are handed to the hook in one call, and its answers go back in.

use super::*;
use dynaplan_agents::context::PlannerContext;
use dynaplan_agents::external::{Answer, ExternalAnswers};

/// Answer every episode waiting for an external decision with one call of `hook`, in episode
/// order. Missing answers (a hook that returned fewer) are faults of those episodes.
pub fn serve_external(world: &mut World, hook: &ExternalHook) {
    let waiting = match world.get_resource::<ExternalAnswers>() {
        Some(a) if !a.waiting.is_empty() => a.waiting.clone(),
        _ => return,
    };
    let mut q = world.query::<(&Episode, &PlannerContext)>();
    let mut reqs: Vec<(Entity, ExternalRequest)> = waiting
        .iter()
        .filter_map(|&e| {
            let (ep, ctx) = q.get(world, e).ok()?;
            Some((
                e,
                ExternalRequest {
                    episode: ep.index,
                    step: ep.step,
                    context: ctx,
                },
            ))
        })
        .collect();
    reqs.sort_by_key(|(_, r)| r.episode);
    let list: Vec<ExternalRequest> = reqs.iter().map(|(_, r)| *r).collect();
    let mut answers = (hook.0)(&list).into_iter();
    let entities: Vec<Entity> = reqs.iter().map(|(e, _)| *e).collect();
    let mut res = world.resource_mut::<ExternalAnswers>();
    res.waiting.retain(|e| entities.contains(e));
    for e in entities {
        let a = answers.next().unwrap_or_else(|| {
            Answer::Fault("the agent returned no action for this episode".into())
        });
        res.answers.insert(e, a);
    }
}
