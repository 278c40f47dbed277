//! The synset knowledge base: abilities and their parameters per BEHAVIOR synset.
//!
//! The asset (`assets/kb/synsets.json`) is produced by `dynaplan kb import` from the MIT-licensed
//! `bddl` package's generated data (see [`import`]): `propagated_annots_params.json`, the
//! `synsets.csv` rows it lacks and the object categories of `category_mapping.csv`; the engine
//! never retypes abilities.

use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

mod import;
mod recipes;
pub use import::{PackageReport, import_bddl_kb, import_bddl_kbs};
pub use recipes::{Recipe, RecipeKind, import_recipes};

/// Cook temperature used when the knowledge base gives none.
pub const DEFAULT_COOK_C: f32 = 70.0;

/// One condition of a particle remover or source: `(state, argument)`, e.g. `("saturated", "water.n.06")`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Condition {
    pub state: String,
    pub arg: String,
}

/// A heat or cold source's parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ThermalSource {
    pub temperature: f32,
    pub heating_rate: f32,
    pub requires_toggled_on: bool,
    pub requires_closed: bool,
    pub requires_inside: bool,
}

/// Abilities of one synset, decoded from the knowledge base.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Abilities {
    /// Every ability name the synset carries (sorted).
    pub names: Vec<String>,
    pub openable: bool,
    pub toggleable: bool,
    pub toggle_requires_closed: bool,
    pub cookable: bool,
    pub cook_temperature: Option<f32>,
    pub freezable: bool,
    pub heatable: bool,
    pub fillable: bool,
    pub sliceable: bool,
    pub slicer: bool,
    pub substance: bool,
    pub liquid: bool,
    pub rigid: bool,
    pub scene_object: bool,
    pub heat_source: Option<ThermalSource>,
    pub cold_source: Option<ThermalSource>,
    /// Substances this object can remove, each with alternative conditions (any one suffices;
    /// an empty list means no condition).
    pub particle_remover: BTreeMap<String, Vec<Condition>>,
    /// Substances this object produces, each with conditions that must all hold.
    pub particle_source: BTreeMap<String, Vec<Condition>>,
    /// Substances this object applies from its own store (BEHAVIOR's `particleApplier`: an
    /// atomizer sprays, a shaker sprinkles), each with conditions that must all hold.
    #[serde(default)]
    pub particle_applier: BTreeMap<String, Vec<Condition>>,
    /// A remover's conditions for the substances its list does not name, by the substance's
    /// kind (`default_fluid_conditions`, `default_non_fluid_conditions`,
    /// `default_visual_conditions`; None: it cannot remove them). Grounding resolves them for
    /// the episode's substances into [`particle_remover`](Self::particle_remover).
    #[serde(default)]
    pub remover_defaults: RemoverDefaults,
    /// Substances the remover's list names with `null` (never removable by it; sorted).
    #[serde(default)]
    pub remover_never: Vec<String>,
    /// What cooking turns this substance into (`water.n.06` -> `cooked__water.n.01`).
    #[serde(default)]
    pub cooked_into: Option<String>,
    /// What melting turns this object into (`butter.n.01` -> `melted__butter.n.01`).
    #[serde(default)]
    pub melts_into: Option<String>,
    /// What slicing yields (`apple.n.01` -> `half__apple.n.01`, two of them).
    #[serde(default)]
    pub sliced_into: Option<String>,
    /// What dicing an uncooked one yields (a substance, e.g. `diced__carrot.n.01`).
    #[serde(default)]
    pub diced_into: Option<String>,
}

/// A particle remover's default conditions per substance kind (see
/// [`Abilities::remover_defaults`]).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RemoverDefaults {
    pub fluid: Option<Vec<Condition>>,
    pub non_fluid: Option<Vec<Condition>>,
    pub visual: Option<Vec<Condition>>,
}

impl RemoverDefaults {
    pub fn is_empty(&self) -> bool {
        self.fluid.is_none() && self.non_fluid.is_none() && self.visual.is_none()
    }
}

/// What kind of particle system a substance is, for a remover's defaults.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SubstanceKind {
    /// A liquid (`liquid`).
    Fluid,
    /// A visual overlay (`visualSubstance`: dust, stains, lint).
    Visual,
    /// Any other substance (granular matter: salt, sand, rice).
    NonFluid,
}

