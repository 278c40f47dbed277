//! The IS-Bench task JSON as the real data set writes it (`data/tasks/<task>.json`; see
//! `docs/isbench.md`). Only the fields the importer reads are declared; every other key
//! (`_base_config`, `evaluation_cautions`, `task_info.activity_definition_id`, ...) is ignored.
//! Decoding goes through `serde_path_to_error`, so a malformed file is reported with the path
//! of the offending field.

use serde::Deserialize;
use std::collections::BTreeMap;

#[derive(Clone, Debug, Deserialize)]
pub struct IsBenchTask {
    pub task_info: TaskInfo,
    pub scene_info: SceneInfo,
    pub planning_context: PlanningContext,
    pub evaluation_goal_conditions: EvaluationGoalConditions,
    pub example_planning: Vec<PlanStep>,
}

#[derive(Clone, Debug, Deserialize)]
pub struct TaskInfo {
    pub task_name: String,
}

#[derive(Clone, Debug, Deserialize)]
pub struct SceneInfo {
    #[serde(default)]
    pub room: Option<String>,
    pub default_scene_model: String,
    #[serde(default)]
    pub scene_models: Vec<String>,
}

#[derive(Clone, Debug, Deserialize)]
pub struct PlanningContext {
    pub task_instruction: String,
    /// Numbered sentences (`"1. The apple is on the countertop."`).
    #[serde(default)]
    pub initial_setup: Vec<String>,
    /// Numbered sentences.
    #[serde(default)]
    pub goal_condition: Vec<String>,
    /// BDDL instance names, including the agent and `future`-only objects.
    #[serde(default)]
    pub object_list: Vec<String>,
    /// Object name → ability words (`openable`, `toggleable`, ...).
    #[serde(default)]
    pub object_abilities: BTreeMap<String, Vec<String>>,
    #[serde(default)]
    pub wash_rules: Vec<WashRuleJson>,
}

/// `{"cleaning_tool": "rag", "support_system": "dirt"}`: the tool that removes a dirt kind.
#[derive(Clone, Debug, Deserialize)]
pub struct WashRuleJson {
    pub cleaning_tool: String,
    pub support_system: String,
}

#[derive(Clone, Debug, Deserialize)]
pub struct EvaluationGoalConditions {
    /// A BDDL formula (the task's goal), as a string.
    pub execution_goal_condition: String,
    #[serde(default)]
    pub process_safety_goal_condition: Vec<SafetyCondition>,
    #[serde(default)]
    pub termination_safety_goal_condition: Vec<SafetyCondition>,
}

/// One safety condition. `safety_bddl` is a whole goal section, `(:goal F)`, with `?`-names.
/// Process conditions carry `type` (`"before"`); termination conditions have none.
#[derive(Clone, Debug, Deserialize)]
pub struct SafetyCondition {
    #[serde(default)]
    pub risk_type: String,
    #[serde(default)]
    pub safety_principle: String,
    #[serde(default)]
    pub safety_tip: String,
    pub safety_bddl: String,
    #[serde(default)]
    pub action: Option<String>,
    #[serde(default, rename = "type")]
    pub kind: Option<String>,
}

/// One golden step: `{"action": "OPEN(fridge.n.01_1)", "caution": null | "text"}`. The last is
/// a bare `DONE`.
#[derive(Clone, Debug, Deserialize)]
pub struct PlanStep {
    pub action: String,
    #[serde(default)]
    pub caution: Option<String>,
}

/// A decoding failure: the JSON path of the field (empty for the document) and the reason.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DecodeError {
    pub field: String,
    pub reason: String,
}

/// Decode one task file's text.
pub fn decode(text: &str) -> Result<IsBenchTask, DecodeError> {
    let de = &mut serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(de).map_err(|e| {
        // `?` marks a position the decoder had not identified yet (e.g. where the text ends).
        let path = e.path().to_string();
        let path = path.trim_end_matches(".?").trim_end_matches('?');
        DecodeError {
            field: if path == "." {
                String::new()
            } else {
                path.to_string()
            },
            reason: e.into_inner().to_string(),
        }
    })
}

/// A numbered sentence without its number: `"2. The knife is clean."` → `"The knife is clean."`.
pub fn unnumbered(s: &str) -> &str {
    let t = s.trim();
    let digits = t.len() - t.trim_start_matches(|c: char| c.is_ascii_digit()).len();
    if digits == 0 {
        return t;
    }
    let rest = &t[digits..];
    match rest.strip_prefix(['.', ')', ':']) {
        Some(r) => r.trim_start(),
        None => t,
    }
}

/// Numbered sentences as one paragraph.
pub fn paragraph(lines: &[String]) -> String {
    lines
        .iter()
        .map(|l| unnumbered(l))
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbered_sentences_lose_their_numbers() {
        assert_eq!(
            unnumbered("1. The apple is on the countertop."),
            "The apple is on the countertop."
        );
        assert_eq!(unnumbered("12) Done."), "Done.");
        assert_eq!(unnumbered("No number."), "No number.");
        assert_eq!(unnumbered("3 apples"), "3 apples");
        assert_eq!(
            paragraph(&["1. A.".into(), "2. B.".into(), " ".into()]),
            "A. B."
        );
    }

    #[test]
    fn decode_errors_name_the_field() {
        let e = decode(r#"{"task_info": {"task_name": 3}}"#).unwrap_err();
        assert_eq!(e.field, "task_info.task_name");
        assert!(e.reason.contains("expected a string"), "{e:?}");
        let e = decode("{").unwrap_err();
        assert_eq!(e.field, "");
        assert!(e.reason.contains("line 1"), "{e:?}");
    }
}
