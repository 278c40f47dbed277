//! The compact context encoding (the default for model requests and SFT samples) carries the
//! same information in fewer bytes: DynaPlanner-small's features of a compact context equal
//! those of the full one, every key it drops held an empty value, and the text is shorter.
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
            only_empties_dropped(&c.json, Some(&compact), "");
            assert_eq!(
                dynaplan_learn::features::encode(&compact),
                dynaplan_learn::features::encode(&c.json),
                "episode {} step {}",
                r.episode,
                c.step
            );
            assert!(compact["current_hand_state"].get("holding").is_some());
            assert_eq!(
                compact.as_object().unwrap().keys().collect::<Vec<_>>(),
                c.json.as_object().unwrap().keys().collect::<Vec<_>>()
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
