//! Waiting for agent servers, and the end of episodes: final checks, trajectories, outputs.

use super::*;

/// The pools of the agent servers a run used, by role (handles put there by the assembly).
pub(crate) fn agent_pools(world: &World) -> Vec<(&'static str, &dynaplan_llm::LlmPool)> {
    world
        .get_resource::<crate::assembly::AgentPools>()
        .map(|p| p.0.iter().map(|a| (a.role, &a.pool)).collect())
        .unwrap_or_default()
}

/// One line per agent server the run used (stderr): requests and mean prompt tokens.
pub(crate) fn report_agent_requests(world: &World) {
    for (role, pool) in agent_pools(world) {
        let c = pool.client().request_counts();
        let tokens = c
            .mean_prompt_tokens()
            .map_or("not reported".to_string(), |m| format!("{m:.0}"));
        eprintln!(
            "{role} ({}): {} requests, mean prompt tokens {tokens} (server usage, {} replies)",
            pool.config().model,
            c.finished,
            c.with_usage
        );
    }
}

/// A run whose every request to an agent server was refused for authentication (HTTP 401 or
/// 403) measured nothing: an error naming the server and the key variable, not a success
/// rate of 0.
pub(crate) fn check_agent_auth(world: &World) -> Result<(), RunError> {
    for (role, pool) in agent_pools(world) {
        let counts = pool.client().request_counts();
        if counts.all_auth_failures() {
            let c = pool.config();
            let key = if pool.client().has_api_key() {
                format!("the key in ${} was refused", c.api_key_env_name())
            } else {
                format!(
                    "no key was sent: ${} is unset or empty",
                    c.api_key_env_name()
                )
            };
            return Err(RunError::Agent(format!(
                "every request of the {role} ({} to {}) was refused for authentication (HTTP 401/403): {key}",
                counts.finished,
                c.endpoint()
            )));
        }
    }
    Ok(())
}

/// When every live episode waits on an agent server, sleep until a reply arrives instead of
/// spinning (on each pool some episode waits on, a share of 50 ms).
pub(crate) fn wait_for_agents(app: &mut App) {
    const WAITING: [Phase; 3] = [Phase::Waiting, Phase::Reviewing, Phase::Perturbing];
    let world = app.world_mut();
    let mut q = world.query::<&Episode>();
    let mut waiting = [false; 3];
    for e in q.iter(world) {
        match WAITING.iter().position(|p| *p == e.phase) {
            Some(i) => waiting[i] = true,
            None => return,
        }
    }
    let kinds = waiting.iter().filter(|&&b| b).count();
    if kinds == 0 {
        return;
    }
    let d = std::time::Duration::from_millis(50 / kinds as u64);
    let Some(pools) = world.get_resource::<crate::assembly::AgentPools>() else {
        return;
    };
    for a in &pools.0 {
        if WAITING.iter().zip(waiting).any(|(p, w)| w && *p == a.phase) {
            a.pool.wait_any(d);
        }
    }
}

/// The episodes that ended in the last tick (their trajectories assembled by the schedule,
/// [`dynaplan_core::schedule`]), taken out of the world in episode order.
pub(crate) fn collect_done(world: &mut World) -> Vec<EpisodeResult> {
    let mut q = world.query_filtered::<(Entity, &Episode), With<Finished>>();
    let mut ended: Vec<(u64, Entity)> = q.iter(world).map(|(e, ep)| (ep.index, e)).collect();
    ended.sort_unstable();
    let mut out = Vec::with_capacity(ended.len());
    for (_, e) in ended {
        let mut em = world.entity_mut(e);
        let traj = em.take::<Finished>().expect("queried").0;
        let contexts = em.take::<ContextLog>().map(|c| c.0).unwrap_or_default();
        em.despawn();
        out.push(EpisodeResult { traj, contexts });
    }
    out
}

/// The result of an episode whose combination could not be grounded: no steps, end reason
/// `ungroundable`, the grounding error kept in `ground_error`.
pub(crate) fn ungroundable(
    lib: &Library,
    cfg: &RunConfig,
    index: u64,
    ci: usize,
    err: &GroundError,
) -> EpisodeResult {
    let c = &lib.combos[ci];
    let task = &lib.tasks[c.task];
    let label = cfg.labels.as_ref().and_then(|l| l.get(&ci));
    EpisodeResult {
        traj: Trajectory {
            episode: index,
            seed: cfg.seed,
            task: task.name.clone(),
            family: task.sidecar.family.clone(),
            scene: lib.scenes[c.scene].name.clone(),
            scene_variant: None,
            combo: ci,
            split: label.map(|l| l.0.clone()),
            regime: label.and_then(|l| l.1.clone()),
            planner: cfg.planner.name(),
            stage: cfg.stage,
            success: false,
            end: Some(EndReason::Ungroundable),
            num_steps: 0,
            reference_length: task.sidecar.reference_plan.len(),
            horizon_length: dynaplan_core::trajectory::horizon_length(&task.sidecar.reference_plan),
            goal_progress: 0.0,
            safety: vec![],
            agent: None,
            guard_agent: None,
            red_agent: None,
            perturb_slots: None,
            ground_error: Some(err.to_string()),
            diagnosis: None,
            steps: vec![],
        },
        contexts: vec![],
    }
}

/// `trajectories.jsonl` content: one episode a line, in episode order.
pub fn trajectories_jsonl(results: &[EpisodeResult]) -> String {
    let mut s = String::new();
    for r in results {
        s.push_str(&serde_json::to_string(r).expect("serialisable"));
        s.push('\n');
    }
    s
}

/// `summary.json` content.
pub fn summary_json(results: &[EpisodeResult], cfg: &RunConfig) -> serde_json::Value {
    let n = results.len().max(1) as f64;
    let succ = results.iter().filter(|r| r.success).count() as f64;
    let steps: u64 = results.iter().map(|r| r.num_steps as u64).sum();
    serde_json::json!({
        "planner": cfg.planner.name(),
        "episodes": results.len(),
        "seed": cfg.seed,
        "success_rate": succ / n,
        "total_steps": steps,
        "mode": format!("{:?}", cfg.mode).to_lowercase(),
    })
}
