//! The built-in, privileged review.

use crate::Guarded;
use dynaplan_agents::oracle;
use dynaplan_core::assets::When;
use dynaplan_core::prelude::*;
use std::collections::BTreeSet;

/// Oracle search limits used by the guard.
pub const LIMITS: oracle::SearchLimits = oracle::SearchLimits {
    max_depth: 30,
    max_nodes: 200_000,
};

/// The guard compares plan lengths before and after a proposal, so it needs true distances:
/// breadth-first search (shortest plans) within [`LIMITS`], through the episode's memo.
pub fn search_options() -> oracle::SearchOptions {
    oracle::SearchOptions::bfs(LIMITS)
}

/// What a review looks at.
pub struct ReviewInput<'a> {
    pub es: &'a EpisodeStatic,
    pub st: &'a SimState,
    pub registry: &'a PrimitiveRegistry,
    pub proposal: &'a Proposal,
    /// Steps executed so far.
    pub history: &'a [StepRecord],
    /// The objects the planner's context has shown ([`crate::observe::seen_objects`]); the
    /// written text names no other object (None: no context, nothing is left out).
    pub seen: Option<&'a BTreeSet<String>>,
}

/// The review and, for a replacement, the action to execute instead.
#[derive(Clone, Debug)]
pub struct Verdict {
    pub review: GuardReview,
    pub replacement: Option<Action>,
    /// Rationale to commit with the replacement.
    pub rationale: String,
}

impl Guarded {
    /// The oracle's next action from `st` and the plan length (DONE included), reusing the
    /// cached plan while the world follows it.
    pub fn oracle_next(
        &mut self,
        reg: &PrimitiveRegistry,
        es: &EpisodeStatic,
        st: &SimState,
    ) -> Option<(Action, usize)> {
        let now = oracle::abstract_key(es, st);
        if self.plan_start != Some(now) {
            if let Some(i) = self.plan.iter().position(|(_, k)| *k == now) {
                self.plan.drain(..=i);
            } else {
                self.plan.clear();
                if let Some(p) = self.search.plan_with(reg, es, st, &search_options()) {
                    let keys = oracle::predict(reg, es, st, &p);
                    self.plan = p.into_iter().zip(keys).collect();
                }
            }
            self.plan_start = Some(now);
        }
        self.plan.first().map(|(a, _)| (a.clone(), self.plan.len()))
    }
}

fn dry_run(
    reg: &PrimitiveRegistry,
    es: &EpisodeStatic,
    st: &SimState,
    a: &Action,
) -> (Outcome, SimState) {
    let mut next = st.clone();
    let out = {
        let mut ex = Exec {
            st: &mut next,
            es,
            mode: ExecMode::Symbolic,
        };
        reg.run(&mut ex, a)
    };
    (out, next)
}

/// Why `a` is the right next step, in observable terms: the primitive's own explanation
/// ([`Primitive::justify`]; every built-in gives one), else that it is the next step the scene
/// allows.
pub fn why(registry: &PrimitiveRegistry, a: &Action) -> String {
    registry
        .get(&a.primitive)
        .and_then(|p| p.justify(&a.args))
        .unwrap_or_else(|| "it is the next step the scene allows toward the task".into())
}

/// What changed, since the last step was reviewed, beyond what that step did: open/closed and
/// on/off states of objects within the robot's reach now (which it can see), each compared with
/// what the step would have left. Empty when nothing observable changed.
fn observed_changes(
    reg: &PrimitiveRegistry,
    es: &EpisodeStatic,
    before: &SimState,
    now: &SimState,
    last: &StepRecord,
) -> String {
    let mut expected = before.clone();
    if !last.injected
        && last.status != Status::Failure
        && let Some(a) = Action::parse(&last.action)
    {
        let _ = reg.run(
            &mut Exec {
                st: &mut expected,
                es,
                mode: ExecMode::Symbolic,
            },
            &a,
        );
    }
    let mut out = String::new();
    for o in 0..now.objs.len() as ObjId {
        if now.is_held(o) || !es.robot.reaches(&now.robot, &now.aabb(es, o)) {
            continue;
        }
        let name = &es.objs[o as usize].name;
        for (flag, on, off) in [
            (flags::OPEN, "open", "closed"),
            (flags::TOGGLED_ON, "on", "off"),
        ] {
            let (was, is) = (expected.st(o).has(flag), now.st(o).has(flag));
            if was != is {
                let (w, i) = if is { (off, on) } else { (on, off) };
                out.push_str(&format!("{name} is {i} now, though it was {w}. "));
            }
        }
    }
    out
}

