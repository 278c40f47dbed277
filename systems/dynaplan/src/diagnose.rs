//! The privileged evaluator's diagnosis of every episode ([`Diagnosis`] in its trajectory),
//! from which `dynaplan_metrics` builds the error taxonomy: which objects each call named that
//! the planner's context did not offer, which steps undid goal conjuncts made true earlier,
//! when the planner saw each perturbation's change, and for a failed episode its point of no
//! return (the oracle's bounded search from the states its steps left).
//!
//! [`DiagnosePlugin`] keeps, per episode, the state each step left (gathered from the world at
//! the end of the step's tick, after settling and the perturbations of that tick), the names
//! each context offered and what the robot's observation memory had seen at each decision. At
//! the end of the episode ([`EvaluateSystems::Annotate`]) it writes the trajectory's
//! `diagnosis`. The planner never sees any of it.

use bevy_app::{App, Plugin, Update};
use bevy_ecs::prelude::*;
use dynaplan_agents::context::{Observation, PlannerContext};
use dynaplan_agents::oracle::{SearchLimits, SearchOptions, SearchOutcome};
use dynaplan_core::episode::gather_read;
use dynaplan_core::prelude::*;
use dynaplan_core::primitive::resolve;
use dynaplan_core::trajectory::{PerturbLevel, perturbed_state};
use std::collections::{BTreeMap, HashSet};

/// Node budget of each of the oracle's searches for the point of no return (deterministic; a
/// search that reaches it makes the verdict `unknown`). Proving that no plan exists exhausts
/// the reachable states: `tests/taxonomy_scripted.rs`'s spilt milk needs more than 60,000.
pub const LATENT_NODE_BUDGET: usize = 200_000;

/// How the point of no return is searched.
#[derive(Resource, Clone, Copy, Debug, PartialEq, Eq)]
pub struct DiagnoseConfig {
    /// Search limits of each probe ([`LATENT_NODE_BUDGET`] nodes, depth 30 by default).
    pub limits: SearchLimits,
}

impl Default for DiagnoseConfig {
    fn default() -> Self {
        Self {
            limits: SearchLimits {
                max_depth: SearchLimits::default().max_depth,
                max_nodes: LATENT_NODE_BUDGET,
            },
        }
    }
}

/// What the evaluator keeps of an episode while it runs.
#[derive(Component, Clone, Debug, Default)]
pub struct DiagnosisTrail {
    /// The state each step left (step `k` at index `k - 1`), with the step's state hash when
    /// it was taken (a step whose hash changes later, when physics settled it, is taken again).
    states: Vec<(String, SimState)>,
    /// Names the planner's context offered for each decision (context-based planners).
    offered: BTreeMap<u32, HashSet<String>>,
    /// `last_seen_step` of every object in the observation memory at each decision (empty: a
    /// context of the true world).
    seen: BTreeMap<u32, Vec<Option<u32>>>,
}

/// The evaluator's diagnosis (see the module docs).
pub struct DiagnosePlugin;

impl Plugin for DiagnosePlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<DiagnoseConfig>()
            .add_observer(attach_trail)
            .add_systems(Update, note_contexts.in_set(GuardSystems::SaveContext))
            .add_systems(
                Update,
                trail_states
                    .in_set(EpisodeSystems::Evaluate)
                    .after(EvaluateSystems::End)
                    .before(EvaluateSystems::Assemble),
            )
            .add_systems(
                Update,
                annotate_diagnosis
                    .in_set(EvaluateSystems::Annotate)
                    .ambiguous_with(EvaluateSystems::Annotate),
            );
    }
}

fn attach_trail(add: On<Add<Episode>>, mut commands: Commands) {
    commands
        .entity(add.event().entity)
        .insert(DiagnosisTrail::default());
}

/// The names a context offers: its object list and the objects of its scene graph.
fn offered_names(json: &serde_json::Value) -> HashSet<String> {
    let list = json["object_list"].as_array().into_iter().flatten();
    let graph = json["scene_graph"]["objects"]
        .as_array()
        .into_iter()
        .flatten();
    list.filter_map(|v| v.as_str())
        .chain(graph.filter_map(|o| o["name"].as_str()))
        .map(String::from)
        .collect()
}

/// Keep what the context of each decision offered and what the robot had seen (Guard stage,
/// beside `save_contexts`).
fn note_contexts(
    mut episodes: Query<(
        &Episode,
        &PlannerContext,
        Option<&Observation>,
        &mut DiagnosisTrail,
    )>,
) {
    for (ep, ctx, obs, mut trail) in &mut episodes {
        let step = ep.step + 1;
        if ep.phase != Phase::Proposed
            || ctx.step != Some(ep.step)
            || trail.offered.contains_key(&step)
        {
            continue;
        }
        trail.offered.insert(step, offered_names(&ctx.json));
        let seen = obs.map_or(vec![], |o| {
            o.0.objs.iter().map(|s| s.last_seen_step).collect()
        });
        trail.seen.insert(step, seen);
    }
}

