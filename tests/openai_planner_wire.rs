//! `--planner openai` against a real HTTP server on 127.0.0.1: episodes complete, and every
//! request has the exact wire format (model, system + user messages, text and two PNG image
//! parts, response_format json_object, bearer key from the named environment variable).

mod support;
use support::*;

#[test]
fn episodes_complete_and_requests_have_the_wire_format() {
    let lib = lib();
    let ci = combo(&lib, "store_milk");
    let server = plan_server(reference_plan(&lib, ci));
    // SAFETY: tests in this binary do not read this variable concurrently.
    unsafe { std::env::set_var("DYNAPLAN_TEST_KEY_WIRE", "sk-test-123") };
    let mut cfg = client(&server.base_url());
    cfg.api_key_env = Some("DYNAPLAN_TEST_KEY_WIRE".into());
    let results = run_openai(&lib, cfg, vec![ci], 3);
    for r in &results {
        assert!(
            r.success,
            "episode {} failed: {:?}",
            r.episode,
            r.steps.last()
        );
        assert_eq!(r.planner, "openai:scripted-model");
        assert_eq!(r.agent.as_ref().unwrap().faults, 0);
    }
    let reqs = server.requests();
    let steps: usize = results.iter().map(|r| r.steps.len()).sum();
    assert_eq!(reqs.len(), steps, "one request per step");
    for q in &reqs {
        assert_eq!(q.path, "/v1/chat/completions");
        assert_eq!(q.header("authorization"), Some("Bearer sk-test-123"));
        let body = q.json().unwrap();
        assert_eq!(body["model"], "scripted-model");
        assert_eq!(body["response_format"]["type"], "json_object");
        let msgs = body["messages"].as_array().unwrap();
        assert_eq!(msgs[0]["role"], "system");
        assert!(
            msgs[0]["content"]
                .as_str()
                .unwrap()
                .contains("\"primitive\"")
        );
        assert_eq!(msgs[1]["role"], "user");
        let parts = msgs[1]["content"].as_array().unwrap();
        assert_eq!(parts[0]["type"], "text");
        let images: Vec<&str> = parts[1..]
            .iter()
            .map(|p| p["image_url"]["url"].as_str().unwrap())
            .collect();
        let tail = context_of(q)["execution_history_tail"]
            .as_array()
            .unwrap()
            .len();
        assert_eq!(
            images.len(),
            2 + tail.min(5),
            "semantic map, first-person view, then one episodic frame per step of the tail's \
             last K (the stepped tail can show up to 2K-1 steps)"
        );
        assert!(
            images
                .iter()
                .all(|u| u.starts_with("data:image/png;base64,"))
        );
        let ctx = context_of(q);
        for k in [
            "task_instruction",
            "goal_condition",
            "object_list",
            "object_abilities",
            "current_hand_state",
            "nearby_task_objects",
            "scene_graph",
            "execution_history_tail",
            "execution_history_full",
            "process_safety_obligations",
            "wash_rules",
            "required_wash_sources",
        ] {
            assert!(ctx.get(k).is_some(), "context lacks {k}");
        }
    }
}
