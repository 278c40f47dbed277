//! Each memory switch visibly changes what the planner receives: no scene graph → null graph;
//! no episodic memory → empty histories; no semantic map → no map image; no images → neither.

mod support;
use dynaplan::runner::{PlannerKind, RunConfig, run};
use dynaplan_agents::context::MemoryConfig;
use support::*;

fn contexts(mut memory: MemoryConfig) -> Vec<dynaplan_agents::context::SavedContext> {
    // The room rule: with the camera (`observed`) `belief` does not solve this episode
    // (issue 29: its exploration visits rooms, and a visit no longer shows the whole room);
    // the switches are what this test is about.
    memory.observability = dynaplan_agents::context::Observability::Room;
    let lib = lib();
    let ci = combo(&lib, "store_milk");
    let cfg = RunConfig {
        planner: PlannerKind::Belief { noise: 0.0 },
        episodes: 1,
        combos: Some(vec![ci]),
        memory,
        save_contexts: true,
        ..Default::default()
    };
    let mut r = run(&lib, &cfg, |_| {}).unwrap();
    // Without the scene graph the context-only planner has to search and may run out of steps;
    // with it, it solves the task.
    if cfg.memory.scene_graph {
        assert!(r[0].success);
    }
    assert!(
        r[0].contexts.len() >= 3,
        "at least three steps were planned"
    );
    r.remove(0).contexts
}

#[test]
fn each_switch_changes_the_context() {
    let full = contexts(MemoryConfig::default());
    assert!(full.len() >= 3);
    let c = &full[2];
    assert!(c.json["scene_graph"].is_object());
    assert_eq!(
        c.json["execution_history_tail"].as_array().unwrap().len(),
        2
    );
    assert!(c.semantic_map.is_some() && c.egocentric.is_some());

    let no_graph = contexts(MemoryConfig {
        scene_graph: false,
        ..Default::default()
    });
    assert!(no_graph[2].json["scene_graph"].is_null());

    let no_epi = contexts(MemoryConfig {
        episodic: false,
        ..Default::default()
    });
    assert!(
        no_epi[2].json["execution_history_tail"]
            .as_array()
            .unwrap()
            .is_empty()
    );
    assert!(
        no_epi[2].json["execution_history_full"]
            .as_array()
            .unwrap()
            .is_empty()
    );

    let no_map = contexts(MemoryConfig {
        semantic_map: false,
        ..Default::default()
    });
    assert!(no_map[2].semantic_map.is_none() && no_map[2].egocentric.is_some());

    let no_img = contexts(MemoryConfig {
        images: false,
        ..Default::default()
    });
    assert!(no_img[2].semantic_map.is_none() && no_img[2].egocentric.is_none());

    let k2 = contexts(MemoryConfig {
        k: 1,
        ..Default::default()
    });
    assert_eq!(
        k2[2].json["execution_history_tail"]
            .as_array()
            .unwrap()
            .len(),
        1
    );
}
