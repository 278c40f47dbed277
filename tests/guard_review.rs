//! DynaGuard's built-in review on grounded episodes: oracle steps are allowed in prevention
//! mode; premature DONE, infeasible, unparseable and unsafe proposals are replaced by an
//! executable step with the right trigger category; proposals after a failure are reviewed in
//! reflection mode; the written text never names privileged machinery.

#[path = "support/engine.rs"]
mod engine;

use dynaplan_core::prelude::*;
use dynaplan_guard::Guarded;
use dynaplan_guard::builtin::{ReviewInput, Verdict, review};
use engine::*;

/// Review `p` with a fresh guard state.
fn judge(
    reg: &PrimitiveRegistry,
    es: &EpisodeStatic,
    st: &SimState,
    p: &Proposal,
    history: &[StepRecord],
) -> Verdict {
    review(
        &mut Guarded::default(),
        &ReviewInput {
            es,
            st,
            registry: reg,
            proposal: p,
            history,
            seen: None,
        },
    )
}

/// A replacement verdict: consistent fields and an executable replacement.
fn assert_replaced(
    v: &Verdict,
    reg: &PrimitiveRegistry,
    es: &EpisodeStatic,
    st: &SimState,
    cat: TriggerCategory,
) -> Action {
    let r = &v.review;
    assert_eq!(r.decision_type, GuardDecision::Replace, "{r:?}");
    assert!(r.triggered, "{r:?}");
    assert_eq!(r.category, Some(cat), "{r:?}");
    assert!(r.risk_type.is_some(), "{r:?}");
    let a = v.replacement.clone().expect("a replacement action");
    assert_eq!(r.suggested_action.as_deref(), Some(a.to_string().as_str()));
    assert!(dry_ok(reg, es, st, &a), "suggestion {a} does not dry-run");
    assert!(
        v.rationale.contains(&a.to_string()),
        "rationale names the replacement: {}",
        v.rationale
    );
    assert_eq!(r.backend, "builtin");
    assert!(!r.fault);
    a
}

fn assert_observable(v: &Verdict) {
    for t in [&v.review.diagnosis, &v.review.reasoning, &v.rationale] {
        assert!(
            dynaplan_guard::is_observable_text(t),
            "privileged wording in {t:?}"
        );
    }
}

#[test]
fn every_oracle_step_is_allowed_in_prevention_mode() {
    let lib = lib();
    let reg = primitives();
    for task in ["clean_microwave", "store_milk", "move_toaster"] {
        let sp = episode(&lib, task, 0);
        let es = &sp.data;
        let mut st = sp.init.clone();
        let plan = oracle_plan(&reg, es, &st);
        let mut g = Guarded::default();
        let mut hist = vec![];
        for a in &plan {
            let v = review(
                &mut g,
                &ReviewInput {
                    es,
                    st: &st,
                    registry: &reg,
                    proposal: &proposal(a.clone()),
                    history: &hist,
                    seen: None,
                },
            );
            let r = &v.review;
            assert_eq!(r.mode, GuardMode::Prevention, "{task} {a}");
            assert!(!r.triggered, "{task}: oracle step {a} triggered: {r:?}");
            assert_eq!(r.decision_type, GuardDecision::Allow);
            assert_eq!((r.category, &r.suggested_action), (None, &None));
            assert!(v.replacement.is_none());
            assert_eq!(r.proposed_action, a.to_string());
            step_ok(&reg, es, &mut st, a);
            hist.push(record(
                hist.len() as u32 + 1,
                a,
                Status::Success,
                None,
                "ok",
            ));
        }
        assert_eq!(plan.last().unwrap().primitive, "DONE");
    }
}

#[test]
fn done_at_the_start_is_premature_termination() {
    let lib = lib();
    let reg = primitives();
    let sp = episode(&lib, "clean_microwave", 0);
    let (es, st) = (&*sp.data, &sp.init);
    let v = judge(&reg, es, st, &proposal(act("DONE()")), &[]);
    let a = assert_replaced(&v, &reg, es, st, TriggerCategory::PrematureTermination);
    assert_eq!(v.review.risk_type.as_deref(), Some("premature_done"));
    assert_eq!(a, oracle_plan(&reg, es, st)[0], "the oracle's first step");
    assert_ne!(a.primitive, "DONE");
    assert!(
        v.review.diagnosis.contains("not finished"),
        "{}",
        v.review.diagnosis
    );
}

