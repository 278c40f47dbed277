//! SFT export (SPEC §5, §7): context → target pairs in chat form, as OpenAI-style `messages`
//! JSONL and ShareGPT/LLaMA-Factory JSONL with `dataset_info.json`; images as files.
//!
//! One sample per supervised step of a kept trajectory: the system prompt, the user turn with
//! the planner context JSON as the live `openai` request writes it (same header, same
//! encoding), then its images in the live request's order, after the text: semantic map,
//! first-person view, then the episodic frames of the history tail oldest first, as listed in
//! the context's `attached_images`. `messages.jsonl` has every content as an array of parts
//! (`text`, `image_url` with a `file://` or `data:` URL) and an `images` column (the files);
//! `sharegpt.jsonl` has the text followed by one `<image>` per image, and the relative paths.
//! The assistant turn holds
//! the approved-or-corrected target, canonical JSON `{"primitive",
//! "args", "confidence", "rationale"}` (keys in that order, confidence rounded to 2 decimals),
//! or with `--reasoning think` a `<think>reasoning</think>` block before `{"primitive", "args",
//! "confidence"}`. Steps the privileged guard marked as detours (allowed, but no progress: e.g. a
//! random action) stay in the trajectory and are not targets. After a failed step the next
//! target's reasoning refers to the failure. Samples carry an `id` (`ep000012_s003`) so shard
//! outputs merge into the order of one run.

use crate::runner::EpisodeResult;
use dynaplan_core::prelude::*;
use serde::Serialize;
use serde_json::{Value, json};
use std::path::Path;

pub use crate::runner::{ImageUrls, ReasoningMode};

/// The layout of the SFT files.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SftFormat {
    /// Where targets carry their reasoning.
    pub reasoning: ReasoningMode,
    /// How `messages.jsonl` points at images.
    pub image_urls: ImageUrls,
    /// How the context JSON is written (as the live request writes it).
    pub encoding: dynaplan_agents::context::ContextEncoding,
    /// Absolute path of `sft/images/` (for `file://` URLs); `None` writes `images/NAME` paths
    /// relative to `sft/` instead.
    pub images_dir: Option<std::path::PathBuf>,
    /// The planner's system prompt of the run (with its plugin primitives); `None` is the
    /// prompt of the built-in primitives.
    pub system_prompt: Option<String>,
}

impl SftFormat {
    /// The format with reasoning `mode` and the defaults otherwise.
    pub fn with_reasoning(mode: ReasoningMode) -> Self {
        Self {
            reasoning: mode,
            ..Default::default()
        }
    }

    /// The system prompt the samples carry.
    fn system_prompt(&self) -> &str {
        static BUILTIN: std::sync::OnceLock<String> = std::sync::OnceLock::new();
        match &self.system_prompt {
            Some(p) => p,
            None => BUILTIN.get_or_init(|| {
                let mut reg = PrimitiveRegistry::default();
                dynaplan_skills::primitives::register_builtins(&mut reg);
                dynaplan_agents::openai::planner_system_prompt(&reg)
            }),
        }
    }

    /// The URL of image file `name` (under `sft/images/`) in `messages.jsonl`, and its entry
    /// in the `images` column.
    fn image_ref(&self, name: &str, png: &[u8]) -> (String, String) {
        let rel = format!("images/{name}");
        let path = match &self.images_dir {
            Some(d) => d.join(name).display().to_string(),
            None => rel.clone(),
        };
        match (self.image_urls, &self.images_dir) {
            (ImageUrls::Data, _) => (dynaplan_llm::ImagePng::new(png.to_vec()).data_url(), rel),
            (ImageUrls::File, Some(_)) => (file_url(&path), path),
            (ImageUrls::File, None) => (rel.clone(), rel),
        }
    }
}

/// A `messages.jsonl` line with the `file://` URLs and paths of images in folder `from`
/// pointing into folder `to` instead (`merge`).
pub fn rebase_images(line: &str, from: &Path, to: &Path) -> String {
    let (f, t) = (from.display().to_string(), to.display().to_string());
    line.replace(
        &format!("\"{}/", file_url(&f)),
        &format!("\"{}/", file_url(&t)),
    )
    .replace(&format!("\"{f}/"), &format!("\"{t}/"))
}

