//! DynaPerturb: task-relevant, physically plausible, recoverable perturbations, injected by
//! scheduled systems at their stages.
//!
//! - `PerturbExecution` set (before Execute): execution-level perturbations of the step about
//!   to run (`navigation_failure`, `action_forced_failure`) become an [`InjectedFailure`].
//! - `PerturbWorld` set (after Execute, before Physics): `placement_regression` undoes the
//!   relation the step just established; environment-level perturbations
//!   (`object_relocation`, `pre_open_state_flip`, `pre_toggle_state_flip`) change the world
//!   before the next decision. Physics settles every moved object in the same tick.
//!
//! Every type is a [`Perturbation`] registered through [`RegisterPerturbation`], the same public
//! API a plugin uses (see `plugins/knock`). Which type acts when is decided by the budgeted
//! sampler ([`PerturbPlan`], configured by [`PerturbConfig`], SPEC §4), deterministic from the
//! episode's seed, or, with a [`red::RedAgent`] resource, by a chat model choosing from the menu
//! of applicable candidates at each slot (the sampler is its fallback). A world change is kept
//! only if the privileged oracle can still solve the task from the perturbed state
//! (recoverable); otherwise the next candidate is tried.

pub mod builtin;
pub mod config;
pub mod red;

use bevy_app::{App, Plugin, Update};
use bevy_ecs::prelude::*;
use dynaplan_agents::oracle;
use dynaplan_core::episode::{gather, scatter};
use dynaplan_core::prelude::*;
use dynaplan_core::rng::{Rng, stream};
use dynaplan_core::trajectory::AgentCounts;
use dynaplan_core::world::Binding;
use std::collections::BTreeMap;
use std::sync::Arc;

/// The perturbation API for plugin crates (re-exported by `dynaplan::prelude`).
pub mod prelude {
    pub use crate::{
        Effect, Params, PerturbConfig, PerturbCx, Perturbation, PerturbationRegistry,
        RegisterPerturbation,
    };
}

pub use config::{BUILTIN_TYPES, ConfigError, DEFAULT_TYPES, ForceMode, PerturbConfig};

/// Parameters of one perturbation (object names, target state...).
pub type Params = BTreeMap<String, String>;

/// What a perturbation sees when it looks for candidates or applies itself.
pub struct PerturbCx<'a> {
    pub es: &'a EpisodeStatic,
    /// The world now (before the step for `During`, after it for `After`/`Before`).
    pub st: &'a SimState,
    pub registry: &'a PrimitiveRegistry,
    /// `During`: the action about to execute. `After`: the action that just executed.
    pub action: Option<&'a Action>,
    /// `After`: the step record of the action that just executed (None while predicting).
    pub last: Option<&'a StepRecord>,
    /// Cache of [`PerturbCx::subgoal_objects`] (leave it empty: `Default::default()`).
    pub subgoal: std::cell::OnceCell<Vec<ObjId>>,
}

impl<'a> PerturbCx<'a> {
    pub fn new(
        es: &'a EpisodeStatic,
        st: &'a SimState,
        registry: &'a PrimitiveRegistry,
        action: Option<&'a Action>,
        last: Option<&'a StepRecord>,
    ) -> Self {
        Self {
            es,
            st,
            registry,
            action,
            last,
            subgoal: Default::default(),
        }
    }
}