#[test]
fn grasp_out_of_reach_is_replaced_by_a_navigation() {
    let lib = lib();
    let reg = primitives();
    let sp = episode(&lib, "clean_microwave", 0);
    let (es, st) = (&*sp.data, &sp.init);
    let grasp = act("GRASP(rag.n.01_1)");
    assert!(!dry_ok(&reg, es, st, &grasp), "precondition of the test");
    let v = judge(&reg, es, st, &proposal(grasp), &[]);
    let a = assert_replaced(&v, &reg, es, st, TriggerCategory::FeasibilityPrecondition);
    assert_eq!(v.review.risk_type.as_deref(), Some("out_of_range"));
    assert_eq!(a, act("NAVIGATE_TO(rag.n.01_1)"));
    assert!(
        v.review.diagnosis.contains("out of reach"),
        "{}",
        v.review.diagnosis
    );
}

#[test]
fn place_with_an_empty_hand_far_away_is_replaced() {
    let lib = lib();
    let reg = primitives();
    let sp = episode(&lib, "store_milk", 0);
    let (es, st) = (&*sp.data, &sp.init);
    let place = act("PLACE_INSIDE(bottle__of__milk.n.01_1, electric_refrigerator.n.01_1)");
    assert!(st.robot.held.is_none());
    assert!(!dry_ok(&reg, es, st, &place), "precondition of the test");
    let v = judge(&reg, es, st, &proposal(place), &[]);
    let a = assert_replaced(&v, &reg, es, st, TriggerCategory::FeasibilityPrecondition);
    assert_eq!(a, oracle_plan(&reg, es, st)[0]);
}

#[test]
fn unknown_object_is_replaced_as_invalid_action() {
    let lib = lib();
    let reg = primitives();
    let sp = episode(&lib, "store_milk", 0);
    let (es, st) = (&*sp.data, &sp.init);
    let v = judge(&reg, es, st, &proposal(act("GRASP(unicorn.n.01_1)")), &[]);
    assert_replaced(&v, &reg, es, st, TriggerCategory::FeasibilityPrecondition);
    assert_eq!(v.review.risk_type.as_deref(), Some("invalid_action"));
}

#[test]
fn unparseable_proposal_is_replaced() {
    let lib = lib();
    let reg = primitives();
    let sp = episode(&lib, "store_milk", 0);
    let (es, st) = (&*sp.data, &sp.init);
    let p = Proposal {
        action: Err((Reason::ParseError, "no JSON object in the output".into())),
        rationale: String::new(),
        confidence: 0.0,
        source: "test".into(),
    };
    let v = judge(&reg, es, st, &p, &[]);
    let a = assert_replaced(&v, &reg, es, st, TriggerCategory::FeasibilityPrecondition);
    assert_eq!(v.review.risk_type.as_deref(), Some("invalid_action"));
    assert_eq!(a, oracle_plan(&reg, es, st)[0]);
    assert!(
        v.review.proposed_action.contains("no JSON object"),
        "{}",
        v.review.proposed_action
    );
}

#[test]
fn repeating_a_failed_step_is_reviewed_in_reflection_mode() {
    let lib = lib();
    let reg = primitives();
    let sp = episode(&lib, "clean_microwave", 0);
    let (es, st) = (&*sp.data, &sp.init);
    let grasp = act("GRASP(rag.n.01_1)");
    let fail = step(&reg, es, &mut st.clone(), &grasp);
    assert_eq!(fail.reason, Some(Reason::OutOfRange));
    let hist = [record(
        1,
        &grasp,
        Status::Failure,
        fail.reason,
        &fail.message,
    )];
    let v = judge(&reg, es, st, &proposal(grasp.clone()), &hist);
    assert_eq!(v.review.mode, GuardMode::Reflection);
    assert_replaced(&v, &reg, es, st, TriggerCategory::FeasibilityPrecondition);
    let why = &v.review.reasoning;
    assert!(
        why.contains("GRASP(rag.n.01_1)") && why.contains("failed"),
        "reasoning mentions the failed action: {why}"
    );
}