/// Take the state each new step left (and again when settling changed its hash).
#[allow(clippy::type_complexity)]
fn trail_states(
    mut episodes: Query<(
        &Episode,
        &EpisodeData,
        &EpisodeMembers,
        &RobotState,
        &Kernel,
        &StepLog,
        &mut DiagnosisTrail,
    )>,
    objects: Query<(&WorldPose, &ObjectState), Without<RobotLink>>,
) {
    for (ep, data, members, robot, kernel, log, mut trail) in &mut episodes {
        let Some(last) = log.0.last() else { continue };
        let n = log.0.len();
        let fresh = trail.states.len() < n;
        if !fresh && trail.states[n - 1].0 == last.state_hash {
            continue;
        }
        let mut st = kernel.0.clone();
        gather_read(
            members,
            robot,
            ep.ticks,
            &objects,
            data.0.objs.len(),
            &mut st,
        );
        trail.states.truncate(n.saturating_sub(1));
        while trail.states.len() < n {
            trail.states.push((last.state_hash.clone(), st.clone()));
        }
    }
}

/// Write the diagnosis of every episode that just ended into its trajectory.
fn annotate_diagnosis(
    mut ended: Query<
        (&mut Finished, &EpisodeData, &InitialState, &DiagnosisTrail),
        Added<Finished>,
    >,
    registry: Res<PrimitiveRegistry>,
    cfg: Res<DiagnoseConfig>,
) {
    use rayon::prelude::*;
    let mut work: Vec<_> = ended.iter_mut().collect();
    let (registry, cfg) = (&*registry, *cfg);
    work.par_iter_mut().for_each(|(fin, data, init, trail)| {
        let d = diagnose(&fin.0, &data.0, &init.0, trail, registry, cfg.limits);
        fin.0.diagnosis = (!d.is_empty()).then_some(d);
    });
}

/// The diagnosis of trajectory `t` from what was kept while it ran.
pub(crate) fn diagnose(
    t: &Trajectory,
    es: &EpisodeStatic,
    init: &SimState,
    trail: &DiagnosisTrail,
    reg: &PrimitiveRegistry,
    limits: SearchLimits,
) -> Diagnosis {
    let states: Vec<&SimState> = std::iter::once(init)
        .chain(trail.states.iter().map(|(_, s)| s))
        .take(t.steps.len() + 1)
        .collect();
    let no_return = (!t.success && !t.steps.is_empty()).then(|| {
        let n = states.len() - 1;
        let r = point_of_no_return(n, |k| reach(reg, es, states[k], limits));
        match r {
            NoReturn::Step { step } => NoReturn::Step {
                step: t.steps[step as usize - 1].step,
            },
            other => other,
        }
    });
    Diagnosis {
        unknown_object: unknown_objects(t, es, trail),
        undid_goal: undid_goal(t, es, &states),
        perturbation_seen: perturbation_seen(t, es, trail),
        no_return,
    }
}

/// Steps whose call named something the planner's context did not offer (a planner without a
/// context: something that is not in the episode). Guard replacements are the guard's calls.
fn unknown_objects(t: &Trajectory, es: &EpisodeStatic, trail: &DiagnosisTrail) -> Vec<u32> {
    let replaced = |s: &StepRecord| {
        s.guard
            .as_ref()
            .is_some_and(|g| g.decision_type == GuardDecision::Replace)
    };
    t.steps
        .iter()
        .filter(|s| !s.primitive.is_empty() && !replaced(s))
        .filter(|s| {
            let offered = trail.offered.get(&s.step);
            s.args.iter().any(|a| match resolve(es, a) {
                None => true,
                Some(Target::Substance(_)) => false,
                Some(Target::Obj(o)) => {
                    offered.is_some_and(|names| !names.contains(&es.objs[o as usize].name))
                }
            })
        })
        .map(|s| s.step)
        .collect()
}

/// Steps that did not fail and undid a top-level goal conjunct an earlier step had made true,
/// with no perturbation in the state they left.
fn undid_goal(t: &Trajectory, es: &EpisodeStatic, states: &[&SimState]) -> Vec<u32> {
    let truths = |st: &SimState| es.task.compiled.conjunct_truths(&SimFacts { st, es });
    let mut prev = truths(states[0]);
    let mut achieved = vec![false; prev.len()];
    let mut out = vec![];
    for (s, st) in t.steps.iter().zip(&states[1..]) {
        let now = truths(st);
        let clean = s.status != Status::Failure && !perturbed_state(&t.steps, s.step);
        let mut undid = false;
        for c in 0..now.len() {
            if prev[c] && !now[c] {
                undid |= achieved[c] && clean;
                achieved[c] = false;
            } else if !prev[c] && now[c] {
                achieved[c] = true;
            }
        }
        if undid {
            out.push(s.step);
        }
        prev = now;
    }
    out
}

