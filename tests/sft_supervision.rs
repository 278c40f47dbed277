//! Supervision worth training on: on a stage-2 synthesis with a noisy planner (random actions,
//! perturbations, guard corrections), no SFT target is an action that makes no progress (checked
//! against the oracle's distance on re-simulated true states), the target after every failed
//! step refers to that failure, confidences print with at most 2 decimals, targets are canonical
//! JSON, and `--reasoning think` puts the reasoning in a think block the planner's parser reads.

use dynaplan::jobs;
use dynaplan::runner::{EpisodeResult, GuardKind, PlannerKind, RunConfig, prepare_episode};
use dynaplan::sft::{self, ReasoningMode};
use dynaplan_agents::oracle;
use dynaplan_core::prelude::*;
use serde_json::Value;
use std::sync::OnceLock;

mod support;

const SEED: u64 = 3;
const EPISODES: usize = 12;

fn config() -> RunConfig {
    let base = RunConfig {
        planner: PlannerKind::Belief { noise: 0.3 },
        episodes: EPISODES,
        seed: SEED,
        mode: ExecMode::Symbolic,
        perturb: Some(dynaplan_perturb::PerturbConfig::default()),
        ..Default::default()
    };
    jobs::synthesis_config(base, 2, GuardKind::Builtin)
}

struct Synth {
    results: Vec<EpisodeResult>,
    /// (episode, step) -> assistant text, from sft/messages.jsonl (field mode).
    field: Vec<((u64, u32), String)>,
    sharegpt: Vec<String>,
}

fn synth() -> &'static Synth {
    static S: OnceLock<Synth> = OnceLock::new();
    S.get_or_init(|| {
        let lib = support::lib();
        let dir = tempfile::tempdir().unwrap();
        let (results, _) = jobs::synthesize(&lib, &config(), dir.path(), |_| {}).unwrap();
        let read = |f: &str| std::fs::read_to_string(dir.path().join("sft").join(f)).unwrap();
        let field = read("messages.jsonl")
            .lines()
            .map(|l| {
                let v: Value = serde_json::from_str(l).unwrap();
                let m = &v["metadata"];
                (
                    (
                        m["episode"].as_u64().unwrap(),
                        m["step"].as_u64().unwrap() as u32,
                    ),
                    v["messages"][2]["content"][0]["text"]
                        .as_str()
                        .unwrap()
                        .to_string(),
                )
            })
            .collect();
        let sharegpt = read("sharegpt.jsonl").lines().map(str::to_string).collect();
        Synth {
            results,
            field,
            sharegpt,
        }
    })
}

fn kept(s: &Synth) -> impl Iterator<Item = &EpisodeResult> {
    s.results.iter().filter(|r| r.success)
}

fn dist(reg: &PrimitiveRegistry, es: &EpisodeStatic, st: &SimState) -> usize {
    oracle::plan(reg, es, st, dynaplan_guard::builtin::LIMITS)
        .expect("the oracle solves it")
        .len()
}

#[test]
fn the_synthesis_has_detours_and_no_target_is_one() {
    let s = synth();
    let detours: Vec<(u64, u32)> = kept(s)
        .flat_map(|r| {
            r.steps
                .iter()
                .filter(|x| x.guard.as_ref().is_some_and(|g| g.detour))
                .map(move |x| (r.episode, x.step))
        })
        .collect();
    assert!(
        !detours.is_empty(),
        "no detour in the kept trajectories: the test would prove nothing"
    );
    for d in &detours {
        assert!(
            !s.field.iter().any(|(k, _)| k == d),
            "detour {d:?} exported as a target"
        );
    }
    // Every other step is a target, but belief's noise actions and calls that genuinely failed.
    let others: usize = kept(s)
        .flat_map(|r| &r.steps)
        .filter(|x| {
            !x.guard.as_ref().is_some_and(|g| g.detour)
                && (x.primitive.is_empty()
                    || x.source == "belief:noise"
                    || (x.status == Status::Failure && !x.injected))
        })
        .count();
    let steps: usize = kept(s).map(|r| r.steps.len()).sum();
    assert_eq!(s.field.len() + detours.len() + others, steps);
}

