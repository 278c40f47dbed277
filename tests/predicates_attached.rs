//! `attached`: an attachable object hung on or mounted in an attachable partner (a poster on a
//! wall nail, a hanger in a wardrobe) rests on or inside it; placing it there attaches it,
//! picking it up detaches it, and an object that is not attachable is only on top.

use dynaplan_bddl::{Arg, Facts};
use dynaplan_core::prelude::*;
use dynaplan_core::rng::{Rng, stream};
use dynaplan_core::synth::{bare_task, synthesize};
use dynaplan_core::variant::scene_nav;
use dynaplan_core::world::ground_task;
use std::sync::{Arc, OnceLock};

fn library() -> &'static Library {
    static LIB: OnceLock<Library> = OnceLock::new();
    LIB.get_or_init(|| dynaplan::load_library(&dynaplan::default_assets()).expect("assets load"))
}

fn registry() -> PrimitiveRegistry {
    let mut reg = PrimitiveRegistry::default();
    dynaplan_skills::primitives::register_builtins(&mut reg);
    reg
}

fn grounded(text: &str, seed: u64) -> (Arc<EpisodeStatic>, SimState) {
    let lib = library();
    let t = Arc::new(bare_task("fixture", std::path::Path::new("f.bddl"), text, &lib.kb).unwrap());
    let s =
        Arc::new(synthesize("fixture", &[t.compiled.as_ref()], lib.synth_assets(), seed).unwrap());
    let nav = Arc::new(scene_nav(&s, &lib.robot));
    let (es, st) = ground_task(lib, t, s, nav, &mut Rng::new(seed, 0, stream::GROUND)).unwrap();
    (Arc::new(es), st)
}

fn holds(es: &EpisodeStatic, st: &SimState, pred: &str, objs: &[&str]) -> bool {
    let args: Vec<Arg<'_>> = objs
        .iter()
        .map(|n| Arg::Obj(es.task.compiled.object_index(n).unwrap()))
        .collect();
    SimFacts { st, es }.holds(pred, &args)
}

fn run(reg: &PrimitiveRegistry, es: &EpisodeStatic, st: &mut SimState, step: &str) -> Outcome {
    let a = Action::parse(step).unwrap();
    let mut ex = Exec {
        st,
        es,
        mode: ExecMode::Symbolic,
    };
    reg.run(&mut ex, &a)
}

fn ok(reg: &PrimitiveRegistry, es: &EpisodeStatic, st: &mut SimState, step: &str) {
    let o = run(reg, es, st, step);
    assert!(o.is_ok(), "{step}: {}", o.message);
}

const HANG: &str = r#"
(define (problem hang-0)
    (:domain omnigibson)
    (:objects
        poster.n.01_1 - poster.n.01
        hanger.n.02_1 - hanger.n.02
        apple.n.01_1 - apple.n.01
        wall_nail.n.01_1 - wall_nail.n.01
        wardrobe.n.01_1 - wardrobe.n.01
        table.n.02_1 - table.n.02
        floor.n.01_1 - floor.n.01
        agent.n.01_1 - agent.n.01
    )
    (:init
        (ontop poster.n.01_1 table.n.02_1)
        (ontop apple.n.01_1 table.n.02_1)
        (attached hanger.n.02_1 wardrobe.n.01_1)
        (inroom wall_nail.n.01_1 living_room)
        (inroom wardrobe.n.01_1 living_room)
        (inroom table.n.02_1 living_room)
        (inroom floor.n.01_1 living_room)
        (ontop agent.n.01_1 floor.n.01_1)
    )
    (:goal (and (attached ?poster.n.01_1 ?wall_nail.n.01_1)))
)
"#;

#[test]
fn init_attachment_holds_after_grounding() {
    let (es, st) = grounded(HANG, 0);
    assert!(holds(
        &es,
        &st,
        "attached",
        &["hanger.n.02_1", "wardrobe.n.01_1"]
    ));
    assert!(!holds(
        &es,
        &st,
        "attached",
        &["poster.n.01_1", "wall_nail.n.01_1"]
    ));
}

#[test]
fn placing_attaches_and_grasping_detaches() {
    let (es, mut st) = grounded(HANG, 1);
    let reg = registry();
    ok(&reg, &es, &mut st, "NAVIGATE_TO(poster.n.01_1)");
    ok(&reg, &es, &mut st, "GRASP(poster.n.01_1)");
    ok(&reg, &es, &mut st, "NAVIGATE_TO(wall_nail.n.01_1)");
    ok(
        &reg,
        &es,
        &mut st,
        "PLACE_ON_TOP(poster.n.01_1, wall_nail.n.01_1)",
    );
    assert!(holds(
        &es,
        &st,
        "attached",
        &["poster.n.01_1", "wall_nail.n.01_1"]
    ));
    assert!(es.task.compiled.goal_holds(&SimFacts { st: &st, es: &es }));
    ok(&reg, &es, &mut st, "GRASP(poster.n.01_1)");
    assert!(!holds(
        &es,
        &st,
        "attached",
        &["poster.n.01_1", "wall_nail.n.01_1"]
    ));
}

#[test]
fn an_object_that_is_not_attachable_only_rests_on_the_nail() {
    let (es, mut st) = grounded(HANG, 2);
    let reg = registry();
    ok(&reg, &es, &mut st, "NAVIGATE_TO(apple.n.01_1)");
    ok(&reg, &es, &mut st, "GRASP(apple.n.01_1)");
    ok(&reg, &es, &mut st, "NAVIGATE_TO(wall_nail.n.01_1)");
    ok(
        &reg,
        &es,
        &mut st,
        "PLACE_ON_TOP(apple.n.01_1, wall_nail.n.01_1)",
    );
    assert!(holds(
        &es,
        &st,
        "ontop",
        &["apple.n.01_1", "wall_nail.n.01_1"]
    ));
    assert!(!holds(
        &es,
        &st,
        "attached",
        &["apple.n.01_1", "wall_nail.n.01_1"]
    ));
}

#[test]
fn the_oracle_hangs_the_poster() {
    let (es, st) = grounded(HANG, 3);
    let reg = registry();
    let plan = dynaplan_agents::oracle::plan(
        &reg,
        &es,
        &st,
        dynaplan_agents::oracle::SearchLimits {
            max_depth: 12,
            max_nodes: 20_000,
        },
    )
    .expect("a plan");
    let text: Vec<String> = plan.iter().map(|a| a.to_string()).collect();
    assert!(
        text.contains(&"PLACE_ON_TOP(poster.n.01_1, wall_nail.n.01_1)".to_string()),
        "{text:?}"
    );
}
