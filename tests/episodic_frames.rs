//! Episodic memory per the paper: with images on, each planner request carries, after the text,
//! the semantic map, the current first-person view and the first-person frames the last K steps
//! were decided from (oldest first, as listed in `attached_images`); SFT samples carry the same
//! images; `--no-episodic-memory` drops the frames.

mod support;
use dynaplan::runner::{PlannerKind, RunConfig, run};
use dynaplan_agents::context::MemoryConfig;
use dynaplan_llm::testing::RecordedRequest;
use serde_json::Value;
use support::*;

/// (text is first, image URLs in order) of a request's user turn.
fn parts(r: &RecordedRequest) -> (bool, Vec<String>) {
    let body = r.json().unwrap();
    let user = body["messages"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["role"] == "user")
        .unwrap()
        .clone();
    let parts = user["content"].as_array().unwrap();
    let text_first = parts[0]["type"] == "text";
    let urls = parts[1..]
        .iter()
        .map(|p| {
            assert_eq!(p["type"], "image_url");
            p["image_url"]["url"].as_str().unwrap().to_string()
        })
        .collect();
    (text_first, urls)
}

fn requests(memory: MemoryConfig) -> (Vec<RecordedRequest>, dynaplan::runner::EpisodeResult) {
    let lib = lib();
    let ci = combo(&lib, "cook_chicken");
    let server = plan_server(reference_plan(&lib, ci));
    let cfg = RunConfig {
        planner: PlannerKind::OpenAi(Box::new(client(&server.base_url()))),
        combos: Some(vec![ci]),
        memory,
        save_contexts: true,
        ..Default::default()
    };
    let r = run(&lib, &cfg, |_| {}).unwrap().remove(0);
    (server.requests(), r)
}

#[test]
fn requests_and_sft_samples_carry_the_last_k_first_person_frames() {
    let k = 3;
    let (reqs, r) = requests(MemoryConfig {
        k,
        ..Default::default()
    });
    assert!(r.success, "the reference plan solves it");
    assert!(reqs.len() >= 6);
    let all: Vec<(bool, Vec<String>)> = reqs.iter().map(parts).collect();
    for (i, (text_first, urls)) in all.iter().enumerate() {
        assert!(text_first, "request {i}: text first");
        let hist = i.min(k);
        assert_eq!(
            urls.len(),
            2 + hist,
            "request {i}: map, view, {hist} frames"
        );
        // Frame j is the current view (second image) of the request that decided that step.
        for (j, url) in urls[2..].iter().enumerate() {
            let from = i - hist + j;
            assert_eq!(
                url,
                &all[from].1[1],
                "request {i} frame {j} is step {}'s view",
                from + 1
            );
        }
        let ctx = context_of(&reqs[i]);
        let listed: Vec<&str> = ctx["attached_images"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_str().unwrap())
            .collect();
        assert_eq!(listed.len(), urls.len());
        for (j, l) in listed[2..].iter().enumerate() {
            assert_eq!(
                *l,
                format!("first-person view before step {}", i - hist + j + 1)
            );
        }
    }
    // SFT samples: the same images as files, in the same order.
    let samples = dynaplan::sft::episode_samples(
        &r,
        &dynaplan::sft::SftFormat::with_reasoning(dynaplan::sft::ReasoningMode::Field),
    );
    let files: std::collections::BTreeMap<_, _> = samples.images.iter().cloned().collect();
    for (i, line) in samples.messages.iter().enumerate() {
        let v: Value = serde_json::from_str(line).unwrap();
        let content = v["messages"][1]["content"].as_array().unwrap();
        assert_eq!(content[0]["type"], "text");
        let names: Vec<&str> = content[1..]
            .iter()
            .map(|p| p["image_url"]["url"].as_str().unwrap())
            .collect();
        assert_eq!(names.len(), 2 + i.min(k), "sample {i}");
        for n in &names {
            assert!(
                files.contains_key(n.strip_prefix("images/").unwrap()),
                "{n}"
            );
        }
        for (j, n) in names[2..].iter().enumerate() {
            let step = i - i.min(k) + j + 1;
            assert_eq!(*n, format!("images/ep{:06}_s{step:03}_view.png", r.episode));
        }
    }
}

#[test]
fn no_episodic_memory_drops_the_frames() {
    let (reqs, r) = requests(MemoryConfig {
        episodic: false,
        ..Default::default()
    });
    // (Without the history the scripted server cannot follow the plan; it repeats step 1.)
    assert!(reqs.len() >= 3);
    for (i, req) in reqs.iter().enumerate() {
        assert_eq!(parts(req).1.len(), 2, "request {i}: map and view only");
    }
    for line in dynaplan::sft::episode_samples(
        &r,
        &dynaplan::sft::SftFormat::with_reasoning(dynaplan::sft::ReasoningMode::Field),
    )
    .messages
    {
        let v: Value = serde_json::from_str(&line).unwrap();
        assert_eq!(v["messages"][1]["content"].as_array().unwrap().len(), 3);
    }
}
