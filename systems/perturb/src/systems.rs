//! The two injection systems: execution-level failures of the step about to run, and world changes between steps.

use super::*;
use bevy_ecs::system::SystemParam;
use rayon::prelude::*;
use world::{world_episode, world_in_order};

mod world;

/// What both injection systems read: the registries, the run's perturbation config and the
/// red agent (live or replayed), if one chooses.
#[derive(SystemParam)]
pub struct PerturbRun<'w> {
    registry: Res<'w, PrimitiveRegistry>,
    types: Res<'w, PerturbationRegistry>,
    cfg: Res<'w, PerturbConfig>,
    red: Res<'w, ChatModel<red::RedRole>>,
}

/// Execution-level perturbations of the proposal about to execute.
#[allow(clippy::type_complexity)]
pub fn perturb_execution(
    run: PerturbRun,
    mut episodes: Query<(
        &mut Episode,
        &EpisodeData,
        &EpisodeMembers,
        &RobotState,
        &mut Kernel,
        &PendingProposal,
        &mut InjectedFailure,
        &mut PendingEvents,
        &mut PerturbPlan,
        &StepLog,
    )>,
    objects: ObjQuery,
) {
    let PerturbRun {
        registry,
        types,
        cfg,
        red,
    } = run;
    for (mut ep, data, members, robot, mut kernel, prop, mut inj, mut events, mut plan, log) in
        &mut episodes
    {
        if ep.phase != Phase::Proposed {
            continue;
        }
        let step = ep.step + 1;
        let strict = plan.strict_slots;
        if !slot_due(&mut plan.exec_at, step, strict) {
            continue;
        }
        let Some(Ok(action)) = prop.0.as_ref().map(|p| &p.action) else {
            continue;
        };
        if action.primitive == "DONE" {
            continue;
        }
        let es = &data.0;
        let k = &mut kernel.0;
        gather(members, robot, ep.ticks, &objects, es.objs.len(), k);
        let cx = PerturbCx {
            es,
            st: k,
            registry: &registry,
            action: Some(action),
            last: None,
        };
        let options = applicable(&types, &cfg, PerturbLevel::Execution, &cx);
        let plan = &mut *plan;
        if !options.is_empty() {
            plan.offered(PerturbLevel::Execution);
        }
        let backends = RedBackends {
            live: red.live(),
            replay: red.replay(),
        };
        let decision = if options.is_empty() {
            Decision::Sample
        } else {
            red_decision(
                backends,
                plan,
                es,
                ep.index,
                PerturbLevel::Execution,
                step,
                &options,
                &log.0,
                Some(action),
            )
        };
        let (pick, chosen_by) = match decision {
            Decision::Asked => {
                ep.phase = Phase::Perturbing;
                continue;
            }
            Decision::Skip => {
                plan.exec_at = None;
                plan.slots.execution = SlotOutcome::Declined;
                continue;
            }
            Decision::Red(name, params) => (
                options
                    .iter()
                    .find(|(t, _)| t.name() == name)
                    .map(|(t, c)| (t.clone(), c, Some(params))),
                backends.label(),
            ),
            Decision::Sample => (
                draw_type(&options, &cfg.preferred_step_noise_types, &mut plan.rng)
                    .map(|(t, c)| (t.clone(), c, None)),
                "sampler".to_string(),
            ),
        };
        let Some(pick) = pick else {
            if plan.strict_slots {
                plan.exec_at = None;
            }
            continue;
        };
        apply_execution(pick, chosen_by, step, &cx, plan, &mut inj, &mut events);
    }
}

/// Apply the execution-level perturbation type `t` chosen for step `step` (by `chosen_by`,
/// with its `chosen` parameters, else one of its candidates `cands` drawn): a placement
/// regression is planned for the world stage after the step; the others inject their failure
/// now.
fn apply_execution(
    (t, cands, chosen): (Arc<dyn Perturbation>, &Vec<Params>, Option<Params>),
    chosen_by: String,
    step: u32,
    cx: &PerturbCx,
    plan: &mut PerturbPlan,
    inj: &mut InjectedFailure,
    events: &mut PendingEvents,
) {
    match t.stage() {
        PerturbStage::After => {
            plan.after_pending = Some((t.name().to_string(), step, chosen_by));
        }
        _ => {
            let params = match chosen {
                Some(p) => p,
                None => cands[plan.rng.below(cands.len())].clone(),
            };
            if let Some((
                Effect::Inject {
                    reason,
                    message,
                    robot,
                },
                summary,
            )) = t.apply(cx, &params, &mut plan.rng)
            {
                inj.0 = Some(Injected {
                    reason,
                    message,
                    robot,
                });
                events.0.push(event(
                    &*t,
                    PerturbStage::During,
                    &params,
                    summary,
                    &chosen_by,
                ));
                plan.applied.push(t.name().to_string());
                plan.exec_at = None;
                plan.slots.execution = SlotOutcome::Applied;
            }
        }
    }
}