impl PerturbCx<'_> {
    /// Whether `a` would succeed from the current state (symbolic dry run).
    pub fn would_succeed(&self, a: &Action) -> bool {
        let mut st = self.st.clone();
        let mut ex = Exec {
            st: &mut st,
            es: self.es,
            mode: ExecMode::Symbolic,
        };
        self.registry.run(&mut ex, a).is_ok()
    }

    /// Task-relevant objects: those the task's BDDL names.
    pub fn task_objects(&self) -> impl Iterator<Item = ObjId> + '_ {
        self.es
            .objs
            .iter()
            .enumerate()
            .filter(|(_, o)| o.task_object)
            .map(|(i, _)| i as ObjId)
    }

    pub fn name(&self, o: ObjId) -> &str {
        &self.es.objs[o as usize].name
    }

    /// Objects the next subgoal depends on (the paper's eligibility for state flips): those
    /// named by a top-level goal conjunct that does not hold now, and the arguments of the
    /// oracle's next step from the current state. Privileged, like every perturbation. Sorted,
    /// without duplicates; computed once per context.
    pub fn subgoal_objects(&self) -> &[ObjId] {
        self.subgoal.get_or_init(|| self.find_subgoal_objects())
    }

    fn find_subgoal_objects(&self) -> Vec<ObjId> {
        let es = self.es;
        let compiled = &es.task.compiled;
        let facts = SimFacts { st: self.st, es };
        let mut out: Vec<ObjId> = vec![];
        for (i, holds) in compiled.conjunct_truths(&facts).into_iter().enumerate() {
            if holds {
                continue;
            }
            out.extend(
                compiled
                    .goal()
                    .conjunct_objects(i)
                    .into_iter()
                    .filter_map(|b| match es.bindings.get(b) {
                        Some(Binding::Obj(o)) => Some(*o),
                        _ => None,
                    }),
            );
        }
        if let Some(next) = oracle::plan(self.registry, es, self.st, SUBGOAL_LIMITS)
            .as_ref()
            .and_then(|p| p.first())
        {
            out.extend(next.args.iter().filter_map(|n| es.by_name.get(n).copied()));
        }
        out.sort_unstable();
        out.dedup();
        out
    }
}

/// Search limits of the oracle step that [`PerturbCx::subgoal_objects`] looks at.
const SUBGOAL_LIMITS: oracle::SearchLimits = oracle::SearchLimits {
    max_depth: 30,
    max_nodes: 60_000,
};

/// The effect of an applied perturbation.
pub enum Effect {
    /// The step about to execute fails with this reason and message (looks like a normal
    /// failure to the planner; the step is marked injected).
    Inject { reason: Reason, message: String },
    /// The world becomes this state (poses and symbolic states); physics settles it.
    World(SimState),
}

/// A perturbation type.
pub trait Perturbation: Send + Sync + 'static {
    /// The `noise_type` name (SPEC §4).
    fn name(&self) -> &'static str;
    fn level(&self) -> PerturbLevel;
    fn stage(&self) -> PerturbStage;
    /// Every applicable parameter set now, in a deterministic order. Must only return
    /// task-relevant, plausible candidates.
    fn candidates(&self, cx: &PerturbCx) -> Vec<Params>;
    /// Apply one candidate; returns the effect and a short description, or None if it turned
    /// out not to apply.
    fn apply(&self, cx: &PerturbCx, params: &Params, rng: &mut Rng) -> Option<(Effect, String)>;
    /// `After` types: the outcome the step that executed `action` reads once its result is
    /// undone, which must be one a genuine failure of that primitive produces (the step is then
    /// marked injected). None keeps the step's own outcome.
    fn after_outcome(&self, action: &Action) -> Option<Outcome> {
        let _ = action;
        None
    }
}

/// Registered perturbation types, in registration order.
#[derive(Resource, Default, Clone)]
pub struct PerturbationRegistry {
    types: Vec<Arc<dyn Perturbation>>,
}

impl PerturbationRegistry {
    pub fn register(&mut self, p: impl Perturbation) {
        let name = p.name();
        self.types.retain(|t| t.name() != name);
        self.types.push(Arc::new(p));
    }
    pub fn get(&self, name: &str) -> Option<&Arc<dyn Perturbation>> {
        self.types.iter().find(|t| t.name() == name)
    }
    pub fn iter(&self) -> impl Iterator<Item = &Arc<dyn Perturbation>> {
        self.types.iter()
    }
    pub fn names(&self) -> Vec<&'static str> {
        self.types.iter().map(|t| t.name()).collect()
    }
}

/// Register perturbation types on an [`App`].
pub trait RegisterPerturbation {
    fn register_perturbation(&mut self, p: impl Perturbation) -> &mut Self;
}