impl SubstanceKind {
    pub fn of(ab: &Abilities) -> Self {
        if ab.liquid {
            SubstanceKind::Fluid
        } else if ab.has("visualSubstance") {
            SubstanceKind::Visual
        } else {
            SubstanceKind::NonFluid
        }
    }
}

impl Abilities {
    /// These abilities with the remover's defaults resolved for `substances` (synset and
    /// kind): a substance the remover's list does not name gets the default of its kind, if
    /// any. None when that adds nothing.
    pub fn with_remover_defaults(&self, substances: &[(String, SubstanceKind)]) -> Option<Self> {
        if self.remover_defaults.is_empty() || self.particle_remover.is_empty() {
            return None;
        }
        let mut out = self.clone();
        let mut added = false;
        for (s, kind) in substances {
            if self.particle_remover.contains_key(s) || self.remover_listed_never(s) {
                continue;
            }
            let d = match kind {
                SubstanceKind::Fluid => &self.remover_defaults.fluid,
                SubstanceKind::Visual => &self.remover_defaults.visual,
                SubstanceKind::NonFluid => &self.remover_defaults.non_fluid,
            };
            if let Some(conds) = d {
                out.particle_remover.insert(s.clone(), conds.clone());
                added = true;
            }
        }
        added.then_some(out)
    }

    /// Whether the remover's list names `substance` as never removable (`null`).
    fn remover_listed_never(&self, substance: &str) -> bool {
        self.remover_never
            .binary_search_by(|n| n.as_str().cmp(substance))
            .is_ok()
    }

    pub fn has(&self, name: &str) -> bool {
        self.names
            .binary_search_by(|n| n.as_str().cmp(name))
            .is_ok()
    }
}

/// The knowledge base file format.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct KbFile {
    pub provenance: String,
    pub license: String,
    pub synsets: BTreeMap<String, BTreeMap<String, Value>>,
    /// Object categories (`top_cabinet`) → the synset they belong to (`cabinet.n.01`), from
    /// the packages' `category_mapping.csv`: a BDDL name `<category>.n.NN` that is no synset
    /// resolves to that synset's abilities and keeps its own name.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub categories: BTreeMap<String, String>,
    /// Multi-input transition rules (mixing, machines, cooking in a container), from the
    /// packages' transition map ([`Recipe`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub recipes: Vec<Recipe>,
}

/// Decoded knowledge base, shared by all episodes.
#[derive(Clone, Debug, Default)]
pub struct KnowledgeBase {
    synsets: BTreeMap<String, Arc<Abilities>>,
    categories: BTreeMap<String, String>,
    recipes: Arc<Vec<Recipe>>,
}

#[derive(Debug, thiserror::Error)]
pub enum KbError {
    #[error("{path}: {message}")]
    Load { path: String, message: String },
    #[error(
        "unknown synset `{0}`: not in the knowledge base (assets/kb/synsets.json), neither as a \
         synset nor as an object category"
    )]
    UnknownSynset(String),
}

fn num(v: &Value, key: &str) -> Option<f32> {
    v.get(key).and_then(Value::as_f64).map(|x| x as f32)
}

fn flag(v: &Value, key: &str) -> bool {
    match v.get(key) {
        Some(Value::Bool(b)) => *b,
        Some(Value::Number(n)) => n.as_f64().unwrap_or(0.0) != 0.0,
        _ => false,
    }
}

fn thermal(v: &Value) -> ThermalSource {
    ThermalSource {
        temperature: num(v, "temperature").unwrap_or(200.0),
        heating_rate: num(v, "heating_rate").unwrap_or(0.1),
        requires_toggled_on: flag(v, "requires_toggled_on"),
        requires_closed: flag(v, "requires_closed"),
        requires_inside: flag(v, "requires_inside"),
    }
}

/// A condition list (`[["saturated", "water.n.06"], ...]`); None for `null`.
fn condition_list(conds: &Value) -> Option<Vec<Condition>> {
    if conds.is_null() {
        return None;
    }
    Some(
        conds
            .as_array()
            .map(|a| {
                a.iter()
                    .filter_map(|c| {
                        let c = c.as_array()?;
                        let state = c.first()?.as_str()?.to_string();
                        let arg = match c.get(1)? {
                            Value::String(s) => s.clone(),
                            other => other.to_string(),
                        };
                        Some(Condition { state, arg })
                    })
                    .collect()
            })
            .unwrap_or_default(),
    )
}