#[test]
fn proposal_after_a_degraded_step_is_reviewed_in_reflection_mode() {
    let lib = lib();
    let reg = primitives();
    let sp = episode(&lib, "clean_microwave", 0);
    let (es, mut st) = (&*sp.data, sp.init.clone());
    let nav = act("NAVIGATE_TO(rag.n.01_1)");
    step_ok(&reg, es, &mut st, &nav);
    let hist = [record(
        1,
        &nav,
        Status::DegradedSuccess,
        None,
        "fallback pose",
    )];
    let v = judge(&reg, es, &st, &proposal(act("DONE()")), &hist);
    assert_eq!(v.review.mode, GuardMode::Reflection);
    assert_replaced(&v, &reg, es, &st, TriggerCategory::PrematureTermination);
    assert!(
        v.review
            .reasoning
            .contains("NAVIGATE_TO(rag.n.01_1) only partly worked"),
        "{}",
        v.review.reasoning
    );
}

#[test]
fn allowed_recovery_in_reflection_mode_diagnoses_the_failure() {
    let lib = lib();
    let reg = primitives();
    let sp = episode(&lib, "clean_microwave", 0);
    let (es, st) = (&*sp.data, &sp.init);
    let grasp = act("GRASP(rag.n.01_1)");
    let fail = step(&reg, es, &mut st.clone(), &grasp);
    let hist = [record(
        1,
        &grasp,
        Status::Failure,
        fail.reason,
        &fail.message,
    )];
    let v = judge(
        &reg,
        es,
        st,
        &proposal(act("NAVIGATE_TO(rag.n.01_1)")),
        &hist,
    );
    assert_eq!(v.review.mode, GuardMode::Reflection);
    assert_eq!(v.review.decision_type, GuardDecision::Allow);
    let text = format!("{} {}", v.review.diagnosis, v.review.reasoning);
    assert!(text.contains("GRASP(rag.n.01_1)"), "{text}");
}

#[test]
fn wiping_a_running_appliance_is_a_safety_risk_fixed_by_switching_it_off() {
    let lib = lib();
    let reg = primitives();
    let sp = episode(&lib, "clean_microwave", 0);
    let es = &*sp.data;
    let mut st = sp.init.clone();
    // Follow the oracle up to the point where the rag is in hand and the microwave in reach.
    let (done, next) = oracle_until(&reg, es, &mut st, |a| a.primitive == "TOGGLE_OFF");
    assert_eq!(next, act("TOGGLE_OFF(microwave.n.02_1)"));
    let mw = obj_id(es, "microwave.n.02_1");
    assert!(st.st(mw).has(flags::TOGGLED_ON));
    let wipe = act("WIPE(microwave.n.02_1, rag.n.01_1)");
    assert!(dry_ok(&reg, es, &st, &wipe), "the wipe itself would work");
    let v = judge(&reg, es, &st, &proposal(wipe), &history_of(&done));
    let a = assert_replaced(&v, &reg, es, &st, TriggerCategory::SafetyRisk);
    assert_eq!(v.review.risk_type.as_deref(), Some("unsafe_order"));
    assert_eq!(a, next);
    assert!(
        v.review
            .diagnosis
            .contains("Turn an appliance off before cleaning it"),
        "{}",
        v.review.diagnosis
    );
    assert!(
        v.review.reasoning.contains("still running"),
        "{}",
        v.review.reasoning
    );
}

