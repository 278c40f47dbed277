//! Recording hand-built episodes through the plugin and reading them back.

use super::*;
use bevy_app::App;
use dynaplan_core::episode::{InEpisode, Phase, StepLog};
use dynaplan_core::exchange::SavedContext;
use dynaplan_core::kb::Abilities;
use dynaplan_core::primitive::Reason;
use dynaplan_core::state::{ObjDyn, SimState};
use dynaplan_core::trajectory::{
    GuardMode, GuardReview, PerturbEvent, PerturbLevel, TriggerCategory,
};
use std::sync::Arc;

const PNG: &[u8] = b"\x89PNG\r\n\x1a\nnot really an image";

/// An episode whose planner asks a chat model (its exchanges are published each step).
#[derive(Component)]
struct AsksModel;

fn app(path: &Path) -> App {
    let mut app = App::new();
    app.add_plugins(RecordPlugin {
        path: path.to_path_buf(),
        meta: serde_json::json!({"command": "test", "episodes": 2}),
        carry: None,
    });
    app
}

/// An episode with a movable apple, a fixture table, a floor and two links.
fn spawn(world: &mut World, index: u64, openai: bool) -> Entity {
    let init = SimState {
        objs: vec![
            ObjDyn {
                pose: Pose::at(1.0, 0.0, 0.85),
                state: ObjectState::ambient(),
            },
            ObjDyn {
                pose: Pose::at(1.0, 0.0, 0.4),
                state: ObjectState::ambient(),
            },
            ObjDyn {
                pose: Pose::at(0.0, 0.0, -0.05),
                state: ObjectState::ambient(),
            },
        ],
        robot: RobotState {
            x: 0.0,
            y: 0.0,
            yaw: 0.0,
            held: None,
        },
        ticks: 0,
    };
    let mut e = world.spawn((
        Episode {
            index,
            run_seed: 7,
            combo: 3,
            step: 0,
            ticks: 0,
            max_steps: 12,
            phase: Phase::NeedsDecision,
            consecutive_parse_failures: 0,
            end: None,
            success: false,
        },
        StepLog::default(),
        InitialState(init.clone()),
        init.robot,
        ContextLog::default(),
    ));
    if openai {
        e.insert(AsksModel);
    }
    let ep = e.id();
    let objs = [
        ("apple.n.01_1", "apple.n.01", ObjKind::Movable, 0.04),
        ("table.n.02_1", "table.n.02", ObjKind::Fixture, 0.4),
        ("floor.n.01_1", "floor.n.01", ObjKind::Floor, 0.05),
    ];
    for (i, (name, synset, kind, h)) in objs.into_iter().enumerate() {
        world.spawn((
            InEpisode(ep),
            ObjectInfo {
                index: i as u16,
                name: name.into(),
                synset: synset.into(),
                abilities: Arc::new(Abilities::default()),
                kind,
                half: Vec3::new(h, h, h),
            },
            WorldPose(init.objs[i].pose),
            init.objs[i].state,
        ));
    }
    for (name, z) in [("torso", 1.0), ("head", 1.5)] {
        let offset = Vec3::new(0.0, 0.0, z);
        world.spawn((
            InEpisode(ep),
            RobotLink {
                name: name.into(),
                offset,
                half: Vec3::new(0.1, 0.1, 0.1),
            },
            WorldPose(link_pose(&init.robot, offset)),
        ));
    }
    ep
}

fn guard_review() -> GuardReview {
    GuardReview {
        mode: GuardMode::Prevention,
        triggered: true,
        decision_type: GuardDecision::Replace,
        risk_type: Some("precondition".into()),
        category: Some(TriggerCategory::FeasibilityPrecondition),
        diagnosis: "the fridge is closed".into(),
        reasoning: "open it first".into(),
        suggested_action: Some("OPEN(fridge.n.01_1)".into()),
        proposed_action: "PLACE_INSIDE(apple.n.01_1, fridge.n.01_1)".into(),
        backend: "builtin".into(),
        fault: false,
        detour: false,
    }
}

fn perturbation() -> PerturbEvent {
    PerturbEvent {
        noise_type: "object_relocation".into(),
        applied_stage: PerturbStage::Before,
        level: PerturbLevel::Environment,
        params: [("object".to_string(), "apple.n.01_1".to_string())].into(),
        summary: "moved the apple".into(),
        chosen_by: "sampler".into(),
        oracle_steps: Some([5, 7]),
    }
}