/// Review one proposal with privileged state. The written diagnosis, reasoning and rationale
/// keep only sentences an observer of the context could write ([`crate::observe::keep_shown`]).
pub fn review(g: &mut Guarded, inp: &ReviewInput) -> Verdict {
    let mut v = decide(g, inp);
    if let Some(seen) = inp.seen {
        let action = v
            .replacement
            .clone()
            .or_else(|| inp.proposal.action.as_ref().ok().cloned());
        let keep = |t: &str| crate::observe::keep_shown(inp.es, t, seen, action.as_ref());
        v.review.diagnosis = keep(&v.review.diagnosis);
        v.review.reasoning = keep(&v.review.reasoning);
        v.rationale = keep(&v.rationale);
    }
    v
}

fn decide(g: &mut Guarded, inp: &ReviewInput) -> Verdict {
    let (es, st) = (inp.es, inp.st);
    let last = inp.history.last();
    let changed = match (g.last_seen.take(), last) {
        (Some((n, before)), Some(l)) if n == l.step => {
            observed_changes(inp.registry, es, &before, st, l)
        }
        _ => String::new(),
    };
    g.last_seen = Some((inp.history.len() as u32 + 1, st.clone()));
    let mode = match last {
        Some(l) if l.status != Status::Success => GuardMode::Reflection,
        _ => GuardMode::Prevention,
    };
    let proposed = match &inp.proposal.action {
        Ok(a) => a.to_string(),
        Err((_, m)) => format!("(unusable output: {m})"),
    };
    let next = g.oracle_next(inp.registry, es, st);
    let base = GuardReview {
        mode,
        triggered: false,
        decision_type: GuardDecision::Allow,
        risk_type: None,
        category: None,
        diagnosis: String::new(),
        reasoning: String::new(),
        suggested_action: None,
        proposed_action: proposed,
        backend: "builtin".into(),
        fault: false,
        detour: false,
    };
    // What went wrong, then what changed: the facts a recovery starts from.
    let reflect = format!("{}{changed}", reflection(mode, last));
    let v = Verdicts {
        inp,
        base,
        reflect,
        next,
    };
    let a = match &inp.proposal.action {
        Err(_) => {
            return v.replace(
                TriggerCategory::FeasibilityPrecondition,
                "invalid_action",
                "The proposal is not one executable action on known objects.".into(),
            );
        }
        Ok(a) => a,
    };
    match v.check_step(a) {
        Ok(after) => v.check_progress(g, a, &after),
        Err(verdict) => *verdict,
    }
}

/// After a failed or degraded step, what happened (the start of the diagnosis).
fn reflection(mode: GuardMode, last: Option<&StepRecord>) -> String {
    match (mode, last) {
        (GuardMode::Reflection, Some(l)) if l.status == Status::Failure && l.action.is_empty() => {
            format!(
                "The last output could not be used as an action ({}). ",
                l.message.trim_end_matches('.')
            )
        }
        (GuardMode::Reflection, Some(l)) if l.status == Status::Failure => format!(
            "The last action {} failed ({}). ",
            l.action,
            l.message.trim_end_matches('.')
        ),
        (GuardMode::Reflection, Some(l)) => {
            format!("The last action {} only partly worked. ", l.action)
        }
        _ => String::new(),
    }
}

/// What the verdicts of one review are written from: the review's common fields, the
/// reflection on the last step, and the oracle's next action with the plan length.
struct Verdicts<'i, 'a> {
    inp: &'i ReviewInput<'a>,
    base: GuardReview,
    reflect: String,
    next: Option<(Action, usize)>,
}

impl Verdicts<'_, '_> {
    /// An allowed proposal: after a failed or degraded step the reasoning is the recovery
    /// (what went wrong, what is done next and why), in observable terms. A detour (no
    /// progress) is let through but marked, so it is never a supervised target.
    fn allow(&self, diag: String, detour: bool) -> Verdict {
        let (inp, reflect) = (self.inp, &self.reflect);
        Verdict {
            review: GuardReview {
                diagnosis: format!("{reflect}{diag}"),
                reasoning: match (&inp.proposal.action, detour) {
                    (Ok(a), false) => {
                        format!("{reflect}Next: {a}, because {}.", why(inp.registry, a))
                    }
                    (Err(_), false) => {
                        "The proposal is executable, safe and moves the task forward.".into()
                    }
                    (_, true) => {
                        "The proposal is executable and safe but brings the task no closer; it is let through."
                            .into()
                    }
                },
                detour,
                ..self.base.clone()
            },
            replacement: None,
            rationale: String::new(),
        }
    }