fn conditions(v: &Value) -> BTreeMap<String, Vec<Condition>> {
    let mut out = BTreeMap::new();
    if let Some(map) = v.get("conditions").and_then(Value::as_object) {
        for (sub, conds) in map {
            // `null` means the substance can never be removed/produced this way; `[]` means
            // always (OmniGibson's particle modifier convention).
            if let Some(list) = condition_list(conds) {
                out.insert(sub.clone(), list);
            }
        }
    }
    out
}

/// Substances a modifier's list names with `null` (sorted).
fn never(v: &Value) -> Vec<String> {
    let mut out: Vec<String> = v
        .get("conditions")
        .and_then(Value::as_object)
        .map(|m| {
            m.iter()
                .filter(|(_, c)| c.is_null())
                .map(|(s, _)| s.clone())
                .collect()
        })
        .unwrap_or_default();
    out.sort();
    out
}

/// Decode one synset's annotation map into [`Abilities`].
pub fn decode_abilities(annots: &BTreeMap<String, Value>) -> Abilities {
    let mut a = Abilities {
        names: annots.keys().cloned().collect(),
        ..Default::default()
    };
    let get = |k: &str| annots.get(k);
    a.openable = get("openable").is_some();
    if let Some(t) = get("toggleable") {
        a.toggleable = true;
        a.toggle_requires_closed = flag(t, "requires_closed");
    }
    if let Some(c) = get("cookable") {
        a.cookable = true;
        a.cook_temperature = num(c, "cook_temperature");
    }
    a.freezable = get("freezable").is_some();
    a.heatable = get("heatable").is_some();
    a.fillable = get("fillable").is_some();
    a.sliceable = get("sliceable").is_some();
    a.slicer = get("slicer").is_some();
    a.substance = get("substance").is_some();
    a.liquid = get("liquid").is_some();
    a.rigid = get("rigidBody").is_some();
    a.scene_object = get("sceneObject").is_some();
    a.heat_source = get("heatSource").map(thermal);
    a.cold_source = get("coldSource").map(thermal);
    if let Some(r) = get("particleRemover") {
        a.particle_remover = conditions(r);
        a.remover_never = never(r);
        let default = |k: &str| r.get(k).and_then(condition_list);
        a.remover_defaults = RemoverDefaults {
            fluid: default("default_fluid_conditions"),
            non_fluid: default("default_non_fluid_conditions"),
            visual: default("default_visual_conditions"),
        };
    }
    if let Some(s) = get("particleSource") {
        a.particle_source = conditions(s);
    }
    if let Some(s) = get("particleApplier") {
        a.particle_applier = conditions(s);
    }
    let text = |k: &str, f: &str| {
        get(k)
            .and_then(|v| v.get(f))
            .and_then(|v| v.as_str())
            .map(str::to_string)
    };
    a.cooked_into = text("cookable", "substance_cooking_derivative_synset");
    a.melts_into = text("meltable", "meltable_derivative_synset");
    a.sliced_into = text("sliceable", "sliceable_derivative_synset");
    a.diced_into = text("diceable", "uncooked_diceable_derivative_synset");
    a
}

impl KnowledgeBase {
    pub fn from_file(file: &KbFile) -> Self {
        let synsets = file
            .synsets
            .iter()
            .map(|(k, v)| (k.clone(), Arc::new(decode_abilities(v))))
            .collect();
        Self {
            synsets,
            categories: file.categories.clone(),
            recipes: Arc::new(file.recipes.clone()),
        }
    }

