//! A batched world stepped from outside, one decision per episode at a time: the engine behind
//! the Python package's Gymnasium environments (`python/`, `docs/python.md`).
//!
//! Every slot holds one live episode of the run, decided by the `external` planner
//! ([`dynaplan_agents::external`]). [`EnvWorld::advance`] ticks the world until every live slot
//! waits for its next action (its context built) or has ended; the caller then reads the
//! contexts, hands in one answer per waiting slot with [`EnvWorld::answer`] and advances
//! again. Slot `j`'s `n`-th episode (from 0, counted since the last seeded reset) is episode
//! index `j + n * num_envs` of the run, so with one episode per slot the slots are exactly
//! the episodes `0..num_envs` of `dynaplan run --seed S --episodes num_envs`.

use crate::runner::{self, EpisodeResult, PlannerKind, RunConfig, RunError};
use bevy_app::App;
use bevy_ecs::prelude::*;
use dynaplan_agents::context::{PlannerContext, RawImages};
use dynaplan_agents::external::{Answer, ExternalAnswers};
use dynaplan_core::assets::Library;
use dynaplan_core::prelude::*;
use std::sync::Arc;

/// Most ticks one [`EnvWorld::advance`] may take before it reports a stuck world.
pub const MAX_TICKS_PER_ADVANCE: usize = 100_000;

/// One slot: its live episode (if any) and how many episodes it has started.
#[derive(Clone, Debug, Default)]
struct Slot {
    entity: Option<Entity>,
    episode: u64,
    started: u64,
    /// Goal progress of the episode's initial state.
    progress0: f32,
}

/// The batched world of an environment.
pub struct EnvWorld {
    lib: Arc<Library>,
    cfg: RunConfig,
    combos: Vec<usize>,
    app: App,
    pool: rayon::ThreadPool,
    slots: Vec<Slot>,
    raw_images: bool,
}

impl EnvWorld {
    /// A world of `num_envs` slots running `cfg` (its planner is replaced by the external
    /// one named `agent`); `raw_images` keeps each context's images as RGB arrays too.
    pub fn new(
        lib: Arc<Library>,
        mut cfg: RunConfig,
        num_envs: usize,
        agent: &str,
        raw_images: bool,
    ) -> Result<Self, RunError> {
        if num_envs == 0 {
            return Err(RunError::Agent("num_envs must be at least 1".into()));
        }
        let combos = cfg
            .combos
            .clone()
            .unwrap_or_else(|| (0..lib.combos.len()).collect());
        if combos.is_empty() || combos.iter().any(|&c| c >= lib.combos.len()) {
            return Err(RunError::NoCombos);
        }
        if let Some(p) = &cfg.perturb {
            p.check("perturbation config")?;
        }
        // The answers come from `answer`, not from a hook: a hook that is never called.
        let hook = runner::ExternalHook::new(|reqs| vec![Answer::Fault(String::new()); reqs.len()]);
        cfg.planner = PlannerKind::External {
            name: agent.to_string(),
            hook: Some(hook),
        };
        let (mut app, _) = runner::run_app(&lib, &cfg)?;
        app.init_resource::<ExternalAnswers>();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(cfg.threads.max(1))
            .build()
            .expect("thread pool");
        Ok(Self {
            lib,
            cfg,
            combos,
            app,
            pool,
            slots: vec![Slot::default(); num_envs],
            raw_images,
        })
    }

    pub fn num_envs(&self) -> usize {
        self.slots.len()
    }

    /// The run configuration (seed, memory switches...).
    pub fn config(&self) -> &RunConfig {
        &self.cfg
    }

    /// End every live episode (without a trajectory) and, with `seed`, restart the episode
    /// count under that run seed. A recording world keeps its seed and its count: a log holds
    /// one run, each episode index once.
    pub fn reset(&mut self, seed: Option<u64>) -> Result<(), RunError> {
        if let Some(s) = seed {
            if self.cfg.record.is_some() && s != self.cfg.seed {
                return Err(RunError::Agent(format!(
                    "this environment records one run with seed {}; reset(seed={s}) would start another",
                    self.cfg.seed
                )));
            }
            self.cfg.seed = s;
        }
        for j in 0..self.slots.len() {
            if let Some(e) = self.slots[j].entity.take() {
                self.app.world_mut().entity_mut(e).despawn();
            }
            if seed.is_some() && self.cfg.record.is_none() {
                self.slots[j].started = 0;
            }
        }
        let mut answers = self.app.world_mut().resource_mut::<ExternalAnswers>();
        answers.answers.clear();
        answers.waiting.clear();
        Ok(())
    }

