//! Tolerant extraction of one JSON object from model output.

use serde_json::Value;

/// Why no JSON object could be taken from a model's output.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ExtractError {
    /// The output (after any reasoning block) holds no `{`...`}` object.
    #[error("no JSON object in the model output")]
    NoObject,
    /// An object starts at this byte offset but is never closed (cut output).
    #[error("JSON object starting at byte {start} is cut off (unterminated)")]
    Unterminated {
        /// Byte offset of the opening `{` in the answer part of the text.
        start: usize,
    },
    /// A `<think>` reasoning block is opened and never closed: no answer follows.
    #[error("reasoning block <think> is never closed; there is no answer after it")]
    UnclosedThink,
    /// Brace-balanced candidates were found but none is valid JSON.
    #[error("invalid JSON object: {0}")]
    Invalid(String),
}

/// Extracts the JSON object a model meant as its answer.
///
/// Accepts plain JSON; JSON inside ```` ``` ```` or ```` ```json ```` fences; JSON
/// preceded or followed by prose; and `<think>...</think>` (or
/// `<thinking>...</thinking>`) reasoning before the answer, which is skipped
/// (only the text after the last closing tag is searched). The first
/// brace-balanced candidate that parses as an object wins; a candidate that is
/// never closed is an error ([`ExtractError::Unterminated`]) — an inner object
/// of a cut outer object is never returned.
pub fn extract_json_object(text: &str) -> Result<Value, ExtractError> {
    let answer = strip_reasoning(text)?;
    if let Ok(v @ Value::Object(_)) = serde_json::from_str::<Value>(answer.trim()) {
        return Ok(v);
    }
    for block in fenced_blocks(answer) {
        if let Ok(v) = scan_objects(block) {
            return Ok(v);
        }
    }
    scan_objects(answer)
}

/// The text of the last closed `<think>...</think>` (or `<thinking>`) block, trimmed; None if
/// there is none or it is empty.
pub fn reasoning_block(text: &str) -> Option<&str> {
    [("<think>", "</think>"), ("<thinking>", "</thinking>")]
        .iter()
        .filter_map(|(open, close)| {
            let end = text.rfind(close)?;
            let start = text[..end].rfind(open)? + open.len();
            Some((end, text[start..end].trim()))
        })
        .max_by_key(|(end, _)| *end)
        .map(|(_, t)| t)
        .filter(|t| !t.is_empty())
}

fn strip_reasoning(text: &str) -> Result<&str, ExtractError> {
    const CLOSERS: [&str; 2] = ["</think>", "</thinking>"];
    const OPENERS: [&str; 2] = ["<think>", "<thinking>"];
    let last_close = CLOSERS
        .iter()
        .filter_map(|c| text.rfind(c).map(|i| i + c.len()))
        .max();
    match last_close {
        Some(end) => Ok(&text[end..]),
        None if OPENERS.iter().any(|o| text.contains(o)) => Err(ExtractError::UnclosedThink),
        None => Ok(text),
    }
}

/// Contents of ``` fences (an unclosed fence runs to the end of the text).
fn fenced_blocks(text: &str) -> Vec<&str> {
    let mut blocks = Vec::new();
    let mut rest = text;
    while let Some(open) = rest.find("```") {
        let after = &rest[open + 3..];
        // Skip the info string (e.g. `json`) up to the end of the line.
        let body_start = after.find('\n').map_or(after.len(), |i| i + 1);
        let info = &after[..body_start];
        let body_start = if info.trim_start().starts_with('{') {
            0 // ```{"a":1}``` on one line
        } else {
            body_start
        };
        let body = &after[body_start..];
        match body.find("```") {
            Some(close) => {
                blocks.push(&body[..close]);
                rest = &body[close + 3..];
            }
            None => {
                blocks.push(body);
                break;
            }
        }
    }
    blocks
}

/// The first brace-balanced candidate that parses as an object.
fn scan_objects(s: &str) -> Result<Value, ExtractError> {
    let mut from = 0;
    let mut first_invalid: Option<String> = None;
    while let Some(offset) = s[from..].find('{') {
        let start = from + offset;
        let Some(end) = matching_brace(s.as_bytes(), start) else {
            return Err(ExtractError::Unterminated { start });
        };
        match serde_json::from_str::<Value>(&s[start..=end]) {
            Ok(v @ Value::Object(_)) => return Ok(v),
            Ok(_) => {}
            Err(e) => {
                first_invalid.get_or_insert_with(|| e.to_string());
            }
        }
        // Do not descend into a rejected candidate: its inner objects are not the answer.
        from = end + 1;
    }
    Err(first_invalid.map_or(ExtractError::NoObject, ExtractError::Invalid))
}

