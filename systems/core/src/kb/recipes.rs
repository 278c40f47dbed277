//! Recipes: the transition rules of BEHAVIOR-1K's transition map
//! (`generated_data/transition_map/tm_jsons/` of a `bddl` package), the ones that make a new
//! substance or object out of several inputs in one vessel:
//! - `mixing_stick.json`: inputs in a vessel, stirred by a mixing tool (lemonade);
//! - `single_toggleable_machine.json`: inputs in a machine that is switched on (a smoothie in
//!   a blender, coffee in a coffee maker);
//! - `heat_cook.json`: inputs in a container of the given kind, heated (cookies on a baking
//!   sheet in an oven, salt water in a stockpot on a stove);
//! - `substance_watercooking.json`: a substance in boiling water (rice, beans).
//!
//! One-input transitions (cooking a substance, melting, slicing, dicing) are abilities of the
//! input's synset and are not recipes. Input states (`cooked: false` of a dough) are not kept:
//! the vessel's conditions decide.

use super::KbError;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;

/// How a recipe is set off.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RecipeKind {
    /// A mixing tool (an object with the `mixingTool` ability) in or on the vessel.
    Mixing,
    /// The vessel is one of `vessels`, a machine, and it is switched on.
    Machine,
    /// The vessel is one of `vessels` and hot enough to cook.
    HeatCook,
    /// The vessel holds boiling water (`cooked__water`) and is hot.
    WaterCook,
}

/// One recipe.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Recipe {
    pub name: String,
    pub kind: RecipeKind,
    /// Input synsets (substances or objects) with how many objects of each it takes.
    pub inputs: BTreeMap<String, u32>,
    /// Output synsets with how many objects of each come into being.
    pub outputs: BTreeMap<String, u32>,
    /// The containers (heat_cook) or machines it happens in; empty: any vessel.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub vessels: Vec<String>,
    /// The heat sources the rule names (heat_cook; informational: any active heat source
    /// hot enough heats the vessel).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub heat_sources: Vec<String>,
}

/// The transition-map files read, with the kind of their rules.
const FILES: [(&str, RecipeKind); 4] = [
    ("mixing_stick.json", RecipeKind::Mixing),
    ("single_toggleable_machine.json", RecipeKind::Machine),
    ("heat_cook.json", RecipeKind::HeatCook),
    ("substance_watercooking.json", RecipeKind::WaterCook),
];

fn counts(v: Option<&Value>) -> BTreeMap<String, u32> {
    v.and_then(Value::as_object)
        .map(|m| {
            m.iter()
                .map(|(k, n)| (k.clone(), n.as_u64().unwrap_or(1).clamp(1, 64) as u32))
                .collect()
        })
        .unwrap_or_default()
}

fn names(v: Option<&Value>) -> Vec<String> {
    counts(v).into_keys().collect()
}

/// The recipes of one package's `generated_data/` folder (none when it has no transition map).
pub fn import_recipes(generated_data: &Path) -> Result<Vec<Recipe>, KbError> {
    let dir = generated_data.join("transition_map").join("tm_jsons");
    let mut out = vec![];
    for (file, kind) in FILES {
        let path = dir.join(file);
        let Ok(text) = std::fs::read_to_string(&path) else {
            continue;
        };
        let err = |m: String| KbError::Load {
            path: path.display().to_string(),
            message: m,
        };
        let rules: Vec<Value> = serde_json::from_str(&text)
            .map_err(|e| err(format!("line {}, column {}: {e}", e.line(), e.column())))?;
        for (i, r) in rules.iter().enumerate() {
            let name = r
                .get("rule_name")
                .and_then(Value::as_str)
                .ok_or_else(|| err(format!("rule {i}: no `rule_name` string")))?;
            let inputs = counts(r.get("input_synsets"));
            let outputs = counts(r.get("output_synsets"));
            if inputs.is_empty() || outputs.is_empty() {
                return Err(err(format!(
                    "rule {i} (`{name}`): `input_synsets` and `output_synsets` must be \
                     non-empty objects of synset → count"
                )));
            }
            let vessels = match kind {
                RecipeKind::Machine => names(r.get("machine")),
                RecipeKind::HeatCook => names(r.get("container")),
                _ => vec![],
            };
            out.push(Recipe {
                name: name.to_string(),
                kind,
                inputs,
                outputs,
                vessels,
                heat_sources: names(r.get("heat_source")),
            });
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_each_kind_and_rejects_a_rule_without_outputs() {
        let d = std::env::temp_dir().join(format!("dynaplan-recipes-{}", std::process::id()));
        let tm = d.join("transition_map").join("tm_jsons");
        std::fs::create_dir_all(&tm).unwrap();
        std::fs::write(
            tm.join("mixing_stick.json"),
            r#"[{"rule_name": "lemonade", "input_synsets": {"water.n.06": 1, "lemon_juice.n.01": 1},
                "input_states": null, "output_synsets": {"lemonade.n.01": 1}, "output_states": null}]"#,
        )
        .unwrap();
        std::fs::write(
            tm.join("heat_cook.json"),
            r#"[{"rule_name": "cookies", "input_synsets": {"dough.n.01": 1},
                "container": {"cookie_sheet.n.01": 1}, "heat_source": {"oven.n.01": 1},
                "output_synsets": {"cookie.n.01": 6}, "timesteps": null}]"#,
        )
        .unwrap();
        let r = import_recipes(&d).unwrap();
        assert_eq!(r.len(), 2);
        assert_eq!(r[0].kind, RecipeKind::Mixing);
        assert_eq!(r[0].inputs.len(), 2);
        assert_eq!(r[1].kind, RecipeKind::HeatCook);
        assert_eq!(r[1].vessels, vec!["cookie_sheet.n.01".to_string()]);
        assert_eq!(r[1].outputs["cookie.n.01"], 6);
        std::fs::write(
            tm.join("mixing_stick.json"),
            r#"[{"rule_name": "nothing", "input_synsets": {"water.n.06": 1}, "output_synsets": {}}]"#,
        )
        .unwrap();
        let e = import_recipes(&d).unwrap_err().to_string();
        assert!(
            e.contains("mixing_stick.json") && e.contains("`nothing`"),
            "{e}"
        );
        std::fs::remove_dir_all(&d).ok();
    }
}
