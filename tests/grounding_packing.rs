//! The grounding fallback for loaded movables and fixtures: when no draw can place what
//! `:init` puts on or in an object (a dozen eggs in one bowl, books in a bookcase), grounding
//! retries with movables grown to hold their load ([`dynaplan_core::place::packed`]) and
//! fixtures given the cavity `:init` puts things in. Deterministic, and never used by a task
//! that grounds as authored.

use dynaplan_core::prelude::*;
use dynaplan_core::rng::{Rng, stream};
use dynaplan_core::synth::{bare_task, synthesize};
use dynaplan_core::variant::scene_nav;
use dynaplan_core::world::{ObjKind, ground_task};
use std::sync::{Arc, OnceLock};

fn library() -> &'static Library {
    static LIB: OnceLock<Library> = OnceLock::new();
    LIB.get_or_init(|| dynaplan::load_library(&dynaplan::default_assets()).expect("assets load"))
}

fn task(text: &str) -> Arc<TaskDef> {
    let lib = library();
    Arc::new(bare_task("fixture", std::path::Path::new("f.bddl"), text, &lib.kb).unwrap())
}

fn ground(t: &Arc<TaskDef>, seed: u64) -> Result<(EpisodeStatic, SimState), String> {
    let lib = library();
    let s = Arc::new(
        synthesize("fixture", &[t.compiled.as_ref()], lib.synth_assets(), seed)
            .map_err(|e| e.to_string())?,
    );
    let nav = Arc::new(scene_nav(&s, &lib.robot));
    ground_task(
        lib,
        t.clone(),
        s,
        nav,
        &mut Rng::new(seed, 0, stream::GROUND),
    )
    .map_err(|e| e.to_string())
}

/// Eight eggs in one bowl, and three apples in a sack (a movable with no cavity of its own).
fn eggs() -> String {
    let mut objects = String::new();
    let mut init = String::new();
    for i in 1..=8 {
        objects.push_str(&format!("        raw_egg.n.01_{i} - raw_egg.n.01\n"));
        init.push_str(&format!("        (inside raw_egg.n.01_{i} bowl.n.01_1)\n"));
    }
    for i in 1..=3 {
        objects.push_str(&format!("        apple.n.01_{i} - apple.n.01\n"));
        init.push_str(&format!("        (inside apple.n.01_{i} sack.n.01_1)\n"));
    }
    format!(
        r#"(define (problem eggs-0)
    (:domain omnigibson)
    (:objects
{objects}        bowl.n.01_1 - bowl.n.01
        sack.n.01_1 - sack.n.01
        countertop.n.01_1 - countertop.n.01
        floor.n.01_1 - floor.n.01
        agent.n.01_1 - agent.n.01
    )
    (:init
{init}        (ontop bowl.n.01_1 countertop.n.01_1)
        (ontop sack.n.01_1 floor.n.01_1)
        (inroom countertop.n.01_1 kitchen)
        (inroom floor.n.01_1 kitchen)
        (ontop agent.n.01_1 floor.n.01_1)
    )
    (:goal (and (ontop ?bowl.n.01_1 ?floor.n.01_1)))
)"#
    )
}

const BOOKS: &str = r#"(define (problem books-0)
    (:domain omnigibson)
    (:objects
        book.n.02_1 book.n.02_2 - book.n.02
        bookcase.n.01_1 - bookcase.n.01
        floor.n.01_1 - floor.n.01
        agent.n.01_1 - agent.n.01
    )
    (:init
        (inside book.n.02_1 bookcase.n.01_1)
        (inside book.n.02_2 bookcase.n.01_1)
        (inroom bookcase.n.01_1 living_room)
        (inroom floor.n.01_1 living_room)
        (ontop agent.n.01_1 floor.n.01_1)
    )
    (:goal (and (ontop ?book.n.02_1 ?floor.n.01_1)))
)"#;

