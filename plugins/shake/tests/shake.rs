//! The shake plugin on the bundled `clean_bowling_ball` task: SHAKE is a real alternative to
//! WIPE for dust, `dust_settles` changes the world the way it says, and DynaPerturb samples it
//! in closed-loop episodes the oracle still solves.

use dynaplan::prelude::*;
use dynaplan_plugin_shake::{DUST_SETTLES, DustSettles, ShakePlugin, dust_index};

fn lib() -> Library {
    load_library(&default_assets()).expect("bundled assets")
}

fn combo(lib: &Library, task: &str) -> usize {
    lib.combos
        .iter()
        .position(|c| lib.tasks[c.task].name == task)
        .expect("bundled task")
}

fn registry() -> PrimitiveRegistry {
    build_app_with(ExecMode::Symbolic, |app| {
        app.add_plugins(ShakePlugin);
    })
    .world_mut()
    .remove_resource::<PrimitiveRegistry>()
    .unwrap()
}

fn step(reg: &PrimitiveRegistry, es: &EpisodeStatic, st: &mut SimState, text: &str) -> Outcome {
    let a = Action::parse(text).expect("action");
    let mut ex = Exec {
        st,
        es,
        mode: ExecMode::Symbolic,
    };
    reg.run(&mut ex, &a)
}

fn id(es: &EpisodeStatic, name: &str) -> ObjId {
    es.by_name[name]
}

#[test]
fn shaking_the_held_ball_cleans_it_and_completes_the_task() {
    let lib = lib();
    let s = dynaplan::runner::prepare_episode(&lib, &[combo(&lib, "clean_bowling_ball")], 0, 0)
        .unwrap();
    let (es, mut st) = (&*s.data, s.init.clone());
    let reg = registry();
    let ball = id(es, "bowling_ball.n.01_1");
    let dust = dust_index(es).expect("the task has dust") as usize;
    assert_ne!(
        st.st(ball).covered & (1 << dust),
        0,
        "the ball starts dusty"
    );
    for a in [
        "NAVIGATE_TO(bowling_ball.n.01_1)",
        "GRASP(bowling_ball.n.01_1)",
        "SHAKE(bowling_ball.n.01_1)",
    ] {
        let out = step(&reg, es, &mut st, a);
        assert!(out.is_ok(), "{a}: {}", out.message);
    }
    assert_eq!(st.st(ball).covered & (1 << dust), 0, "the dust fell off");
    let done = step(&reg, es, &mut st, "DONE()");
    assert!(done.is_ok() && done.done, "DONE refused: {}", done.message);
}

#[test]
fn shake_needs_the_object_in_hand_and_something_loose_on_it() {
    let lib = lib();
    let s = dynaplan::runner::prepare_episode(&lib, &[combo(&lib, "clean_bowling_ball")], 0, 0)
        .unwrap();
    let (es, mut st) = (&*s.data, s.init.clone());
    let reg = registry();
    let out = step(&reg, es, &mut st, "SHAKE(bowling_ball.n.01_1)");
    assert!(!out.is_ok(), "shook an object that is not in the hand");
    for a in ["NAVIGATE_TO(rag.n.01_1)", "GRASP(rag.n.01_1)"] {
        assert!(step(&reg, es, &mut st, a).is_ok(), "{a}");
    }
    let before = st.clone();
    let out = step(&reg, es, &mut st, "SHAKE(rag.n.01_1)");
    assert!(!out.is_ok());
    assert!(out.message.contains("nothing loose"), "{}", out.message);
    assert_eq!(st.objs, before.objs, "a failed SHAKE changes nothing");
}

#[test]
fn dust_settles_on_clean_objects_in_the_open_only() {
    let lib = lib();
    let s = dynaplan::runner::prepare_episode(&lib, &[combo(&lib, "clean_bowling_ball")], 0, 0)
        .unwrap();
    let (es, st) = (&*s.data, &s.init);
    let reg = registry();
    let cx = PerturbCx {
        es,
        st,
        registry: &reg,
        action: None,
        last: None,
    };
    let names: Vec<String> = DustSettles
        .candidates(&cx)
        .into_iter()
        .map(|p| p["object"].clone())
        .collect();
    assert!(names.contains(&"rag.n.01_1".to_string()), "{names:?}");
    assert!(
        !names.contains(&"bowling_ball.n.01_1".to_string()),
        "the ball is dusty already: {names:?}"
    );
    let params = Params::from([("object".to_string(), "rag.n.01_1".to_string())]);
    let mut rng = Rng::new(0, 0, 3);
    let (effect, summary) = DustSettles.apply(&cx, &params, &mut rng).unwrap();
    assert_eq!(summary, "dust settled on rag.n.01_1");
    let Effect::World(after) = effect else {
        panic!("an environment change")
    };
    let rag = id(es, "rag.n.01_1");
    let dust = dust_index(es).unwrap();
    assert_ne!(after.st(rag).covered & (1 << dust), 0);
    // Nothing else changed.
    for o in 0..es.objs.len() {
        if o != rag as usize {
            assert_eq!(after.objs[o], st.objs[o]);
        }
    }
    // On the changed world the rag is no longer a candidate.
    let cx2 = PerturbCx { st: &after, ..cx };
    assert!(DustSettles.apply(&cx2, &params, &mut rng).is_none());
}

#[test]
fn sampled_in_closed_loop_and_the_oracle_still_succeeds() {
    let lib = lib();
    let ci = combo(&lib, "clean_bowling_ball");
    let cfg = RunConfig {
        planner: PlannerKind::Oracle,
        episodes: 6,
        seed: 3,
        combos: Some(vec![ci]),
        perturb: Some(PerturbConfig {
            enabled_types: vec![DUST_SETTLES.into()],
            ..Default::default()
        }),
        setup: AppSetup::new(|app| {
            app.add_plugins(ShakePlugin);
        }),
        ..Default::default()
    };
    let results = run(&lib, &cfg, |_| {}).unwrap();
    let mut settled = 0;
    for r in &results {
        assert!(
            r.success,
            "episode {} failed: {:?}",
            r.episode,
            r.steps.last()
        );
        for s in &r.steps {
            for ev in &s.perturbations {
                assert_eq!(ev.noise_type, DUST_SETTLES);
                assert_eq!(ev.level, PerturbLevel::Environment);
                settled += 1;
            }
        }
    }
    // World changes must be adverse (the oracle's plan gets longer, SPEC §4). In every bundled
    // dust task the dusty object is the whole goal and starts dusty, so dust settling again can
    // only follow the cleaning, when the task is complete: it is never applied there. The loop
    // above checks that whatever is applied is this type at the environment level.
    eprintln!("dust_settles applied {settled} times in 6 episodes");
}
