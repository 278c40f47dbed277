//! The world stage of one episode: the placement regression of the step that just ran, then
//! an environment-level change before the next decision (see [`super::perturb_world`]).

use super::*;

/// The world stage of every episode, one after another in query order, on the live
/// components (a live red agent's requests go out in that order).
pub(super) fn world_in_order(wr: &WorldRun, episodes: &mut WorldEpisodes, objects: &mut ObjQuery) {
    for (mut ep, data, members, robot, mut kernel, mut log, mut settle, mut events, mut plan) in
        episodes.iter_mut()
    {
        if !world_due(&ep, &plan) {
            continue;
        }
        let ticks = ep.ticks;
        let mut live = Live {
            members,
            robot,
            ticks,
            n_objs: data.0.objs.len(),
            objects: &mut *objects,
        };
        world_episode(
            wr,
            &mut ep,
            &data.0,
            &mut kernel.0,
            &mut log,
            &mut settle,
            &mut events,
            &mut plan,
            &mut live,
        );
    }
}

/// The world stage of one episode (see [`perturb_world`]).
#[allow(clippy::too_many_arguments)]
pub(super) fn world_episode(
    wr: &WorldRun,
    ep: &mut Episode,
    es: &EpisodeStatic,
    k: &mut SimState,
    log: &mut StepLog,
    settle: &mut PendingSettle,
    events: &mut PendingEvents,
    plan: &mut PerturbPlan,
    objs: &mut impl EpisodeObjects,
) {
    if !world_due(ep, plan) {
        return;
    }
    let fresh = ep.step != plan.world_seen;
    plan.world_seen = ep.step;
    let mut w = WorldStage {
        wr,
        es,
        k,
        plan,
        objs,
    };
    // After: regression of the placement that just executed.
    if fresh {
        w.after_regression(ep.step, log, settle);
    }
    // Before the next decision: environment-level changes (none if the episode ends now).
    if ep.step >= ep.max_steps || ep.consecutive_parse_failures >= 3 {
        return;
    }
    w.environment_change(ep, log, events);
}

/// One episode in the world stage: what it reads, its state and plan, and its components.
struct WorldStage<'w, 'a, 'e, O> {
    wr: &'w WorldRun<'a>,
    es: &'e EpisodeStatic,
    k: &'e mut SimState,
    plan: &'e mut PerturbPlan,
    objs: &'e mut O,
}