    /// Start slot `j`'s next episode. An episode that cannot be grounded ends at once: its
    /// result is returned.
    pub fn start(&mut self, j: usize) -> Option<EpisodeResult> {
        if let Some(e) = self.slots[j].entity.take() {
            self.app.world_mut().entity_mut(e).despawn();
            let mut answers = self.app.world_mut().resource_mut::<ExternalAnswers>();
            answers.answers.remove(&e);
            answers.waiting.retain(|w| *w != e);
        }
        let n = self.slots.len() as u64;
        let slot = &mut self.slots[j];
        let index = j as u64 + slot.started * n;
        slot.started += 1;
        slot.episode = index;
        let prepared = runner::prepare_episode_with(
            &self.lib,
            &self.combos,
            self.cfg.seed,
            index,
            &self.cfg.variation,
        );
        let spawn = match prepared {
            Ok(s) => s,
            Err(err) => {
                let ci = self.combos[(index as usize) % self.combos.len()];
                let r = runner::ungroundable(&self.lib, &self.cfg, index, ci, &err);
                if self.cfg.record.is_some() {
                    dynaplan_record::episode_finished(self.app.world_mut(), &r.traj);
                }
                return Some(r);
            }
        };
        self.slots[j].progress0 = dynaplan_core::goal_progress(
            &spawn.data,
            &SimFacts {
                st: &spawn.init,
                es: &spawn.data,
            },
        );
        let e = dynaplan_core::episode::spawn_episode(self.app.world_mut(), spawn);
        if self.raw_images {
            self.app
                .world_mut()
                .entity_mut(e)
                .insert(RawImages::default());
        }
        self.slots[j].entity = Some(e);
        None
    }

    /// Hand in the answer for slot `j`'s waiting episode (ignored for a slot with none).
    pub fn answer(&mut self, j: usize, answer: Answer) {
        if let Some(e) = self.slots[j].entity {
            self.app
                .world_mut()
                .resource_mut::<ExternalAnswers>()
                .answers
                .insert(e, answer);
        }
    }

    /// Tick until every live slot waits for an answer or has ended; the episodes that ended,
    /// by slot.
    pub fn advance(&mut self) -> Result<Vec<Option<EpisodeResult>>, RunError> {
        let mut ended: Vec<Option<EpisodeResult>> = vec![None; self.slots.len()];
        for _ in 0..MAX_TICKS_PER_ADVANCE {
            if self.all_waiting() {
                return Ok(ended);
            }
            runner::tick(&mut self.app, &self.pool);
            for r in runner::collect_done(self.app.world_mut()) {
                if let Some(j) = self
                    .slots
                    .iter()
                    .position(|s| s.entity.is_some() && s.episode == r.episode)
                {
                    self.slots[j].entity = None;
                    ended[j] = Some(r);
                }
            }
        }
        Err(RunError::Agent(format!(
            "the world did not settle within {MAX_TICKS_PER_ADVANCE} ticks"
        )))
    }

    /// Whether every live slot waits for an answer it has not been given.
    fn all_waiting(&self) -> bool {
        let w = self.app.world();
        let a = w.resource::<ExternalAnswers>();
        self.slots.iter().filter_map(|s| s.entity).all(|e| {
            !a.answers.contains_key(&e)
                && w.get::<Episode>(e)
                    .is_some_and(|ep| ep.phase == Phase::Waiting)
        })
    }

    /// Slot `j`'s live episode: its index, steps taken and current context.
    pub fn context(&self, j: usize) -> Option<(u64, u32, &PlannerContext)> {
        let e = self.slots[j].entity?;
        let w = self.app.world();
        let ep = w.get::<Episode>(e)?;
        Some((ep.index, ep.step, w.get::<PlannerContext>(e)?))
    }

    /// Slot `j`'s current images as RGB arrays (when the world keeps them).
    pub fn raw_images(&self, j: usize) -> Option<&RawImages> {
        self.app.world().get::<RawImages>(self.slots[j].entity?)
    }

    /// Slot `j`'s steps so far.
    pub fn steps(&self, j: usize) -> &[StepRecord] {
        self.slots[j]
            .entity
            .and_then(|e| self.app.world().get::<StepLog>(e))
            .map_or(&[], |l| &l.0)
    }

    /// Share of slot `j`'s goal conjuncts that held in its episode's initial state.
    pub fn initial_progress(&self, j: usize) -> f32 {
        self.slots[j].progress0
    }

    /// Finish the recording (if any): the log is complete and can be replayed.
    pub fn close(&mut self) -> Result<(), RunError> {
        if self.cfg.record.is_some() {
            dynaplan_record::finish(self.app.world_mut())
                .map_err(|e| RunError::Agent(e.to_string()))?;
            self.cfg.record = None;
        }
        Ok(())
    }
}
