//! A relocation applied while the robot is in another room leaves the observed scene graph's old
//! entry (room, relations, last_seen_step) in place; when the robot comes back and sees the
//! object, the entry follows the object to its new place with a newer `last_seen_step`.

mod support;
use bevy_ecs::prelude::*;
use dynaplan::runner::{AppSetup, PlannerKind, RunConfig, prepare_episode, run};
use dynaplan_agents::context::SavedContext;
use dynaplan_core::prelude::*;
use dynaplan_memory::graph::object_room;
use serde_json::Value;
use std::sync::Arc;
use support::*;

/// The out-of-view change: after step 1, object `obj` goes to `pose`.
#[derive(Resource, Clone)]
struct Relocation {
    obj: ObjId,
    pose: Pose,
}

fn relocate(
    reloc: Res<Relocation>,
    episodes: Query<(&Episode, &EpisodeMembers)>,
    mut poses: Query<&mut WorldPose, Without<RobotLink>>,
    mut done: Local<bool>,
) {
    for (ep, members) in &episodes {
        if ep.step == 1 && !*done {
            *done = true;
            poses
                .get_mut(members.entities()[reloc.obj as usize])
                .unwrap()
                .0 = reloc.pose;
        }
    }
}

/// A combination whose robot starts in the room of a movable task object resting on a
/// fixture, with another room holding a fixture the planner may name:
/// (combo, object, its support, the other room's fixture).
fn setup(lib: &dynaplan_core::assets::Library) -> (usize, ObjId, ObjId, ObjId, Pose) {
    for ci in 0..lib.combos.len() {
        let s = prepare_episode(lib, &[ci], 0, 0).unwrap();
        let (es, st) = (&s.data, &s.init);
        let Some(home) = dynaplan_memory::graph::room_at(es, st.robot.x, st.robot.y) else {
            continue;
        };
        let named = |o: ObjId| es.by_name.get(&es.objs[o as usize].name) == Some(&o);
        let n = es.objs.len() as ObjId;
        let obj = (0..n).find_map(|o| {
            let so = &es.objs[o as usize];
            let sup = st.support_of(es, o)?;
            (so.kind == ObjKind::Movable
                && so.task_object
                && named(o)
                && object_room(es, st, o) == Some(home)
                && st.container_of(es, o).is_none()
                && es.objs[sup as usize].kind == ObjKind::Fixture
                && named(sup))
            .then_some((o, sup))
        });
        let away = (0..n).find(|&f| {
            es.objs[f as usize].kind == ObjKind::Fixture
                && named(f)
                && es.objs[f as usize].room.is_some_and(|r| r != home)
        });
        if let (Some((o, sup)), Some(f)) = (obj, away) {
            // Its new place: on the floor where the robot started (free space in the same room).
            let pose = Pose::at(st.robot.x, st.robot.y, es.objs[o as usize].half.z);
            return (ci, o, sup, f, pose);
        }
    }
    panic!("no combination fits the scenario");
}

fn entry<'a>(ctx: &'a SavedContext, name: &str) -> &'a Value {
    ctx.json["scene_graph"]["objects"]
        .as_array()
        .unwrap()
        .iter()
        .find(|o| o["name"] == name)
        .unwrap_or_else(|| panic!("{name} listed at step {}", ctx.step))
}

fn has(ctx: &SavedContext, a: &str, r: &str, b: &str) -> bool {
    ctx.json["scene_graph"]["relations"]
        .as_array()
        .unwrap()
        .iter()
        .any(|t| t[0] == a && t[1] == r && t[2] == b)
}

#[test]
fn relocation_out_of_view_stays_unseen_until_the_robot_looks_again() {
    let lib = lib();
    let (ci, o, sup, away, pose) = setup(&lib);
    let s = prepare_episode(&lib, &[ci], 0, 0).unwrap();
    let es = &s.data;
    let name = |i: ObjId| es.objs[i as usize].name.clone();
    let (x, support) = (name(o), name(sup));
    let home = object_room(es, &s.init, o).unwrap();
    let floor = (0..es.objs.len())
        .find(|&f| es.objs[f].kind == ObjKind::Floor && es.objs[f].room == Some(home))
        .map(|f| name(f as ObjId))
        .expect("home floor");
    let plan = [
        format!("NAVIGATE_TO({})", name(away)),
        "WAIT()".to_string(),
        format!("NAVIGATE_TO({support})"),
        "DONE()".to_string(),
    ];
    let replies: dynaplan_agents::replay::Replies = plan
        .iter()
        .enumerate()
        .map(|(i, a)| {
            let a = Action::parse(a).unwrap();
            let r = serde_json::json!({"primitive": a.primitive, "args": a.args, "rationale": "scripted"});
            ((0, i as u32 + 1), r.to_string())
        })
        .collect();
    let reloc = Relocation { obj: o, pose };
    let cfg = RunConfig {
        planner: PlannerKind::Replay {
            model: "scripted".into(),
            replies: Arc::new(replies),
        },
        combos: Some(vec![ci]),
        mode: ExecMode::Symbolic,
        save_contexts: true,
        // The room rule, whose "in another room" this scenario is built on; the camera's
        // out-of-view staleness is `dynaplan_memory::sight::tests::memory_notices_an_object_
        // gone_from_a_place_in_view_and_not_out_of_view`.
        memory: dynaplan_agents::context::MemoryConfig {
            observability: dynaplan_agents::context::Observability::Room,
            ..Default::default()
        },
        setup: AppSetup::new(move |app| {
            app.insert_resource(reloc.clone());
            app.add_systems(
                bevy_app::Update,
                // After DynaPerturb's own world changes (the order must be stated).
                relocate
                    .in_set(EpisodeSystems::PerturbWorld)
                    .after(dynaplan_perturb::perturb_world),
            );
        }),
        ..Default::default()
    };
    let r = run(&lib, &cfg, |_| {}).unwrap().remove(0);
    let steps: Vec<_> = r
        .steps
        .iter()
        .map(|s| (s.action.clone(), s.status))
        .collect();
    assert!(
        r.steps[..3].iter().all(|s| s.status != Status::Failure),
        "{steps:?}"
    );
    let c = &r.contexts;
    let room_name = &es.scene.rooms[home].name;
    // Step 0: seen on its support.
    assert_eq!(entry(&c[0], &x)["last_seen_step"], 0);
    assert!(has(&c[0], &x, "ontop", &support));
    // Steps 2 and 3 were decided from another room, after the relocation: the old entry stays.
    for ctx in &c[1..3] {
        assert_ne!(ctx.json["scene_graph"]["agent"]["room"], *room_name);
        let e = entry(ctx, &x);
        assert_eq!(e["last_seen_step"], 0, "step {}", ctx.step);
        assert_eq!(e["room"], *room_name);
        assert!(has(ctx, &x, "ontop", &support), "step {}", ctx.step);
        assert!(!has(ctx, &x, "ontop", &floor));
    }
    // Back home (step 3): seen where it is now.
    let ctx = &c[3];
    assert_eq!(ctx.json["scene_graph"]["agent"]["room"], *room_name);
    assert_eq!(entry(ctx, &x)["last_seen_step"], 3);
    assert!(has(ctx, &x, "ontop", &floor), "{}", ctx.json["scene_graph"]);
    assert!(!has(ctx, &x, "ontop", &support));
}