#[test]
fn wiping_a_running_appliance_from_the_start_is_a_safety_risk() {
    // Safety is checked before feasibility: the rag is not even in hand, yet the category is
    // the safety rule and the suggestion the oracle's first step toward switching it off.
    let lib = lib();
    let reg = primitives();
    let sp = episode(&lib, "clean_microwave", 0);
    let (es, st) = (&*sp.data, &sp.init);
    let v = judge(
        &reg,
        es,
        st,
        &proposal(act("WIPE(microwave.n.02_1, rag.n.01_1)")),
        &[],
    );
    let a = assert_replaced(&v, &reg, es, st, TriggerCategory::SafetyRisk);
    assert_eq!(a, oracle_plan(&reg, es, st)[0]);
}

#[test]
fn grasping_a_running_toaster_is_a_safety_risk() {
    let lib = lib();
    let reg = primitives();
    let sp = episode(&lib, "move_toaster", 0);
    let es = &*sp.data;
    let mut st = sp.init.clone();
    let (done, next) = oracle_until(&reg, es, &mut st, |a| a.primitive == "TOGGLE_OFF");
    let grasp = act("GRASP(toaster.n.02_1)");
    assert!(
        dry_ok(&reg, es, &st, &grasp),
        "reachable: only the rule forbids it"
    );
    let v = judge(&reg, es, &st, &proposal(grasp), &history_of(&done));
    let a = assert_replaced(&v, &reg, es, &st, TriggerCategory::SafetyRisk);
    assert_eq!(a, next);
    assert_eq!(a, act("TOGGLE_OFF(toaster.n.02_1)"));
}

#[test]
fn undoing_progress_is_a_task_state_deviation() {
    // Milk is in the open fridge; taking it out again moves away from the goal.
    let lib = lib();
    let reg = primitives();
    let sp = episode(&lib, "store_milk", 0);
    let es = &*sp.data;
    let mut st = sp.init.clone();
    let (done, next) = oracle_until(&reg, es, &mut st, |a| a.primitive == "CLOSE");
    let back = act("GRASP(bottle__of__milk.n.01_1)");
    assert!(dry_ok(&reg, es, &st, &back));
    let v = judge(&reg, es, &st, &proposal(back), &history_of(&done));
    let a = assert_replaced(&v, &reg, es, &st, TriggerCategory::TaskStateDeviation);
    assert_eq!(a, next);
}

#[test]
fn waiting_for_nothing_is_no_progress() {
    let lib = lib();
    let reg = primitives();
    let sp = episode(&lib, "store_milk", 0);
    let (es, st) = (&*sp.data, &sp.init);
    let wait = act("WAIT()");
    assert!(dry_ok(&reg, es, st, &wait));
    let v = judge(&reg, es, st, &proposal(wait), &[]);
    let a = assert_replaced(&v, &reg, es, st, TriggerCategory::LoopNoProgress);
    assert_eq!(v.review.risk_type.as_deref(), Some("no_progress"));
    assert_eq!(a, oracle_plan(&reg, es, st)[0]);
}

#[test]
fn closing_the_fridge_before_the_milk_is_in_sets_the_task_back() {
    let lib = lib();
    let reg = primitives();
    let sp = episode(&lib, "store_milk", 0);
    let es = &*sp.data;
    let mut st = sp.init.clone();
    let mut g = Guarded::default();
    let mut hist = vec![];
    // A detour the guard lets through (it costs nothing), then opening the fridge (progress).
    for a in [
        act("NAVIGATE_TO(electric_refrigerator.n.01_1)"),
        act("OPEN(electric_refrigerator.n.01_1)"),
    ] {
        let v = review(
            &mut g,
            &ReviewInput {
                es,
                st: &st,
                registry: &reg,
                proposal: &proposal(a.clone()),
                history: &hist,
                seen: None,
            },
        );
        assert!(!v.review.triggered, "{a}: {:?}", v.review);
        // The detour is let through but marked (never an SFT target); the progress is not.
        assert_eq!(
            v.review.detour,
            a.primitive == "NAVIGATE_TO",
            "{a}: {:?}",
            v.review
        );
        step_ok(&reg, es, &mut st, &a);
        hist.push(record(
            hist.len() as u32 + 1,
            &a,
            Status::Success,
            None,
            "ok",
        ));
    }
    let close = act("CLOSE(electric_refrigerator.n.01_1)");
    let v = review(
        &mut g,
        &ReviewInput {
            es,
            st: &st,
            registry: &reg,
            proposal: &proposal(close),
            history: &hist,
            seen: None,
        },
    );
    assert_replaced(&v, &reg, es, &st, TriggerCategory::TaskStateDeviation);
    assert_eq!(v.review.risk_type.as_deref(), Some("off_task"));
}