#[test]
fn packed_grows_the_loaded_movables_only() {
    let lib = library();
    let t = task(&eggs());
    let c = &t.compiled;
    let p = dynaplan_core::place::packed(c, &lib.geoms, &lib.kb);
    let bowl = c.object_index("bowl.n.01_1").unwrap();
    let sack = c.object_index("sack.n.01_1").unwrap();
    assert_eq!(p.keys().copied().collect::<Vec<_>>(), {
        let mut v = vec![bowl, sack];
        v.sort();
        v
    });
    let authored = lib.geoms.get("bowl.n.01").size;
    let grown = p[&bowl].size;
    assert!(grown.0 > authored.0 && grown.1 > authored.1, "{grown:?}");
    // The floor of the cavity holds the eggs side by side, filled corner first.
    let egg = lib.geoms.get("raw_egg.n.01").size;
    assert!(dynaplan_core::place::fits_corner_first(
        &[(egg.0, egg.1); 8],
        grown.0 - 0.02,
        grown.1 - 0.02
    ));
    assert!(!dynaplan_core::place::fits_corner_first(
        &[(egg.0, egg.1); 8],
        authored.0 - 0.02,
        authored.1 - 0.02
    ));
    assert!(p[&sack].cavity && !lib.geoms.get("sack.n.01").open_top);
    // Same problem, same answer.
    assert_eq!(p, dynaplan_core::place::packed(c, &lib.geoms, &lib.kb));
}

#[test]
fn eight_eggs_ground_in_a_grown_bowl_and_apples_in_a_sack() {
    let lib = library();
    let t = task(&eggs());
    let (es, st) = ground(&t, 0).expect("the packing fallback grounds it");
    let bowl = es.by_name["bowl.n.01_1"];
    let sack = es.by_name["sack.n.01_1"];
    let authored = lib.geoms.get("bowl.n.01").size;
    assert!(2.0 * es.objs[bowl as usize].half.x > authored.0);
    assert!(es.objs[sack as usize].interior.is_some() && es.objs[sack as usize].open_top);
    for i in 1..=8 {
        let e = es.by_name[&format!("raw_egg.n.01_{i}")];
        assert!(st.inside(&es, e, bowl), "egg {i} is not in the bowl");
    }
    for i in 1..=3 {
        let a = es.by_name[&format!("apple.n.01_{i}")];
        assert!(st.inside(&es, a, sack), "apple {i} is not in the sack");
    }
    dynaplan_core::world::verify_init(&es, &st, &t.compiled).unwrap();
    // Deterministic: the same seed gives the same episode.
    let (es2, st2) = ground(&t, 0).unwrap();
    assert_eq!(st.digest(), st2.digest());
    assert_eq!(es.objs[bowl as usize].half, es2.objs[bowl as usize].half);
}

#[test]
fn a_bookcase_holds_books_inside_in_the_fallback() {
    let t = task(BOOKS);
    let (es, st) = ground(&t, 0).expect("grounds with the bookcase's cavity");
    let case = es.by_name["bookcase.n.01_1"];
    assert_eq!(es.objs[case as usize].kind, ObjKind::Fixture);
    assert!(es.objs[case as usize].interior.is_some());
    for b in ["book.n.02_1", "book.n.02_2"] {
        assert!(st.inside(&es, es.by_name[b], case), "{b}");
    }
}

#[test]
fn the_bundled_tasks_ground_as_authored() {
    // No bundled combination needs the fallback: every movable has its table size and only
    // authored containers have cavities.
    let lib = library();
    for (i, combo) in lib.combos.iter().enumerate() {
        let spawn = dynaplan::runner::prepare_episode(lib, &[i], 0, 0)
            .unwrap_or_else(|e| panic!("combo {i}: {e}"));
        let es = &spawn.data;
        for o in &es.objs {
            if o.kind != ObjKind::Movable {
                continue;
            }
            let g = lib.geoms.get(&o.synset);
            let half = Vec3::new(g.size.0 / 2.0, g.size.1 / 2.0, g.size.2 / 2.0);
            assert_eq!(o.half, half, "{} in combo {i} ({:?})", o.name, combo);
            assert_eq!(o.interior.is_some(), g.open_top || o.abilities.openable);
        }
    }
}
