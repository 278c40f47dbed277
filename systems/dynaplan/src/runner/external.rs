//! Serving the `external` planner from the batch runner: after each tick, the episodes that
//! wait for a decision are handed to the hook in one call, and its answers go back in.

use super::*;
use dynaplan_agents::context::PlannerContext;
use dynaplan_agents::external::{Answer, ExternalAnswers};

/// One episode waiting for an external decision.
#[derive(Clone, Copy)]
pub struct ExternalRequest<'a> {
    pub episode: u64,
    /// Steps taken so far (the answer decides step `step + 1`).
    pub step: u32,
    /// The context the planner is given (JSON and PNG images, exactly as a chat model gets).
    pub context: &'a PlannerContext,
}

/// The function behind an `external` planner: one answer per request, in request order.
pub type ExternalFn = dyn Fn(&[ExternalRequest]) -> Vec<Answer> + Send + Sync;

/// A shareable [`ExternalFn`].
#[derive(Clone)]
pub struct ExternalHook(pub Arc<ExternalFn>);

impl ExternalHook {
    pub fn new(f: impl Fn(&[ExternalRequest]) -> Vec<Answer> + Send + Sync + 'static) -> Self {
        Self(Arc::new(f))
    }
}

impl std::fmt::Debug for ExternalHook {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("ExternalHook(..)")
    }
}

impl PartialEq for ExternalHook {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
    }
}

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
