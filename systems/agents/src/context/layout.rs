//! The order in which a context is written into a request (prefix caching; see
//! [`layout_rank`]).

use serde_json::Value;

/// The scene graph's objects and relations in the order in which their entries are likely to
/// change, what changes soonest last, so that the entries that have not changed since the
/// previous request stay in front. Observed graph: the objects in order of `last_seen_step`
/// (never seen first, then the longest unseen, then those of `in_view_now`, the compact
/// encoding's list of what is in view); a graph without `last_seen_step` (full
/// observability): the objects the task does not name first, then those of `object_list`
/// (what the robot acts on). Ties keep the graph's order; a relation goes by the later of its
/// two objects. Only the order of the two lists changes.
pub(super) fn order_by_recency(ctx: &mut Value) {
    let names = |v: &Value| -> Vec<String> {
        v.as_array()
            .map(|a| {
                a.iter()
                    .filter_map(|n| n.as_str().map(str::to_string))
                    .collect()
            })
            .unwrap_or_default()
    };
    let in_view = names(&ctx["in_view_now"]);
    let task = names(&ctx["object_list"]);
    let Some(g) = ctx.get_mut("scene_graph").and_then(Value::as_object_mut) else {
        return;
    };
    let Some(objs) = g.get_mut("objects").and_then(Value::as_array_mut) else {
        return;
    };
    let observed = !in_view.is_empty() || objs.iter().any(|o| o.get("last_seen_step").is_some());
    let rank = |o: &Value| {
        let name = o.get("name").and_then(Value::as_str).unwrap_or_default();
        match observed {
            true if in_view.iter().any(|v| v == name) => Some(u64::MAX),
            true => o.get("last_seen_step").and_then(Value::as_u64),
            false => Some(task.iter().any(|t| t == name) as u64),
        }
    };
    objs.sort_by_key(|o| rank(o));
    let last: std::collections::HashMap<String, Option<u64>> = objs
        .iter()
        .filter_map(|o| Some((o.get("name")?.as_str()?.to_string(), rank(o))))
        .collect();
    if let Some(rels) = g.get_mut("relations").and_then(Value::as_array_mut) {
        let at = |v: Option<&Value>| {
            v.and_then(Value::as_str)
                .and_then(|n| last.get(n).copied().flatten())
        };
        rels.sort_by_key(|r| at(r.get(0)).max(at(r.get(2))));
    }
}

/// Where a key goes among its siblings when a context is written into a request: what stays
/// the same within an episode first, what changes last, so that consecutive requests of an
/// episode share a long common prefix (model servers reuse the prompt cache of the longest
/// common prefix). Top level: task, goal, objects and their abilities, safety rules and wash
/// rules, the scene graph, the history (the full history, which grows when the tail's window
/// moves, before the tail, which grows by one step), then what may change with every step:
/// the hand, what is near, what is in view, the current step. In the scene graph: rooms,
/// objects, relations, then the agent (its pose changes when it moves); in an object entry:
/// name, category, kind, then room, states and `last_seen_step`. Other keys (the list of
/// attached images) keep alphabetical order after the listed ones. The
/// observed scene graph's objects and relations are also put in order of recency
/// (`order_by_recency`).
pub fn layout_rank(key: &str) -> usize {
    const ORDER: &[&str] = &[
        // top level, unchanging within an episode
        "task_instruction",
        "goal_condition",
        "object_list",
        "object_abilities",
        "process_safety_obligations",
        "wash_rules",
        "required_wash_sources",
        // the scene graph and its parts
        "scene_graph",
        "rooms",
        "objects",
        "relations",
        "agent",
        // object entries: identity before state
        "name",
        "category",
        "kind",
        "room",
        "states",
        "last_seen_step",
        // top level: the history, which grows
        "execution_history_full",
        "execution_history_tail",
        // top level, changing with any step
        "current_hand_state",
        "nearby_task_objects",
        "in_view_now",
        "current_step",
    ];
    ORDER.iter().position(|k| *k == key).unwrap_or(ORDER.len())
}

/// `v` as compact JSON with every object's keys in [`layout_rank`] order (the same content as
/// `serde_json::to_string`, only the key order differs).
pub(super) fn write_in_layout(v: &Value, out: &mut String) {
    match v {
        Value::Object(m) => {
            let mut keys: Vec<&String> = m.keys().collect();
            keys.sort_by_key(|k| layout_rank(k));
            out.push('{');
            for (i, k) in keys.into_iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                out.push_str(&serde_json::to_string(k).expect("json"));
                out.push(':');
                write_in_layout(&m[k], out);
            }
            out.push('}');
        }
        Value::Array(a) => {
            out.push('[');
            for (i, x) in a.iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                write_in_layout(x, out);
            }
            out.push(']');
        }
        scalar => out.push_str(&serde_json::to_string(scalar).expect("json")),
    }
}

#[cfg(test)]
mod tests {
    use super::super::{CONTEXT_HEADER, ContextEncoding, compact_context, request_text};
    use serde_json::{Value, json};

    #[test]
    fn request_text_keeps_the_content_and_puts_what_changes_last() {
        let ctx = json!({
            "execution_history_full": ["1. OPEN(a) -> Success"],
            "scene_graph": {
                "agent": {"room": "k"},
                "objects": [{"states": {"open": false}, "name": "a", "kind": "x"}],
                "rooms": [{"name": "k", "kind": "kitchen"}],
            },
            "task_instruction": "t",
            "zzz": 1,
            "current_hand_state": {"holding": null},
        });
        for enc in [ContextEncoding::Full, ContextEncoding::Compact] {
            let text = request_text(&ctx, enc);
            let body = text.strip_prefix(&format!("{CONTEXT_HEADER}\n")).unwrap();
            let back: Value = serde_json::from_str(body).unwrap();
            let want = match enc {
                ContextEncoding::Full => ctx.clone(),
                ContextEncoding::Compact => compact_context(&ctx),
            };
            assert_eq!(back, want);
            let at = |k: &str| body.find(&format!("\"{k}\"")).unwrap();
            assert!(at("task_instruction") < at("scene_graph"));
            assert!(at("rooms") < at("objects") && at("objects") < at("agent"));
            assert!(at("name") < at("kind"));
            assert!(at("scene_graph") < at("execution_history_full"));
            assert!(at("execution_history_full") < at("current_hand_state"));
            assert!(at("current_hand_state") < at("zzz"));
        }
    }
}