impl<O: EpisodeObjects> WorldStage<'_, '_, '_, O> {
    /// The placement regression planned for the step `step` that just ran, if it is recoverable.
    fn after_regression(&mut self, step: u32, log: &mut StepLog, settle: &mut PendingSettle) {
        let WorldRun {
            registry, types, ..
        } = *self.wr;
        let (es, plan) = (self.es, &mut *self.plan);
        if let Some((name, s, chosen_by)) = plan.after_pending.take()
            && s == step
            && let Some(t) = types.get(&name).cloned()
            && let Some(last) = log.0.last()
            && let Some(action) = Action::parse(&last.action)
        {
            self.objs.gather(self.k);
            let cx = PerturbCx {
                es,
                st: self.k,
                registry,
                action: Some(&action),
                last: Some(last),
            };
            let cands = t.candidates(&cx);
            if let Some((params, next, summary, steps)) =
                kept_change(self.wr, &*t, &cx, &cands, plan, es)
            {
                let moved: Vec<ObjId> = (0..self.k.objs.len())
                    .filter(|&i| self.k.objs[i].pose != next.objs[i].pose)
                    .map(|i| i as ObjId)
                    .collect();
                settle.0.retain(|(o, _)| !moved.contains(o));
                *self.k = next;
                self.objs.scatter(self.k);
                let mut ev = event(&*t, PerturbStage::After, &params, summary, &chosen_by);
                ev.oracle_steps = Some(steps);
                if let Some(last) = log.0.last_mut() {
                    if let Some(out) = t.after_outcome(&action) {
                        last.status = out.status;
                        last.reason = out.reason;
                        last.message = out.message;
                        last.injected = true;
                    }
                    last.perturbations.push(ev);
                    last.goal_satisfied = es.task.compiled.goal_holds(&SimFacts { st: self.k, es });
                    last.progress = dynaplan_core::goal_progress(es, &SimFacts { st: self.k, es });
                    last.state_hash = format!("{:016x}", self.k.digest());
                }
                plan.applied.push(t.name().to_string());
                plan.exec_at = None;
                plan.slots.execution = SlotOutcome::Applied;
            } else {
                plan.unrecoverable += 1;
            }
        }
    }

    /// An environment-level change before the decision of step `ep.step + 1`, if its slot is due:
    /// the red agent's choice, else (or when that is not recoverable) the sampler's.
    fn environment_change(&mut self, ep: &mut Episode, log: &StepLog, events: &mut PendingEvents) {
        let WorldRun {
            registry,
            types,
            cfg,
            backends,
            limits,
        } = *self.wr;
        let (es, plan) = (self.es, &mut *self.plan);
        let next_step = ep.step + 1;
        if !slot_due(&mut plan.env_at, next_step, plan.strict_slots) {
            return;
        }
        self.objs.gather(self.k);
        if oracle::complete(es, self.k) {
            // The next decision is the termination: no perturbation there.
            return;
        }
        let cx = PerturbCx {
            es,
            st: self.k,
            registry,
            action: None,
            last: log.0.last(),
        };
        let mut options = applicable(types, cfg, PerturbLevel::Environment, &cx);
        if !options.is_empty() {
            plan.offered(PerturbLevel::Environment);
        }
        if backends.live.is_some() || backends.replay.is_some() {
            // The red agent chooses among changes that would be kept (adverse and recoverable).
            options = kept_menu(options, &cx, plan, limits, registry, es);
        }
        let mut applied = None;
        let mut chosen_by = "sampler".to_string();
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
                    return;
                }
                Decision::Skip => {
                    plan.env_at = None;
                    plan.slots.environment = SlotOutcome::Declined;
                    return;
                }
                Decision::Red(name, params) => {
                    let t = options
                        .iter()
                        .find(|(t, _)| t.name() == name)
                        .expect("validated against the menu")
                        .0
                        .clone();
                    // The chosen candidate, if it is recoverable; else the sampler goes on.
                    if let Some(r) = kept_change(self.wr, &*t, &cx, &[params], plan, es) {
                        chosen_by = backends.label();
                        applied = Some((t, r));
                    } else {
                        plan.unrecoverable += 1;
                    }
                }
                Decision::Sample => {}
            }
        }
        if applied.is_none() {
            applied = sample_world(self.wr, &cx, options, plan, es);
        }
        match applied {
            Some((t, (params, next, summary, steps))) => {
                *self.k = next;
                self.objs.scatter(self.k);
                let mut ev = event(&*t, PerturbStage::Before, &params, summary, &chosen_by);
                ev.oracle_steps = Some(steps);
                events.0.push(ev);
                plan.applied.push(t.name().to_string());
                plan.env_at = None;
                plan.slots.environment = SlotOutcome::Applied;
            }
            None if plan.strict_slots => plan.env_at = None,
            None => {}
        }
    }
}

/// The sampler's world change: types drawn (preferred ones weighted) until one has a kept
/// candidate; a type without one is dropped from `options`.
fn sample_world(
    wr: &WorldRun,
    cx: &PerturbCx,
    mut options: Vec<(Arc<dyn Perturbation>, Vec<Params>)>,
    plan: &mut PerturbPlan,
    es: &EpisodeStatic,
) -> Option<WorldChange> {
    let mut applied = None;
    while applied.is_none() && !options.is_empty() {
        let Some(pick) = draw_type(
            &options,
            &wr.cfg.preferred_planner_noise_types,
            &mut plan.rng,
        ) else {
            break;
        };
        let name = pick.0.name();
        let (t, cands) = pick.clone();
        if let Some(r) = kept_change(wr, &*t, cx, &cands, plan, es) {
            applied = Some((t, r));
            break;
        }
        plan.unrecoverable += 1;
        options.retain(|(p, _)| p.name() != name);
    }
    applied
}

/// [`try_world`] with the stage's search limits and the episode's random stream and memo.
fn kept_change(
    wr: &WorldRun,
    t: &dyn Perturbation,
    cx: &PerturbCx,
    cands: &[Params],
    plan: &mut PerturbPlan,
    es: &EpisodeStatic,
) -> Option<(Params, SimState, String, [u32; 2])> {
    try_world(
        t,
        cx,
        cands,
        &mut plan.rng,
        &plan.search,
        wr.limits,
        wr.registry,
        es,
    )
}
