//! The engine app of a run (plugins and agent backends from the run configuration) and the
//! components an episode of the run gets when it is spawned.

use super::*;

/// The app of a run: default plugins, the run's plugins, recorder and agent backends; with the
/// `external` planner's hook.
pub(crate) fn run_app(cfg: &RunConfig) -> Result<(App, Option<ExternalHook>), RunError> {
    let policy = match &cfg.planner {
        PlannerKind::Model { dir } => Some(Arc::new(
            dynaplan_learn::Policy::load(dir)
                .map_err(|e| RunError::Agent(format!("--planner model:{}: {e}", dir.display())))?,
        )),
        _ => None,
    };
    let mut app = build_app_with(cfg.mode, |app| {
        cfg.setup.apply(app);
        if policy.is_some() {
            app.add_plugins(dynaplan_learn::LearnPlugin);
        }
        if let Some(path) = &cfg.record {
            app.add_plugins(dynaplan_record::RecordPlugin {
                path: path.clone(),
                meta: cfg.record_meta.clone(),
                carry: cfg.carry.clone(),
            });
        }
    });
    app.insert_resource(cfg.memory.clone());
    app.insert_resource(RunLabels {
        planner: cfg.planner.name(),
        stage: cfg.stage,
        combos: cfg.labels.as_deref().cloned().unwrap_or_default(),
    });
    let hook = insert_planner_backend(&mut app, cfg, policy)?;
    insert_perturber(&mut app, cfg)?;
    insert_guard_backend(&mut app, cfg)?;
    Ok((app, hook))
}

/// The perturbation types of the app (built-in and plugins').
pub(crate) fn perturbation_types(app: &App) -> dynaplan_perturb::PerturbationRegistry {
    app.world()
        .get_resource::<dynaplan_perturb::PerturbationRegistry>()
        .cloned()
        .unwrap_or_default()
}

/// The reference plan length of an episode's task.
pub(crate) fn ref_len(lib: &Library, spawn: &EpisodeSpawn) -> usize {
    lib.tasks[lib.combos[spawn.combo].task]
        .sidecar
        .reference_plan
        .len()
}

/// Spawn an episode with the run's planner, guard, perturbation plan and context log.
pub(crate) fn attach_episode(
    app: &mut App,
    cfg: &RunConfig,
    types: &dynaplan_perturb::PerturbationRegistry,
    spawn: EpisodeSpawn,
    ref_len: usize,
) -> Entity {
    let index = spawn.index;
    let e = spawn_episode(app.world_mut(), spawn);
    let mut em = app.world_mut().entity_mut(e);
    // One search memo per episode, shared by the privileged searchers.
    let search = dynaplan_agents::oracle::SearchCache::default();
    if let Some(p) = &cfg.perturb {
        let mut pp = dynaplan_perturb::PerturbPlan::new(p, types, cfg.seed, index, ref_len);
        pp.search = search.clone();
        em.insert(pp);
    }
    if cfg.guard.is_some() {
        let mut g = dynaplan_guard::Guarded::default();
        g.search = search.clone();
        em.insert(g);
    }
    match &cfg.planner {
        PlannerKind::Oracle => {
            em.insert(OraclePlanner {
                cache: search,
                ..Default::default()
            });
        }
        // Planners that read a context require its components (`#[require]`).
        PlannerKind::Belief { noise } => {
            em.insert(BeliefPlanner::new(*noise));
        }
        PlannerKind::OpenAi(_) => {
            em.insert(OpenAiPlanner::default());
        }
        PlannerKind::Model { .. } => {
            em.insert(dynaplan_learn::ModelPlanner::default());
        }
        PlannerKind::Replay { .. } => {
            em.insert(dynaplan_agents::replay::ReplayPlanner::default());
        }
        PlannerKind::External { .. } => {
            em.insert(dynaplan_agents::external::ExternalPlanner);
        }
    }
    if cfg.save_contexts || cfg.record.is_some() {
        em.insert(ContextLog::default());
    }
    e
}

/// The backend of the run's planner (a chat model's pool, a checkpoint, recorded replies, the
/// external planner's answers); the external planner's hook.
fn insert_planner_backend(
    app: &mut App,
    cfg: &RunConfig,
    policy: Option<Arc<dynaplan_learn::Policy>>,
) -> Result<Option<ExternalHook>, RunError> {
    if let PlannerKind::OpenAi(c) = &cfg.planner {
        let pool = dynaplan_llm::LlmPool::new((**c).clone())
            .map_err(|e| RunError::Agent(e.to_string()))?;
        app.insert_resource(OpenAiBackend {
            pool,
            system_prompt: planner_system_prompt(app.world().resource::<PrimitiveRegistry>()),
            model: c.model.clone(),
        });
    }
    if let Some(policy) = policy {
        app.insert_resource(dynaplan_learn::ModelBackend { policy });
    }
    if let PlannerKind::Replay { model, replies } = &cfg.planner {
        app.insert_resource(dynaplan_agents::replay::ReplayBackend {
            model: model.clone(),
            replies: replies.clone(),
        });
    }
    let hook = match &cfg.planner {
        PlannerKind::External { hook: Some(h), .. } => {
            app.init_resource::<dynaplan_agents::external::ExternalAnswers>();
            Some(h.clone())
        }
        PlannerKind::External { name, hook: None } => {
            return Err(RunError::Agent(format!(
                "the external planner `{name}` has no function to call"
            )));
        }
        _ => None,
    };
    Ok(hook)
}

/// The perturbation budget, and the red agent choosing perturbations (live or replayed).
fn insert_perturber(app: &mut App, cfg: &RunConfig) -> Result<(), RunError> {
    if let Some(p) = &cfg.perturb {
        app.insert_resource(p.clone());
        match (&cfg.perturber, &cfg.perturber_replay) {
            (Some(c), Some(replies)) => {
                app.insert_resource(dynaplan_perturb::red::RedReplay {
                    model: c.model.clone(),
                    replies: replies.clone(),
                });
            }
            (Some(c), None) => {
                let pool = dynaplan_llm::LlmPool::new((**c).clone())
                    .map_err(|e| RunError::Agent(e.to_string()))?;
                app.insert_resource(dynaplan_perturb::red::RedAgent {
                    pool,
                    model: c.model.clone(),
                });
            }
            (None, _) => {}
        }
    }
    Ok(())
}

/// The chat-model guard (live or replayed); the built-in review needs nothing.
fn insert_guard_backend(app: &mut App, cfg: &RunConfig) -> Result<(), RunError> {
    match &cfg.guard {
        Some(GuardKind::OpenAi(c)) if cfg.guard_replay.is_some() => {
            app.insert_resource(dynaplan_guard::GuardBackend::OpenAi);
            app.insert_resource(dynaplan_guard::llm::GuardReplay {
                model: c.model.clone(),
                replies: cfg.guard_replay.clone().expect("checked"),
            });
        }
        Some(GuardKind::OpenAi(c)) => {
            let pool = dynaplan_llm::LlmPool::new((**c).clone())
                .map_err(|e| RunError::Agent(e.to_string()))?;
            app.insert_resource(dynaplan_guard::GuardBackend::OpenAi);
            let system_prompt = dynaplan_guard::llm::guard_system_prompt(
                app.world().resource::<PrimitiveRegistry>(),
            );
            app.insert_resource(dynaplan_guard::llm::GuardLlm {
                pool,
                model: c.model.clone(),
                system_prompt,
            });
        }
        Some(GuardKind::Builtin) | None => {}
    }
    Ok(())
}