    pub fn load(path: &Path) -> Result<Self, KbError> {
        let text = std::fs::read_to_string(path).map_err(|e| KbError::Load {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        let file: KbFile = serde_json::from_str(&text).map_err(|e| KbError::Load {
            path: path.display().to_string(),
            message: format!("line {}, column {}: {e}", e.line(), e.column()),
        })?;
        Ok(Self::from_file(&file))
    }

    /// The abilities of `synset`; a name that is no synset but `<category>.n.NN` of an object
    /// category (`top_cabinet.n.01`) gets the abilities of the category's synset.
    pub fn get(&self, synset: &str) -> Result<Arc<Abilities>, KbError> {
        self.resolve(synset)
            .and_then(|s| self.synsets.get(s))
            .cloned()
            .ok_or_else(|| KbError::UnknownSynset(synset.to_string()))
    }

    /// The synset whose abilities `name` has: itself when it is a synset, else the synset of
    /// its object category (`top_cabinet.n.01` → `cabinet.n.01`), else None.
    pub fn resolve<'a>(&'a self, name: &'a str) -> Option<&'a str> {
        if self.synsets.contains_key(name) {
            return Some(name);
        }
        let category = category_of(name)?;
        let s = self.categories.get(category)?;
        self.synsets.contains_key(s).then_some(s.as_str())
    }

    /// The recipes (multi-input transition rules) of the knowledge base.
    pub fn recipes(&self) -> &[Recipe] {
        &self.recipes
    }

    pub fn len(&self) -> usize {
        self.synsets.len()
    }

    pub fn is_empty(&self) -> bool {
        self.synsets.is_empty()
    }
}

/// The object category a BDDL name `<category>.n.NN` names (`top_cabinet.n.01` →
/// `top_cabinet`); None for other shapes.
pub fn category_of(name: &str) -> Option<&str> {
    let (lemma, rest) = name.rsplit_once(".n.")?;
    (!lemma.is_empty() && !rest.is_empty() && rest.bytes().all(|b| b.is_ascii_digit()))
        .then_some(lemma)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn decodes_sources_and_removers() {
        let annots: BTreeMap<String, Value> = serde_json::from_value(json!({
            "heatSource": {"requires_toggled_on": 1.0, "requires_closed": 0.0, "requires_inside": 0.0, "temperature": 1980.0, "heating_rate": 0.1},
            "toggleable": {"requires_closed": 0.0},
            "particleRemover": {"conditions": {"dust.n.01": [], "mud.n.03": [["saturated", "water.n.06"]]}},
            "particleSource": {"conditions": {"water.n.06": [["toggled_on", true]]}}
        }))
        .unwrap();
        let a = decode_abilities(&annots);
        let h = a.heat_source.unwrap();
        assert!(h.requires_toggled_on && !h.requires_closed);
        assert_eq!(h.temperature, 1980.0);
        assert!(a.toggleable && !a.toggle_requires_closed);
        assert!(a.particle_remover["dust.n.01"].is_empty());
        assert_eq!(a.particle_remover["mud.n.03"][0].arg, "water.n.06");
        assert_eq!(a.particle_source["water.n.06"][0].arg, "true");
        assert!(a.has("toggleable") && !a.has("openable"));
    }

    #[test]
    fn remover_defaults_resolve_by_substance_kind() {
        let annots: BTreeMap<String, Value> = serde_json::from_value(json!({
            "particleRemover": {
                "conditions": {"dust.n.01": [], "water.n.06": null,
                               "mud.n.03": [["saturated", "water.n.06"]]},
                "default_fluid_conditions": [],
                "default_non_fluid_conditions": null,
                "default_visual_conditions": [["saturated", "water.n.06"]]
            },
            "particleApplier": {"conditions": {"water.n.06": [["toggled_on", true]]}}
        }))
        .unwrap();
        let a = decode_abilities(&annots);
        assert_eq!(a.remover_never, vec!["water.n.06".to_string()]);
        assert_eq!(a.particle_applier["water.n.06"][0].state, "toggled_on");
        let subs = [
            ("dust.n.01".to_string(), SubstanceKind::Visual),
            ("water.n.06".to_string(), SubstanceKind::Fluid),
            ("lint.n.01".to_string(), SubstanceKind::Visual),
            ("olive_oil.n.01".to_string(), SubstanceKind::Fluid),
            ("salt.n.02".to_string(), SubstanceKind::NonFluid),
        ];
        let r = a.with_remover_defaults(&subs).unwrap();
        // Listed entries stay as listed; a listed `null` stays impossible.
        assert!(r.particle_remover["dust.n.01"].is_empty());
        assert!(!r.particle_remover.contains_key("water.n.06"));
        // Unlisted ones take their kind's default, or none.
        assert_eq!(r.particle_remover["lint.n.01"][0].arg, "water.n.06");
        assert!(r.particle_remover["olive_oil.n.01"].is_empty());
        assert!(!r.particle_remover.contains_key("salt.n.02"));
        // Nothing to add: no new value.
        assert!(a.with_remover_defaults(&subs[..2]).is_none());
    }
}