/// Re-simulate each kept episode from its grounding (symbolic; the default perturbation set
/// flips flags before a step or fails a step with the base slipped back), check every
/// state hash against the record, and check that every target's action brings the true state
/// closer to the goal.
#[test]
fn every_target_makes_progress_on_the_true_state() {
    let s = synth();
    let lib = support::lib();
    let reg = dynaplan::runner::build_app(ExecMode::Symbolic)
        .world()
        .resource::<PrimitiveRegistry>()
        .clone();
    let combos: Vec<usize> = (0..lib.combos.len()).collect();
    let mut checked = 0;
    let mut noisy = 0;
    for r in kept(s) {
        let sp = prepare_episode(&lib, &combos, SEED, r.episode).unwrap();
        let es = &*sp.data;
        let mut st = sp.init.clone();
        for x in &r.steps {
            let mut slip = None;
            for e in &x.perturbations {
                let flag = match e.noise_type.as_str() {
                    "pre_open_state_flip" => flags::OPEN,
                    "pre_toggle_state_flip" => flags::TOGGLED_ON,
                    "action_forced_failure" => {
                        // The base slips back as the perturbation decided from this state.
                        let a = Action::parse(&e.params["action"]).expect("an action");
                        let cx = dynaplan_perturb::PerturbCx::new(es, &st, &reg, Some(&a), None);
                        let Some(dynaplan_perturb::Effect::Inject {
                            robot: Some(robot), ..
                        }) = dynaplan_perturb::builtin::inject(&cx, &a)
                        else {
                            panic!("ep {} step {}: {a} could not fail", r.episode, x.step)
                        };
                        slip = Some(robot);
                        continue;
                    }
                    other => panic!("{other} is not in the default set"),
                };
                let o = es.by_name[&e.params["object"]];
                let to = e.params["to"].as_str();
                st.st_mut(o).set(flag, to == "open" || to == "on");
            }
            let a = Action::parse(&x.action);
            if s.field.iter().any(|(k, _)| *k == (r.episode, x.step)) && x.primitive != "DONE" {
                let a = a.as_ref().expect("a target is an action");
                let before = dist(&reg, es, &st);
                let mut after = st.clone();
                let out = engine_step(&reg, es, &mut after, a);
                assert!(
                    out.is_ok(),
                    "ep {} step {}: target {a} fails",
                    r.episode,
                    x.step
                );
                let d = dist(&reg, es, &after);
                assert!(
                    d < before,
                    "ep {} step {}: target {a} ({}) does not progress: {before} -> {d}",
                    r.episode,
                    x.step,
                    x.source
                );
                checked += 1;
                noisy += (x.source == "belief:noise") as usize;
            }
            if let Some(robot) = slip {
                st.robot = RobotState {
                    held: st.robot.held,
                    ..robot
                };
                dynaplan_core::carry_held(es, &mut st);
            }
            if let Some(a) = &a
                && !x.injected
            {
                engine_step(&reg, es, &mut st, a);
            }
            assert_eq!(
                format!("{:016x}", st.digest()),
                x.state_hash,
                "ep {} step {}: re-simulation diverged",
                r.episode,
                x.step
            );
        }
    }
    assert!(checked > 20, "only {checked} targets checked");
    eprintln!("{checked} targets checked, {noisy} of them from noise proposals");
}

fn engine_step(
    reg: &PrimitiveRegistry,
    es: &EpisodeStatic,
    st: &mut SimState,
    a: &Action,
) -> Outcome {
    let mut ex = Exec {
        st,
        es,
        mode: ExecMode::Symbolic,
    };
    reg.run(&mut ex, a)
}

fn rationale_of(text: &str) -> String {
    let v: Value = serde_json::from_str(text).unwrap();
    v["rationale"].as_str().unwrap().to_string()
}

#[test]
fn after_every_failed_step_the_next_target_refers_to_the_failure() {
    let s = synth();
    let mut after_failure = 0;
    for r in kept(s) {
        let mut failed: Option<&StepRecord> = None;
        for x in &r.steps {
            let target = s
                .field
                .iter()
                .find(|(k, _)| *k == (r.episode, x.step))
                .map(|(_, t)| t);
            if let Some(t) = target
                && let Some(f) = failed.take()
            {
                let why = rationale_of(t);
                let msg = f.message.trim_end_matches('.');
                assert!(
                    (!f.action.is_empty() && why.contains(&f.action)) || why.contains(msg),
                    "ep {} step {}: after `{}` failed ({}), the target says: {why}",
                    r.episode,
                    x.step,
                    f.action,
                    f.message
                );
                assert!(dynaplan_guard::is_observable_text(&why), "{why}");
                after_failure += 1;
            }
            if x.status == Status::Failure {
                failed = Some(x);
            }
        }
    }
    assert!(
        after_failure >= 5,
        "only {after_failure} targets after a failure"
    );
}