impl RegisterPerturbation for App {
    fn register_perturbation(&mut self, p: impl Perturbation) -> &mut Self {
        self.init_resource::<PerturbationRegistry>();
        self.world_mut()
            .resource_mut::<PerturbationRegistry>()
            .register(p);
        self
    }
}

/// Per-episode perturbation budget and schedule (the budgeted sampler of SPEC §4).
#[derive(Component, Clone, Debug)]
pub struct PerturbPlan {
    rng: Rng,
    /// Earliest step (1-based) of the environment-level perturbation, if one is planned.
    pub env_at: Option<u32>,
    /// Earliest step (1-based) of the execution-level perturbation, if one is planned.
    pub exec_at: Option<u32>,
    /// `at_most` mode: a slot that finds no candidate at its step is dropped.
    pub strict_slots: bool,
    /// A placement regression chosen for this step (type, step, who chose it), applied after
    /// it executes.
    pub after_pending: Option<(String, u32, String)>,
    /// Types applied so far.
    pub applied: Vec<String>,
    /// Candidates rejected because the oracle could not recover from them.
    pub unrecoverable: u32,
    /// The last executed step the world stage looked at (it acts once per executed step, so
    /// agent latency never changes what happens).
    pub world_seen: u32,
    /// Red agent: the request in flight, the reply waiting to be used, and its counters.
    pub red_pending: Option<red::RedPending>,
    pub red_reply: Option<(u32, PerturbLevel, dynaplan_llm::ChatOutcome)>,
    pub red_counts: AgentCounts,
    /// Every reply used, in order (recorded to the MCAP log for replay).
    pub red_log: Vec<red::RedExchange>,
    /// The episode's oracle search memo (the runner shares one handle between the planner,
    /// the guard and this recoverability check; see [`oracle::SearchCache`]).
    pub search: oracle::SearchCache,
}

impl PerturbPlan {
    /// Draw the schedule for an episode of a task whose reference plan has `ref_len` steps.
    pub fn new(
        cfg: &PerturbConfig,
        types: &PerturbationRegistry,
        run_seed: u64,
        episode: u64,
        ref_len: usize,
    ) -> Self {
        let has = |l: PerturbLevel| {
            types
                .iter()
                .any(|t| t.level() == l && cfg.enabled(t.name()))
        };
        let mut rng = Rng::new(run_seed, episode, stream::PERTURB);
        let total = match cfg.red_force_mode {
            ForceMode::ExactlyTotal => cfg.red_force_total_target.min(cfg.red_max_total),
            ForceMode::AtMost => rng.below(cfg.red_max_total as usize + 1) as u32,
        };
        let mut env = 0;
        let mut exec = 0;
        // Alternate the classes so a total of 2 with 1+1 maxima gives one of each.
        let mut left = total;
        let mut env_first = rng.below(2) == 0;
        while left > 0 {
            let env_ok = env < cfg.red_max_planner && has(PerturbLevel::Environment);
            let exec_ok = exec < cfg.red_max_step && has(PerturbLevel::Execution);
            match (env_ok, exec_ok) {
                (false, false) => break,
                (true, false) => env += 1,
                (false, true) => exec += 1,
                (true, true) => {
                    if env_first {
                        env += 1
                    } else {
                        exec += 1
                    }
                    env_first = !env_first;
                }
            }
            left -= 1;
        }
        // The last reference step is DONE (no termination perturbations): execution slots
        // fall in steps 1..len-1, environment slots before steps 2..len-1.
        let span = ref_len.saturating_sub(1).max(1);
        let exec_at = (exec > 0).then(|| 1 + rng.below(span) as u32);
        let env_at = (env > 0).then(|| 2 + rng.below(span.saturating_sub(1).max(1)) as u32);
        Self {
            rng,
            env_at,
            exec_at,
            strict_slots: cfg.red_force_mode == ForceMode::AtMost,
            after_pending: None,
            applied: vec![],
            unrecoverable: 0,
            world_seen: 0,
            red_pending: None,
            red_reply: None,
            red_counts: AgentCounts::default(),
            red_log: vec![],
            search: oracle::SearchCache::default(),
        }
    }
}

