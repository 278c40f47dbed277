//! `dynaplan sft check DIR`: what a synthesis folder's SFT set teaches, measured from its files
//! (`DIR/trajectories.jsonl`, the steps; `DIR/sft/messages.jsonl`, the samples), never from
//! the code that wrote them. A sample is linked to its step by its id `ep{episode}_s{step}`;
//! its user text is the observable context, its assistant text the target.
//!
//! - **Failures** by kind (reason code `/` primitive of the failed call, e.g.
//!   `OUT_OF_RANGE/GRASP`) and by reason, genuine (`injected: false`) and injected apart, over
//!   every episode of the file: the count; the *retry-success rate* (of failed steps whose next
//!   executed step repeats the same call, the share whose repetition did not fail); the
//!   *repeat-target share* (of failed steps a target answers, the share whose target repeats
//!   the failed call). The target that answers a failed step is the first sample of its episode
//!   after it, unless another step fails in between (that later failure is the one the target
//!   answers, as in `sft.rs`).
//! - **Contradictions**: samples grouped by canonical observable context
//!   ([`canon::canonical_context`]); a sample is contradicted when its group's targets are not
//!   all the same action ([`canon::canonical_action`]). Rate: contradicted samples / samples.
//! - **Unseen objects**: target rationales that name an object absent from the sample's user
//!   text. An object name is a token with an instance suffix (`_<digits>`) that is a BDDL
//!   instance name ([`canon::is_bddl_instance`]) or a name of the episode: an argument of one of
//!   its steps, a perturbation parameter, or a string in one of its contexts' `object_list`,
//!   `nearby_task_objects` or `scene_graph`.
//! - **Noise targets**: the step's source is belief's noise source
//!   ([`dynaplan_agents::belief::NOISE_SOURCE`]) or the rationale says "at random".
//! - **Printout rationales**: the rationale holds a model's printout (`policy head: X (p=…)`,
//!   also after the failure sentence `sft.rs` may put first).
//! - **Failed targets**: targets whose step failed.

use crate::jobs::JobError;
use dynaplan_core::prelude::*;
use serde::Serialize;
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::io::BufRead;
use std::path::Path;

pub mod canon;
mod text;

/// The prefix of a learned model's printed rationale (`dynaplan_learn`'s `reply_json`).
pub const PRINTOUT: &str = "policy head:";
/// The phrase of a random action's rationale.
pub const AT_RANDOM: &str = "at random";
/// Examples listed per measure.
pub const EXAMPLES: usize = 10;
/// `--strict` fails above this contradiction rate.
pub const STRICT_CONTRADICTION_RATE: f64 = 0.02;

