//! `knock_to_floor` on grounded episode worlds of the bundled library: which objects are
//! candidates, what applying one changes, and what it leaves alone.

use dynaplan::runner::{build_app, prepare_episode};
use dynaplan_core::assets::Library;
use dynaplan_core::episode::EpisodeSpawn;
use dynaplan_core::prelude::*;
use dynaplan_core::rng::Rng;
use dynaplan_perturb::{Effect, Params, PerturbCx, Perturbation};
use dynaplan_plugin_knock::{KnockToFloor, MIN_DROP, NAME, knock_of};
use std::sync::OnceLock;

fn lib() -> &'static Library {
    static LIB: OnceLock<Library> = OnceLock::new();
    LIB.get_or_init(|| dynaplan::load_library(&dynaplan::default_assets()).unwrap())
}

fn registry() -> &'static PrimitiveRegistry {
    static REG: OnceLock<PrimitiveRegistry> = OnceLock::new();
    REG.get_or_init(|| {
        build_app(ExecMode::Symbolic)
            .world()
            .resource::<PrimitiveRegistry>()
            .clone()
    })
}

/// Episode 0 of every combination, grounded with seed 1.
fn episodes() -> Vec<EpisodeSpawn> {
    let lib = lib();
    (0..lib.combos.len())
        .map(|ci| prepare_episode(lib, &[ci], 1, 0).unwrap())
        .collect()
}

fn cx<'a>(es: &'a EpisodeStatic, st: &'a SimState) -> PerturbCx<'a> {
    PerturbCx {
        es,
        st,
        registry: registry(),
        action: None,
        last: None,
    }
}

fn id(es: &EpisodeStatic, name: &str) -> ObjId {
    es.by_name[name]
}

fn run(es: &EpisodeStatic, st: &mut SimState, a: &str) -> Outcome {
    let mut ex = Exec {
        st,
        es,
        mode: ExecMode::Symbolic,
    };
    registry().run(&mut ex, &Action::parse(a).unwrap())
}

fn apply(es: &EpisodeStatic, st: &SimState, p: &Params) -> Option<(SimState, String)> {
    let mut rng = Rng::new(0, 0, 0);
    match KnockToFloor.apply(&cx(es, st), p, &mut rng)? {
        (Effect::World(next), summary) => Some((next, summary)),
        (Effect::Inject { .. }, _) => panic!("knock_to_floor must change the world"),
    }
}

#[test]
fn type_is_an_environment_perturbation_before_the_decision() {
    assert_eq!(KnockToFloor.name(), NAME);
    assert_eq!(NAME, "knock_to_floor");
    assert_eq!(KnockToFloor.level(), PerturbLevel::Environment);
    assert_eq!(KnockToFloor.stage(), PerturbStage::Before);
}

#[test]
fn candidates_are_task_objects_resting_on_elevated_fixtures() {
    let mut total = 0;
    let mut excluded_on_floor = 0;
    let mut excluded_inside = 0;
    for ep in episodes() {
        let (es, st) = (&*ep.data, &ep.init);
        let cands = KnockToFloor.candidates(&cx(es, st));
        let again = KnockToFloor.candidates(&cx(es, st));
        assert_eq!(cands, again, "candidates must be deterministic");
        let mut last = None;
        for p in &cands {
            let o = id(es, &p["object"]);
            let from = id(es, &p["from"]);
            assert!(last < Some(o), "candidates in object order, one per object");
            last = Some(o);
            let s = &es.objs[o as usize];
            assert!(s.task_object, "{} is not a task object", s.name);
            assert_eq!(s.kind, ObjKind::Movable, "{}", s.name);
            assert!(!st.is_held(o));
            assert_eq!(
                st.support_of(es, o),
                Some(from),
                "{} rests on {}",
                s.name,
                p["from"]
            );
            assert_eq!(
                es.objs[from as usize].kind,
                ObjKind::Fixture,
                "{}",
                p["from"]
            );
            assert!(
                st.aabb(es, from).max.z >= MIN_DROP,
                "{} is not elevated",
                p["from"]
            );
            assert!(
                st.container_of(es, o).is_none(),
                "{} is inside something",
                s.name
            );
            assert!(
                !(0..st.objs.len() as ObjId)
                    .any(|x| st.container_of(es, x) == Some(o) || st.on_top(es, x, o)),
                "{} carries other objects",
                s.name
            );
        }
        total += cands.len();
        // Task objects lying on a floor or stored inside something are never candidates.
        let named: Vec<ObjId> = cands.iter().map(|p| id(es, &p["object"])).collect();
        for o in 0..es.objs.len() as ObjId {
            let s = &es.objs[o as usize];
            if !s.task_object || s.kind != ObjKind::Movable {
                assert!(!named.contains(&o));
                continue;
            }
            if st
                .support_of(es, o)
                .is_some_and(|f| es.objs[f as usize].kind == ObjKind::Floor)
            {
                assert!(!named.contains(&o), "{} already lies on the floor", s.name);
                excluded_on_floor += 1;
            }
            if st.container_of(es, o).is_some() {
                assert!(!named.contains(&o), "{} is inside a container", s.name);
                excluded_inside += 1;
            }
        }
    }
    assert!(total >= 20, "the library should offer knocks, got {total}");
    assert!(excluded_inside > 0, "no stored task object was checked");
    // Not every library grounds task objects on the floor; only report the count.
    eprintln!(
        "{total} candidates; excluded {excluded_on_floor} on floors, {excluded_inside} inside"
    );
}

