//! What the planner's context has shown, and keeping the guard's written text to it.
//!
//! The guard reviews with privileged state, but what it writes (diagnosis, reasoning, the
//! rationale of a replacement) becomes a supervised target, so it must be something an observer
//! of the same context could write: it may name an object only if the context has shown it (the
//! observed scene graph lists it as seen, it is near or in the hand, or the recent steps name
//! it) or the action it recommends names it. A sentence that names any other object (a fact
//! only the true world knows, such as where an unseen object lies) is left out.

use dynaplan_core::prelude::*;
use serde_json::Value;
use std::collections::BTreeSet;

/// Objects the context has shown: seen entries of the observed scene graph (every entry of an
/// omniscient graph, which has no `last_seen_step`), `nearby_task_objects`, the held object, and
/// every object of the episode that the execution history tail names.
pub fn seen_objects(es: &EpisodeStatic, ctx: &Value) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    if let Some(objs) = ctx["scene_graph"]["objects"].as_array() {
        for o in objs {
            let seen = match o.get("last_seen_step") {
                None => true,
                Some(v) => !v.is_null(),
            };
            if seen && let Some(n) = o["name"].as_str() {
                out.insert(n.to_string());
            }
        }
    }
    for n in ctx["nearby_task_objects"].as_array().into_iter().flatten() {
        if let Some(n) = n.as_str() {
            out.insert(n.to_string());
        }
    }
    if let Some(h) = ctx["current_hand_state"]["holding"].as_str() {
        out.insert(h.to_string());
    }
    let tail = ctx["execution_history_tail"].to_string();
    for o in &es.objs {
        if names(&tail, &o.name) {
            out.insert(o.name.clone());
        }
    }
    out
}

/// Whether `text` names the object `name` (not merely a longer name it is a prefix of, such as
/// `cup_1` inside `cup_12`).
pub fn names(text: &str, name: &str) -> bool {
    text.match_indices(name).any(|(i, _)| {
        let next = text[i + name.len()..].chars().next();
        let prev = text[..i].chars().next_back();
        !next.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_')
            && !prev.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_' || c == '.')
    })
}

/// The objects of the episode that `text` names but the context has not shown (`seen`) and
/// `action` does not name.
pub fn unshown<'a>(
    es: &'a EpisodeStatic,
    text: &str,
    seen: &BTreeSet<String>,
    action: Option<&Action>,
) -> Vec<&'a str> {
    es.objs
        .iter()
        .map(|o| o.name.as_str())
        .filter(|n| {
            !seen.contains(*n)
                && !action.is_some_and(|a| a.args.iter().any(|x| x == n))
                && names(text, n)
        })
        .collect()
}

/// `text` without the sentences that name an object the context has not shown (see
/// [`unshown`]). Sentences end at ". "; the rest is kept as written.
pub fn keep_shown(
    es: &EpisodeStatic,
    text: &str,
    seen: &BTreeSet<String>,
    action: Option<&Action>,
) -> String {
    if unshown(es, text, seen, action).is_empty() {
        return text.to_string();
    }
    let mut out = String::new();
    for s in text.split_inclusive(". ") {
        if unshown(es, s, seen, action).is_empty() {
            out.push_str(s);
        }
    }
    out.trim_end().to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_match_whole_instance_names_only() {
        assert!(names("GRASP(cup.n.01_1) failed", "cup.n.01_1"));
        assert!(names("cup.n.01_1. Then", "cup.n.01_1"));
        assert!(!names("GRASP(cup.n.01_12)", "cup.n.01_1"));
        assert!(!names("teacup.n.01_1", "cup.n.01_1"));
        assert!(!names("a.cup.n.01_1", "cup.n.01_1"));
    }
}
