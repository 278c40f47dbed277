//! Two worlds whose difference the robot cannot observe get the same decisions from the
//! `belief` planner, step by step, until they become observably different: it decides from its
//! context and its own memory, never from the true state or the BDDL `:init`.
//! - The goal object shut in one or another closed container: the same contexts while both
//!   stay closed, so the same steps (it opens the fridge, finds nothing, searches on), until it
//!   opens one of them.
//! - The same world under a task whose `:init` (the privileged description of the initial
//!   state) says something else about the objects the robot has not seen: the contexts never
//!   differ, so neither does any decision, over a whole episode.

#[path = "support/belief_drive.rs"]
mod drive;
#[path = "support/engine.rs"]
mod engine;

use drive::Drive;
use dynaplan_core::prelude::*;
use engine::*;
use std::sync::Arc;

/// Step two drives in lockstep while their contexts are equal, asserting the same proposal
/// (action, rationale, confidence) and the same planner memory at each step. Returns the number
/// of steps decided alike and whether the contexts came to differ within `n` steps.
fn lockstep(a: &mut Drive, b: &mut Drive, n: usize) -> (usize, bool) {
    for k in 0..n {
        let (ca, cb) = (a.context(), b.context());
        if ca != cb {
            return (k, true);
        }
        let (pa, pb) = (a.propose(&ca), b.propose(&cb));
        let trace = || a.log.iter().map(|s| s.action.clone()).collect::<Vec<_>>();
        assert_eq!(pa.action, pb.action, "step {k} after {:?}", trace());
        assert_eq!(pa.rationale, pb.rationale, "step {k}");
        assert_eq!(pa.confidence, pb.confidence, "step {k}");
        assert!(
            a.mem == b.mem,
            "step {k}: the same memory after {:?}",
            trace()
        );
        let done = pa.action.as_ref().is_ok_and(|x| x.primitive == "DONE");
        a.execute(&pa, None);
        b.execute(&pb, None);
        if done {
            return (k + 1, false);
        }
    }
    (n, false)
}

#[test]
fn a_hidden_object_in_another_closed_container_changes_nothing_until_seen() {
    let lib = lib();
    let s = episode(&lib, "cook_chicken", 11);
    let (es, init) = (s.data.clone(), s.init.clone());
    let chicken = es.by_name["chicken.n.01_1"];
    let fridge = es.by_name["electric_refrigerator.n.01_1"];
    assert_eq!(init.enclosed_by_closed(&es, chicken), Some(fridge));
    // Two worlds: the chicken in one or another closed container of the house, neither the
    // fridge (which it opens first, in reach from the start).
    let others: Vec<(ObjId, Pose)> = (0..es.objs.len() as ObjId)
        .filter(|&c| c != fridge && es.objs[c as usize].abilities.openable)
        .filter(|&c| !init.st(c).has(flags::OPEN))
        .filter_map(|c| {
            dynaplan_core::place::spot_inside(&init, &es, c, chicken, None, None).map(|p| (c, p))
        })
        .take(2)
        .collect();
    assert_eq!(
        others.len(),
        2,
        "two more closed containers hold the chicken"
    );
    let world = |(c, spot): (ObjId, Pose)| {
        let mut st = init.clone();
        st.objs[chicken as usize].pose = spot;
        assert_eq!(st.enclosed_by_closed(&es, chicken), Some(c));
        st
    };
    let (x, y) = (others[0].0, others[1].0);
    let mut a = Drive::new(primitives(), es.clone(), world(others[0]));
    let mut b = Drive::new(primitives(), es.clone(), world(others[1]));
    a.hide_enclosed = true;
    b.hide_enclosed = true;
    let (alike, diverged) = lockstep(&mut a, &mut b, 40);
    assert!(alike >= 2, "it decided {alike} steps alike");
    assert!(
        diverged,
        "the worlds become observably different once it looks inside: {:?}",
        a.log.iter().map(|s| &s.action).collect::<Vec<_>>()
    );
    // They differ because it opened one of the two containers.
    let opened = a
        .log
        .iter()
        .any(|s| s.primitive == "OPEN" && [x, y].contains(&a.id(&s.args[0])));
    assert!(
        opened,
        "{:?}",
        a.log.iter().map(|s| &s.action).collect::<Vec<_>>()
    );
}

/// The task of `es` with the `:init` literals naming any of `names` (but `inroom`) removed.
fn without_init_about(es: &EpisodeStatic, names: &[String]) -> EpisodeStatic {
    let text = std::fs::read_to_string(&es.task.bddl_path).expect("the task's BDDL");
    let (start, end) = (text.find("(:init").unwrap(), text.find("(:goal").unwrap());
    let init: Vec<&str> = text[start..end]
        .lines()
        .filter(|l| {
            let lit = l.trim_start().starts_with('(') && !l.contains(":init");
            !lit || l.contains("inroom") || !names.iter().any(|n| l.contains(n.as_str()))
        })
        .collect();
    let new = format!(
        "{}{}\n    {}",
        &text[..start],
        init.join("\n").trim_end(),
        &text[end..]
    );
    let problem = dynaplan_bddl::parse_problem(&new, "b.bddl").expect("parses");
    let compiled = dynaplan_bddl::Compiled::new(&problem, "b.bddl").expect("compiles");
    assert!(
        compiled.init_literals().len() < es.task.compiled.init_literals().len(),
        "the :init differs"
    );
    let mut task = (*es.task).clone();
    task.problem = problem;
    task.compiled = Arc::new(compiled);
    EpisodeStatic {
        task: Arc::new(task),
        ..es.clone()
    }
}

#[test]
fn a_different_init_for_unseen_objects_changes_no_decision() {
    let lib = lib();
    for (task, seed) in [("cook_chicken", 11), ("clean_electric_fan", 3)] {
        let s = episode(&lib, task, seed);
        let (es, init) = (s.data.clone(), s.init.clone());
        // What the robot cannot see at the start: what closed containers hold.
        let unseen: Vec<String> = (0..es.objs.len() as ObjId)
            .filter(|&o| init.enclosed_by_closed(&es, o).is_some())
            .map(|o| es.objs[o as usize].name.clone())
            .collect();
        assert!(!unseen.is_empty(), "{task}: something is hidden");
        let es_b = Arc::new(without_init_about(&es, &unseen));
        let mut a = Drive::new(primitives(), es.clone(), init.clone());
        let mut b = Drive::new(primitives(), es_b, init);
        a.hide_enclosed = true;
        b.hide_enclosed = true;
        let (alike, diverged) = lockstep(&mut a, &mut b, 30);
        assert!(!diverged, "{task}: the same world gives the same contexts");
        assert!(alike >= 5, "{task}: {alike} steps");
    }
}