#[test]
fn applying_moves_only_the_object_onto_the_floor_beside_its_support() {
    let mut applied = 0;
    for ep in episodes() {
        let (es, st) = (&*ep.data, &ep.init);
        for p in KnockToFloor.candidates(&cx(es, st)) {
            let o = id(es, &p["object"]);
            let from = id(es, &p["from"]);
            let (next, summary) = apply(es, st, &p).expect("a listed candidate applies");
            assert_eq!(
                summary,
                format!(
                    "{} was knocked off {} onto the floor",
                    p["object"], p["from"]
                )
            );
            let floor = next.support_of(es, o).expect("rests on something");
            assert_eq!(es.objs[floor as usize].kind, ObjKind::Floor);
            assert_eq!(
                es.objs[floor as usize].room, es.objs[from as usize].room,
                "lands in the support's room"
            );
            assert!(!next.on_top(es, o, from));
            let gap = next.aabb(es, o).gap_xy(&st.aabb(es, from));
            assert!(
                gap <= 0.15,
                "{} landed {gap} m away from {}",
                p["object"],
                p["from"]
            );
            // Nothing else changes: other objects, symbolic states, the robot, the clock.
            assert_eq!(next.robot, st.robot);
            assert_eq!(next.ticks, st.ticks);
            assert_eq!(next.objs[o as usize].state, st.objs[o as usize].state);
            for x in 0..st.objs.len() {
                if x != o as usize {
                    assert_eq!(next.objs[x], st.objs[x], "object {x} changed");
                }
            }
            // The landing spot is free and outside the humanoid's footprint.
            let a = next.aabb(es, o).shrink(0.002);
            for x in 0..st.objs.len() as ObjId {
                if x != o && x != floor && !st.is_held(x) {
                    assert!(
                        !a.overlaps(&st.aabb(es, x)),
                        "{} overlaps object {x}",
                        p["object"]
                    );
                }
            }
            let base = Vec3::new(st.robot.x, st.robot.y, a.min.z);
            let c = a.closest(&base);
            assert!(
                ((c.x - base.x).powi(2) + (c.y - base.y).powi(2)).sqrt() > es.robot.base_radius
            );
            // Deterministic, and not applicable twice.
            assert_eq!(apply(es, st, &p).unwrap().0, next);
            assert!(apply(es, &next, &p).is_none(), "already on the floor");
            applied += 1;
        }
    }
    assert!(applied >= 20);
}

#[test]
fn an_object_in_hand_is_never_a_candidate() {
    let mut checked = 0;
    for ep in episodes() {
        let (es, init) = (&*ep.data, &ep.init);
        for p in KnockToFloor.candidates(&cx(es, init)) {
            let name = &p["object"];
            let o = id(es, name);
            let mut st = init.clone();
            if !run(es, &mut st, &format!("NAVIGATE_TO({name})")).is_ok()
                || !run(es, &mut st, &format!("GRASP({name})")).is_ok()
            {
                continue;
            }
            assert!(st.is_held(o));
            let after = KnockToFloor.candidates(&cx(es, &st));
            assert!(
                after.iter().all(|q| q["object"] != *name),
                "{name} is in the hand but listed"
            );
            assert!(knock_of(es, &st, o).is_none());
            assert!(
                apply(es, &st, &p).is_none(),
                "a stale candidate must not apply"
            );
            checked += 1;
        }
    }
    assert!(checked >= 10, "only {checked} grasps succeeded");
}

#[test]
fn an_object_carrying_another_is_not_knocked() {
    let mut checked = 0;
    'eps: for ep in episodes() {
        let (es, init) = (&*ep.data, &ep.init);
        for p in KnockToFloor.candidates(&cx(es, init)) {
            let o = id(es, &p["object"]);
            // Stack any other movable object that fits on top of the candidate.
            for x in 0..es.objs.len() as ObjId {
                if x == o || es.objs[x as usize].kind != ObjKind::Movable || init.is_held(x) {
                    continue;
                }
                let Some(pose) = dynaplan_core::place::spot_on_top(init, es, o, x, None, None)
                else {
                    continue;
                };
                let mut st = init.clone();
                st.objs[x as usize].pose = pose;
                if !st.on_top(es, x, o) {
                    continue;
                }
                assert!(
                    knock_of(es, &st, o).is_none(),
                    "{} carries another",
                    p["object"]
                );
                assert!(
                    KnockToFloor
                        .candidates(&cx(es, &st))
                        .iter()
                        .all(|q| q["object"] != p["object"])
                );
                checked += 1;
                continue 'eps;
            }
        }
    }
    assert!(checked >= 3, "only {checked} stacks were built");
}

#[test]
fn a_stale_or_malformed_candidate_does_not_apply() {
    let ep = episodes()
        .into_iter()
        .find(|ep| !KnockToFloor.candidates(&cx(&ep.data, &ep.init)).is_empty())
        .unwrap();
    let (es, st) = (&*ep.data, &ep.init);
    let p = KnockToFloor.candidates(&cx(es, st)).remove(0);
    let mut wrong = p.clone();
    // A support the object does not rest on.
    let floor = (0..es.objs.len())
        .find(|&f| es.objs[f].kind == ObjKind::Floor)
        .unwrap();
    wrong.insert("from".into(), es.objs[floor].name.clone());
    assert!(apply(es, st, &wrong).is_none());
    let mut unknown = p.clone();
    unknown.insert("object".into(), "no_such_thing.n.01_1".into());
    assert!(apply(es, st, &unknown).is_none());
    assert!(apply(es, st, &Params::new()).is_none());
    assert!(apply(es, st, &p).is_some());
}