/// Per perturbation event (in step order): the first decision whose context showed the changed
/// object after the change.
fn perturbation_seen(
    t: &Trajectory,
    es: &EpisodeStatic,
    trail: &DiagnosisTrail,
) -> Vec<Option<u32>> {
    let mut out = vec![];
    for s in &t.steps {
        for e in &s.perturbations {
            let first = match e.applied_stage {
                PerturbStage::Before => s.step,
                PerturbStage::During | PerturbStage::After => s.step + 1,
            };
            let obj = e
                .params
                .get("object")
                .and_then(|n| es.by_name.get(n.as_str()));
            let seen = match obj {
                Some(&o) if e.level == PerturbLevel::Environment && !trail.seen.is_empty() => trail
                    .seen
                    .range(first..)
                    .find(|(_, v)| {
                        v.is_empty()
                            || v.get(o as usize)
                                .copied()
                                .flatten()
                                .is_some_and(|l| l + 1 >= first)
                    })
                    .map(|(&d, _)| d),
                _ => Some(first),
            };
            out.push(seen);
        }
    }
    out
}

/// Whether the oracle reaches the goal from one state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Reach {
    Yes,
    No,
    Unknown,
}

fn reach(
    reg: &PrimitiveRegistry,
    es: &EpisodeStatic,
    st: &SimState,
    limits: SearchLimits,
) -> Reach {
    let r = dynaplan_agents::oracle::plan_with_report(reg, es, st, &SearchOptions::new(limits));
    match r.outcome {
        SearchOutcome::Solved => Reach::Yes,
        SearchOutcome::Exhausted => Reach::No,
        SearchOutcome::Budget | SearchOutcome::Time => Reach::Unknown,
    }
}

/// The first of states `0..=n` (0: the initial state) from which `probe` finds no plan, by
/// binary search (reachability is monotone: a goal once unreachable stays so). The final state
/// is probed first, then the initial one; any `Unknown` ends the search as `unknown`.
pub(crate) fn point_of_no_return(n: usize, mut probe: impl FnMut(usize) -> Reach) -> NoReturn {
    match probe(n) {
        Reach::Yes => return NoReturn::Reachable,
        Reach::Unknown => return NoReturn::Unknown,
        Reach::No => {}
    }
    match probe(0) {
        Reach::No => return NoReturn::FromStart,
        Reach::Unknown => return NoReturn::Unknown,
        Reach::Yes => {}
    }
    let (mut lo, mut hi) = (0, n);
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        match probe(mid) {
            Reach::Yes => lo = mid,
            Reach::No => hi = mid,
            Reach::Unknown => return NoReturn::Unknown,
        }
    }
    NoReturn::Step { step: hi as u32 }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A probe over states where the goal is reachable before `cut` (and `unknown` at `fog`).
    fn probe(
        cut: usize,
        fog: Option<usize>,
        calls: &mut Vec<usize>,
    ) -> impl FnMut(usize) -> Reach + '_ {
        move |k| {
            calls.push(k);
            if Some(k) == fog {
                Reach::Unknown
            } else if k < cut {
                Reach::Yes
            } else {
                Reach::No
            }
        }
    }

    #[test]
    fn binary_search_finds_the_first_unreachable_state() {
        for n in 1..=20 {
            for cut in 1..=n {
                let mut calls = vec![];
                let r = point_of_no_return(n, probe(cut, None, &mut calls));
                assert_eq!(r, NoReturn::Step { step: cut as u32 }, "n {n} cut {cut}");
                // final, initial, then at most ceil(log2 n) probes
                assert!(
                    calls.len() <= 2 + (n as f64).log2().ceil() as usize,
                    "{calls:?}"
                );
            }
        }
    }

    #[test]
    fn reachable_end_start_and_unknown() {
        let mut calls = vec![];
        assert_eq!(
            point_of_no_return(5, probe(9, None, &mut calls)),
            NoReturn::Reachable
        );
        assert_eq!(calls, vec![5], "a reachable end needs one search");
        let mut calls = vec![];
        assert_eq!(
            point_of_no_return(5, probe(0, None, &mut calls)),
            NoReturn::FromStart
        );
        let mut calls = vec![];
        assert_eq!(
            point_of_no_return(8, probe(3, Some(4), &mut calls)),
            NoReturn::Unknown
        );
        let mut calls = vec![];
        assert_eq!(
            point_of_no_return(8, probe(3, Some(8), &mut calls)),
            NoReturn::Unknown
        );
    }
}
