//! Containers sized for what the goal puts in them (`behavior solve` only).
//!
//! BEHAVIOR-1K goals often put several items into one small movable container (four groceries
//! in a sack, five toys in a box). Objects take their size from `kb/objects.ron` (most from its
//! 12 cm default), so such a goal cannot hold in the synthesized scene however the oracle
//! searches. The packing fallback of grounding ([`dynaplan_core::place::packed`]) already
//! grows a movable to hold what `:init` puts on or in it; here the same rule is applied to
//! what the goal requires: a movable (not a room fixture, floor or substance) that a goal
//! literal under conjunctions and universal / counted quantifiers puts two or more items
//! `inside` (or `ontop`) of is widened in 8 % steps until their footprints fit its placement
//! grid corner first, and one that the goal fills without a cavity gets an open-top one, tall
//! enough for its tallest item. Under `exists`, every candidate container is sized as if it
//! took the load. A room fixture keeps the scene's size, but one that the knowledge base calls
//! `fillable` and that has no cavity (a cash register) gets an open top when the goal puts
//! something inside it. Sizes change per category, in a copy of the object table used for that
//! activity only; the bundled tasks and the library are untouched.

use dynaplan_bddl::{Compiled, Formula};
use dynaplan_core::assets::{ObjectGeom, ObjectGeomTable, TaskDef};
use dynaplan_core::kb::KnowledgeBase;
use dynaplan_core::place::{cavity_height, grown_to_fit};
use std::collections::{BTreeMap, BTreeSet};

/// Goal loads `(container, item, inside)` over problem object indices.
fn goal_loads(
    c: &Compiled,
    f: &Formula,
    env: &mut Vec<(String, usize)>,
    out: &mut Vec<(usize, usize, bool)>,
) {
    let resolve = |name: &str, env: &[(String, usize)]| {
        env.iter()
            .rev()
            .find(|(v, _)| v == name)
            .map(|(_, i)| *i)
            .or_else(|| c.object_index(name))
    };
    match f {
        Formula::Atom(a) if a.args.len() == 2 => {
            let inside = match a.predicate.as_str() {
                "inside" => true,
                "ontop" => false,
                _ => return,
            };
            if let (Some(x), Some(y)) =
                (resolve(&a.args[0].name, env), resolve(&a.args[1].name, env))
            {
                out.push((y, x, inside));
            }
        }
        Formula::And(k) => k.iter().for_each(|x| goal_loads(c, x, env, out)),
        // Some member of an `exists` takes the load: each is sized as if it took it (a sack
        // of two that some item goes into needs a cavity, whichever sack it is).
        Formula::ForAll(q) | Formula::ForN(_, q) | Formula::Exists(q) => {
            for &m in c.category_members(&q.binding.category) {
                env.push((q.binding.var.clone(), m));
                goal_loads(c, &q.body, env, out);
                env.pop();
            }
        }
        _ => {}
    }
}

