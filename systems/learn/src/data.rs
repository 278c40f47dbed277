//! Reading the SFT samples `dynaplan synthesize` writes (`sft/messages.jsonl`, or
//! `sft/sharegpt.jsonl` when there is no messages file).
//!
//! The user turn holds the planner context JSON after the line `Current task context JSON:`
//! (images ride alongside and are ignored here); the assistant turn holds the target
//! `{"primitive", "args", "confidence", "rationale"}`, possibly after a `<think>…</think>` block or
//! inside a fence: it is read with the same tolerant extraction the `openai` planner uses.

use crate::LearnError;
use serde_json::Value;
use std::path::{Path, PathBuf};

/// One training sample.
#[derive(Clone, Debug)]
pub struct Sample {
    /// `file:line` it came from.
    pub origin: String,
    pub context: Value,
    pub primitive: String,
    pub args: Vec<String>,
}

/// The samples file of a folder: DIR/sft/messages.jsonl, DIR/messages.jsonl, then the
/// sharegpt variants; a path to a `.jsonl` file is used as it is.
pub fn samples_file(dir: &Path) -> Result<PathBuf, LearnError> {
    if dir.is_file() {
        return Ok(dir.to_path_buf());
    }
    for c in [
        "sft/messages.jsonl",
        "messages.jsonl",
        "sft/sharegpt.jsonl",
        "sharegpt.jsonl",
    ] {
        let p = dir.join(c);
        if p.is_file() {
            return Ok(p);
        }
    }
    Err(LearnError::Input(format!(
        "{}: no SFT samples (expected sft/messages.jsonl or sft/sharegpt.jsonl, as `dynaplan synthesize` writes)",
        dir.display()
    )))
}

/// The context JSON inside a user turn's text (the first JSON object in it).
pub fn context_from_text(text: &str) -> Option<Value> {
    let start = match text.find("Current task context JSON:") {
        Some(i) => i + text[i..].find('{')?,
        None => text.find('{')?,
    };
    let mut de = serde_json::Deserializer::from_str(&text[start..]).into_iter::<Value>();
    match de.next() {
        Some(Ok(v @ Value::Object(_))) => Some(v),
        _ => None,
    }
}

/// Text of a chat `content`: a string, or the concatenated `text` parts of an array.
pub fn content_text(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        Value::Array(parts) => parts
            .iter()
            .filter_map(|p| match p {
                Value::String(s) => Some(s.as_str()),
                _ => p["text"].as_str(),
            })
            .collect::<Vec<_>>()
            .join(""),
        _ => String::new(),
    }
}

/// (primitive, args) of a target reply; `NAME(a, b)` in the primitive field is accepted.
pub fn target_from_text(text: &str) -> Result<(String, Vec<String>), String> {
    let v = dynaplan_llm::extract_json_object(text).map_err(|e| e.to_string())?;
    let prim = v["primitive"]
        .as_str()
        .ok_or("the target has no \"primitive\" string")?;
    let (mut p, mut args) = crate::features::parse_action(prim);
    if let Some(a) = v["args"].as_array()
        && (!a.is_empty() || args.is_empty())
    {
        args = a
            .iter()
            .map(|x| match x {
                Value::String(s) => s.trim().to_string(),
                other => other.to_string(),
            })
            .collect();
    }
    p = p.trim().to_ascii_uppercase();
    if p.is_empty() {
        return Err("the target's primitive is empty".into());
    }
    Ok((p, args))
}

fn turns(v: &Value) -> Option<(String, String)> {
    // messages.jsonl: {"messages": [{"role", "content"}]}
    if let Some(m) = v["messages"].as_array() {
        let user = m.iter().rev().find(|t| t["role"] == "user")?;
        let asst = m.iter().rev().find(|t| t["role"] == "assistant")?;
        return Some((
            content_text(&user["content"]),
            content_text(&asst["content"]),
        ));
    }
    // sharegpt.jsonl: {"conversations": [{"from", "value"}]}
    let c = v["conversations"].as_array()?;
    let user = c.iter().rev().find(|t| t["from"] == "human")?;
    let asst = c.iter().rev().find(|t| t["from"] == "gpt")?;
    Some((content_text(&user["value"]), content_text(&asst["value"])))
}

/// Read one samples file. A line that is not a sample (not UTF-8, not JSON, no context, a
/// context over the model's size bounds, no action target) is an error naming file and line.
pub fn read_samples(path: &Path) -> Result<Vec<Sample>, LearnError> {
    let bytes = std::fs::read(path).map_err(|e| LearnError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    let mut out = vec![];
    for (i, raw) in bytes.split(|&b| b == b'\n').enumerate() {
        let origin = format!("{}:{}", path.display(), i + 1);
        let bad = |what: &str| LearnError::Input(format!("{origin}: {what}"));
        let line = std::str::from_utf8(raw)
            .map_err(|e| bad(&format!("not UTF-8 ({e})")))?
            .trim_end_matches('\r');
        if line.trim().is_empty() {
            continue;
        }
        let v: Value =
            serde_json::from_str(line).map_err(|e| bad(&format!("not a JSON object ({e})")))?;
        let (user, asst) = turns(&v).ok_or_else(|| {
            bad("expected {\"messages\": [...user, assistant]} or {\"conversations\": [...human, gpt]}")
        })?;
        let context = context_from_text(&user)
            .ok_or_else(|| bad("the user turn holds no context JSON object"))?;
        crate::features::check_bounds(&context).map_err(|e| bad(&e))?;
        let (primitive, args) = target_from_text(&asst)
            .map_err(|e| bad(&format!("the assistant turn is no action target: {e}")))?;
        out.push(Sample {
            origin,
            context,
            primitive,
            args,
        });
    }
    Ok(out)
}

/// Samples of several folders, in the order given.
pub fn read_dirs(dirs: &[PathBuf]) -> Result<Vec<Sample>, LearnError> {
    let mut out = vec![];
    for d in dirs {
        out.extend(read_samples(&samples_file(d)?)?);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn targets_parse_with_think_blocks_and_call_syntax() {
        let t = "<think>the cup fell; pick it up again</think>\n{\"primitive\":\"grasp\",\"args\":[\"cup_1\"],\"confidence\":0.9,\"rationale\":\"x\"}";
        assert_eq!(
            target_from_text(t).unwrap(),
            ("GRASP".to_string(), vec!["cup_1".to_string()])
        );
        let t = r#"{"primitive":"PLACE_ON_TOP(cup_1, table_2)","args":[]}"#;
        assert_eq!(target_from_text(t).unwrap().1, vec!["cup_1", "table_2"]);
        assert!(target_from_text("no json").is_err());
    }

    #[test]
    fn context_is_found_after_the_marker_and_images() {
        let t = "<image><image>Current task context JSON:\n{\"object_list\":[\"a\"]} trailing";
        assert_eq!(context_from_text(t).unwrap()["object_list"][0], "a");
    }

    #[test]
    fn bad_lines_name_file_and_line() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("messages.jsonl");
        std::fs::write(&p, "\n{\"messages\": []}\n").unwrap();
        let e = read_samples(&p).unwrap_err().to_string();
        assert!(e.contains("messages.jsonl:2"), "{e}");
    }

    #[test]
    fn invalid_utf8_names_its_line() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("messages.jsonl");
        std::fs::write(&p, b"\n\n{\"messages\": \"\xff\xfe\"}\n").unwrap();
        let e = read_samples(&p).unwrap_err().to_string();
        assert!(e.contains("messages.jsonl:3: not UTF-8"), "{e}");
    }
}
