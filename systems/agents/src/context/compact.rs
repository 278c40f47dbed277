//! The compact encoding of a context ([`compact_context`]).

use serde_json::Value;

/// The context with the same information in fewer tokens: inside its fields, values that say
/// nothing (`null`, `""`, `[]`, `{}`; not the hand's `"holding": null`) left out of objects,
/// and numbers rounded to 2 decimals. The top-level fields the prompt names all stay, empty or
/// not.
pub fn compact_context(ctx: &Value) -> Value {
    let mut v = ctx.clone();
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