/// The object table for `task`, with goal-filled containers grown (None: nothing changes).
pub fn goal_sized(
    task: &TaskDef,
    geoms: &ObjectGeomTable,
    kb: &KnowledgeBase,
) -> Option<ObjectGeomTable> {
    let c = &task.compiled;
    let objs = c.objects();
    let movables = dynaplan_core::place::problem_movables(c, kb);
    let movable = |i: usize| movables[i];
    let mut loads = vec![];
    goal_loads(c, &task.problem.goal, &mut vec![], &mut loads);
    loads.sort_unstable();
    loads.dedup();
    // Per container category: the largest load of any one container of it.
    let mut grown: BTreeMap<String, ObjectGeom> = BTreeMap::new();
    // Fillable fixtures without a cavity that the goal puts a movable inside: an open top.
    for &(b, a, inside) in &loads {
        let cat = &objs[b].category;
        let ab = kb.get(cat);
        let fixture = !movable(b) && ab.as_ref().is_ok_and(|x| !x.substance && x.fillable);
        if inside && movable(a) && fixture && !ab.is_ok_and(|x| x.openable) {
            let mut g = geoms.get(cat);
            g.open_top = true;
            grown.insert(cat.clone(), g);
        }
    }
    loads.retain(|&(b, a, _)| a != b && movable(a) && movable(b));
    let containers: BTreeSet<usize> = loads.iter().map(|l| l.0).collect();
    for b in containers {
        let cat = &objs[b].category;
        let mut g = grown.get(cat).cloned().unwrap_or_else(|| geoms.get(cat));
        let openable = kb.get(cat).is_ok_and(|a| a.openable);
        for inside in [true, false] {
            let items: Vec<(f32, f32, f32)> = loads
                .iter()
                .filter(|l| l.0 == b && l.2 == inside)
                .map(|l| geoms.get(&objs[l.1].category).size)
                .collect();
            if items.is_empty() || (!inside && items.len() < 2) {
                continue;
            }
            let wall = if inside { 0.02 } else { 0.0 };
            let feet: Vec<(f32, f32)> = items.iter().map(|s| (s.0, s.1)).collect();
            if items.len() > 1
                && let Some((x, y)) = grown_to_fit(&feet, g.size.0, g.size.1, wall)
            {
                g.size.0 = g.size.0.max(x);
                g.size.1 = g.size.1.max(y);
            }
            if inside {
                let tall = items.iter().map(|s| s.2).fold(0.0f32, f32::max);
                g.open_top |= !openable;
                g.size.2 = cavity_height(g.size.2, tall, wall, openable);
            }
        }
        grown.insert(cat.clone(), g);
    }
    grown.retain(|cat, g| *g != geoms.get(cat));
    if grown.is_empty() {
        return None;
    }
    let mut t = geoms.clone();
    t.synsets.extend(grown);
    Some(t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use dynaplan_core::place::fits_corner_first;

    const PROBLEM: &str = "(define (problem trash-0) (:domain omnigibson)
      (:objects ashcan.n.01_1 - ashcan.n.01
                can__of__soda.n.01_1 can__of__soda.n.01_2 can__of__soda.n.01_3 - can__of__soda.n.01
                countertop.n.01_1 - countertop.n.01
                floor.n.01_1 - floor.n.01 agent.n.01_1 - agent.n.01)
      (:init (ontop ashcan.n.01_1 floor.n.01_1)
             (ontop can__of__soda.n.01_1 countertop.n.01_1)
             (ontop can__of__soda.n.01_2 countertop.n.01_1)
             (ontop can__of__soda.n.01_3 countertop.n.01_1)
             (inroom countertop.n.01_1 kitchen) (inroom floor.n.01_1 kitchen)
             (ontop agent.n.01_1 floor.n.01_1))
      (:goal GOAL))";

    fn task(goal: &str) -> (TaskDef, dynaplan_core::assets::Library) {
        let lib = crate::load_library(&crate::default_assets()).unwrap();
        let text = PROBLEM.replace("GOAL", goal);
        let t = dynaplan_core::synth::bare_task(
            "trash",
            std::path::Path::new("t.bddl"),
            &text,
            &lib.kb,
        )
        .unwrap();
        (t, lib)
    }

    #[test]
    fn a_container_the_goal_fills_grows_to_hold_its_load_and_gets_a_cavity() {
        let (t, lib) = task("(forall (?c - can__of__soda.n.01) (inside ?c ashcan.n.01_1))");
        let before = lib.geoms.get("ashcan.n.01");
        let after = goal_sized(&t, &lib.geoms, &lib.kb).expect("the ashcan changes");
        let g = after.get("ashcan.n.01");
        let can = lib.geoms.get("can__of__soda.n.01").size;
        let wall = 0.02;
        assert!(
            fits_corner_first(&[(can.0, can.1); 3], g.size.0 - wall, g.size.1 - wall),
            "{g:?}"
        );
        assert!(g.size.0 >= before.size.0 && g.size.1 >= before.size.1);
        assert!(
            g.open_top || lib.kb.get("ashcan.n.01").unwrap().openable,
            "{g:?}"
        );
        // Only the container changes.
        assert_eq!(
            after.get("can__of__soda.n.01"),
            lib.geoms.get("can__of__soda.n.01")
        );
    }

    #[test]
    fn every_candidate_of_an_exists_gets_a_cavity() {
        let (t, lib) = task("(exists (?a - ashcan.n.01) (inside can__of__soda.n.01_1 ?a))");
        let after = goal_sized(&t, &lib.geoms, &lib.kb);
        let before = lib.geoms.get("ashcan.n.01");
        if before.open_top {
            return;
        }
        let g = after.expect("the ashcan gets a cavity").get("ashcan.n.01");
        assert!(g.open_top, "{g:?}");
    }

    #[test]
    fn a_fillable_fixture_the_goal_fills_gets_an_open_top() {
        let lib = crate::load_library(&crate::default_assets()).unwrap();
        let text = "(define (problem pay-0) (:domain omnigibson)
          (:objects cash_register.n.01_1 - cash_register.n.01 money.n.01_1 - money.n.01
                    countertop.n.01_1 - countertop.n.01
                    floor.n.01_1 - floor.n.01 agent.n.01_1 - agent.n.01)
          (:init (ontop money.n.01_1 countertop.n.01_1)
                 (inroom cash_register.n.01_1 kitchen) (inroom countertop.n.01_1 kitchen)
                 (inroom floor.n.01_1 kitchen) (ontop agent.n.01_1 floor.n.01_1))
          (:goal (inside money.n.01_1 cash_register.n.01_1)))";
        let t =
            dynaplan_core::synth::bare_task("pay", std::path::Path::new("p.bddl"), text, &lib.kb)
                .unwrap();
        assert!(!lib.geoms.get("cash_register.n.01").open_top);
        let g = goal_sized(&t, &lib.geoms, &lib.kb).expect("the register changes");
        let r = g.get("cash_register.n.01");
        assert!(r.open_top, "{r:?}");
        // The scene sizes the fixture: only the open top changes.
        assert_eq!(r.size, lib.geoms.get("cash_register.n.01").size);
        assert_eq!(g.get("money.n.01"), lib.geoms.get("money.n.01"));
    }

    #[test]
    fn fixtures_disjunctions_and_other_predicates_leave_sizes_alone() {
        // A fixture (inroom) is sized by the scene, not here.
        let (t, lib) = task("(forall (?c - can__of__soda.n.01) (ontop ?c countertop.n.01_1))");
        assert!(goal_sized(&t, &lib.geoms, &lib.kb).is_none());
        // Either-or goals do not require the load.
        let (t, lib) = task(
            "(or (inside can__of__soda.n.01_1 ashcan.n.01_1) (inside can__of__soda.n.01_2 ashcan.n.01_1))",
        );
        assert!(goal_sized(&t, &lib.geoms, &lib.kb).is_none());
        let (t, lib) = task("(nextto can__of__soda.n.01_1 ashcan.n.01_1)");
        assert!(goal_sized(&t, &lib.geoms, &lib.kb).is_none());
    }
}