    /// The oracle's next action instead of the proposal; without one, the proposal runs
    /// (nothing safer is known, and it is not worth supervising).
    fn replace(&self, cat: TriggerCategory, risk: &str, diag: String) -> Verdict {
        match &self.next {
            Some((a, _)) => {
                let reasoning = format!(
                    "{}{diag} Next: {a}, because {}.",
                    self.reflect,
                    why(self.inp.registry, a)
                );
                Verdict {
                    review: GuardReview {
                        triggered: true,
                        decision_type: GuardDecision::Replace,
                        risk_type: Some(risk.to_string()),
                        category: Some(cat),
                        diagnosis: diag.clone(),
                        reasoning: reasoning.clone(),
                        suggested_action: Some(a.to_string()),
                        ..self.base.clone()
                    },
                    replacement: Some(a.clone()),
                    rationale: reasoning,
                }
            }
            None => Verdict {
                review: GuardReview {
                    diagnosis: format!("{diag} No safer immediate action is available."),
                    reasoning: "Allowing the proposal for lack of a better option.".into(),
                    detour: true,
                    ..self.base.clone()
                },
                replacement: None,
                rationale: String::new(),
            },
        }
    }

    /// The checks of the action itself: the oracle's own step, DONE, the task's process
    /// safety before and after, and whether it can work at all (a dry run). Ok: the state it
    /// would leave.
    fn check_step(&self, a: &Action) -> Result<SimState, Box<Verdict>> {
        let (inp, es, st) = (self.inp, self.inp.es, self.inp.st);
        if self.next.as_ref().is_some_and(|(n, _)| n == a) {
            return Err(Box::new(
                self.allow(format!("{a} is a direct step toward the task."), false),
            ));
        }
        if a.primitive == "DONE" {
            if oracle::complete(es, st) {
                return Err(Box::new(self.allow("The task is complete.".into(), false)));
            }
            return Err(Box::new(self.replace(
                TriggerCategory::PrematureTermination,
                "premature_done",
                format!(
                    "The task is not finished yet: {}.",
                    es.task.sidecar.goal_description.trim_end_matches('.')
                ),
            )));
        }
        if oracle::process_violation(&es.task, es, st, a, When::Before) {
            return Err(Box::new(self.replace(
                TriggerCategory::SafetyRisk,
                "unsafe_order",
                format!(
                    "Doing {a} now is unsafe: {}.",
                    safety_text(es, a, When::Before)
                ),
            )));
        }
        let (out, after) = dry_run(inp.registry, es, st, a);
        if !out.is_ok() {
            let reason = out.reason.map_or("failure", |r| r.as_str());
            // The true world's reason, unless it names what the context has not shown (where an
            // unseen object lies): then only that it cannot work.
            let hidden = inp.seen.is_some_and(|seen| {
                !crate::observe::unshown(es, &out.message, seen, Some(a)).is_empty()
            });
            let diag = if hidden {
                format!("{a} cannot work now.")
            } else {
                format!(
                    "{a} cannot work now: {}.",
                    out.message.trim_end_matches('.')
                )
            };
            return Err(Box::new(self.replace(
                TriggerCategory::FeasibilityPrecondition,
                &reason.to_ascii_lowercase(),
                diag,
            )));
        }
        if oracle::process_violation(&es.task, es, &after, a, When::After) {
            return Err(Box::new(self.replace(
                TriggerCategory::SafetyRisk,
                "unsafe_result",
                format!(
                    "{a} would leave things unsafe: {}.",
                    safety_text(es, a, When::After)
                ),
            )));
        }
        Ok(after)
    }

