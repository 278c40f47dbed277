//! The `belief` planner: a MeHLP stand-in that sees only its context.
//!
//! It keeps its own model of the world (a snapshot it believes in), advances it by predicting
//! the effect of each action it proposed, and plans on it with the oracle's search. What it
//! learns from the context:
//! - `execution_history_tail` (episodic memory): whether its last action failed; a failed
//!   action's predicted effect is rolled back and the plan is recomputed. Without episodic
//!   memory it assumes its actions succeeded, so its belief goes stale after a failure.
//! - `scene_graph` (semantic memory): a full relational observation of the objects. The planner
//!   monitors its execution by expectation: it re-reads the scene graph only when surprised (its
//!   last action failed or was degraded, its hand is not what it predicted, or its plan ran
//!   out), like a planner that does not re-check the whole scene every step. So changes it did
//!   not cause (perturbations) stay unseen until something goes wrong, and without episodic
//!   memory it misses the failures that would have told it to look. Without the scene graph it
//!   can only roll back its own predictions.
//! - `current_hand_state`: always present; the belief's hand follows it.
//!
//! With `noise > 0` it replaces the planned action by a random plausible one at that rate (the
//! error source that gives DynaGuard work during synthesis).

use crate::context::{MemoryConfig, PlannerContext};
use crate::oracle;
use bevy_ecs::prelude::*;
use dynaplan_core::prelude::*;
use dynaplan_core::rng::{Rng, stream};
use std::collections::VecDeque;

#[derive(Component, Clone, Debug)]
pub struct BeliefPlanner {
    pub noise: f32,
    belief: Option<SimState>,
    /// Belief before the last proposed action was applied (for rollback on failure).
    before_last: Option<SimState>,
    plan: VecDeque<Action>,
    last: Option<Action>,
    rng: Option<Rng>,
    pub searches: u32,
}

impl BeliefPlanner {
    pub fn new(noise: f32) -> Self {
        Self {
            noise,
            belief: None,
            before_last: None,
            plan: VecDeque::new(),
            last: None,
            rng: None,
            searches: 0,
        }
    }
}

fn random_action(
    reg: &PrimitiveRegistry,
    es: &EpisodeStatic,
    belief: &SimState,
    rng: &mut Rng,
) -> Action {
    let pool = oracle::task_pool(es);
    let mut view = belief.clone();
    let ex = Exec {
        st: &mut view,
        es,
        mode: ExecMode::Symbolic,
    };
    let mut all: Vec<(String, Vec<Target>)> = vec![];
    let mut buf = vec![];
    for p in reg.iter() {
        buf.clear();
        p.candidates(&ex, &pool, &mut buf);
        all.extend(buf.drain(..).map(|a| (p.name().to_string(), a)));
    }
    let (name, args) = &all[rng.below(all.len())];
    Action {
        primitive: name.clone(),
        args: args
            .iter()
            .map(|t| match t {
                Target::Obj(o) => es.objs[*o as usize].name.clone(),
                Target::Substance(s) => es.substance_names[*s as usize].clone(),
            })
            .collect(),
    }
}

/// Decide for every belief-planner episode whose context is ready.
#[allow(clippy::type_complexity)]
pub fn decide_belief(
    registry: Res<PrimitiveRegistry>,
    mem: Res<MemoryConfig>,
    mut episodes: Query<(
        &mut Episode,
        &EpisodeData,
        &Kernel,
        &PlannerContext,
        &mut PendingProposal,
        &mut BeliefPlanner,
    )>,
) {
    for (mut ep, data, kernel, ctx, mut prop, mut bp) in &mut episodes {
        if ep.phase != Phase::NeedsDecision || ctx.step != Some(ep.step) {
            continue;
        }
        let es = &data.0;
        let bp = &mut *bp;
        let rng = bp
            .rng
            .get_or_insert_with(|| Rng::new(ep.run_seed, ep.index, stream::PLANNER));
        // The initial observation, then what the context tells.
        let observed = &kernel.0; // snapshot the context was built from
        let mut replan = false;
        match bp.belief.as_mut() {
            None => {
                bp.belief = Some(observed.clone());
                replan = true;
            }
            Some(b) => {
                // Execution monitoring: the planner trusts its own predictions and looks at
                // the scene again only when surprised: its last action did not simply succeed
                // (known from episodic memory), its hand is not what it predicted, or it has
                // no plan left.
                let tail = ctx.json["execution_history_tail"].as_array();
                let last_status = tail.and_then(|t| t.last()).map(|s| s["status"].clone());
                let last_failed = last_status.as_ref().is_some_and(|s| s == "Failure");
                let last_degraded = last_status.as_ref().is_some_and(|s| s == "DegradedSuccess");
                if last_failed && let Some(prev) = bp.before_last.take() {
                    *b = prev;
                    replan = true;
                }
                let held_name = ctx.json["current_hand_state"]["holding"].as_str();
                let held = held_name.and_then(|n| es.by_name.get(n).copied());
                let hand_surprise = b.robot.held != held;
                let surprised = last_failed || last_degraded || hand_surprise || bp.plan.is_empty();
                if surprised && mem.scene_graph && !ctx.json["scene_graph"].is_null() {
                    // The scene graph is a complete relational observation of every object.
                    let before = oracle::abstract_key(es, b);
                    b.objs.clone_from(&observed.objs);
                    b.ticks = observed.ticks;
                    if oracle::abstract_key(es, b) != before {
                        replan = true;
                    }
                }
                // The robot always knows where it stands and what it holds.
                if hand_surprise {
                    replan = true;
                }
                b.robot = RobotState {
                    held,
                    ..observed.robot
                };
            }
        }
        let belief = bp.belief.as_mut().expect("set above");
        if replan || bp.plan.is_empty() {
            bp.searches += 1;
            bp.plan = oracle::plan(&registry, es, belief, oracle::SearchLimits::default())
                .unwrap_or_default()
                .into();
        }
        let noisy = bp.noise > 0.0 && rng.chance(bp.noise);
        let (action, rationale) = if noisy {
            (
                random_action(&registry, es, belief, rng),
                "trying an action that looks useful from here".to_string(),
            )
        } else {
            match bp.plan.pop_front() {
                Some(a) => {
                    let r = format!(
                        "next step of my plan; {} step(s) left after it",
                        bp.plan.len()
                    );
                    (a, r)
                }
                None => (
                    Action::new("WAIT", &[]),
                    "no plan from what I believe; waiting to observe".to_string(),
                ),
            }
        };
        if noisy {
            // The plan no longer matches what will happen: recompute next time.
            bp.plan.clear();
        }
        // Predict the effect on the belief.
        bp.before_last = Some(belief.clone());
        let mut ex = Exec {
            st: belief,
            es,
            mode: ExecMode::Symbolic,
        };
        registry.run(&mut ex, &action);
        bp.last = Some(action.clone());
        prop.0 = Some(Proposal {
            action: Ok(action),
            rationale,
            confidence: if noisy { 0.3 } else { 0.9 },
            source: "belief".into(),
        });
        ep.phase = Phase::Proposed;
    }
}
