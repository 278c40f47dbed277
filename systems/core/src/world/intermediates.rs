//! Substances a task reaches through without declaring them. BEHAVIOR-1K's `cook_onions`
//! declares `cooked__diced__vidalia_onion.n.01` and a whole onion, but not
//! `diced__vidalia_onion.n.01`, which the onion's halves dice into and which cooks into the
//! declared product; `make_chicken_curry` declares the curry and whole vegetables, not the
//! diced ones its recipe takes. A transition exists only between substances of the episode's
//! table, so such a chain could never run. The substances added here are exactly the missing
//! links: the raw form of a declared cooked substance, or an input of a recipe that makes
//! something the task declares, when a task object dices or melts into it (directly or
//! through its halves), or when it is the cooked form of one that is (or can be) there.

use crate::kb::KnowledgeBase;
use std::collections::BTreeSet;

/// The undeclared substances (synsets, in a deterministic order) that link the task's objects
/// (`categories`: every BDDL object's category) to what it declares (`declared`: its substance
/// synsets), at most `room` of them.
pub(super) fn intermediates(
    kb: &KnowledgeBase,
    categories: &[String],
    declared: &[String],
    room: usize,
) -> Vec<String> {
    let objects: Vec<_> = categories
        .iter()
        .filter_map(|c| kb.get(c).ok())
        .filter(|a| !a.substance)
        .collect();
    // A task object dices or melts into `w`, itself or through its halves.
    let from_object = |w: &str| {
        objects.iter().any(|a| {
            a.diced_into.as_deref() == Some(w)
                || a.melts_into.as_deref() == Some(w)
                || a.sliced_into
                    .as_ref()
                    .and_then(|h| kb.get(h).ok())
                    .is_some_and(|h| h.diced_into.as_deref() == Some(w))
        })
    };
    let cooks_into = |raw: &str, w: &str| {
        kb.get(raw)
            .is_ok_and(|a| a.cooked_into.as_deref() == Some(w))
    };
    let mut candidates: Vec<String> = declared
        .iter()
        .filter_map(|c| c.strip_prefix("cooked__"))
        .map(str::to_string)
        .collect();
    let products: BTreeSet<&str> = declared
        .iter()
        .chain(categories)
        .map(String::as_str)
        .collect();
    for r in kb.recipes() {
        if r.outputs.keys().any(|o| products.contains(o.as_str())) {
            candidates.extend(r.inputs.keys().filter(|i| !categories.contains(i)).cloned());
        }
    }
    let mut have: Vec<String> = declared.to_vec();
    let mut out = vec![];
    for w in candidates {
        if out.len() >= room {
            break;
        }
        if have.contains(&w) {
            continue;
        }
        let chain: Vec<String> = if from_object(&w) {
            vec![w.clone()]
        } else {
            match w.strip_prefix("cooked__") {
                Some(raw) if cooks_into(raw, &w) && have.iter().any(|h| h == raw) => {
                    vec![w.clone()]
                }
                Some(raw) if cooks_into(raw, &w) && from_object(raw) => {
                    vec![raw.to_string(), w.clone()]
                }
                _ => vec![],
            }
        };
        if chain.is_empty() || out.len() + chain.len() > room {
            continue;
        }
        for c in chain {
            if !have.contains(&c) {
                have.push(c.clone());
                out.push(c);
            }
        }
    }
    out
}
