//! Text normalisation for `sft check`: the canonical observable context (what two samples must
//! share to count as "the same situation"), the canonical target action, and object names.
//!
//! A *token* is a maximal run of ASCII letters, digits, `_`, `-` and `.`, with trailing dots
//! removed (so `cup.n.01_1.` at the end of a sentence is `cup.n.01_1`).
//!
//! [`canonical_context`] rewrites the user text so:
//! - every token ending in `_` followed by digits, whose part before that has a letter (an
//!   object instance id such as `apple.n.01_1` or `countertop_2`, a room such as `kitchen_0`,
//!   an image name such as `egocentric_before_step_4`), ends in `_#` instead;
//! - the number after any JSON key ending in `step` (`"step": 7`, `"last_seen_step":3`) is `#`
//!   (a `null` stays `null`);
//! - a JSON string starting with digits and `". "` (the `execution_history_full` entries,
//!   `"3. GRASP(cup.n.01_1) -> Success"`) starts with `#. ` instead.
//!
//! Nothing else changes: the task, the goal, states, positions and the history's actions,
//! statuses and messages stay as written.

/// Whether `c` belongs to a token.
fn token_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.')
}

/// The tokens of `text` (see the module docs), with their byte ranges.
pub fn tokens(text: &str) -> impl Iterator<Item = (usize, &str)> {
    let mut out = vec![];
    let mut start = None;
    for (i, c) in text
        .char_indices()
        .chain(std::iter::once((text.len(), ' ')))
    {
        match (start, token_char(c)) {
            (None, true) => start = Some(i),
            (Some(s), false) => {
                let t = text[s..i].trim_end_matches('.');
                if !t.is_empty() {
                    out.push((s, t));
                }
                start = None;
            }
            _ => {}
        }
    }
    out.into_iter()
}

/// Whether `t` is a BDDL object instance name: `[a-z][a-z0-9_-]*\.n\.[0-9]+_[0-9]+`
/// (`apple.n.01_1`, `hard-boiled_egg.n.01_2`).
pub fn is_bddl_instance(t: &str) -> bool {
    let Some((word, rest)) = t.split_once(".n.") else {
        return false;
    };
    let Some((sense, inst)) = rest.split_once('_') else {
        return false;
    };
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    word.starts_with(|c: char| c.is_ascii_lowercase())
        && word
            .bytes()
            .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'_' || b == b'-')
        && digits(sense)
        && digits(inst)
}

/// `t` with a trailing `_<digits>` instance suffix replaced by `_#`, when the part before it
/// has a letter; None if `t` has no such suffix.
fn instance_stem(t: &str) -> Option<&str> {
    let (stem, n) = t.rsplit_once('_')?;
    (!n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()) && stem.contains(char::is_alphabetic))
        .then_some(stem)
}

/// `text` with every instance suffix of its tokens replaced by `_#`.
pub fn canonical_names(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut last = 0;
    for (at, t) in tokens(text) {
        if let Some(stem) = instance_stem(t) {
            out.push_str(&text[last..at]);
            out.push_str(stem);
            out.push_str("_#");
            last = at + t.len();
        }
    }
    out.push_str(&text[last..]);
    out
}

/// The canonical observable context of a sample's user text (see the module docs).
pub fn canonical_context(text: &str) -> String {
    let text = canonical_names(text);
    let b = text.as_bytes();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    let digits_from = |j: usize| {
        let mut k = j;
        while k < b.len() && b[k].is_ascii_digit() {
            k += 1;
        }
        k
    };
    while i < b.len() {
        // `step": N` (any key ending in `step`).
        if text[i..].starts_with("step\"") {
            let mut j = i + 5;
            while j < b.len() && b[j] == b' ' {
                j += 1;
            }
            if j < b.len() && b[j] == b':' {
                j += 1;
                while j < b.len() && b[j] == b' ' {
                    j += 1;
                }
                let k = digits_from(j);
                if k > j {
                    out.push_str(&text[i..j]);
                    out.push('#');
                    i = k;
                    continue;
                }
            }
        }
        // `"N. ` at the start of a string.
        if b[i] == b'"' {
            let k = digits_from(i + 1);
            if k > i + 1 && text[k..].starts_with(". ") {
                out.push_str("\"#");
                i = k;
                continue;
            }
        }
        let c = text[i..].chars().next().expect("char boundary");
        out.push(c);
        i += c.len_utf8();
    }
    out
}