/// Adds the built-in perturbation types and the injection systems. Episodes are perturbed only
/// if they carry a [`PerturbPlan`].
#[derive(Default)]
pub struct PerturbPlugin;

impl Plugin for PerturbPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<PerturbConfig>()
            .register_perturbation(builtin::ObjectRelocation)
            .register_perturbation(builtin::OpenStateFlip)
            .register_perturbation(builtin::ToggleStateFlip)
            .register_perturbation(builtin::NavigationFailure)
            .register_perturbation(builtin::ActionForcedFailure)
            .register_perturbation(builtin::PlacementRegression)
            .add_systems(
                Update,
                (collect_red, perturb_execution)
                    .chain()
                    .in_set(EpisodeSystems::PerturbExecution),
            )
            .add_systems(Update, perturb_world.in_set(EpisodeSystems::PerturbWorld));
    }
}

type ObjQuery<'w, 's> =
    Query<'w, 's, (&'static mut WorldPose, &'static mut ObjectState), Without<RobotLink>>;

/// Enabled types of `level` with their candidates now (those without any are left out).
/// Execution-level types act during or after a step, never before it.
fn applicable(
    types: &PerturbationRegistry,
    cfg: &PerturbConfig,
    level: PerturbLevel,
    cx: &PerturbCx,
) -> Vec<(Arc<dyn Perturbation>, Vec<Params>)> {
    types
        .iter()
        .filter(|t| t.level() == level && cfg.enabled(t.name()))
        .filter(|t| level == PerturbLevel::Environment || t.stage() != PerturbStage::Before)
        .map(|t| (t.clone(), t.candidates(cx)))
        .filter(|(_, c)| !c.is_empty())
        .collect()
}

/// Weighted draw of a type among those with candidates: preferred types weigh 3, others 1.
fn draw_type<'a>(
    options: &'a [(Arc<dyn Perturbation>, Vec<Params>)],
    preferred: &[String],
    rng: &mut Rng,
) -> Option<&'a (Arc<dyn Perturbation>, Vec<Params>)> {
    let w = |p: &Arc<dyn Perturbation>| {
        if preferred.iter().any(|n| n == p.name()) {
            3
        } else {
            1
        }
    };
    let total: usize = options.iter().map(|(p, _)| w(p)).sum();
    if total == 0 {
        return None;
    }
    let mut r = rng.below(total);
    for o in options {
        let k = w(&o.0);
        if r < k {
            return Some(o);
        }
        r -= k;
    }
    None
}

fn event(
    p: &dyn Perturbation,
    stage: PerturbStage,
    params: &Params,
    summary: String,
    chosen_by: &str,
) -> PerturbEvent {
    PerturbEvent {
        noise_type: p.name().to_string(),
        applied_stage: stage,
        level: p.level(),
        params: params.clone(),
        summary,
        chosen_by: chosen_by.to_string(),
    }
}

/// Collect red-agent replies: the episode resumes where it stopped (execution slots before the
/// step runs, environment slots before the next decision) and the slot's system uses the reply.
pub fn collect_red(
    red: Option<Res<red::RedAgent>>,
    mut episodes: Query<(&mut Episode, &mut PerturbPlan)>,
) {
    let Some(red) = red else { return };
    for (mut ep, mut plan) in &mut episodes {
        if ep.phase != Phase::Perturbing {
            continue;
        }
        let Some(p) = plan.red_pending.clone() else {
            ep.phase = Phase::NeedsDecision;
            continue;
        };
        let Some(outcome) = red.pool.try_take(p.ticket) else {
            continue;
        };
        plan.red_pending = None;
        plan.red_reply = Some((p.step, p.level, outcome));
        ep.phase = match p.level {
            PerturbLevel::Execution => Phase::Proposed,
            PerturbLevel::Environment => Phase::NeedsDecision,
        };
    }
}