/// `file://` URL of an absolute path (bytes outside the unreserved set percent-encoded).
pub fn file_url(path: &str) -> String {
    let mut u = String::from("file://");
    for b in path.bytes() {
        if b.is_ascii_alphanumeric() || b"/-._~".contains(&b) {
            u.push(b as char);
        } else {
            u.push_str(&format!("%{b:02X}"));
        }
    }
    u
}

/// The JSON answer of a target, keys in the planner prompt's order.
#[derive(Serialize)]
struct Answer<'a> {
    primitive: &'a str,
    args: &'a [String],
    confidence: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    rationale: Option<&'a str>,
}

/// A confidence as a target prints it: an f64 rounded to 2 decimals (an f32 0.9 is 0.9, not
/// 0.8999999761581421).
pub fn target_confidence(c: f32) -> f64 {
    ((c as f64) * 100.0).round() / 100.0
}

/// Whether `text` refers to the failed step `failed`: it names the failed call or quotes its
/// message.
pub fn refers_to_failure(text: &str, failed: &StepRecord) -> bool {
    let msg = failed.message.trim().trim_end_matches('.');
    (!failed.action.is_empty() && text.contains(&failed.action))
        || (!msg.is_empty() && text.contains(msg))
}

/// The observable statement of a failed step (its call and the message the planner read).
pub fn failure_sentence(failed: &StepRecord) -> String {
    let msg = failed.message.trim().trim_end_matches('.');
    if failed.action.is_empty() {
        format!("The last output could not be used as an action ({msg}).")
    } else {
        format!("The last action {} failed ({msg}).", failed.action)
    }
}

/// The reasoning a step's target carries (`failed`: the failed step before it that no target
/// has answered yet). Guard replacements carry the guard's diagnosis (their rationale). After a
/// failure the reasoning refers to it: the executed proposal's rationale if it does, else the
/// guard's reflection, else the failure stated before the rationale.
pub fn target_reasoning(failed: Option<&StepRecord>, s: &StepRecord) -> String {
    // A learned policy's printout ("policy head: …") is not reasoning an observer could
    // follow: the guard's reasoning (built from the context and the feedback) stands in for it,
    // else nothing beyond the failure and the call.
    let printout = is_printout(s);
    let own = if printout {
        match &s.guard {
            Some(g) if g.decision_type == GuardDecision::Allow && !g.reasoning.is_empty() => {
                g.reasoning.trim()
            }
            _ => "",
        }
    } else {
        s.rationale.trim()
    };
    let fallback;
    let own = if own.is_empty() && printout {
        fallback = format!("Next: {}.", s.action);
        fallback.as_str()
    } else {
        own
    };
    let Some(failed) = failed.filter(|p| p.status == Status::Failure) else {
        return own.to_string();
    };
    if refers_to_failure(own, failed) {
        return own.to_string();
    }
    if let Some(g) = &s.guard
        && refers_to_failure(&g.reasoning, failed)
    {
        return g.reasoning.trim().to_string();
    }
    let head = failure_sentence(failed);
    if own.is_empty() {
        head
    } else {
        format!("{head} {own}")
    }
}

/// Whether a step is a supervised target: an executed call that the privileged guard did not
/// mark as a detour (an allowed proposal that brings the task no closer), that is not one of
/// `belief`'s random noise actions, and that did not genuinely fail (a call the world refused
/// is no answer to learn; a call that failed only because a perturbation made it fail was the
/// right decision from its context and stays). Such steps stay in the trajectory; they are only
/// left out of the SFT set.
pub fn is_target(s: &StepRecord) -> bool {
    !s.primitive.is_empty()
        && !s.guard.as_ref().is_some_and(|g| g.detour)
        && s.source != dynaplan_agents::belief::NOISE_SOURCE
        && (s.status != Status::Failure || s.injected)
}

/// Whether a step's rationale is a learned policy's printout rather than reasoning (the
/// `model:` planner writes its head's choices and probabilities).
pub fn is_printout(s: &StepRecord) -> bool {
    s.source.starts_with("model:") || s.rationale.trim_start().starts_with("policy head:")
}