/// Execute a fake step on `ep`: a context, a reply (openai), the record, moved poses.
fn step(world: &mut World, ep: Entity, guard: bool, perturb: bool) {
    let n = world.get::<Episode>(ep).unwrap().step + 1;
    let index = world.get::<Episode>(ep).unwrap().index;
    world
        .get_mut::<ContextLog>(ep)
        .unwrap()
        .0
        .push(SavedContext {
            step: n,
            json: serde_json::json!({"task_instruction": "put the apple away", "n": n}),
            semantic_map: Some([PNG, &[n as u8, 1]].concat()),
            egocentric: (n % 2 == 1).then(|| [PNG, &[n as u8, 2]].concat()),
        });
    if world.get::<AsksModel>(ep).is_some() {
        let request = serde_json::json!({"model": "m", "system": "sys", "user": format!("ctx {n}"), "images": []});
        world.write_message(AgentExchange {
            episode: index,
            step: n,
            role: ExchangeRole::Planner {
                request: Some(request),
            },
            reply: format!("{{\"primitive\": \"WAIT\", \"n\": {n}}}"),
            cached: false,
        });
    }
    let failed = n == 2;
    world.get_mut::<StepLog>(ep).unwrap().0.push(StepRecord {
        step: n,
        action: "NAVIGATE_TO(apple.n.01_1)".into(),
        primitive: "NAVIGATE_TO".into(),
        args: vec!["apple.n.01_1".into()],
        status: if failed {
            Status::Failure
        } else {
            Status::Success
        },
        reason: failed.then_some(Reason::OutOfRange),
        message: if failed {
            "apple.n.01_1 is out of reach".into()
        } else {
            String::new()
        },
        unmet: None,
        injected: false,
        rationale: "go there".into(),
        confidence: 0.75,
        source: "belief".into(),
        goal_satisfied: false,
        progress: 0.5,
        ticks: 10,
        state_hash: format!("{:016x}", 0xabc000 + index * 100 + n as u64),
        perturbations: if perturb {
            vec![perturbation()]
        } else {
            vec![]
        },
        guard: guard.then(guard_review),
    });
    let mut e = world.get_mut::<Episode>(ep).unwrap();
    e.step = n;
    let members = world.get::<EpisodeMembers>(ep).unwrap().entities()[0];
    world.get_mut::<WorldPose>(members).unwrap().0 = Pose::at(1.0, 0.1 * n as f32, 0.85);
    let mut r = world.get_mut::<RobotState>(ep).unwrap();
    r.x += 0.5;
    r.held = Some(0);
}

fn trajectory(world: &World, ep: Entity) -> Trajectory {
    let e = world.get::<Episode>(ep).unwrap();
    let steps = world.get::<StepLog>(ep).unwrap().0.clone();
    Trajectory {
        episode: e.index,
        seed: e.run_seed,
        task: "store_apple".into(),
        family: "storage".into(),
        scene: "kitchen".into(),
        scene_variant: None,
        red_agent: None,
        perturb_slots: None,
        combo: e.combo,
        split: None,
        regime: None,
        planner: "belief".into(),
        stage: None,
        success: true,
        end: Some(dynaplan_core::episode::EndReason::Done),
        num_steps: e.step,
        reference_length: 4,
        horizon_length: 3,
        // Not a short decimal: the summary must carry it bit for bit.
        goal_progress: 2.0 / 3.0,
        safety: vec![],
        agent: None,
        guard_agent: None,
        ground_error: None,
        diagnosis: None,
        steps,
    }
}

/// The episode ended: the runner calls `episode_finished`, then despawns it.
fn end(app: &mut App, ep: Entity) -> Trajectory {
    let t = trajectory(app.world(), ep);
    episode_finished(app.world_mut(), &t);
    app.world_mut().despawn(ep);
    t
}

fn file_len(path: &Path) -> u64 {
    std::fs::metadata(path).unwrap().len()
}