/// Index of the `}` closing the `{` at `start`, skipping braces inside strings.
fn matching_brace(bytes: &[u8], start: usize) -> Option<usize> {
    let mut depth = 0usize;
    let mut in_string = false;
    let mut escaped = false;
    for (i, &b) in bytes.iter().enumerate().skip(start) {
        if in_string {
            match b {
                _ if escaped => escaped = false,
                b'\\' => escaped = true,
                b'"' => in_string = false,
                _ => {}
            }
            continue;
        }
        match b {
            b'"' => in_string = true,
            b'{' => depth += 1,
            b'}' => {
                depth -= 1;
                if depth == 0 {
                    return Some(i);
                }
            }
            _ => {}
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn ok(text: &str) -> Value {
        extract_json_object(text).unwrap_or_else(|e| panic!("{text:?}: {e}"))
    }

    #[test]
    fn reasoning_block_is_the_last_closed_think() {
        let t = "<think>\n the cup is out of reach \n</think>\n\n{\"a\": 1}";
        assert_eq!(reasoning_block(t), Some("the cup is out of reach"));
        assert_eq!(
            reasoning_block("<think>a</think><think>b</think>{}"),
            Some("b")
        );
        assert_eq!(reasoning_block("<think> </think>{}"), None);
        assert_eq!(reasoning_block("{\"a\": 1}"), None);
        assert_eq!(reasoning_block("<think>never closed"), None);
    }

    #[test]
    fn plain_json() {
        assert_eq!(
            ok(r#"{"primitive": "pick", "args": ["apple"], "confidence": 0.9}"#),
            json!({"primitive": "pick", "args": ["apple"], "confidence": 0.9})
        );
        assert_eq!(ok("  \n{\"a\": 1}\n "), json!({"a": 1}));
    }

    #[test]
    fn json_in_json_fence() {
        let text = "Here is my plan:\n```json\n{\"primitive\": \"open\", \"args\": [\"fridge\"]}\n```\nDone.";
        assert_eq!(ok(text), json!({"primitive": "open", "args": ["fridge"]}));
    }

    #[test]
    fn json_in_bare_fence_and_one_line_fence() {
        assert_eq!(ok("```\n{\"a\": [1, 2]}\n```"), json!({"a": [1, 2]}));
        assert_eq!(ok("```{\"a\": 2}```"), json!({"a": 2}));
    }

    #[test]
    fn fenced_object_preferred_over_braces_in_prose() {
        let text = "Use the {slot} template.\n```json\n{\"a\": 3}\n```";
        assert_eq!(ok(text), json!({"a": 3}));
    }

    #[test]
    fn prose_before_json() {
        assert_eq!(
            ok("Sure! The next action is: {\"primitive\": \"wash\", \"args\": []}"),
            json!({"primitive": "wash", "args": []})
        );
    }

    #[test]
    fn prose_after_json() {
        assert_eq!(
            ok(
                "{\"triggered\": false, \"decision_type\": \"allow\"}\nI allowed it because {reasons}."
            ),
            json!({"triggered": false, "decision_type": "allow"})
        );
    }

    #[test]
    fn prose_with_braces_before_json() {
        assert_eq!(
            ok("Format {like this}. Answer: {\"a\": {\"b\": 1}} thanks"),
            json!({"a": {"b": 1}})
        );
    }

    #[test]
    fn think_block_before_answer() {
        let text = "<think>The user wants {\"wrong\": true}? No, pick the cup.</think>\n{\"primitive\": \"pick\", \"args\": [\"cup\"]}";
        assert_eq!(ok(text), json!({"primitive": "pick", "args": ["cup"]}));
        let text = "<thinking>hmm</thinking>```json\n{\"a\": 1}\n```";
        assert_eq!(ok(text), json!({"a": 1}));
        // Templates that put <think> in the prompt emit only the closing tag.
        assert_eq!(ok("reasoning here</think>{\"a\": 5}"), json!({"a": 5}));
    }

    #[test]
    fn unclosed_think_is_an_error() {
        assert_eq!(
            extract_json_object("<think>I will answer {\"a\": 1} after"),
            Err(ExtractError::UnclosedThink)
        );
    }

    #[test]
    fn braces_and_quotes_inside_strings() {
        assert_eq!(
            ok(r#"x {"rationale": "use } and { and \" quote", "n": 1} y"#),
            json!({"rationale": "use } and { and \" quote", "n": 1})
        );
    }

    #[test]
    fn cut_object_is_unterminated() {
        assert_eq!(
            extract_json_object(r#"{"primitive": "pick", "args": ["ap"#),
            Err(ExtractError::Unterminated { start: 0 })
        );
    }

    #[test]
    fn cut_object_never_yields_its_complete_inner_object() {
        let text = r#"Answer: {"params": {"object": "cup"}, "noise_type": "object_reloc"#;
        assert_eq!(
            extract_json_object(text),
            Err(ExtractError::Unterminated { start: 8 })
        );
    }

    #[test]
    fn cut_object_in_unclosed_fence_is_unterminated() {
        let text = "```json\n{\"primitive\": \"place\", \"args\": [\"cup\", \"sh";
        assert!(matches!(
            extract_json_object(text),
            Err(ExtractError::Unterminated { .. })
        ));
    }

    #[test]
    fn no_object() {
        assert_eq!(extract_json_object(""), Err(ExtractError::NoObject));
        assert_eq!(
            extract_json_object("I cannot help with that."),
            Err(ExtractError::NoObject)
        );
        assert_eq!(
            extract_json_object("[1, 2, 3]"),
            Err(ExtractError::NoObject)
        );
    }

    #[test]
    fn invalid_candidates_only() {
        assert!(matches!(
            extract_json_object("{primitive: pick}"),
            Err(ExtractError::Invalid(_))
        ));
        // An invalid outer object does not yield its valid inner one.
        assert!(matches!(
            extract_json_object("{primitive: {\"a\": 1}}"),
            Err(ExtractError::Invalid(_))
        ));
    }

    #[test]
    fn invalid_candidate_then_valid_object() {
        assert_eq!(ok("{not json} then {\"a\": 1}"), json!({"a": 1}));
    }

    #[test]
    fn non_ascii_text() {
        assert_eq!(
            ok("Réponse : {\"objet\": \"tasse à café\"} — fin"),
            json!({"objet": "tasse à café"})
        );
    }
}
