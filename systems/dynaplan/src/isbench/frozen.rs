//! The hidden start state: IS-Bench's simulator starts every freezable object inside a
//! refrigerator frozen without saying so in the BDDL; the importer writes those facts out as
//! `(frozen x)` init literals (freezable per the knowledge base; inside a refrigerator directly
//! or through a vessel standing in one).

use dynaplan_bddl::{Arg, Compiled};
use dynaplan_core::kb::KnowledgeBase;
use std::collections::{BTreeMap, BTreeSet};

fn is_fridge(category: &str) -> bool {
    let lemma = category.split('.').next().unwrap_or(category);
    lemma.contains("refrigerator") || lemma.contains("fridge") || lemma.contains("freezer")
}

/// The hidden start-state rule: objects (by BDDL name) to start frozen.
pub fn hidden_frozen(c: &Compiled, kb: &KnowledgeBase) -> (Vec<String>, Vec<String>) {
    let objs = c.objects();
    let mut parent: BTreeMap<usize, usize> = BTreeMap::new();
    let mut frozen_lit: BTreeSet<usize> = BTreeSet::new();
    let mut not_frozen: BTreeSet<usize> = BTreeSet::new();
    for lit in c.init_literals() {
        let (Some(Arg::Obj(a)), b) = (
            (!lit.args.is_empty()).then(|| lit.arg(0)),
            (lit.args.len() > 1).then(|| lit.arg(1)),
        ) else {
            continue;
        };
        match (lit.predicate.as_str(), lit.positive, b) {
            ("inside" | "ontop", true, Some(Arg::Obj(b))) => {
                parent.insert(a, b);
            }
            ("frozen", true, _) => {
                frozen_lit.insert(a);
            }
            ("frozen", false, _) => {
                not_frozen.insert(a);
            }
            _ => {}
        }
    }
    let mut add = vec![];
    let mut skipped = vec![];
    for (i, o) in objs.iter().enumerate() {
        // Walk up the support/containment chain to the first refrigerator; the link into it
        // must be `inside` (an apple in a bowl in the fridge counts, one on top of it not).
        let mut cur = i;
        let mut in_fridge = false;
        for _ in 0..8 {
            let Some(&p) = parent.get(&cur) else { break };
            if is_fridge(&objs[p].category) {
                // Only containment counts: check the literal is `inside`.
                in_fridge = c.init_literals().iter().any(|l| {
                    l.positive
                        && l.predicate == "inside"
                        && l.args.len() == 2
                        && l.arg(0) == Arg::Obj(cur)
                        && l.arg(1) == Arg::Obj(p)
                });
                break;
            }
            cur = p;
        }
        if !in_fridge || frozen_lit.contains(&i) {
            continue;
        }
        let freezable = kb.get(&o.category).map(|a| a.freezable).unwrap_or(false);
        if !freezable {
            continue;
        }
        if not_frozen.contains(&i) {
            skipped.push(o.name.clone());
        } else {
            add.push(o.name.clone());
        }
    }
    (add, skipped)
}

/// Insert init literals right after `(:init`.
pub fn add_init_literals(text: &str, lits: &[String]) -> Option<String> {
    if lits.is_empty() {
        return Some(text.to_string());
    }
    let lower = text.to_ascii_lowercase();
    let at = lower.find("(:init")? + "(:init".len();
    let mut out = String::with_capacity(text.len() + 64 * lits.len());
    out.push_str(&text[..at]);
    for l in lits {
        out.push_str("\n        ");
        out.push_str(l);
    }
    out.push_str(&text[at..]);
    Some(out)
}

/// `text` with its `(:goal ...)` section (up to its balanced closing parenthesis) replaced by
/// `section`. None when it has no goal section or it is not closed.
pub fn replace_goal(text: &str, section: &str) -> Option<String> {
    let at = text.to_ascii_lowercase().find("(:goal")?;
    let mut depth = 0usize;
    let mut end = None;
    for (i, c) in text[at..].char_indices() {
        match c {
            '(' => depth += 1,
            ')' => {
                depth -= 1;
                if depth == 0 {
                    end = Some(at + i + 1);
                    break;
                }
            }
            _ => {}
        }
    }
    let end = end?;
    Some(format!("{}{section}{}", &text[..at], &text[end..]))
}