/// One episode's object components as the world stage reads and writes them: through the
/// live query (episodes one after another), or through a snapshot taken before the stage, whose
/// writes are replayed afterwards in query order (episodes in parallel).
trait EpisodeObjects {
    /// [`gather`] into `k`.
    fn gather(&mut self, k: &mut SimState);
    /// [`scatter`] of `k`.
    fn scatter(&mut self, k: &SimState);
}

/// The live components of one episode.
struct Live<'a, 'w, 's> {
    members: &'a EpisodeMembers,
    robot: &'a RobotState,
    ticks: u32,
    n_objs: usize,
    objects: &'a mut ObjQuery<'w, 's>,
}

impl EpisodeObjects for Live<'_, '_, '_> {
    fn gather(&mut self, k: &mut SimState) {
        gather(
            self.members,
            self.robot,
            self.ticks,
            self.objects,
            self.n_objs,
            k,
        );
    }
    fn scatter(&mut self, k: &SimState) {
        scatter(self.members, k, self.objects);
    }
}

/// A snapshot of one episode's components (what [`gather`] reads) and the snapshots scattered
/// since, in order. Gathering after a scatter reads what that scatter left: [`scatter`] writes
/// a pose or state only where it differs (by `!=`) from the component's.
struct Snapshot {
    comp: SimState,
    writes: Vec<SimState>,
}

impl EpisodeObjects for Snapshot {
    fn gather(&mut self, k: &mut SimState) {
        k.objs.clear();
        k.objs.extend_from_slice(&self.comp.objs);
        k.robot = self.comp.robot;
        k.ticks = self.comp.ticks;
    }
    fn scatter(&mut self, k: &SimState) {
        for (c, d) in self.comp.objs.iter_mut().zip(&k.objs) {
            if c.pose != d.pose {
                c.pose = d.pose;
            }
            if c.state != d.state {
                c.state = d.state;
            }
        }
        self.writes.push(k.clone());
    }
}

/// What the world stage of every episode reads.
struct WorldRun<'a> {
    registry: &'a PrimitiveRegistry,
    types: &'a PerturbationRegistry,
    cfg: &'a PerturbConfig,
    backends: RedBackends<'a>,
    limits: oracle::SearchLimits,
}

/// Whether the world stage has anything to do for this episode now.
/// Whether the perturbation slot `slot` (the step it is planned for) is due at `step`: from its
/// step on, or with `strict` slots at that step only (a strict slot whose step has passed is
/// dropped).
fn slot_due(slot: &mut Option<u32>, step: u32, strict: bool) -> bool {
    let Some(at) = *slot else { return false };
    if step < at || (strict && step != at) {
        if strict && step > at {
            *slot = None;
        }
        return false;
    }
    true
}

fn world_due(ep: &Episode, plan: &PerturbPlan) -> bool {
    if ep.end.is_some() || ep.phase == Phase::Done || ep.phase == Phase::Perturbing {
        return false;
    }
    // A red-agent reply for the environment slot of the coming decision resumes here.
    let red_ready = matches!(
        plan.red_reply,
        Some((s, PerturbLevel::Environment, _)) if s == ep.step + 1
    );
    ep.step != plan.world_seen || red_ready
}