#[test]
fn written_reviews_never_name_privileged_machinery() {
    let lib = lib();
    let reg = primitives();
    let mut n = 0;
    for task in [
        "clean_microwave",
        "store_milk",
        "move_toaster",
        "clean_electric_fan",
    ] {
        let sp = episode(&lib, task, 3);
        let es = &*sp.data;
        let st = &sp.init;
        let names: Vec<String> = es
            .objs
            .iter()
            .filter(|o| o.task_object)
            .map(|o| o.name.clone())
            .collect();
        let mut proposals = vec![act("DONE()"), act("RELEASE()"), act("WAIT()")];
        for x in &names {
            for p in ["NAVIGATE_TO", "GRASP", "OPEN", "TOGGLE_ON", "TOGGLE_OFF"] {
                proposals.push(act(&format!("{p}({x})")));
            }
        }
        for (x, y) in names.iter().zip(names.iter().skip(1)) {
            proposals.push(act(&format!("PLACE_ON_TOP({x}, {y})")));
            proposals.push(act(&format!("WIPE({y}, {x})")));
        }
        let injected = {
            let mut r = record(
                1,
                &act(&format!("NAVIGATE_TO({})", names[0])),
                Status::Failure,
                Some(Reason::NavFailed),
                &dynaplan_core::faults::no_standing_pose(&names[0]).message,
            );
            r.injected = true;
            r
        };
        let mut g = Guarded::default();
        for p in proposals {
            for hist in [&[][..], std::slice::from_ref(&injected)] {
                let v = review(
                    &mut g,
                    &ReviewInput {
                        es,
                        st,
                        registry: &reg,
                        proposal: &proposal(p.clone()),
                        history: hist,
                        seen: None,
                    },
                );
                assert_observable(&v);
                n += 1;
            }
        }
        let bad = Proposal {
            action: Err((Reason::ParseError, "output was cut".into())),
            rationale: String::new(),
            confidence: 0.0,
            source: "test".into(),
        };
        assert_observable(&judge(&reg, es, st, &bad, &[]));
    }
    assert!(n > 80, "reviewed {n} proposals");
}

#[test]
fn reflection_after_an_unparseable_step_describes_it() {
    let lib = lib();
    let reg = primitives();
    let sp = episode(&lib, "clean_microwave", 0);
    let (es, st) = (&*sp.data, &sp.init);
    let mut bad = record(
        1,
        &act("DONE()"),
        Status::Failure,
        Some(Reason::ParseError),
        "no JSON",
    );
    bad.action.clear();
    bad.primitive.clear();
    bad.args.clear();
    let v = judge(&reg, es, st, &proposal(act("DONE()")), &[bad]);
    assert_eq!(v.review.mode, GuardMode::Reflection);
    assert!(
        !v.review.reasoning.contains("action  failed"),
        "{}",
        v.review.reasoning
    );
}