/// The canonical form of a call: `PRIMITIVE(arg, ...)` with instance suffixes as `_#`, so
/// targets compare the way their contexts do.
pub fn canonical_action(primitive: &str, args: &[String]) -> String {
    canonical_names(&format!("{primitive}({})", args.join(", ")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn instance_ids_lose_their_number() {
        assert_eq!(
            canonical_names("GRASP(apple.n.01_1) near countertop_12 in kitchen_0."),
            "GRASP(apple.n.01_#) near countertop_# in kitchen_#."
        );
        // Synset senses, plain numbers and words without an instance suffix stay.
        assert_eq!(
            canonical_names("apple.n.01 at 1.25, 3_4, step_ x_"),
            "apple.n.01 at 1.25, 3_4, step_ x_"
        );
    }

    #[test]
    fn step_numbers_are_normalised() {
        let a = r#"{"execution_history_tail":[{"step":3,"action":"OPEN(fridge.n.01_1)"}],"execution_history_full":["3. OPEN(fridge.n.01_1) -> Success"],"scene_graph":{"objects":[{"name":"apple.n.01_2","last_seen_step": 12},{"name":"cup.n.01_1","last_seen_step":null}]},"attached_images":["egocentric_before_step_3"]}"#;
        let b = r#"{"execution_history_tail":[{"step":9,"action":"OPEN(fridge.n.01_4)"}],"execution_history_full":["9. OPEN(fridge.n.01_4) -> Success"],"scene_graph":{"objects":[{"name":"apple.n.01_1","last_seen_step": 0},{"name":"cup.n.01_3","last_seen_step":null}]},"attached_images":["egocentric_before_step_9"]}"#;
        assert_eq!(canonical_context(a), canonical_context(b));
        assert_eq!(
            canonical_context(a),
            r##"{"execution_history_tail":[{"step":#,"action":"OPEN(fridge.n.01_#)"}],"execution_history_full":["#. OPEN(fridge.n.01_#) -> Success"],"scene_graph":{"objects":[{"name":"apple.n.01_#","last_seen_step": #},{"name":"cup.n.01_#","last_seen_step":null}]},"attached_images":["egocentric_before_step_#"]}"##
        );
    }

    #[test]
    fn other_differences_stay() {
        let a = r#"{"current_hand_state":{"holding":null},"pos":[1.5,2.0],"status":"success"}"#;
        let b = r#"{"current_hand_state":{"holding":"apple.n.01_1"},"pos":[1.5,2.0],"status":"success"}"#;
        let c = r#"{"current_hand_state":{"holding":null},"pos":[1.5,2.5],"status":"success"}"#;
        assert_ne!(canonical_context(a), canonical_context(b));
        assert_ne!(canonical_context(a), canonical_context(c));
        // A number that does not follow a step key is kept, even at the start of a string.
        assert_eq!(
            canonical_context(r#"["12 cups","3.5"]"#),
            r#"["12 cups","3.5"]"#
        );
    }

    #[test]
    fn tokens_and_bddl_names() {
        let t: Vec<&str> = tokens("Grasp cup.n.01_1. Then (hard-boiled_egg.n.01_2), x")
            .map(|(_, t)| t)
            .collect();
        assert_eq!(
            t,
            ["Grasp", "cup.n.01_1", "Then", "hard-boiled_egg.n.01_2", "x"]
        );
        assert!(is_bddl_instance("cup.n.01_1"));
        assert!(is_bddl_instance("hard-boiled_egg.n.01_2"));
        assert!(!is_bddl_instance("cup.n.01"));
        assert!(!is_bddl_instance("Cup.n.01_1"));
        assert!(!is_bddl_instance("kitchen_0"));
        assert_eq!(
            canonical_action("PLACE_ON", &["cup.n.01_2".into(), "table_3".into()]),
            "PLACE_ON(cup.n.01_#, table_#)"
        );
    }
}
