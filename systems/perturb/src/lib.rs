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
//! episode's seed, or, with a red agent ([`red::RedRole`]), by a chat model choosing from the menu
//! of applicable candidates at each slot (the sampler is its fallback). A world change is kept
//! only if the privileged oracle can still solve the task from the perturbed state
//! (recoverable); otherwise the next candidate is tried.

mod choose;
mod sample;
mod systems;
pub use choose::*;
use sample::*;
pub use systems::*;
pub mod builtin;
pub mod config;
pub mod red;

use bevy_app::{App, Plugin, Update};
use bevy_ecs::prelude::*;
use dynaplan_agents::oracle;
use dynaplan_agents::role::{ChatModel, LlmRolePlugin};
use dynaplan_core::episode::{gather, scatter};
use dynaplan_core::prelude::*;
use dynaplan_core::rng::{Rng, stream};
use dynaplan_core::trajectory::AgentCounts;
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
}

/// The effect of an applied perturbation.
pub enum Effect {
    /// The step about to execute fails with this reason and message (looks like a normal
    /// failure to the planner; the step is marked injected), and the base moves to `robot`
    /// (if set) so that the message is true of the world it leaves.
    Inject {
        reason: Reason,
        message: String,
        robot: Option<RobotState>,
    },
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
    /// What has become of the two slots so far (into the trajectory when the episode ends).
    pub slots: PerturbSlots,
    /// The last executed step the world stage looked at (it acts once per executed step, so
    /// agent latency never changes what happens).
    pub world_seen: u32,
    /// Red agent: the request in flight, the reply waiting to be used, and its counters.
    pub red_pending: Option<red::RedPending>,
    pub red_reply: Option<(u32, PerturbLevel, dynaplan_llm::ChatOutcome)>,
    pub red_counts: AgentCounts,
    /// The replies used since the last publishing, which the MCAP log records for replay
    /// ([`dynaplan_agents::role`]).
    pub red_outbox: Vec<dynaplan_core::exchange::AgentExchange>,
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
        // The last reference step is DONE (no termination perturbations). A slot opens at a
        // drawn step and stays due until a candidate applies (or, with strict slots, at that step
        // only): execution slots open in the first two thirds of steps 1..len-1, environment
        // slots before the first two thirds of steps 2..len-1, so that an episode shorter than
        // the reference, or one whose first eligible moment comes late, still gets its budget.
        let span = ref_len.saturating_sub(1).max(1);
        let early = |n: usize| (n * 2).div_ceil(3).max(1);
        let exec_at = (exec > 0).then(|| 1 + rng.below(early(span)) as u32);
        let env_at = (env > 0).then(|| 2 + rng.below(early(span.saturating_sub(1))) as u32);
        Self {
            rng,
            env_at,
            exec_at,
            strict_slots: cfg.red_force_mode == ForceMode::AtMost,
            after_pending: None,
            applied: vec![],
            unrecoverable: 0,
            slots: PerturbSlots {
                environment: Self::open_slot(env_at),
                execution: Self::open_slot(exec_at),
            },
            world_seen: 0,
            red_pending: None,
            red_reply: None,
            red_counts: AgentCounts::default(),
            red_outbox: vec![],
            search: oracle::SearchCache::default(),
        }
    }
}

impl PerturbPlan {
    fn open_slot(at: Option<u32>) -> SlotOutcome {
        match at {
            Some(_) => SlotOutcome::NoCandidate,
            None => SlotOutcome::Unplanned,
        }
    }

    /// The slot of `level`.
    pub fn slot_mut(&mut self, level: PerturbLevel) -> &mut SlotOutcome {
        match level {
            PerturbLevel::Environment => &mut self.slots.environment,
            PerturbLevel::Execution => &mut self.slots.execution,
        }
    }

    /// Note that the open slot of `level` was offered candidates (none kept yet).
    pub(crate) fn offered(&mut self, level: PerturbLevel) {
        let s = self.slot_mut(level);
        if *s == SlotOutcome::NoCandidate {
            *s = SlotOutcome::Rejected;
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
            .add_plugins(LlmRolePlugin::<red::RedRole>::default())
            .register_perturbation(builtin::ObjectRelocation)
            .register_perturbation(builtin::OpenStateFlip)
            .register_perturbation(builtin::ToggleStateFlip)
            .register_perturbation(builtin::NavigationFailure)
            .register_perturbation(builtin::ActionForcedFailure)
            .register_perturbation(builtin::PlacementRegression)
            .add_systems(
                Update,
                (
                    collect_red.run_if(ChatModel::<red::RedRole>::is_live),
                    perturb_execution,
                )
                    .chain()
                    .in_set(EpisodeSystems::PerturbExecution),
            )
            .add_systems(Update, perturb_world.in_set(EpisodeSystems::PerturbWorld))
            .add_systems(
                Update,
                annotate_slots
                    .in_set(EvaluateSystems::Annotate)
                    .ambiguous_with(EvaluateSystems::Annotate),
            );
    }
}

/// What became of the perturbation slots of every episode that just ended, into its trajectory.
pub fn annotate_slots(mut ended: Query<(&mut Finished, &PerturbPlan), Added<Finished>>) {
    for (mut f, p) in &mut ended {
        f.0.perturb_slots = Some(p.slots);
    }
}