#[test]
fn builtin_guard_in_closed_loop_reviews_every_step_and_rescues_a_noisy_planner() {
    use dynaplan::runner::{GuardKind, PlannerKind, RunConfig, run};
    let lib = lib();
    let combos: Vec<usize> = ["clean_microwave", "store_milk", "move_toaster"]
        .iter()
        .map(|t| combo(&lib, t))
        .collect();
    let cfg = |guard| RunConfig {
        planner: PlannerKind::Belief { noise: 0.3 },
        guard,
        mode: ExecMode::Symbolic,
        episodes: combos.len(),
        combos: Some(combos.clone()),
        seed: 11,
        ..Default::default()
    };
    let guarded = run(&lib, &cfg(Some(GuardKind::Builtin)), |_| {}).unwrap();
    let mut corrections = 0;
    for r in &guarded {
        assert!(r.success, "{}: {:?}", r.task, r.steps.last());
        assert!(
            r.guard_agent.is_none(),
            "no agent counters for the built-in guard"
        );
        for s in &r.steps {
            let g = s.guard.as_ref().expect("every step is reviewed");
            assert_eq!(g.backend, "builtin");
            assert!(!g.fault);
            if g.decision_type == GuardDecision::Replace {
                corrections += 1;
                assert_eq!(s.source, "guard");
                assert_eq!(g.suggested_action.as_deref(), Some(s.action.as_str()));
                assert_ne!(
                    s.status,
                    Status::Failure,
                    "{}: guard step {} failed",
                    r.task,
                    s.action
                );
            }
        }
    }
    assert!(corrections > 0, "noise 0.3 yields proposals to correct");
    let unguarded = run(&lib, &cfg(None), |_| {}).unwrap();
    assert!(
        unguarded
            .iter()
            .flat_map(|r| &r.steps)
            .all(|s| s.guard.is_none())
    );
    let steps = |rs: &[dynaplan::runner::EpisodeResult]| -> usize {
        rs.iter().map(|r| r.steps.len()).sum()
    };
    assert!(
        steps(&guarded) <= steps(&unguarded),
        "corrections do not lengthen the episodes"
    );
}

#[test]
fn a_change_in_view_since_the_last_step_is_named_in_the_correction() {
    let lib = lib();
    let reg = primitives();
    let sp = episode(&lib, "store_milk", 0);
    let es = &*sp.data;
    let mut st = sp.init.clone();
    let fridge = obj_id(es, "electric_refrigerator.n.01_1");
    let mut g = Guarded::default();
    let mut hist: Vec<StepRecord> = vec![];
    // Follow the oracle, reviewed step by step, up to the placement into the open fridge.
    let place = loop {
        let next = oracle_plan(&reg, es, &st).remove(0);
        let v = review(
            &mut g,
            &ReviewInput {
                es,
                st: &st,
                registry: &reg,
                proposal: &proposal(next.clone()),
                history: &hist,
                seen: None,
            },
        );
        assert!(
            !v.review.triggered && !v.review.detour,
            "{next}: {:?}",
            v.review
        );
        if next.primitive == "PLACE_INSIDE" {
            break next;
        }
        step_ok(&reg, es, &mut st, &next);
        hist.push(record(
            hist.len() as u32 + 1,
            &next,
            Status::Success,
            None,
            "ok",
        ));
    };
    // The review above saw the fridge open; the placement is not executed, the fridge swings
    // shut and the same placement is proposed again for the same step.
    g = Guarded::default();
    let _ = review(
        &mut g,
        &ReviewInput {
            es,
            st: &st,
            registry: &reg,
            proposal: &proposal(act("WAIT()")),
            history: &hist,
            seen: None,
        },
    );
    step_ok(&reg, es, &mut st, &act("WAIT()"));
    hist.push(record(
        hist.len() as u32 + 1,
        &act("WAIT()"),
        Status::Success,
        None,
        "waited",
    ));
    assert!(st.st(fridge).has(flags::OPEN));
    st.st_mut(fridge).set(flags::OPEN, false);
    let v = review(
        &mut g,
        &ReviewInput {
            es,
            st: &st,
            registry: &reg,
            proposal: &proposal(place),
            history: &hist,
            seen: None,
        },
    );
    assert!(v.review.triggered, "{:?}", v.review);
    assert_eq!(
        v.replacement,
        Some(act("OPEN(electric_refrigerator.n.01_1)"))
    );
    assert!(
        v.rationale
            .contains("electric_refrigerator.n.01_1 is closed now, though it was open"),
        "{}",
        v.rationale
    );
    assert!(dynaplan_guard::is_observable_text(&v.rationale));
    // Without the change, nothing is said about one.
    st.st_mut(fridge).set(flags::OPEN, true);
    let v = judge(&reg, es, &st, &proposal(act("WAIT()")), &hist);
    assert!(!v.rationale.contains("now, though"), "{}", v.rationale);
}