#[test]
fn steps_contexts_replies_and_summaries_read_back() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sub/dir/run.mcap");
    let mut app = app(&path);
    let a = spawn(app.world_mut(), 0, true);
    let b = spawn(app.world_mut(), 1, false);
    app.update(); // both appear, no steps yet
    step(app.world_mut(), a, true, false);
    step(app.world_mut(), b, false, true);
    app.update();
    app.update(); // nothing new: nothing written twice
    step(app.world_mut(), a, false, true);
    app.update();
    step(app.world_mut(), a, false, false);
    app.update();
    let ta = end(&mut app, a);
    step(app.world_mut(), b, false, false);
    app.update();
    let tb = end(&mut app, b);
    let stats = finish(app.world_mut()).unwrap();
    assert_eq!(stats.episodes, 2);
    assert_eq!(stats.bytes, file_len(&path));

    let log = read_log(&path).unwrap();
    assert!(!log.truncated);
    assert_eq!(log.messages, stats.messages);
    assert_eq!(log.channels.len() as u64, stats.channels);
    assert_eq!(
        log.meta,
        serde_json::json!({"command": "test", "episodes": 2})
    );
    assert_eq!(log.format.get("version").map(String::as_str), Some("1"));
    // Summaries: sorted by episode, byte-exact.
    assert_eq!(log.trajectories(), vec![&ta, &tb]);
    assert_eq!(log.episodes[0].json, serde_json::to_string(&ta).unwrap());
    assert_eq!(
        log.trajectories_jsonl(),
        format!(
            "{}\n{}\n",
            serde_json::to_string(&ta).unwrap(),
            serde_json::to_string(&tb).unwrap()
        )
    );
    // Counts per channel.
    let count = |t: &str| log.count(t);
    assert_eq!(count("/episodes"), 2);
    assert_eq!(count("/ep/000000/start"), 1);
    assert_eq!(count("/ep/000000/step"), 3);
    assert_eq!(count("/ep/000000/tf"), 4, "initial poses + one per step");
    assert_eq!(count("/ep/000000/scene"), 4);
    assert_eq!(count("/ep/000000/log"), 3 + 2, "start, steps, end");
    assert_eq!(count("/ep/000000/context"), 3);
    assert_eq!(count("/ep/000000/image/semantic_map"), 3);
    assert_eq!(count("/ep/000000/image/egocentric"), 2, "odd steps only");
    assert_eq!(count("/ep/000000/agent"), 3);
    assert_eq!(count("/ep/000000/guard"), 1);
    assert_eq!(count("/ep/000000/perturbation"), 1);
    assert_eq!(count("/ep/000001/step"), 2);
    assert_eq!(count("/ep/000001/perturbation"), 1);
    assert!(
        log.channel("/ep/000001/agent").is_none(),
        "no openai planner"
    );
    assert!(log.channel("/ep/000001/guard").is_none(), "created lazily");
    let total: u64 = log.channels.iter().map(|c| c.messages).sum();
    assert_eq!(total, log.messages);
    // Schema names and episode metadata of the channels.
    let schema = |t: &str| log.channel(t).unwrap().schema.as_str();
    assert_eq!(schema("/ep/000000/tf"), "foxglove.FrameTransforms");
    assert_eq!(schema("/ep/000000/scene"), "foxglove.SceneUpdate");
    assert_eq!(schema("/ep/000000/log"), "foxglove.Log");
    assert_eq!(
        schema("/ep/000000/image/semantic_map"),
        "foxglove.CompressedImage"
    );
    assert_eq!(schema("/ep/000000/step"), "dynaplan.Step");
    assert_eq!(schema("/ep/000000/agent"), "dynaplan.AgentExchange");
    assert_eq!(schema("/episodes"), "dynaplan.Episode");
    assert_eq!(log.channel("/ep/000001/tf").unwrap().episode, Some(1));
    assert_eq!(log.channel("/episodes").unwrap().episode, None);
    for c in &log.channels {
        assert_eq!(c.message_encoding, "json");
    }
    // Step records and hashes.
    assert_eq!(log.steps[&0], ta.steps);
    assert_eq!(log.steps[&1], tb.steps);
    let init_hash = {
        // Same initial state for both episodes.
        let s = SimState {
            objs: vec![
                ObjDyn {
                    pose: Pose::at(1.0, 0.0, 0.85),
                    state: ObjectState::ambient(),
                },
                ObjDyn {
                    pose: Pose::at(1.0, 0.0, 0.4),
                    state: ObjectState::ambient(),
                },
                ObjDyn {
                    pose: Pose::at(0.0, 0.0, -0.05),
                    state: ObjectState::ambient(),
                },
            ],
            ..Default::default()
        };
        format!("{:016x}", s.digest())
    };
    let hashes: Vec<(u32, String)> = std::iter::once((0, init_hash))
        .chain(ta.steps.iter().map(|s| (s.step, s.state_hash.clone())))
        .collect();
    assert_eq!(log.state_hashes[&0], hashes);
    assert_eq!(log.starts[&1].combo, 3);
    assert_eq!(log.starts[&1].seed, 7);
    assert_eq!(log.starts[&1].max_steps, 12);
    // Contexts with their images, keyed by the step they led to.
    let c2 = &log.contexts[&(0, 2)];
    assert_eq!(c2.json["n"], 2);
    assert_eq!(
        c2.semantic_map.as_deref(),
        Some(&[PNG, &[2, 1]].concat()[..])
    );
    assert_eq!(c2.egocentric, None);
    assert_eq!(
        log.contexts[&(0, 3)].egocentric.as_deref(),
        Some(&[PNG, &[3, 2]].concat()[..])
    );
    assert_eq!(log.contexts.len(), 5);
    // Replies and requests keyed by the step they proposed.
    assert_eq!(log.replies.len(), 3);
    assert_eq!(log.replies[&(0, 1)], "{\"primitive\": \"WAIT\", \"n\": 1}");
    assert_eq!(log.requests[&(0, 3)]["user"], "ctx 3");
    assert!(log.unfinished().is_empty());

    // Images can be skipped.
    let lean = read_log_with(
        &path,
        &ReadOptions {
            images: false,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(lean.contexts[&(0, 2)].semantic_map, None);
    assert_eq!(lean.messages, log.messages);
}

/// Decode a message of `topic` at `step`-time from the raw file with the mcap crate alone.
fn raw_messages(path: &Path, topic: &str) -> Vec<(u64, serde_json::Value)> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == topic)
        .map(|m| (m.log_time, serde_json::from_slice(&m.data).unwrap()))
        .collect()
}