/// The report of [`check`]. Serialised through [`SftCheck::to_json`] its keys are sorted.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct SftCheck {
    pub totals: Totals,
    pub failures: Failures,
    pub contradictions: Contradictions,
    pub unseen_objects: UnseenObjects,
    pub noise_targets: Flagged,
    pub printout_rationales: Flagged,
    pub failed_targets: FailedTargets,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Totals {
    /// Lines of `sft/messages.jsonl`.
    pub samples: usize,
    /// Episodes in `trajectories.jsonl`.
    pub episodes: usize,
    /// Episodes that succeeded (the ones a synthesis keeps).
    pub kept_episodes: usize,
    /// Episodes with at least one sample.
    pub episodes_with_samples: usize,
    pub steps: usize,
    pub failed_steps_genuine: usize,
    pub failed_steps_injected: usize,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Failures {
    pub genuine: FailureTable,
    pub injected: FailureTable,
}

/// Failed steps of one origin (genuine or injected).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct FailureTable {
    /// By `REASON/PRIMITIVE` (`NONE` without a reason code, `-` without a primitive).
    pub by_kind: BTreeMap<String, KindStats>,
    /// By reason code.
    pub by_reason: BTreeMap<String, KindStats>,
    pub total: KindStats,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct KindStats {
    pub failed: usize,
    /// Failed steps whose next executed step repeats the same call.
    pub retried: usize,
    /// Of those, repetitions that did not fail.
    pub retry_succeeded: usize,
    /// `retry_succeeded / retried` (null when nothing was retried).
    pub retry_success_rate: Option<f64>,
    /// Failed steps a target answers.
    pub answered: usize,
    /// Of those, targets that repeat the failed call.
    pub repeat_targets: usize,
    /// `repeat_targets / answered` (null when no target answers one).
    pub repeat_target_share: Option<f64>,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Contradictions {
    /// Distinct canonical contexts.
    pub groups: usize,
    /// Groups whose targets are not all the same action.
    pub contradicting_groups: usize,
    /// Samples in those groups.
    pub samples: usize,
    /// `samples / totals.samples` (0 without samples).
    pub rate: f64,
    pub examples: Vec<ContradictionExample>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ContradictionExample {
    /// The group's sample ids, in file order.
    pub ids: Vec<String>,
    /// Its distinct canonical target actions, sorted.
    pub actions: Vec<String>,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct UnseenObjects {
    /// Samples whose rationale names an object absent from their user text.
    pub count: usize,
    pub examples: Vec<UnseenExample>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct UnseenExample {
    pub id: String,
    /// The names absent from the context, sorted.
    pub objects: Vec<String>,
}

/// Samples flagged by one test.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Flagged {
    pub count: usize,
    /// The first sample ids, in file order.
    pub examples: Vec<String>,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct FailedTargets {
    pub count: usize,
    /// Of those, injected failures.
    pub injected: usize,
    pub examples: Vec<String>,
}

/// One line of `sft/messages.jsonl`, with what the measures need of its user text (not the
/// text itself: a large set would hold every context twice).
struct Sample {
    id: String,
    episode: u64,
    step: u32,
    /// Hash of the canonical context ([`canon::canonical_context`]).
    context: u64,
    /// The tokens of the user text with an instance suffix (the names it holds).
    context_names: BTreeSet<String>,
    /// Strings of its `object_list`, `nearby_task_objects` and `scene_graph` with an instance
    /// suffix.
    listed_names: Vec<String>,
    primitive: String,
    args: Vec<String>,
    rationale: String,
}

/// Check the synthesis folder `dir`.
pub fn check(dir: &Path) -> Result<SftCheck, JobError> {
    let tpath = dir.join("trajectories.jsonl");
    if !tpath.is_file() {
        return Err(missing(&tpath));
    }
    let trajs = crate::jobs::read_trajectories(&tpath)?;
    let mpath = dir.join("sft").join("messages.jsonl");
    let samples = read_samples(&mpath)?;
    let by_episode: HashMap<u64, &Trajectory> = trajs.iter().map(|t| (t.episode, t)).collect();
    let mut steps: Vec<&StepRecord> = Vec::with_capacity(samples.len());
    for (i, s) in samples.iter().enumerate() {
        let step = by_episode
            .get(&s.episode)
            .and_then(|t| t.steps.iter().find(|x| x.step == s.step))
            .ok_or_else(|| {
                JobError::Input(format!(
                    "{}:{}: sample `{}` names episode {} step {}, which {} does not hold",
                    mpath.display(),
                    i + 1,
                    s.id,
                    s.episode,
                    s.step,
                    tpath.display()
                ))
            })?;
        steps.push(step);
    }
    let totals = Totals {
        samples: samples.len(),
        episodes: trajs.len(),
        kept_episodes: trajs.iter().filter(|t| t.success).count(),
        episodes_with_samples: samples
            .iter()
            .map(|s| s.episode)
            .collect::<BTreeSet<_>>()
            .len(),
        steps: trajs.iter().map(|t| t.steps.len()).sum(),
        ..Default::default()
    };
    let mut r = SftCheck {
        totals,
        ..Default::default()
    };
    // Samples of each episode, by step.
    let mut per_episode: HashMap<u64, Vec<(u32, usize)>> = HashMap::new();
    for (i, s) in samples.iter().enumerate() {
        per_episode.entry(s.episode).or_default().push((s.step, i));
    }
    for v in per_episode.values_mut() {
        v.sort_unstable();
    }
    for t in &trajs {
        failures(t, per_episode.get(&t.episode), &samples, &mut r);
    }
    for table in [&mut r.failures.genuine, &mut r.failures.injected] {
        table.total.finish();
        table.by_kind.values_mut().for_each(KindStats::finish);
        table.by_reason.values_mut().for_each(KindStats::finish);
    }
    r.totals.failed_steps_genuine = r.failures.genuine.total.failed;
    r.totals.failed_steps_injected = r.failures.injected.total.failed;
    r.contradictions = contradictions(&samples);
    let names = episode_names(&trajs, &samples);
    let empty = BTreeSet::new();
    for (s, step) in samples.iter().zip(&steps) {
        let unseen = unseen_objects(s, names.get(&s.episode).unwrap_or(&empty));
        if !unseen.is_empty() {
            r.unseen_objects.count += 1;
            if r.unseen_objects.examples.len() < EXAMPLES {
                r.unseen_objects.examples.push(UnseenExample {
                    id: s.id.clone(),
                    objects: unseen,
                });
            }
        }
        if step.source == dynaplan_agents::belief::NOISE_SOURCE || s.rationale.contains(AT_RANDOM) {
            r.noise_targets.add(&s.id);
        }
        if s.rationale.contains(PRINTOUT) {
            r.printout_rationales.add(&s.id);
        }
        if step.status == Status::Failure {
            r.failed_targets.count += 1;
            r.failed_targets.injected += usize::from(step.injected);
            if r.failed_targets.examples.len() < EXAMPLES {
                r.failed_targets.examples.push(s.id.clone());
            }
        }
    }
    Ok(r)
}

fn missing(path: &Path) -> JobError {
    JobError::Io {
        path: path.display().to_string(),
        message: "no such file (expected the output folder of `dynaplan synthesize`)".into(),
    }
}

impl Flagged {
    fn add(&mut self, id: &str) {
        self.count += 1;
        if self.examples.len() < EXAMPLES {
            self.examples.push(id.to_string());
        }
    }
}

impl KindStats {
    fn finish(&mut self) {
        let rate = |a: usize, b: usize| (b > 0).then(|| a as f64 / b as f64);
        self.retry_success_rate = rate(self.retry_succeeded, self.retried);
        self.repeat_target_share = rate(self.repeat_targets, self.answered);
    }
}

/// Whether `b` repeats the call of `a` (same primitive and arguments; without a primitive,
/// the same non-empty action text).
fn same_call(a: &StepRecord, primitive: &str, args: &[String], action: &str) -> bool {
    if a.primitive.is_empty() {
        !a.action.is_empty() && a.action == action
    } else {
        a.primitive == primitive && a.args == args
    }
}

/// The failure kind of a failed step: `REASON/PRIMITIVE`.
pub fn failure_kind(s: &StepRecord) -> String {
    let reason = s.reason.map_or("NONE", |r| r.as_str());
    let primitive = if s.primitive.is_empty() {
        "-"
    } else {
        &s.primitive
    };
    format!("{reason}/{primitive}")
}

/// Count the failed steps of `t` into `r`. `samples`: the episode's (step, sample index),
/// sorted by step.
fn failures(t: &Trajectory, ep: Option<&Vec<(u32, usize)>>, samples: &[Sample], r: &mut SftCheck) {
    let none = vec![];
    let ep = ep.unwrap_or(&none);
    for (i, s) in t.steps.iter().enumerate() {
        if s.status != Status::Failure {
            continue;
        }
        let mut k = KindStats {
            failed: 1,
            ..Default::default()
        };
        if let Some(n) = t.steps.get(i + 1)
            && same_call(s, &n.primitive, &n.args, &n.action)
        {
            k.retried = 1;
            k.retry_succeeded = usize::from(n.status != Status::Failure);
        }
        // The first target after it, unless a later failure comes first.
        let answer = ep.iter().find(|(st, _)| *st > s.step).filter(|(st, _)| {
            !t.steps
                .iter()
                .any(|x| x.step > s.step && x.step < *st && x.status == Status::Failure)
        });
        if let Some(&(_, j)) = answer {
            let a = &samples[j];
            k.answered = 1;
            let action = format!("{}({})", a.primitive, a.args.join(", "));
            k.repeat_targets = usize::from(same_call(s, &a.primitive, &a.args, &action));
        }
        let table = if s.injected {
            &mut r.failures.injected
        } else {
            &mut r.failures.genuine
        };
        let reason = s.reason.map_or("NONE", |r| r.as_str()).to_string();
        for into in [
            &mut table.total,
            table.by_kind.entry(failure_kind(s)).or_default(),
            table.by_reason.entry(reason).or_default(),
        ] {
            into.failed += k.failed;
            into.retried += k.retried;
            into.retry_succeeded += k.retry_succeeded;
            into.answered += k.answered;
            into.repeat_targets += k.repeat_targets;
        }
    }
}

fn contradictions(samples: &[Sample]) -> Contradictions {
    // Canonical context -> sample indices.
    let mut groups: HashMap<u64, Vec<usize>> = HashMap::new();
    for (i, s) in samples.iter().enumerate() {
        groups.entry(s.context).or_default().push(i);
    }
    let mut c = Contradictions {
        groups: groups.len(),
        ..Default::default()
    };
    let mut bad: Vec<(Vec<usize>, BTreeSet<String>)> = groups
        .into_values()
        .filter_map(|g| {
            let actions: BTreeSet<String> = g
                .iter()
                .map(|&i| canon::canonical_action(&samples[i].primitive, &samples[i].args))
                .collect();
            (actions.len() > 1).then_some((g, actions))
        })
        .collect();
    bad.sort_unstable_by_key(|(g, _)| g[0]);
    c.contradicting_groups = bad.len();
    c.samples = bad.iter().map(|(g, _)| g.len()).sum();
    c.rate = if samples.is_empty() {
        0.0
    } else {
        c.samples as f64 / samples.len() as f64
    };
    c.examples = bad
        .into_iter()
        .take(EXAMPLES)
        .map(|(g, actions)| ContradictionExample {
            ids: g.iter().map(|&i| samples[i].id.clone()).collect(),
            actions: actions.into_iter().collect(),
        })
        .collect();
    c
}

/// Whether token `t` has an instance suffix (`word_<digits>`).
fn has_instance_suffix(t: &str) -> bool {
    canon::canonical_names(t) != t
}

/// The object names of each episode: step arguments, perturbation parameters, and the strings
/// of its contexts' `object_list`, `nearby_task_objects` and `scene_graph`; only tokens with
/// an instance suffix.
fn episode_names(trajs: &[Trajectory], samples: &[Sample]) -> HashMap<u64, BTreeSet<String>> {
    let mut names: HashMap<u64, BTreeSet<String>> = HashMap::new();
    let mut add = |ep: u64, text: &str| {
        let set = names.entry(ep).or_default();
        for (_, t) in canon::tokens(text) {
            if has_instance_suffix(t) {
                set.insert(t.to_string());
            }
        }
    };
    for t in trajs {
        for s in &t.steps {
            s.args.iter().for_each(|a| add(t.episode, a));
            for e in &s.perturbations {
                e.params.values().for_each(|v| add(t.episode, v));
            }
        }
    }
    for s in samples {
        s.listed_names.iter().for_each(|x| add(s.episode, x));
    }
    names
}

/// What a sample keeps of its user text: the hash of its canonical context, its tokens with an
/// instance suffix, and the strings of its context JSON's name lists with one.
fn context_digest(user: &str) -> (u64, BTreeSet<String>, Vec<String>) {
    use std::hash::{Hash, Hasher};
    let mut h = std::hash::DefaultHasher::new();
    canon::canonical_context(user).hash(&mut h);
    let names = canon::tokens(user)
        .map(|(_, t)| t)
        .filter(|t| has_instance_suffix(t))
        .map(str::to_string)
        .collect();
    let mut listed = vec![];
    if let Some(ctx) = user
        .split_once('\n')
        .and_then(|(_, j)| serde_json::from_str::<Value>(j).ok())
    {
        for key in ["object_list", "nearby_task_objects", "scene_graph"] {
            strings(&ctx[key], &mut |x| {
                if has_instance_suffix(x) {
                    listed.push(x.to_string())
                }
            });
        }
    }
    (h.finish(), names, listed)
}

/// Every string of `v` (object keys included).
fn strings(v: &Value, f: &mut impl FnMut(&str)) {
    match v {
        Value::String(s) => f(s),
        Value::Array(a) => a.iter().for_each(|x| strings(x, f)),
        Value::Object(m) => m.iter().for_each(|(k, x)| {
            f(k);
            strings(x, f)
        }),
        _ => {}
    }
}

/// Object names the sample's rationale mentions that its user text does not hold (sorted).
fn unseen_objects(s: &Sample, names: &BTreeSet<String>) -> Vec<String> {
    canon::tokens(&s.rationale)
        .map(|(_, t)| t)
        .filter(|t| {
            (canon::is_bddl_instance(t) || names.contains(*t)) && !s.context_names.contains(*t)
        })
        .map(str::to_string)
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect()
}

/// Read `sft/messages.jsonl`; errors name the file and the line.
fn read_samples(path: &Path) -> Result<Vec<Sample>, JobError> {
    let f = std::fs::File::open(path).map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            missing(path)
        } else {
            JobError::Io {
                path: path.display().to_string(),
                message: e.to_string(),
            }
        }
    })?;
    let mut out = vec![];
    for (i, line) in std::io::BufReader::new(f).lines().enumerate() {
        let line = line.map_err(|e| JobError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        if line.trim().is_empty() {
            continue;
        }
        let s = sample(&line)
            .map_err(|e| JobError::Input(format!("{}:{}: {e}", path.display(), i + 1)))?;
        out.push(s);
    }
    Ok(out)
}

/// Parse one `messages.jsonl` line.
fn sample(line: &str) -> Result<Sample, String> {
    let v: Value = serde_json::from_str(line).map_err(|e| {
        format!("expected a JSON object {{\"id\", \"messages\", ...}} per line: {e}")
    })?;
    let id = v["id"]
        .as_str()
        .ok_or("expected a string `id` (ep<episode>_s<step>)")?;
    let (episode, step) = parse_id(id)
        .ok_or_else(|| format!("id `{id}`: expected ep<episode>_s<step>, e.g. ep000012_s003"))?;
    let turn = |role: &str| -> Result<String, String> {
        let m = v["messages"]
            .as_array()
            .ok_or("expected a `messages` array")?
            .iter()
            .find(|m| m["role"] == role)
            .ok_or_else(|| format!("expected a `{role}` message"))?;
        content_text(&m["content"]).ok_or_else(|| {
            format!("the `{role}` message: expected a text content (a string or text parts)")
        })
    };
    let (context, context_names, listed_names) = context_digest(&turn("user")?);
    let (primitive, args, rationale) = parse_target(&turn("assistant")?)?;
    Ok(Sample {
        id: id.to_string(),
        episode,
        step,
        context,
        context_names,
        listed_names,
        primitive,
        args,
        rationale,
    })
}

/// `ep000012_s003` -> (12, 3).
pub fn parse_id(id: &str) -> Option<(u64, u32)> {
    let (e, s) = id.strip_prefix("ep")?.split_once("_s")?;
    let digits = |x: &str| !x.is_empty() && x.bytes().all(|b| b.is_ascii_digit());
    if !digits(e) || !digits(s) {
        return None;
    }
    Some((e.parse().ok()?, s.parse().ok()?))
}

/// The text of a message content: a string, or its text parts joined.
fn content_text(c: &Value) -> Option<String> {
    match c {
        Value::String(s) => Some(s.clone()),
        Value::Array(parts) => {
            let t: Vec<&str> = parts
                .iter()
                .filter(|p| p["type"] == "text")
                .filter_map(|p| p["text"].as_str())
                .collect();
            (!t.is_empty()).then(|| t.join("\n"))
        }
        _ => None,
    }
}

/// A target's (primitive, args, reasoning): canonical JSON with its `rationale`, or a
/// `<think>` block before JSON without one.
pub fn parse_target(text: &str) -> Result<(String, Vec<String>, String), String> {
    let t = text.trim();
    let (think, json) = match t.strip_prefix("<think>") {
        Some(rest) => {
            let (r, j) = rest
                .split_once("</think>")
                .ok_or("the assistant text opens <think> but never closes it")?;
            (Some(r.trim()), j.trim())
        }
        None => (None, t),
    };
    let expected = "the assistant text: expected a target {\"primitive\", \"args\", \"confidence\", \"rationale\"} (optionally after a <think> block)";
    let v: Value = serde_json::from_str(json).map_err(|e| format!("{expected}: {e}"))?;
    let primitive = v["primitive"]
        .as_str()
        .ok_or_else(|| format!("{expected}: no string `primitive`"))?;
    let args: Vec<String> = v["args"]
        .as_array()
        .and_then(|a| a.iter().map(|x| x.as_str().map(str::to_string)).collect())
        .ok_or_else(|| format!("{expected}: `args` is not an array of strings"))?;
    let rationale = v["rationale"]
        .as_str()
        .or(think)
        .unwrap_or_default()
        .to_string();
    Ok((primitive.to_string(), args, rationale))
}
