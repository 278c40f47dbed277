//! The compact context encoding (the default for model requests and SFT samples) carries the
//! same information in fewer bytes: DynaPlanner-small's features of a compact context equal
//! those of the full one; undoing its two rewrites (the full history's lines of the tail's
//! steps, the `last_seen_step` of the objects in `in_view_now`) gives the full context with
//! only empty values dropped; and the text is shorter.
//! Prints the measured sizes (bytes, and bytes/4 as a token estimate).

mod support;
use dynaplan::runner::{PlannerKind, RunConfig, run};
use dynaplan_agents::context::{ContextEncoding, compact_context, request_text};
use dynaplan_core::prelude::ExecMode;
use serde_json::Value;

/// Every value of `full` is in `compact` (rounded for numbers) or was empty.
fn only_empties_dropped(full: &Value, compact: Option<&Value>, path: &str) {
    match (full, compact) {
        (Value::Object(f), Some(Value::Object(c))) => {
            for (k, v) in f {
                only_empties_dropped(v, c.get(k), &format!("{path}.{k}"));
            }
        }
        (Value::Array(f), Some(Value::Array(c))) => {
            assert_eq!(f.len(), c.len(), "{path}");
            for (i, (a, b)) in f.iter().zip(c).enumerate() {
                only_empties_dropped(a, Some(b), &format!("{path}[{i}]"));
            }
        }
        (Value::Number(a), Some(Value::Number(b))) => {
            let (a, b) = (a.as_f64().unwrap(), b.as_f64().unwrap());
            assert!((a - b).abs() <= 0.005 + 1e-9, "{path}: {a} vs {b}");
        }
        (v, None) => assert!(
            matches!(v, Value::Null)
                || v.as_str() == Some("")
                || v.as_array().is_some_and(|a| a.is_empty())
                || v.as_object().is_some_and(|m| m.is_empty()),
            "{path}: dropped a non-empty value {v}"
        ),
        (a, Some(b)) => assert_eq!(a, b, "{path}"),
    }
}

/// `compact` with its two rewrites undone: the in-view entries get `last_seen_step` =
/// `current_step` back, and the full history the lines of the tail's steps (in the format of
/// the context builder), in step order.
fn expand(compact: &Value) -> Value {
    let mut v = compact.clone();
    let now = v["current_step"].clone();
    let in_view: Vec<Value> = v["in_view_now"].as_array().cloned().unwrap_or_default();
    if let Some(objs) = v
        .pointer_mut("/scene_graph/objects")
        .and_then(Value::as_array_mut)
    {
        for o in objs.iter_mut().filter(|o| in_view.contains(&o["name"])) {
            o["last_seen_step"] = now.clone();
        }
    }
    v.as_object_mut().unwrap().remove("in_view_now");
    let mut lines: Vec<Value> = v["execution_history_full"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    for e in v["execution_history_tail"].as_array().into_iter().flatten() {
        let action = e["action"].as_str().filter(|a| !a.is_empty());
        let reason = e["reason"].as_str().map(|r| format!(" {r}"));
        lines.push(Value::String(format!(
            "{}. {} -> {}{}",
            e["step"],
            action.unwrap_or("(no action)"),
            e["status"].as_str().unwrap(),
            reason.unwrap_or_default()
        )));
    }
    let step = |l: &Value| {
        l.as_str()
            .unwrap()
            .split_once(". ")
            .unwrap()
            .0
            .parse::<u64>()
            .unwrap()
    };
    lines.sort_by_key(step);
    if !lines.is_empty() {
        v["execution_history_full"] = Value::Array(lines);
    }
    v
}

#[test]
fn compact_contexts_keep_the_information_in_fewer_bytes() {
    let lib = support::lib();
    let combos: Vec<usize> = (0..lib.combos.len()).step_by(23).collect();
    let cfg = RunConfig {
        planner: PlannerKind::Belief { noise: 0.2 },
        episodes: combos.len(),
        combos: Some(combos),
        mode: ExecMode::Symbolic,
        save_contexts: true,
        ..Default::default()
    };
    let results = run(&lib, &cfg, |_| {}).unwrap();
    let (mut full_bytes, mut compact_bytes, mut n) = (0usize, 0usize, 0usize);
    for r in &results {
        for c in &r.contexts {
            let compact = compact_context(&c.json);
            only_empties_dropped(&c.json, Some(&expand(&compact)), "");
            assert_eq!(
                dynaplan_learn::features::encode(&compact),
                dynaplan_learn::features::encode(&c.json),
                "episode {} step {}",
                r.episode,
                c.step
            );
            assert!(compact["current_hand_state"].get("holding").is_some());
            let mut keys: Vec<&String> = c.json.as_object().unwrap().keys().collect();
            let in_view = "in_view_now".to_string();
            if compact.get("in_view_now").is_some() {
                keys.push(&in_view);
                keys.sort();
            }
            assert_eq!(
                compact.as_object().unwrap().keys().collect::<Vec<_>>(),
                keys
            );
            let f = request_text(&c.json, ContextEncoding::Full).len();
            let k = request_text(&c.json, ContextEncoding::Compact).len();
            assert!(k <= f);
            full_bytes += f;
            compact_bytes += k;
            n += 1;
        }
    }
    assert!(n > 20, "{n} contexts");
    assert!(compact_bytes < full_bytes);
    println!(
        "{n} contexts: full {} bytes/request (~{} tokens at 4 bytes/token), compact {} bytes/request (~{} tokens): {:.1}% fewer",
        full_bytes / n,
        full_bytes / n / 4,
        compact_bytes / n,
        compact_bytes / n / 4,
        100.0 * (full_bytes - compact_bytes) as f64 / full_bytes as f64
    );
}