#[test]
fn confidences_print_with_at_most_two_decimals_and_keys_in_order() {
    let s = synth();
    let mut lines: Vec<String> = s.field.iter().map(|(_, t)| t.clone()).collect();
    for l in &s.sharegpt {
        let v: Value = serde_json::from_str(l).unwrap();
        lines.push(v["conversations"][2]["value"].as_str().unwrap().to_string());
    }
    for t in &lines {
        assert!(t.starts_with("{\"primitive\":"), "{t}");
        let keys: Vec<usize> = [
            "\"primitive\":",
            "\"args\":",
            "\"confidence\":",
            "\"rationale\":",
        ]
        .iter()
        .map(|k| t.find(k).unwrap_or_else(|| panic!("{k} missing in {t}")))
        .collect();
        assert!(keys.windows(2).all(|w| w[0] < w[1]), "key order: {t}");
        let num: String = t[keys[2] + "\"confidence\":".len()..]
            .chars()
            .take_while(|c| c.is_ascii_digit() || *c == '.')
            .collect();
        let decimals = num.split_once('.').map_or(0, |(_, d)| d.len());
        assert!(decimals <= 2, "confidence {num} in {t}");
        assert!(
            num.parse::<f64>().is_ok_and(|c| (0.0..=1.0).contains(&c)),
            "{t}"
        );
    }
}

#[test]
fn think_mode_puts_the_reasoning_before_the_json_and_the_parser_reads_it_back() {
    let s = synth();
    let lib = support::lib();
    let combos: Vec<usize> = (0..lib.combos.len()).collect();
    let dir = tempfile::tempdir().unwrap();
    let kept: Vec<&EpisodeResult> = kept(s).collect();
    let n = sft::write_sft(
        dir.path(),
        &kept,
        2,
        &sft::SftFormat::with_reasoning(ReasoningMode::Think),
    )
    .unwrap();
    assert_eq!(n, s.field.len());
    let msgs = std::fs::read_to_string(dir.path().join("sft/messages.jsonl")).unwrap();
    let share = std::fs::read_to_string(dir.path().join("sft/sharegpt.jsonl")).unwrap();
    for ((l, g), (key, field)) in msgs.lines().zip(share.lines()).zip(&s.field) {
        let v: Value = serde_json::from_str(l).unwrap();
        let text = v["messages"][2]["content"][0]["text"].as_str().unwrap();
        let g: Value = serde_json::from_str(g).unwrap();
        assert_eq!(g["conversations"][2]["value"].as_str().unwrap(), text);
        let rest = text.strip_prefix("<think>\n").expect("opens with <think>");
        let (reasoning, answer) = rest.split_once("\n</think>\n\n").expect("closed think");
        assert!(!reasoning.trim().is_empty());
        assert_eq!(reasoning, rationale_of(field), "{key:?}");
        let a: Value = serde_json::from_str(answer).unwrap();
        let keys: Vec<&str> = a.as_object().unwrap().keys().map(String::as_str).collect();
        let mut want = vec!["args", "confidence", "primitive"];
        want.sort();
        let mut got = keys.clone();
        got.sort();
        assert_eq!(got, want, "{answer}");
        assert!(answer.starts_with("{\"primitive\":"), "{answer}");
        // The planner's own reply parser takes the action from the JSON and the rationale
        // from the think block.
        let es = prepare_episode(&lib, &combos, SEED, key.0).unwrap().data;
        let p = dynaplan_agents::openai::parse_reply(&es, text);
        let act = p.action.expect("parses");
        let f: Value = serde_json::from_str(field).unwrap();
        assert_eq!(act.primitive, f["primitive"].as_str().unwrap());
        assert_eq!(p.rationale, reasoning);
    }
}