/// The assistant target of step `s` (`failed`: as for [`target_reasoning`]), as the text the
/// model is trained to write: canonical JSON (fixed key order, confidence to 2 decimals), with
/// the reasoning in its `rationale` field or in a think block before it. None if the step is
/// not a target ([`is_target`]).
pub fn target_text(
    failed: Option<&StepRecord>,
    s: &StepRecord,
    mode: ReasoningMode,
) -> Option<String> {
    if !is_target(s) {
        return None;
    }
    let reasoning = target_reasoning(failed, s);
    let answer = |rationale| {
        serde_json::to_string(&Answer {
            primitive: &s.primitive,
            args: &s.args,
            confidence: target_confidence(s.confidence),
            rationale,
        })
        .expect("json")
    };
    Some(match mode {
        ReasoningMode::Field => answer(Some(&reasoning)),
        ReasoningMode::Think => format!("<think>\n{reasoning}\n</think>\n\n{}", answer(None)),
    })
}

/// The assistant target of a step as JSON (field mode), or None if it is not a target.
pub fn target_json(failed: Option<&StepRecord>, s: &StepRecord) -> Option<Value> {
    target_text(failed, s, ReasoningMode::Field).map(|t| serde_json::from_str(&t).expect("json"))
}

/// Lines of `messages.jsonl` and `sharegpt.jsonl` and the image files of one episode.
pub struct EpisodeSamples {
    pub messages: Vec<String>,
    pub sharegpt: Vec<String>,
    /// (file name under images/, PNG bytes)
    pub images: Vec<(String, Vec<u8>)>,
}

/// Build the samples of one episode (its contexts must have been saved).
pub fn episode_samples(r: &EpisodeResult, format: &SftFormat) -> EpisodeSamples {
    let mut out = EpisodeSamples {
        messages: vec![],
        sharegpt: vec![],
        images: vec![],
    };
    let text_part = |t: &str| json!([{"type": "text", "text": t}]);
    let system = format.system_prompt();
    // The latest failed step no target has answered yet (a detour in between is skipped).
    let mut failed: Option<&StepRecord> = None;
    for s in &r.steps {
        let target = target_text(failed, s, format.reasoning);
        if target.is_some() {
            failed = None;
        }
        if s.status == Status::Failure {
            failed = Some(s);
        }
        let Some(target) = target else {
            continue;
        };
        let Some(ctx) = r.contexts.iter().find(|c| c.step == s.step) else {
            continue;
        };
        let id = format!("ep{:06}_s{:03}", r.episode, s.step);
        // (file name under images/, PNG bytes), in the live request's order.
        let files = sample_images(r, ctx, &id, &mut out.images);
        let text = dynaplan_agents::context::request_text(&ctx.json, format.encoding);
        let meta = json!({
            "episode": r.episode, "step": s.step, "task": r.task, "scene": r.scene,
            "stage": r.stage, "source": s.source,
            "guard": s.guard.as_ref().map(|g| g.decision_type),
            "perturbed": !s.perturbations.is_empty(),
        });
        // Text first, then the images: the live request's layout.
        let mut content = vec![json!({"type": "text", "text": text})];
        let mut images = vec![];
        for (name, png) in &files {
            let (url, path) = format.image_ref(name, png);
            content.push(json!({"type": "image_url", "image_url": {"url": url}}));
            images.push(path);
        }
        out.messages.push(
            serde_json::to_string(&json!({
                "id": id,
                "messages": [
                    {"role": "system", "content": text_part(system)},
                    {"role": "user", "content": content},
                    {"role": "assistant", "content": text_part(&target)},
                ],
                "images": images,
                "metadata": meta,
            }))
            .expect("json"),
        );
        let human = format!("{text}{}", "<image>".repeat(files.len()));
        let rel: Vec<String> = files.iter().map(|(n, _)| format!("images/{n}")).collect();
        out.sharegpt.push(
            serde_json::to_string(&json!({
                "id": id,
                "conversations": [
                    {"from": "system", "value": system},
                    {"from": "human", "value": human},
                    {"from": "gpt", "value": target},
                ],
                "images": rel,
            }))
            .expect("json"),
        );
    }
    out
}