/// How a slot is decided.
enum Decision {
    /// Ask the red agent first (its request was just submitted).
    Asked,
    /// The red agent chose this (type, params).
    Red(String, Params),
    /// The red agent chose no perturbation.
    Skip,
    /// The sampler decides.
    Sample,
}

/// Red-agent backends of the world: live, or replayed from a log.
#[derive(Clone, Copy)]
struct RedBackends<'a> {
    live: Option<&'a red::RedAgent>,
    replay: Option<&'a red::RedReplay>,
}

impl RedBackends<'_> {
    fn label(&self) -> String {
        match (self.live, self.replay) {
            (Some(r), _) => format!("red:{}", r.model),
            (None, Some(r)) => format!("red:{}", r.model),
            (None, None) => "sampler".into(),
        }
    }
}

/// Decide a slot with the red agent if there is one: use its reply for this slot (live, or
/// recorded when replaying), or submit a request (the caller then pauses the episode).
#[allow(clippy::too_many_arguments)]
fn red_decision(
    red: RedBackends,
    plan: &mut PerturbPlan,
    es: &EpisodeStatic,
    episode: u64,
    level: PerturbLevel,
    step: u32,
    options: &[(Arc<dyn Perturbation>, Vec<Params>)],
    history: &[StepRecord],
    action: Option<&Action>,
) -> Decision {
    let none_allowed = plan.strict_slots;
    let decide = |plan: &mut PerturbPlan, text: String, cached: bool| {
        let choice = red::resolve(&text, cached, options, none_allowed, &mut plan.red_counts);
        plan.red_log.push(red::RedExchange {
            step,
            level,
            reply: text,
            cached,
        });
        match choice {
            red::RedChoice::Pick { noise_type, params } => Decision::Red(noise_type, params),
            red::RedChoice::Skip => Decision::Skip,
            red::RedChoice::Fallback => Decision::Sample,
        }
    };
    if let Some(rp) = red.replay {
        return match rp.replies.get(&red::reply_key(episode, step, level)) {
            Some((text, cached)) => decide(plan, text.clone(), *cached),
            None => Decision::Sample,
        };
    }
    let Some(live) = red.live else {
        return Decision::Sample;
    };
    match plan.red_reply.take() {
        Some((s, l, outcome)) if s == step && l == level => {
            let cached = matches!(&outcome, dynaplan_llm::ChatOutcome::Ok(r) if r.cached);
            decide(plan, red::outcome_text(&outcome), cached)
        }
        _ => {
            let ctx = red::red_context(es, level, options, history, action, none_allowed);
            plan.red_pending = Some(red::submit(live, &ctx, step, level));
            Decision::Asked
        }
    }
}

