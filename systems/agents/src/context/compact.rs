//! The compact encoding of a context ([`compact_context`]).

use serde_json::Value;

/// The context with the same information in fewer tokens: inside its fields, values that say
/// nothing (`null`, `""`, `[]`, `{}`; not the hand's `"holding": null`) left out of objects,
/// and numbers rounded to 2 decimals. The top-level fields the prompt names all stay, empty or
/// not.
pub fn compact_context(ctx: &Value) -> Value {
    let mut v = ctx.clone();
    drop_tail_steps_from_full(&mut v);
    list_objects_in_view(&mut v);
    match &mut v {
        Value::Object(m) => m.values_mut().for_each(prune),
        other => prune(other),
    }
    v
}

fn prune(v: &mut Value) {
    match v {
        Value::Object(m) => {
            for x in m.values_mut() {
                prune(x);
            }
            // `"holding": null` says the hand is empty: kept.
            m.retain(|k, x| k == "holding" || !is_empty_value(x));
        }
        Value::Array(a) => a.iter_mut().for_each(prune),
        Value::Number(n) => {
            if let Some(f) = n.as_f64().filter(|_| !n.is_i64() && !n.is_u64()) {
                let r = (f * 100.0).round() / 100.0;
                *v = if r.fract() == 0.0 && r.abs() < 1e15 {
                    Value::from(r as i64)
                } else {
                    serde_json::Number::from_f64(r).map_or(Value::Null, Value::Number)
                };
            }
        }
        _ => {}
    }
}

fn is_empty_value(v: &Value) -> bool {
    match v {
        Value::Null => true,
        Value::String(s) => s.is_empty(),
        Value::Array(a) => a.is_empty(),
        Value::Object(m) => m.is_empty(),
        _ => false,
    }
}

/// The lines of `execution_history_full` (`"N. ACTION -> Status"`) of the steps
/// `execution_history_tail` shows in detail are left out: the full history then lists the
/// steps before the tail, and it changes only when the tail's window moves.
fn drop_tail_steps_from_full(v: &mut Value) {
    let shown: Vec<u64> = v["execution_history_tail"]
        .as_array()
        .map(|t| t.iter().filter_map(|e| e["step"].as_u64()).collect())
        .unwrap_or_default();
    if let Some(full) = v
        .get_mut("execution_history_full")
        .and_then(Value::as_array_mut)
    {
        full.retain(|line| {
            line.as_str()
                .and_then(super::full_history_step)
                .is_none_or(|s| !shown.contains(&s))
        });
    }
}

/// The scene-graph entries the robot sees now (`last_seen_step` = `current_step`) lose their
/// `last_seen_step`, and their names are listed in `in_view_now`: an entry then stays the same
/// while its object stays in view, and what changes with every look is one short list.
fn list_objects_in_view(v: &mut Value) {
    let Some(now) = v["current_step"].as_u64() else {
        return;
    };
    let Some(objs) = v
        .pointer_mut("/scene_graph/objects")
        .and_then(Value::as_array_mut)
    else {
        return;
    };
    let mut in_view = vec![];
    for o in objs.iter_mut().filter_map(Value::as_object_mut) {
        if o.get("last_seen_step").and_then(Value::as_u64) == Some(now) {
            o.remove("last_seen_step");
            in_view.extend(o.get("name").cloned());
        }
    }
    if !in_view.is_empty() {
        v["in_view_now"] = Value::Array(in_view);
    }
}