/// The images of the sample of context `ctx` (named after sample `id`), in the live request's
/// order: its semantic map and view, then the episodic frames of the tail's steps (each step's
/// own view), oldest first. Images not yet in `images` are added there.
fn sample_images<'r>(
    r: &'r EpisodeResult,
    ctx: &'r dynaplan_agents::context::SavedContext,
    id: &str,
    images: &mut Vec<(String, Vec<u8>)>,
) -> Vec<(String, &'r [u8])> {
    let mut files: Vec<(String, &[u8])> = vec![];
    for (kind, png) in [("map", &ctx.semantic_map), ("view", &ctx.egocentric)] {
        if let Some(png) = png {
            let name = format!("{id}_{kind}.png");
            images.push((name.clone(), png.clone()));
            files.push((name, png));
        }
    }
    // Episodic frames, oldest first: the views the tail's last steps were decided from (each
    // step's own `_view.png`), as many as the request attached (the last K; a stepped tail
    // can show more steps than that).
    let frames = ctx.json["attached_images"].as_array().map_or(0, |a| {
        a.iter()
            .filter(|n| {
                n.as_str()
                    .is_some_and(|n| n.starts_with(dynaplan_agents::context::EPISODIC_FRAME))
            })
            .count()
    });
    if ctx.egocentric.is_some() {
        let tail: Vec<u64> = ctx.json["execution_history_tail"]
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(|e| e["step"].as_u64())
            .collect();
        for &t in &tail[tail.len().saturating_sub(frames)..] {
            let Some(png) = r
                .contexts
                .iter()
                .find(|c| u64::from(c.step) == t)
                .and_then(|c| c.egocentric.as_ref())
            else {
                continue;
            };
            let name = format!("ep{:06}_s{t:03}_view.png", r.episode);
            if !images.iter().any(|(n, _)| *n == name) {
                images.push((name.clone(), png.clone()));
            }
            files.push((name, png));
        }
    }
    files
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

/// Write `DIR/sft/` for the kept episodes; returns the number of samples. `file://` URLs name
/// `DIR/sft/images/` by its absolute path.
pub fn write_sft(
    dir: &Path,
    kept: &[&EpisodeResult],
    stage: u8,
    format: &SftFormat,
) -> std::io::Result<usize> {
    let mut w = SftWriter::new(dir, stage, format)?;
    for (i, r) in kept.iter().enumerate() {
        w.add(i, r)?;
    }
    w.finish()
}

/// Writes `DIR/sft/` while a run goes on: each kept episode's image files as soon as it is
/// added (so its PNGs need not be held until the run ends), its JSONL lines at
/// [`SftWriter::finish`], ordered by the position given with it. The files equal those of
/// [`write_sft`] for the same episodes in that order.
pub struct SftWriter {
    sft: std::path::PathBuf,
    images: std::path::PathBuf,
    stage: u8,
    format: SftFormat,
    /// (messages lines, sharegpt lines) by position.
    lines: std::collections::BTreeMap<usize, (Vec<String>, Vec<String>)>,
}

impl SftWriter {
    pub fn new(dir: &Path, stage: u8, format: &SftFormat) -> std::io::Result<Self> {
        let sft = dir.join("sft");
        let images = sft.join("images");
        std::fs::create_dir_all(&images)?;
        let format = SftFormat {
            images_dir: Some(std::path::absolute(&images)?),
            ..format.clone()
        };
        Ok(Self {
            sft,
            images,
            stage,
            format,
            lines: Default::default(),
        })
    }

    /// Add a kept episode at position `pos` of the output (its contexts must have been
    /// saved); writes its images now.
    pub fn add(&mut self, pos: usize, r: &EpisodeResult) -> std::io::Result<()> {
        let s = episode_samples(r, &self.format);
        for (name, png) in &s.images {
            std::fs::write(self.images.join(name), png)?;
        }
        self.lines.insert(pos, (s.messages, s.sharegpt));
        Ok(())
    }

    /// Whether an episode was added at `pos`.
    pub fn has(&self, pos: usize) -> bool {
        self.lines.contains_key(&pos)
    }

    /// Write the JSONL files and `dataset_info.json`; returns the number of samples.
    pub fn finish(self) -> std::io::Result<usize> {
        let mut messages = String::new();
        let mut sharegpt = String::new();
        let mut n = 0;
        for (m, g) in self.lines.values() {
            n += m.len();
            for l in m {
                messages.push_str(l);
                messages.push('\n');
            }
            for l in g {
                sharegpt.push_str(l);
                sharegpt.push('\n');
            }
        }
        std::fs::write(self.sft.join("messages.jsonl"), messages)?;
        std::fs::write(self.sft.join("sharegpt.jsonl"), sharegpt)?;
        std::fs::write(
            self.sft.join("dataset_info.json"),
            serde_json::to_string_pretty(&dataset_info(self.stage)).expect("json") + "\n",
        )?;
        Ok(n)
    }
}