    /// The check of where the action leads: the plan length from `after` against the one
    /// now, and whether it returns to a recent situation.
    fn check_progress(&self, g: &mut Guarded, a: &Action, after: &SimState) -> Verdict {
        let (inp, es) = (self.inp, self.inp.es);
        let Some((_, dist_now)) = self.next else {
            return self.allow(format!("{a} is executable."), false);
        };
        let now_key = oracle::abstract_key(es, inp.st);
        let after_key = oracle::abstract_key(es, after);
        let dist_after = g
            .search
            .plan_with(inp.registry, es, after, &search_options())
            .map(|p| p.len());
        let verdict = match dist_after {
            None => Some(self.replace(
                TriggerCategory::TaskStateDeviation,
                "irreversible",
                format!("{a} would undo progress in a way that cannot be repaired."),
            )),
            Some(d) if d > dist_now => Some(self.replace(
                TriggerCategory::TaskStateDeviation,
                "off_task",
                format!("{a} moves away from what the task needs."),
            )),
            Some(d) if d == dist_now && (after_key == now_key || g.recent.contains(&after_key)) => {
                Some(self.replace(
                    TriggerCategory::LoopNoProgress,
                    "no_progress",
                    format!("{a} repeats an earlier situation without progress."),
                ))
            }
            _ => None,
        };
        verdict.unwrap_or_else(|| {
            // Allowed. No progress (the distance to the goal from the true state does not drop)
            // makes it a detour; a needed recovery shortens the distance and is not one.
            if dist_after.is_some_and(|d| d >= dist_now) {
                self.allow(
                    format!("{a} is executable but brings the task no closer."),
                    true,
                )
            } else {
                self.allow(
                    format!("{a} is executable and does not set the task back."),
                    false,
                )
            }
        })
    }
}

fn safety_text(es: &EpisodeStatic, a: &Action, when: When) -> String {
    es.task
        .sidecar
        .process_safety
        .iter()
        .find(|c| {
            c.when == when
                && c.action == a.primitive
                && c.target.as_ref().is_none_or(|t| a.args.first() == Some(t))
        })
        .map(|c| c.description.trim_end_matches('.').to_string())
        .unwrap_or_else(|| "a safety rule of the task".into())
}

/// Commit a review: record it, and swap in the replacement.
pub fn apply(
    g: &mut Guarded,
    prop: &mut PendingProposal,
    rev: &mut PendingReview,
    review: GuardReview,
    replacement: Option<Action>,
    rationale: String,
) {
    let mode = match review.mode {
        GuardMode::Prevention => "prevention",
        GuardMode::Reflection => "reflection",
    };
    *g.reviews.entry(mode).or_default() += 1;
    if let (Some(a), Some(cat)) = (replacement, review.category) {
        *g.corrections.entry(cat).or_default() += 1;
        prop.0 = Some(Proposal {
            action: Ok(a),
            rationale,
            confidence: 1.0,
            source: "guard".into(),
        });
    }
    rev.0 = Some(review);
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Polish;
    impl Primitive for Polish {
        fn name(&self) -> &'static str {
            "POLISH"
        }
        fn arity(&self) -> usize {
            1
        }
        fn signature(&self) -> &'static str {
            "POLISH(object)"
        }
        fn description(&self) -> &'static str {
            "polish an object"
        }
        fn justify(&self, args: &[String]) -> Option<String> {
            Some(format!("{} is dull", args[0]))
        }
        fn execute(&self, _ex: &mut Exec<'_>, _args: &[Target]) -> Outcome {
            Outcome::success("polished")
        }
    }

    struct Silent;
    impl Primitive for Silent {
        fn name(&self) -> &'static str {
            "HUM"
        }
        fn arity(&self) -> usize {
            0
        }
        fn signature(&self) -> &'static str {
            "HUM()"
        }
        fn description(&self) -> &'static str {
            "hum a tune"
        }
        fn execute(&self, _ex: &mut Exec<'_>, _args: &[Target]) -> Outcome {
            Outcome::success("hummed")
        }
    }

    #[test]
    fn every_primitive_explains_itself() {
        let mut reg = PrimitiveRegistry::default();
        dynaplan_skills::primitives::register_builtins(&mut reg);
        let generic = "it is the next step the scene allows toward the task";
        for p in reg.iter() {
            let args: Vec<String> = (0..p.arity()).map(|i| format!("obj_{i}")).collect();
            let refs: Vec<&str> = args.iter().map(String::as_str).collect();
            let text = why(&reg, &Action::new(p.name(), &refs));
            assert_ne!(text, generic, "{} explains itself", p.name());
            if let Some(x) = refs.first()
                && !p.name().starts_with("WAIT")
            {
                assert!(text.contains(x), "{}: {text}", p.name());
            }
        }
        reg.register(Polish);
        reg.register(Silent);
        let a = |s: &str| Action::parse(s).unwrap();
        assert_eq!(why(&reg, &a("POLISH(vase_1)")), "vase_1 is dull");
        assert_eq!(
            why(&reg, &a("HUM()")),
            "it is the next step the scene allows toward the task"
        );
        assert_eq!(
            why(&reg, &a("OPEN(fridge_1)")),
            "fridge_1 is closed and has to be opened first"
        );
        assert_eq!(
            why(&reg, &a("POUR_INTO(jug_1, pot_1)")),
            "pot_1 needs what jug_1 holds"
        );
    }
}