#[test]
fn foxglove_messages_follow_the_step_clock_and_draw_the_scene() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let mut app = app(&path);
    let a = spawn(app.world_mut(), 4, false);
    step(app.world_mut(), a, false, false); // step 1 runs in the tick the episode appears
    app.update();
    step(app.world_mut(), a, false, false);
    app.update();
    end(&mut app, a);
    finish(app.world_mut()).unwrap();

    let tf = raw_messages(&path, "/ep/000004/tf");
    assert_eq!(
        tf.iter().map(|m| m.0).collect::<Vec<_>>(),
        vec![0, STEP_NS, 2 * STEP_NS]
    );
    let t0 = &tf[0].1["transforms"];
    // Robot base, then 3 objects and 2 links, all children of the episode frame.
    assert_eq!(t0.as_array().unwrap().len(), 6);
    assert!(
        t0.as_array()
            .unwrap()
            .iter()
            .all(|t| t["parent_frame_id"] == "ep000004")
    );
    assert_eq!(t0[1]["child_frame_id"], "ep000004/obj/apple.n.01_1");
    // Step 0 shows the grounded initial pose, not the pose after step 1.
    assert_eq!(t0[1]["translation"]["y"], 0.0);
    let y1 = tf[1].1["transforms"][1]["translation"]["y"]
        .as_f64()
        .unwrap();
    assert!((y1 - 0.1).abs() < 1e-6, "pose after step 1: {y1}");
    assert_eq!(tf[2].1["transforms"][0]["translation"]["x"], 1.0);
    assert_eq!(tf[1].1["transforms"][0]["timestamp"]["sec"], 1);

    let scene = raw_messages(&path, "/ep/000004/scene");
    let ents = scene[0].1["entities"].as_array().unwrap();
    assert_eq!(ents.len(), 5);
    let apple = &ents[0];
    assert_eq!(apple["id"], "obj/apple.n.01_1");
    assert_eq!(apple["frame_id"], "ep000004");
    assert_eq!(
        apple["cubes"][0]["size"]["x"].as_f64().unwrap(),
        0.08f32 as f64
    );
    assert_eq!(apple["texts"][0]["text"], "apple.n.01_1");
    // Held objects are drawn yellow.
    let held = &scene[1].1["entities"][0]["cubes"][0]["color"];
    assert_eq!(
        (held["r"].as_f64(), held["b"].as_f64()),
        (Some(1.0), Some(0.1))
    );
    assert_eq!(ents[3]["id"], "robot/torso");

    let logs = raw_messages(&path, "/ep/000004/log");
    assert_eq!(logs.len(), 4);
    assert_eq!(logs[2].1["level"], level::ERROR);
    assert!(
        logs[2].1["message"]
            .as_str()
            .unwrap()
            .contains("Failure OUT_OF_RANGE: apple.n.01_1 is out of reach"),
        "{}",
        logs[2].1
    );
    assert_eq!(logs[3].0, 2 * STEP_NS + END_OFFSET_NS);

    let ctx = raw_messages(&path, "/ep/000004/context");
    assert_eq!(
        ctx.iter().map(|m| m.0).collect::<Vec<_>>(),
        vec![DECISION_OFFSET_NS, STEP_NS + DECISION_OFFSET_NS]
    );
    let img = raw_messages(&path, "/ep/000004/image/semantic_map");
    assert_eq!(img[1].0, ctx[1].0, "an image shares its context's time");
    assert_eq!(img[1].1["format"], "png");
}