/// Execution-level perturbations of the proposal about to execute.
#[allow(clippy::type_complexity)]
pub fn perturb_execution(
    registry: Res<PrimitiveRegistry>,
    types: Res<PerturbationRegistry>,
    cfg: Res<PerturbConfig>,
    red: Option<Res<red::RedAgent>>,
    replay: Option<Res<red::RedReplay>>,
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
    for (mut ep, data, members, robot, mut kernel, prop, mut inj, mut events, mut plan, log) in
        &mut episodes
    {
        if ep.phase != Phase::Proposed {
            continue;
        }
        let step = ep.step + 1;
        let Some(at) = plan.exec_at else { continue };
        if step < at || (plan.strict_slots && step != at) {
            if plan.strict_slots && step > at {
                plan.exec_at = None;
            }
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
            subgoal: Default::default(),
        };
        let options = applicable(&types, &cfg, PerturbLevel::Execution, &cx);
        let plan = &mut *plan;
        let backends = RedBackends {
            live: red.as_deref(),
            replay: replay.as_deref(),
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
        let Some((t, cands, chosen)) = pick else {
            if plan.strict_slots {
                plan.exec_at = None;
            }
            continue;
        };
        match t.stage() {
            PerturbStage::After => {
                plan.after_pending = Some((t.name().to_string(), step, chosen_by));
            }
            _ => {
                let params = match chosen {
                    Some(p) => p,
                    None => cands[plan.rng.below(cands.len())].clone(),
                };
                if let Some((Effect::Inject { reason, message }, summary)) =
                    t.apply(&cx, &params, &mut plan.rng)
                {
                    inj.0 = Some((reason, message));
                    events.0.push(event(
                        &*t,
                        PerturbStage::During,
                        &params,
                        summary,
                        &chosen_by,
                    ));
                    plan.applied.push(t.name().to_string());
                    plan.exec_at = None;
                }
            }
        }
    }
}

/// Placement regression of the step that just ran, then environment changes before the next
/// decision.
#[allow(clippy::type_complexity)]
pub fn perturb_world(
    registry: Res<PrimitiveRegistry>,
    types: Res<PerturbationRegistry>,
    cfg: Res<PerturbConfig>,
    red: Option<Res<red::RedAgent>>,
    replay: Option<Res<red::RedReplay>>,
    mut episodes: Query<(
        &mut Episode,
        &EpisodeData,
        &EpisodeMembers,
        &RobotState,
        &mut Kernel,
        &mut StepLog,
        &mut PendingSettle,
        &mut PendingEvents,
        &mut PerturbPlan,
    )>,
    mut objects: ObjQuery,
) {
    let limits = oracle::SearchLimits {
        max_depth: 30,
        max_nodes: cfg.recover_search_nodes,
    };
    for (mut ep, data, members, robot, mut kernel, mut log, mut settle, mut events, mut plan) in
        &mut episodes
    {
        if ep.end.is_some() || ep.phase == Phase::Done || ep.phase == Phase::Perturbing {
            continue;
        }
        // A red-agent reply for the environment slot of the coming decision resumes here.
        let red_ready = matches!(
            plan.red_reply,
            Some((s, PerturbLevel::Environment, _)) if s == ep.step + 1
        );
        if ep.step == plan.world_seen && !red_ready {
            continue;
        }
        let es = &data.0;
        let plan = &mut *plan;
        let fresh = ep.step != plan.world_seen;
        plan.world_seen = ep.step;
        // After: regression of the placement that just executed.
        if fresh
            && let Some((name, s, chosen_by)) = plan.after_pending.take()
            && s == ep.step
            && let Some(t) = types.get(&name).cloned()
            && let Some(last) = log.0.last()
            && let Some(action) = Action::parse(&last.action)
        {
            let k = &mut kernel.0;
            gather(members, robot, ep.ticks, &objects, es.objs.len(), k);
            let cx = PerturbCx {
                es,
                st: k,
                registry: &registry,
                action: Some(&action),
                last: Some(last),
                subgoal: Default::default(),
            };
            let cands = t.candidates(&cx);
            if let Some((params, next, summary)) = try_world(
                &*t,
                &cx,
                &cands,
                &mut plan.rng,
                &plan.search,
                limits,
                &registry,
                es,
            ) {
                let moved: Vec<ObjId> = (0..k.objs.len())
                    .filter(|&i| k.objs[i].pose != next.objs[i].pose)
                    .map(|i| i as ObjId)
                    .collect();
                settle.0.retain(|(o, _)| !moved.contains(o));
                *k = next;
                scatter(members, k, &mut objects);
                let ev = event(&*t, PerturbStage::After, &params, summary, &chosen_by);
                if let Some(last) = log.0.last_mut() {
                    if let Some(out) = t.after_outcome(&action) {
                        last.status = out.status;
                        last.reason = out.reason;
                        last.message = out.message;
                        last.injected = true;
                    }
                    last.perturbations.push(ev);
                    last.goal_satisfied = es.task.compiled.goal_holds(&SimFacts { st: k, es });
                    last.progress = dynaplan_core::goal_progress(es, &SimFacts { st: k, es });
                    last.state_hash = format!("{:016x}", k.digest());
                }
                plan.applied.push(t.name().to_string());
                plan.exec_at = None;
            } else {
                plan.unrecoverable += 1;
            }
        }
        // Before the next decision: environment-level changes (none if the episode ends now).
        if ep.step >= ep.max_steps || ep.consecutive_parse_failures >= 3 {
            continue;
        }
        let next_step = ep.step + 1;
        let Some(at) = plan.env_at else { continue };
        if next_step < at || (plan.strict_slots && next_step != at) {
            if plan.strict_slots && next_step > at {
                plan.env_at = None;
            }
            continue;
        }
        let k = &mut kernel.0;
        gather(members, robot, ep.ticks, &objects, es.objs.len(), k);
        if oracle::complete(es, k) {
            // The next decision is the termination: no perturbation there.
            continue;
        }
        let cx = PerturbCx {
            es,
            st: k,
            registry: &registry,
            action: None,
            last: log.0.last(),
            subgoal: Default::default(),
        };
        let mut options = applicable(&types, &cfg, PerturbLevel::Environment, &cx);
        let mut applied = None;
        let mut chosen_by = "sampler".to_string();
        let backends = RedBackends {
            live: red.as_deref(),
            replay: replay.as_deref(),
        };
        if !options.is_empty() {
            match red_decision(
                backends,
                plan,
                es,
                ep.index,
                PerturbLevel::Environment,
                next_step,
                &options,
                &log.0,
                None,
            ) {
                Decision::Asked => {
                    ep.phase = Phase::Perturbing;
                    continue;
                }
                Decision::Skip => {
                    plan.env_at = None;
                    continue;
                }
                Decision::Red(name, params) => {
                    let t = options
                        .iter()
                        .find(|(t, _)| t.name() == name)
                        .expect("validated against the menu")
                        .0
                        .clone();
                    // The chosen candidate, if it is recoverable; else the sampler goes on.
                    if let Some(r) = try_world(
                        &*t,
                        &cx,
                        &[params],
                        &mut plan.rng,
                        &plan.search,
                        limits,
                        &registry,
                        es,
                    ) {
                        chosen_by = backends.label();
                        applied = Some((t, r));
                    } else {
                        plan.unrecoverable += 1;
                    }
                }
                Decision::Sample => {}
            }
        }
        while applied.is_none() && !options.is_empty() {
            let Some(pick) = draw_type(&options, &cfg.preferred_planner_noise_types, &mut plan.rng)
            else {
                break;
            };
            let name = pick.0.name();
            let (t, cands) = pick.clone();
            if let Some(r) = try_world(
                &*t,
                &cx,
                &cands,
                &mut plan.rng,
                &plan.search,
                limits,
                &registry,
                es,
            ) {
                applied = Some((t, r));
                break;
            }
            plan.unrecoverable += 1;
            options.retain(|(p, _)| p.name() != name);
        }
        match applied {
            Some((t, (params, next, summary))) => {
                *k = next;
                scatter(members, k, &mut objects);
                events.0.push(event(
                    &*t,
                    PerturbStage::Before,
                    &params,
                    summary,
                    &chosen_by,
                ));
                plan.applied.push(t.name().to_string());
                plan.env_at = None;
            }
            None if plan.strict_slots => plan.env_at = None,
            None => {}
        }
    }
}

/// Try up to three candidates of a world-changing type; keep the first the oracle can recover
/// from.
#[allow(clippy::too_many_arguments)]
fn try_world(
    t: &dyn Perturbation,
    cx: &PerturbCx,
    cands: &[Params],
    rng: &mut Rng,
    search: &oracle::SearchCache,
    limits: oracle::SearchLimits,
    registry: &PrimitiveRegistry,
    es: &EpisodeStatic,
) -> Option<(Params, SimState, String)> {
    let mut order: Vec<usize> = (0..cands.len()).collect();
    for i in (1..order.len()).rev() {
        order.swap(i, rng.below(i + 1));
    }
    for &i in order.iter().take(3) {
        let params = &cands[i];
        let Some((Effect::World(next), summary)) = t.apply(cx, params, rng) else {
            continue;
        };
        if search.plan(registry, es, &next, limits).is_some() {
            return Some((params.clone(), next, summary));
        }
    }
    None
}