/// Placement regression of the step that just ran, then environment changes before the next
/// decision. Each episode reads and writes only its own components and search memo. Without a
/// live red agent (whose requests go out in query order) the episodes run in parallel on the
/// ambient rayon pool: their components are gathered first and their writes scattered after,
/// both in query order, so the result does not depend on threads.
pub fn perturb_world(run: PerturbRun, mut episodes: WorldEpisodes, mut objects: ObjQuery) {
    let PerturbRun {
        registry,
        types,
        cfg,
        red,
    } = run;
    let wr = WorldRun {
        registry: &registry,
        types: &types,
        cfg: &cfg,
        backends: RedBackends {
            live: red.live(),
            replay: red.replay(),
        },
        limits: oracle::SearchLimits {
            max_depth: 30,
            max_nodes: cfg.recover_search_nodes,
        },
    };
    if red.live().is_some() {
        world_in_order(&wr, &mut episodes, &mut objects);
        return;
    }
    let mut work: Vec<_> = episodes
        .iter_mut()
        .filter(|(ep, .., plan)| world_due(ep, plan))
        .map(
            |(ep, data, members, robot, kernel, log, settle, events, plan)| {
                let mut comp = SimState::default();
                gather(
                    members,
                    robot,
                    ep.ticks,
                    &objects,
                    data.0.objs.len(),
                    &mut comp,
                );
                let snap = Snapshot {
                    comp,
                    writes: vec![],
                };
                (ep, data, members, kernel, log, settle, events, plan, snap)
            },
        )
        .collect();
    work.par_iter_mut()
        .for_each(|(ep, data, _, kernel, log, settle, events, plan, snap)| {
            world_episode(
                &wr,
                ep,
                &data.0,
                &mut kernel.0,
                log,
                settle,
                events,
                plan,
                snap,
            );
        });
    for (_, _, members, .., snap) in &work {
        for k in &snap.writes {
            scatter(members, k, &mut objects);
        }
    }
}

/// A world change that was kept: its type, and what [`try_world`] returned (parameters, next
/// state, summary, oracle steps before and after).
type WorldChange = (Arc<dyn Perturbation>, (Params, SimState, String, [u32; 2]));

/// The episodes of the world query, as [`perturb_world`] takes them.
type WorldEpisodes<'w, 's> = Query<
    'w,
    's,
    (
        &'static mut Episode,
        &'static EpisodeData,
        &'static EpisodeMembers,
        &'static RobotState,
        &'static mut Kernel,
        &'static mut StepLog,
        &'static mut PendingSettle,
        &'static mut PendingEvents,
        &'static mut PerturbPlan,
    ),
>;

/// The red agent's menu of world changes: each candidate that [`try_world`] would keep on its
/// own (tried with a copy of the episode's random stream, which stays as it was); types left
/// without any are dropped.
fn kept_menu(
    options: Vec<(Arc<dyn Perturbation>, Vec<Params>)>,
    cx: &PerturbCx,
    plan: &PerturbPlan,
    limits: oracle::SearchLimits,
    registry: &PrimitiveRegistry,
    es: &EpisodeStatic,
) -> Vec<(Arc<dyn Perturbation>, Vec<Params>)> {
    let kept = |t: &dyn Perturbation, c: &Params| {
        let mut rng = plan.rng.clone();
        let one = std::slice::from_ref(c);
        try_world(t, cx, one, &mut rng, &plan.search, limits, registry, es).is_some()
    };
    options
        .into_iter()
        .map(|(t, cands)| {
            let cands: Vec<Params> = cands.into_iter().filter(|c| kept(&*t, c)).collect();
            (t, cands)
        })
        .filter(|(_, c)| !c.is_empty())
        .collect()
}

/// How many candidates of a world-changing type are tried at one slot.
const WORLD_TRIES: usize = 4;

/// Try up to [`WORLD_TRIES`] candidates of a world-changing type, in a seeded order; keep the
/// first that is adverse and recoverable: the task is not complete after it, and the oracle
/// can still solve it, with a longer plan than from the state before (it undoes progress or
/// invalidates the next subgoal; SPEC §4). Returns the parameters, the new state, the summary
/// and the two plan lengths.
#[allow(clippy::too_many_arguments)]
pub fn try_world(
    t: &dyn Perturbation,
    cx: &PerturbCx,
    cands: &[Params],
    rng: &mut Rng,
    search: &oracle::SearchCache,
    limits: oracle::SearchLimits,
    registry: &PrimitiveRegistry,
    es: &EpisodeStatic,
) -> Option<(Params, SimState, String, [u32; 2])> {
    let mut order: Vec<usize> = (0..cands.len()).collect();
    for i in (1..order.len()).rev() {
        order.swap(i, rng.below(i + 1));
    }
    // Without a plan from the state before, adversity cannot be told: nothing is kept.
    let before = search.plan(registry, es, cx.st, limits)?.len() as u32;
    for &i in order.iter().take(WORLD_TRIES) {
        let params = &cands[i];
        let Some((Effect::World(next), summary)) = t.apply(cx, params, rng) else {
            continue;
        };
        if oracle::complete(es, &next) {
            continue;
        }
        let Some(after) = search.plan(registry, es, &next, limits) else {
            continue;
        };
        let after = after.len() as u32;
        if after > before {
            return Some((params.clone(), next, summary, [before, after]));
        }
    }
    None
}