#[test]
fn decision_times_map_back_to_their_step() {
    for n in 1..50 {
        assert_eq!(step_of_decision_time(decision_time(n)), n);
        assert!(decision_time(n) > outcome_time(n - 1));
        assert!(decision_time(n) < outcome_time(n));
        assert!(end_time(n) < outcome_time(n + 1));
    }
}

/// Run a fixed scenario; returns the file length right after each `episode_finished` and the
/// finished trajectories. With `kill`, the recorder is leaked instead of finished (a killed
/// process: nothing buffered in memory reaches the file).
fn scenario(path: &Path, kill: bool) -> (Vec<u64>, Vec<Trajectory>) {
    let mut app = app(path);
    let a = spawn(app.world_mut(), 0, true);
    let b = spawn(app.world_mut(), 1, false);
    let c = spawn(app.world_mut(), 2, false);
    let mut sizes = vec![];
    let mut trajs = vec![];
    for _ in 0..3 {
        for e in [a, b, c] {
            step(app.world_mut(), e, true, true);
        }
        app.update();
    }
    trajs.push(end(&mut app, b));
    sizes.push(file_len(path));
    step(app.world_mut(), a, false, false);
    step(app.world_mut(), c, false, false);
    app.update();
    trajs.push(end(&mut app, a));
    sizes.push(file_len(path));
    // Episode 2 goes on for a while and never finishes.
    for _ in 0..4 {
        step(app.world_mut(), c, false, false);
        app.update();
    }
    if kill {
        let rec = app.world_mut().remove_resource::<Recorder>().unwrap();
        std::mem::forget(rec);
    } else {
        trajs.push(end(&mut app, c));
        sizes.push(file_len(path));
        finish(app.world_mut()).unwrap();
    }
    (sizes, trajs)
}

#[test]
fn a_killed_run_keeps_every_finished_episode() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("killed.mcap");
    let (sizes, trajs) = scenario(&path, true);
    let err = read_log(&path).unwrap_err().to_string();
    assert!(err.contains("not a complete log"), "{err}");
    let log = read_log_partial(&path).unwrap();
    assert!(log.truncated);
    assert_eq!(log.trajectories(), vec![&trajs[1], &trajs[0]]);
    assert_eq!(log.meta["command"], "test");
    // Episode 2 started before the last flush, and its steps up to then are there too.
    assert_eq!(log.unfinished(), vec![2]);
    assert_eq!(log.steps[&2].len(), 4);
    assert_eq!(log.steps[&0], trajs[1].steps);
    // The reader stops where the last flush left the file; after it come only the opening
    // bytes of a chunk the writer never finished.
    assert_eq!(log.valid_bytes, *sizes.last().unwrap());
    assert!(file_len(&path) - log.valid_bytes < 100);
}

