//! SFT export (SPEC §5, §7): context → target pairs in chat form, as OpenAI-style `messages`
//! JSONL and ShareGPT/LLaMA-Factory JSONL with `dataset_info.json`; images as files.
//!
//! One sample per executed step of a kept trajectory: the system prompt, the user turn with the
//! planner context JSON (and its images: semantic map, first-person view, then the episodic
//! frames of the history tail oldest first, as listed in the context's `attached_images`), and
//! the assistant turn with the approved-or-corrected
//! target `{"primitive", "args", "confidence", "rationale"}`. Samples carry an `id`
//! (`ep000012_s003`) so shard outputs merge into the order of one run.

use crate::runner::EpisodeResult;
use dynaplan_agents::openai::PLANNER_SYSTEM_PROMPT;
use dynaplan_core::prelude::*;
use serde_json::{Value, json};
use std::path::Path;

/// The assistant target of a step.
pub fn target_json(s: &StepRecord) -> Option<Value> {
    if s.primitive.is_empty() {
        return None;
    }
    Some(json!({
        "primitive": s.primitive,
        "args": s.args,
        "confidence": (s.confidence * 100.0).round() / 100.0,
        "rationale": s.rationale,
    }))
}

/// Lines of `messages.jsonl` and `sharegpt.jsonl` and the image files of one episode.
pub struct EpisodeSamples {
    pub messages: Vec<String>,
    pub sharegpt: Vec<String>,
    /// (file name under images/, PNG bytes)
    pub images: Vec<(String, Vec<u8>)>,
}

/// Build the samples of one episode (its contexts must have been saved).
pub fn episode_samples(r: &EpisodeResult) -> EpisodeSamples {
    let mut out = EpisodeSamples {
        messages: vec![],
        sharegpt: vec![],
        images: vec![],
    };
    for s in &r.steps {
        let Some(target) = target_json(s) else {
            continue;
        };
        let Some(ctx) = r.contexts.iter().find(|c| c.step == s.step) else {
            continue;
        };
        let id = format!("ep{:06}_s{:03}", r.episode, s.step);
        let mut files = vec![];
        for (kind, png) in [("map", &ctx.semantic_map), ("view", &ctx.egocentric)] {
            if let Some(png) = png {
                let name = format!("{id}_{kind}.png");
                out.images.push((name.clone(), png.clone()));
                files.push(format!("images/{name}"));
            }
        }
        // Episodic frames, oldest first: the views the tail's steps were decided from (each
        // step's own `_view.png`), as the planner received them.
        if ctx.egocentric.is_some() {
            for t in ctx.json["execution_history_tail"]
                .as_array()
                .into_iter()
                .flatten()
                .filter_map(|e| e["step"].as_u64())
            {
                let Some(png) = r
                    .contexts
                    .iter()
                    .find(|c| u64::from(c.step) == t)
                    .and_then(|c| c.egocentric.as_ref())
                else {
                    continue;
                };
                let name = format!("ep{:06}_s{t:03}_view.png", r.episode);
                if !out.images.iter().any(|(n, _)| *n == name) {
                    out.images.push((name.clone(), png.clone()));
                }
                files.push(format!("images/{name}"));
            }
        }
        let text = format!(
            "Current task context JSON:\n{}",
            serde_json::to_string(&ctx.json).expect("json")
        );
        let target = serde_json::to_string(&target).expect("json");
        let meta = json!({
            "episode": r.episode, "step": s.step, "task": r.task, "scene": r.scene,
            "stage": r.stage, "source": s.source,
            "guard": s.guard.as_ref().map(|g| g.decision_type),
            "perturbed": !s.perturbations.is_empty(),
        });
        let mut content = vec![json!({"type": "text", "text": text})];
        for f in &files {
            content.push(json!({"type": "image_url", "image_url": {"url": f}}));
        }
        out.messages.push(
            serde_json::to_string(&json!({
                "id": id,
                "messages": [
                    {"role": "system", "content": PLANNER_SYSTEM_PROMPT},
                    {"role": "user", "content": content},
                    {"role": "assistant", "content": target},
                ],
                "metadata": meta,
            }))
            .expect("json"),
        );
        let human = format!("{}{text}", "<image>".repeat(files.len()));
        out.sharegpt.push(
            serde_json::to_string(&json!({
                "id": id,
                "conversations": [
                    {"from": "system", "value": PLANNER_SYSTEM_PROMPT},
                    {"from": "human", "value": human},
                    {"from": "gpt", "value": target},
                ],
                "images": files,
            }))
            .expect("json"),
        );
    }
    out
}

/// `dataset_info.json` for LLaMA-Factory.
pub fn dataset_info(stage: u8) -> Value {
    json!({
        format!("dynaplan_stage{stage}"): {
            "file_name": "sharegpt.jsonl",
            "formatting": "sharegpt",
            "columns": {"messages": "conversations", "images": "images"},
            "tags": {
                "role_tag": "from", "content_tag": "value", "user_tag": "human",
                "assistant_tag": "gpt", "system_tag": "system"
            }
        }
    })
}

/// Write `DIR/sft/` for the kept episodes; returns the number of samples.
pub fn write_sft(dir: &Path, kept: &[&EpisodeResult], stage: u8) -> std::io::Result<usize> {
    let sft = dir.join("sft");
    let images = sft.join("images");
    std::fs::create_dir_all(&images)?;
    let mut messages = String::new();
    let mut sharegpt = String::new();
    let mut n = 0;
    for r in kept {
        let s = episode_samples(r);
        n += s.messages.len();
        for l in s.messages {
            messages.push_str(&l);
            messages.push('\n');
        }
        for l in s.sharegpt {
            sharegpt.push_str(&l);
            sharegpt.push('\n');
        }
        for (name, png) in s.images {
            std::fs::write(images.join(name), png)?;
        }
    }
    std::fs::write(sft.join("messages.jsonl"), messages)?;
    std::fs::write(sft.join("sharegpt.jsonl"), sharegpt)?;
    std::fs::write(
        sft.join("dataset_info.json"),
        serde_json::to_string_pretty(&dataset_info(stage)).expect("json") + "\n",
    )?;
    Ok(n)
}