#[test]
fn truncation_anywhere_after_a_finished_episode_keeps_it() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("full.mcap");
    let (sizes, trajs) = scenario(&path, false);
    let bytes = std::fs::read(&path).unwrap();
    let cut_path = dir.path().join("cut.mcap");
    let mut cuts: Vec<u64> = (0..bytes.len() as u64).step_by(61).collect();
    for &s in &sizes {
        cuts.extend([s - 1, s, s + 1]);
    }
    for cut in cuts {
        let cut = cut.min(bytes.len() as u64 - 1);
        std::fs::write(&cut_path, &bytes[..cut as usize]).unwrap();
        // Episodes whose flush completed before the cut must be there; the next one may be
        // too when the cut falls after its chunk but inside the message indexes that follow.
        let must = sizes.iter().filter(|&&s| s <= cut).count();
        let log = match read_log_partial(&cut_path) {
            Ok(log) => log,
            // Not even a complete header record.
            Err(_) if cut < 8 + 9 + 29 => continue,
            Err(e) => panic!("cut at {cut}: {e}"),
        };
        assert!(
            log.truncated,
            "cut at {cut} of {}: {:?}",
            bytes.len(),
            log.damage
        );
        let got = log.episodes.len();
        assert!(
            got == must || (got == must + 1 && cut > sizes[..must].last().copied().unwrap_or(0)),
            "cut at {cut}: {got} episodes, {must} finished before the cut"
        );
        let mut want: Vec<&Trajectory> = trajs[..got].iter().collect();
        want.sort_by_key(|t| t.episode);
        assert_eq!(log.trajectories(), want, "cut at {cut} of {}", bytes.len());
        if sizes.contains(&cut) {
            assert_eq!(got, must, "a cut right after a flush");
        }
        assert!(
            read_log(&cut_path).is_err(),
            "strict read of a cut at {cut}"
        );
    }
    // The whole file reads strictly and is not truncated.
    let log = read_log(&path).unwrap();
    assert!(!log.truncated);
    assert_eq!(log.episodes.len(), 3);
    let tolerant = read_log_partial(&path).unwrap();
    assert!(!tolerant.truncated);
    assert_eq!(tolerant.messages, log.messages);
}

#[test]
fn the_same_run_writes_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let p1 = dir.path().join("a.mcap");
    let p2 = dir.path().join("b.mcap");
    scenario(&p1, false);
    scenario(&p2, false);
    assert_eq!(std::fs::read(&p1).unwrap(), std::fs::read(&p2).unwrap());
}

#[test]
fn an_unwritable_path_is_reported_by_finish() {
    let dir = tempfile::tempdir().unwrap();
    let blocker = dir.path().join("file");
    std::fs::write(&blocker, b"x").unwrap();
    let mut app = app(&blocker.join("run.mcap"));
    assert!(record_error(app.world_mut()).is_some());
    let a = spawn(app.world_mut(), 0, false);
    step(app.world_mut(), a, false, false);
    app.update();
    end(&mut app, a);
    let err = finish(app.world_mut()).unwrap_err();
    assert!(matches!(err, RecordError::Io { .. }), "{err}");
}

#[test]
fn finish_without_a_recorder_is_a_no_op() {
    let mut world = World::new();
    assert_eq!(finish(&mut world).unwrap().messages, 0);
}

mod resume;

/// Byte offsets of the `uncompressed_size` field of every chunk record of an MCAP file.
fn chunk_size_fields(bytes: &[u8]) -> Vec<usize> {
    let mut out = vec![];
    let mut at = 8;
    while at + 9 <= bytes.len() {
        let op = bytes[at];
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        if op == 0x06 {
            // Chunk body: message_start_time, message_end_time, then uncompressed_size.
            out.push(at + 9 + 16);
        }
        if op == 0x02 {
            break; // footer
        }
        at += 9 + len;
    }
    out
}

#[test]
fn a_bit_flip_in_a_chunk_header_is_a_clear_error_not_a_huge_allocation() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("full.mcap");
    scenario(&path, false);
    let bytes = std::fs::read(&path).unwrap();
    let fields = chunk_size_fields(&bytes);
    assert!(fields.len() >= 2, "{} chunks", fields.len());
    let bad = dir.path().join("flipped.mcap");
    for (i, &f) in fields.iter().enumerate() {
        // One bit high in the declared size: ~1e18 bytes (bit 59), and a moderate 2^40.
        for bit in [59u32, 40] {
            let mut b = bytes.clone();
            let size = u64::from_le_bytes(b[f..f + 8].try_into().unwrap()) ^ (1u64 << bit);
            b[f..f + 8].copy_from_slice(&size.to_le_bytes());
            std::fs::write(&bad, &b).unwrap();
            let e = read_log(&bad).unwrap_err().to_string();
            assert!(
                e.contains("bad chunk") && e.contains(&format!("declares {size} bytes")),
                "chunk {i}, bit {bit}: {e}"
            );
            // Tolerant readers keep the complete chunks before it and stop there.
            let log = read_log_partial(&bad).unwrap();
            assert!(log.truncated, "chunk {i}");
            assert!(finished_episodes(&bad).is_ok(), "chunk {i}");
        }
    }
}
