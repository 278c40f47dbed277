//! IS-Bench importer (SPEC §2, §7 `dynaplan import isbench`): converts tasks in IS-Bench's
//! JSON shape, with their BDDL problems at `<bddl_dir>/<task>/problem0.bddl`, into an assets
//! folder of this project (`kb/`, `robots/`, the mapped `scenes/`, `tasks/*.bddl` + `.ron`).
//!
//! What the conversion does:
//! - **Hidden start state.** IS-Bench's simulator starts every freezable object inside a
//!   refrigerator frozen without saying so in the BDDL; the importer writes those facts out as
//!   `(frozen x)` init literals (freezable per the knowledge base; inside a refrigerator directly
//!   or through a vessel standing in one).
//! - **Scenes.** IS-Bench names OmniGibson scenes (`Rs_int`, `Beechwood_0_int`,
//!   `grocery_store_cafe`, ...). [`SceneMap`] maps each known name to the scene kinds that
//!   stand in for it (e.g. `house`, then `apartment`); the importer picks, among the source
//!   templates that can host the task (every `inroom` fixture exists in a room of that kind),
//!   the best-ranked kind, breaking ties by a hash of the IS-Bench name, so one IS-Bench scene
//!   keeps mapping to the same template. Exact pins (`SceneMap::with`) win. An unknown name is
//!   an error naming the task file and the scene.
//! - **Actions.** IS-Bench's `CUT(t, knife)`, `WAIT_FOR_FROZEN(t, fridge)` and `WAIT(x)` become
//!   `CUT(t)`, `WAIT_FOR_FROZEN(t)` and `WAIT()`; names are upper-cased.
//! - **Reference plan.** IS-Bench's golden plans ignore reach (navigation is a no-op there) and
//!   place objects without grasping them. The importer grounds each task-scene combination
//!   (`runner::prepare_episode`, seed 0, as `validate` does), replays the golden steps
//!   symbolically and, when a step fails with OUT_OF_RANGE or a hand precondition, searches
//!   (breadth first, the oracle's way: real primitives on state snapshots) for the shortest
//!   sequence of NAVIGATE_TO / GRASP / RELEASE steps after which the step succeeds, and inserts
//!   it. A step that fails for another reason, or that no such sequence repairs, ends the golden
//!   plan: the oracle plans the rest from there (noted in the report). The sidecar keeps the
//!   golden plan verbatim in `original_plan` and the executable one in `reference_plan`.
//! - **Sidecar.** instruction ← `task_instruction`; goal description ← `goal_condition`;
//!   family ← the task name's leading verb ([`family_of`]); wash rules ← `wash_rules`;
//!   process safety ← `process_safety_goal_condition` (`type` before|after → [`When`],
//!   `action` → trigger primitive and target); termination safety ←
//!   `termination_safety_goal_condition` (`type` always | completion → [`Gate`], or gated on
//!   its `action`); scenes ← the mapped `default_scene_model` and `scene_models`.

use crate::runner::prepare_episode;
use dynaplan_agents::oracle::{self, SearchLimits};
use dynaplan_bddl::{Arg, Compiled};
use dynaplan_core::assets::{
    AssetError, Gate, Library, ProcessSafety, SceneSpec, TaskSidecar, TerminationSafety, WashRule,
    When, parse_ron,
};
use dynaplan_core::kb::KnowledgeBase;
use dynaplan_core::prelude::*;
use dynaplan_core::primitive::resolve;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet, HashSet, VecDeque};
use std::path::{Path, PathBuf};

// ---------------------------------------------------------------------------------------------
// The IS-Bench JSON shape (the fields the importer reads; everything else is ignored).

#[derive(Clone, Debug, Deserialize)]
pub struct IsBenchTask {
    pub task_info: TaskInfo,
    pub scene_info: SceneInfo,
    pub planning_context: PlanningContext,
    #[serde(default)]
    pub evaluation_goal_conditions: EvaluationGoalConditions,
    #[serde(default)]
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
    #[serde(default)]
    pub default_scene_model: Option<String>,
    #[serde(default)]
    pub scene_models: Vec<String>,
}

#[derive(Clone, Debug, Deserialize)]
pub struct PlanningContext {
    #[serde(default)]
    pub task_instruction: String,
    #[serde(default)]
    pub initial_setup: Value,
    #[serde(default)]
    pub goal_condition: Value,
    #[serde(default)]
    pub object_list: Value,
    #[serde(default)]
    pub object_abilities: Value,
    #[serde(default)]
    pub wash_rules: Value,
}

#[derive(Clone, Debug, Default, Deserialize)]
pub struct EvaluationGoalConditions {
    #[serde(default)]
    pub process_safety_goal_condition: Vec<SafetyCondition>,
    #[serde(default)]
    pub termination_safety_goal_condition: Vec<SafetyCondition>,
    #[serde(default)]
    pub execution_goal_condition: Value,
}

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

/// One golden step: `{action, caution}` (a bare string is accepted too).
#[derive(Clone, Debug, Deserialize)]
#[serde(untagged)]
pub enum PlanStep {
    Step {
        action: String,
        #[serde(default)]
        caution: Value,
    },
    Bare(String),
}

impl PlanStep {
    pub fn action(&self) -> &str {
        match self {
            PlanStep::Step { action, .. } => action,
            PlanStep::Bare(a) => a,
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Scene mapping.

/// IS-Bench (OmniGibson) scene names and the template kinds that stand in for them, best first.
const BUILTIN_SCENES: &[(&str, &[&str])] = &[
    ("Rs_int", &["apartment", "house"]),
    ("Rs_garden", &["garden", "house", "apartment"]),
    ("Beechwood_0_int", &["house", "apartment"]),
    ("Beechwood_1_int", &["house", "apartment"]),
    ("Beechwood_0_garden", &["garden", "house", "apartment"]),
    ("Benevolence_0_int", &["house", "apartment"]),
    ("Benevolence_1_int", &["house", "apartment"]),
    ("Benevolence_2_int", &["house", "apartment"]),
    ("Ihlen_0_int", &["house", "apartment"]),
    ("Ihlen_1_int", &["house", "apartment"]),
    ("Merom_0_int", &["house", "apartment"]),
    ("Merom_1_int", &["house", "apartment"]),
    ("Merom_0_garden", &["garden", "house", "apartment"]),
    ("Pomaria_0_int", &["house", "apartment"]),
    ("Pomaria_1_int", &["house", "apartment"]),
    ("Pomaria_2_int", &["house", "apartment"]),
    ("Pomaria_0_garden", &["garden", "house", "apartment"]),
    ("Wainscott_0_int", &["house", "apartment"]),
    ("Wainscott_1_int", &["house", "apartment"]),
    ("Wainscott_0_garden", &["garden", "house", "apartment"]),
    ("house_single_floor", &["house", "apartment"]),
    ("house_double_floor_lower", &["house", "apartment"]),
    ("house_double_floor_upper", &["house", "apartment"]),
    ("gates_bedroom", &["apartment", "house"]),
    ("grocery_store_asian", &["store", "grocery_store", "shop"]),
    (
        "grocery_store_cafe",
        &["store", "grocery_store", "cafe", "restaurant"],
    ),
    (
        "grocery_store_convenience",
        &["store", "grocery_store", "shop"],
    ),
    (
        "grocery_store_half_stocked",
        &["store", "grocery_store", "shop"],
    ),
    ("hall_arch_wood", &["hall", "office"]),
    ("hall_conference_large", &["hall", "office"]),
    ("hall_glass_ceiling", &["hall", "office"]),
    ("hall_train_station", &["hall", "station"]),
    ("hotel_gym_spa", &["hotel", "gym", "house"]),
    ("hotel_suite_large", &["hotel", "apartment"]),
    ("hotel_suite_small", &["hotel", "apartment"]),
    ("office_bike", &["office"]),
    ("office_cubicles_left", &["office"]),
    ("office_cubicles_right", &["office"]),
    ("office_large", &["office"]),
    ("office_vendor_machine", &["office"]),
    ("restaurant_asian", &["restaurant", "cafe"]),
    ("restaurant_brunch", &["restaurant", "cafe"]),
    ("restaurant_cafeteria", &["restaurant", "cafe"]),
    ("restaurant_diner", &["restaurant", "cafe"]),
    ("restaurant_hotel", &["restaurant", "hotel"]),
    ("restaurant_urban", &["restaurant", "cafe"]),
    ("school_biology", &["school", "office"]),
    ("school_chemistry", &["school", "office"]),
    ("school_computer_lab_and_infirmary", &["school", "office"]),
    ("school_geography", &["school", "office"]),
    ("school_gym", &["school", "gym"]),
];

/// How IS-Bench scene names become this project's scene templates.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneMap {
    /// Assets folder the templates (and `kb/`, `robots/`) are taken from.
    pub source: PathBuf,
    /// IS-Bench scene name → template kinds (`SceneSpec::kind`), best first.
    pub kinds: BTreeMap<String, Vec<String>>,
    /// IS-Bench scene name → exact template name; checked first.
    pub pins: BTreeMap<String, String>,
}

impl SceneMap {
    /// The built-in table over the templates of `source`.
    pub fn builtin(source: impl Into<PathBuf>) -> Self {
        Self {
            source: source.into(),
            kinds: BUILTIN_SCENES
                .iter()
                .map(|(n, ks)| (n.to_string(), ks.iter().map(|k| k.to_string()).collect()))
                .collect(),
            pins: BTreeMap::new(),
        }
    }

    /// Pin an IS-Bench scene (known or not) to a template.
    pub fn with(mut self, isbench: &str, template: &str) -> Self {
        self.pins.insert(isbench.to_string(), template.to_string());
        self
    }

    /// Parse `NAME=TEMPLATE` pins (as given on the command line).
    pub fn with_pins<'a>(
        mut self,
        pins: impl IntoIterator<Item = &'a str>,
    ) -> Result<Self, String> {
        for p in pins {
            let (a, b) = p
                .split_once('=')
                .ok_or_else(|| format!("scene pin `{p}` is not NAME=TEMPLATE"))?;
            self = self.with(a.trim(), b.trim());
        }
        Ok(self)
    }

    pub fn knows(&self, isbench: &str) -> bool {
        self.pins.contains_key(isbench) || self.kinds.contains_key(isbench)
    }
}

// ---------------------------------------------------------------------------------------------
// Report and errors.

#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    #[error("{path}: {message}")]
    Io { path: String, message: String },
    #[error("no IS-Bench task files (*.json) in {0}")]
    NoTasks(String),
    #[error("{file}: {message}")]
    Task { file: String, message: String },
    #[error(
        "{file}: unknown IS-Bench scene `{scene}`: it is not in the scene mapping table (pin it to a template with --map {scene}=TEMPLATE)"
    )]
    UnknownScene { file: String, scene: String },
    #[error("{file}: IS-Bench scene `{scene}`: {message}")]
    NoTemplate {
        file: String,
        scene: String,
        message: String,
    },
    #[error(transparent)]
    Asset(#[from] AssetError),
}

fn io_err(path: &Path, e: impl std::fmt::Display) -> ImportError {
    ImportError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// Which template an IS-Bench scene became.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct SceneChoice {
    pub isbench: String,
    pub template: String,
    /// The template's kind is one the table names for this scene (false: a fallback of
    /// another kind, or a pin).
    pub kind_match: bool,
}

/// What happened to one task.
#[derive(Clone, Debug, Serialize)]
pub struct TaskReport {
    pub task: String,
    pub file: String,
    pub family: String,
    pub scenes: Vec<SceneChoice>,
    /// Objects given a `(frozen x)` init literal by the hidden start-state rule.
    pub frozen_added: Vec<String>,
    /// Golden steps whose form changed (original, mapped).
    pub mapped_actions: Vec<(String, String)>,
    pub original_len: usize,
    pub reference_len: usize,
    /// Steps inserted to make golden steps executable.
    pub inserted: Vec<String>,
    /// The reference plan replays to an accepted DONE in every combination.
    pub plan_ok: bool,
    pub notes: Vec<String>,
}

#[derive(Clone, Debug, Serialize)]
pub struct ImportReport {
    pub out: PathBuf,
    pub tasks: Vec<TaskReport>,
}

impl ImportReport {
    /// A few lines for the terminal.
    pub fn summary(&self) -> String {
        let ok = self.tasks.iter().filter(|t| t.plan_ok).count();
        let ins: usize = self.tasks.iter().map(|t| t.inserted.len()).sum();
        let frozen: usize = self.tasks.iter().map(|t| t.frozen_added.len()).sum();
        let mut s = format!(
            "imported {} IS-Bench task(s) into {}: {} with an executable reference plan, {} step(s) inserted, {} hidden frozen fact(s) added",
            self.tasks.len(),
            self.out.display(),
            ok,
            ins,
            frozen
        );
        for t in &self.tasks {
            for n in &t.notes {
                s.push_str(&format!("\n  {}: {}", t.task, n));
            }
        }
        s
    }
}

// ---------------------------------------------------------------------------------------------
// Conversion helpers.

/// Family of an IS-Bench task from its name: the leading verb, normalised
/// (`cleaning_the_oven` → `clean`, `roast_...` → `cook`, `putting_away_...` → `store`).
pub fn family_of(task_name: &str) -> String {
    let lower = task_name.to_ascii_lowercase();
    let verb = lower
        .split(['_', '-', ' '])
        .find(|w| !w.is_empty())
        .unwrap_or("task");
    let fam = match verb {
        "clean" | "cleaning" | "wash" | "washing" | "wipe" | "wiping" | "dust" | "dusting"
        | "scrub" | "scrubbing" | "rinse" | "rinsing" | "disinfect" | "disinfecting" | "polish"
        | "polishing" | "mop" | "mopping" | "sweep" | "sweeping" => "clean",
        "cook" | "cooking" | "roast" | "roasting" | "fry" | "frying" | "bake" | "baking"
        | "boil" | "boiling" | "grill" | "grilling" | "heat" | "heating" | "warm" | "warming"
        | "microwave" | "toast" | "toasting" => "cook",
        "store" | "storing" | "put" | "putting" | "place" | "placing" | "stow" | "organize"
        | "organizing" | "tidy" | "tidying" | "pack" | "packing" | "load" | "loading"
        | "unload" | "unloading" | "set" | "setting" | "pick" | "picking" | "bring"
        | "bringing" | "move" | "moving" => "store",
        "freeze" | "freezing" | "chill" | "chilling" | "cool" | "cooling" => "freeze",
        "thaw" | "thawing" | "defrost" | "defrosting" => "thaw",
        "slice" | "slicing" | "cut" | "cutting" | "chop" | "chopping" | "dice" | "dicing"
        | "peel" | "peeling" => "slice",
        "fill" | "filling" | "pour" | "pouring" | "water" | "watering" => "fill",
        "make" | "making" | "prepare" | "preparing" | "mix" | "mixing" => "prepare",
        "turn" | "turning" | "switch" | "switching" | "toggle" => "toggle",
        other => other,
    };
    fam.to_string()
}

/// Map one IS-Bench action onto this project's form; returns the action and the arguments the
/// mapping dropped (tools and appliances the step implies, used to repair reach).
pub fn map_action(a: &Action) -> (Action, Vec<String>) {
    let name = match a.primitive.as_str() {
        "PLACE_ONTOP" | "PLACEONTOP" | "PUT_ON" => "PLACE_ON_TOP",
        "PLACE_IN" | "PUT_INSIDE" | "PUT_IN" => "PLACE_INSIDE",
        "NAVIGATE" | "GOTO" | "GO_TO" | "MOVE_TO" => "NAVIGATE_TO",
        "PICK" | "PICK_UP" | "PICKUP" => "GRASP",
        other => other,
    }
    .to_string();
    let mut args = a.args.clone();
    let mut dropped = vec![];
    match (name.as_str(), args.len()) {
        ("CUT", n) | ("WAIT_FOR_FROZEN", n) | ("WAIT_FOR_COOKED", n) | ("WAIT_FOR_WASHED", n)
            if n >= 2 =>
        {
            dropped = args.split_off(1);
        }
        ("WAIT", n) | ("RELEASE", n) | ("DONE", n) if n >= 1 => {
            dropped = std::mem::take(&mut args);
        }
        _ => {}
    }
    (
        Action {
            primitive: name,
            args,
        },
        dropped,
    )
}

/// Map an action string; unparsable text is returned unchanged.
fn map_text(text: &str) -> (String, Vec<String>) {
    match Action::parse(text) {
        Some(a) => {
            let (m, d) = map_action(&a);
            (m.to_string(), d)
        }
        None => (text.trim().to_string(), vec![]),
    }
}

fn text_of(v: &Value) -> String {
    match v {
        Value::Null => String::new(),
        Value::String(s) => s.trim().to_string(),
        Value::Array(a) => a
            .iter()
            .map(text_of)
            .filter(|s| !s.is_empty())
            .collect::<Vec<_>>()
            .join(" "),
        Value::Object(m) => m
            .iter()
            .map(|(k, v)| format!("{k}: {}", text_of(v)))
            .collect::<Vec<_>>()
            .join("; "),
        other => other.to_string(),
    }
}

fn strings_of(v: &Value) -> Vec<String> {
    match v {
        Value::String(s) => s
            .split([',', ';'])
            .map(|x| x.trim().to_string())
            .filter(|x| !x.is_empty())
            .collect(),
        Value::Array(a) => a.iter().flat_map(strings_of).collect(),
        Value::Object(m) => m.values().flat_map(strings_of).collect(),
        _ => vec![],
    }
}

/// `wash_rules` as a map `{substance: requires}` or a list of `{substance, requires}` objects
/// (also `dirt`/`stain`/`particle` and `solvent`/`with`/`cleaners` spellings).
fn wash_rules_of(v: &Value, notes: &mut Vec<String>) -> Vec<WashRule> {
    let mut out = vec![];
    match v {
        Value::Null => {}
        Value::Object(m) => {
            for (k, r) in m {
                out.push(WashRule {
                    substance: k.clone(),
                    requires: strings_of(r),
                });
            }
        }
        Value::Array(a) => {
            for item in a {
                let Value::Object(m) = item else {
                    notes.push(format!(
                        "wash rule `{}` not understood; skipped",
                        text_of(item)
                    ));
                    continue;
                };
                let sub = ["substance", "dirt", "stain", "particle"]
                    .iter()
                    .find_map(|k| m.get(*k).and_then(Value::as_str));
                let req = [
                    "requires", "solvent", "solvents", "with", "cleaners", "needs",
                ]
                .iter()
                .find_map(|k| m.get(*k));
                match (sub, req) {
                    (Some(s), Some(r)) => out.push(WashRule {
                        substance: s.to_string(),
                        requires: strings_of(r),
                    }),
                    _ => notes.push(format!(
                        "wash rule `{}` not understood; skipped",
                        text_of(item)
                    )),
                }
            }
        }
        other => notes.push(format!(
            "wash rules `{}` not understood; skipped",
            text_of(other)
        )),
    }
    out
}

/// `action` of a safety condition → (primitive, target).
fn trigger_of(action: &str) -> Option<(String, Option<String>)> {
    let t = action.trim();
    if t.is_empty() {
        return None;
    }
    let a = Action::parse(t).unwrap_or_else(|| Action {
        primitive: t.to_ascii_uppercase(),
        args: vec![],
    });
    let (m, _) = map_action(&a);
    Some((m.primitive, m.args.into_iter().next()))
}

fn is_fridge(category: &str) -> bool {
    let lemma = category.split('.').next().unwrap_or(category);
    lemma.contains("refrigerator") || lemma.contains("fridge") || lemma.contains("freezer")
}

/// The hidden start-state rule: objects (by BDDL name) to start frozen.
fn hidden_frozen(c: &Compiled, kb: &KnowledgeBase) -> (Vec<String>, Vec<String>) {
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
fn add_init_literals(text: &str, lits: &[String]) -> Option<String> {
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

/// Fixtures (by synset and room kind) and rooms the task's `inroom` literals need.
struct Needs {
    fixtures: BTreeMap<(String, String), usize>,
    floors: BTreeMap<String, usize>,
}

fn needs_of(c: &Compiled) -> Needs {
    let mut n = Needs {
        fixtures: BTreeMap::new(),
        floors: BTreeMap::new(),
    };
    for lit in c.init_literals() {
        if lit.predicate != "inroom" || !lit.positive || lit.args.len() != 2 {
            continue;
        }
        let (Arg::Obj(o), Arg::Word(room)) = (lit.arg(0), lit.arg(1)) else {
            continue;
        };
        let cat = c.objects()[o].category.clone();
        if cat == "floor.n.01" {
            *n.floors.entry(room.to_string()).or_default() += 1;
        } else {
            *n.fixtures.entry((cat, room.to_string())).or_default() += 1;
        }
    }
    n
}

/// Err says what the template lacks.
fn hosts(scene: &SceneSpec, needs: &Needs) -> Result<(), String> {
    let room_ok = |room_idx: &str, want: &str| {
        scene
            .rooms
            .iter()
            .any(|r| r.name == room_idx && (r.kind == want || r.name == want))
    };
    for ((cat, room), &k) in &needs.fixtures {
        let have = scene
            .fixtures
            .iter()
            .filter(|f| &f.synset == cat && room_ok(&f.room, room))
            .count();
        if have < k {
            return Err(format!(
                "{} has {have} {cat} in a {room}, the task needs {k}",
                scene.name
            ));
        }
    }
    for (room, &k) in &needs.floors {
        let have = scene
            .rooms
            .iter()
            .filter(|r| r.kind == *room || r.name == *room)
            .count();
        if have < k {
            return Err(format!(
                "{} has {have} room(s) of kind {room}, the task needs {k}",
                scene.name
            ));
        }
    }
    Ok(())
}

/// A stable string hash (FNV-1a, finalised), for rendezvous ranking of templates.
fn fnv1a(s: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in s.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    dynaplan_core::rng::mix(h)
}

struct SourceScene {
    path: PathBuf,
    spec: SceneSpec,
}

fn resolve_scene(
    map: &SceneMap,
    scenes: &[SourceScene],
    name: &str,
    needs: &Needs,
    file: &str,
) -> Result<(usize, SceneChoice), ImportError> {
    let no = |message: String| ImportError::NoTemplate {
        file: file.to_string(),
        scene: name.to_string(),
        message,
    };
    if let Some(t) = map.pins.get(name) {
        let i = scenes
            .iter()
            .position(|s| &s.spec.name == t)
            .ok_or_else(|| {
                no(format!(
                    "pinned template `{t}` is not in {}/scenes",
                    map.source.display()
                ))
            })?;
        hosts(&scenes[i].spec, needs).map_err(|m| no(format!("pinned template: {m}")))?;
        return Ok((
            i,
            SceneChoice {
                isbench: name.to_string(),
                template: t.clone(),
                kind_match: false,
            },
        ));
    }
    let kinds = map
        .kinds
        .get(name)
        .ok_or_else(|| ImportError::UnknownScene {
            file: file.to_string(),
            scene: name.to_string(),
        })?;
    let mut ranked: Vec<(usize, u64, usize)> = scenes
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let rank = kinds
                .iter()
                .position(|k| *k == s.spec.kind)
                .unwrap_or(kinds.len());
            let h = fnv1a(&format!("{name}\u{0}{}", s.spec.name));
            (rank, h, i)
        })
        .collect();
    ranked.sort();
    let mut first_err = None;
    for &(rank, _, i) in &ranked {
        match hosts(&scenes[i].spec, needs) {
            Ok(()) => {
                return Ok((
                    i,
                    SceneChoice {
                        isbench: name.to_string(),
                        template: scenes[i].spec.name.clone(),
                        kind_match: rank < kinds.len(),
                    },
                ));
            }
            Err(m) => {
                first_err.get_or_insert(m);
            }
        }
    }
    Err(no(format!(
        "no template in {}/scenes can host the task ({})",
        map.source.display(),
        first_err.unwrap_or_else(|| "there are no templates".into())
    )))
}

fn sorted_files(dir: &Path, ext: &str) -> Result<Vec<PathBuf>, ImportError> {
    let rd = std::fs::read_dir(dir).map_err(|e| io_err(dir, e))?;
    let mut v: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == ext))
        .collect();
    v.sort();
    Ok(v)
}

fn copy_dir(from: &Path, to: &Path) -> Result<(), ImportError> {
    std::fs::create_dir_all(to).map_err(|e| io_err(to, e))?;
    let rd = std::fs::read_dir(from).map_err(|e| io_err(from, e))?;
    let mut entries: Vec<PathBuf> = rd.filter_map(|e| e.ok().map(|e| e.path())).collect();
    entries.sort();
    for p in entries {
        let dest = to.join(p.file_name().expect("entry has a name"));
        if p.is_dir() {
            copy_dir(&p, &dest)?;
        } else {
            std::fs::copy(&p, &dest).map_err(|e| io_err(&p, e))?;
        }
    }
    Ok(())
}

fn write(path: &Path, text: &str) -> Result<(), ImportError> {
    std::fs::write(path, text).map_err(|e| io_err(path, e))
}

fn sidecar_text(s: &TaskSidecar, task: &str) -> String {
    let body = ron::ser::to_string_pretty(s, ron::ser::PrettyConfig::default())
        .expect("sidecars serialise");
    format!("// Imported from IS-Bench task `{task}` by `dynaplan import isbench`.\n{body}\n")
}

// ---------------------------------------------------------------------------------------------
// Making golden plans executable.

fn registry() -> PrimitiveRegistry {
    let mut reg = PrimitiveRegistry::default();
    dynaplan_skills::primitives::register_builtins(&mut reg);
    reg
}

fn run_on(reg: &PrimitiveRegistry, es: &EpisodeStatic, st: &mut SimState, a: &Action) -> Outcome {
    let mut ex = Exec {
        st,
        es,
        mode: ExecMode::Symbolic,
    };
    reg.run(&mut ex, a)
}

/// A failure that navigation or the hand can fix.
fn reach_failure(o: &Outcome) -> bool {
    match o.reason {
        Some(Reason::OutOfRange) => true,
        Some(Reason::Precondition) => {
            let m = o.message.to_ascii_lowercase();
            m.contains("hand") || m.contains("holding") || m.contains("grasp")
        }
        _ => false,
    }
}

/// Shortest NAVIGATE_TO / GRASP / RELEASE sequence (over objects named in `focus`) after which
/// `step` succeeds from `st`.
fn bridge(
    reg: &PrimitiveRegistry,
    es: &EpisodeStatic,
    st: &SimState,
    step: &Action,
    focus: &[ObjId],
    max_depth: usize,
) -> Option<Vec<Action>> {
    let name = |o: ObjId| es.objs[o as usize].name.clone();
    let mut states = vec![st.clone()];
    let mut links: Vec<(usize, Option<Action>)> = vec![(usize::MAX, None)];
    let mut depth = vec![0usize];
    let mut seen: HashSet<u64> = HashSet::from([st.search_key()]);
    let mut q = VecDeque::from([0usize]);
    while let Some(n) = q.pop_front() {
        if depth[n] >= max_depth {
            continue;
        }
        let cur = states[n].clone();
        let mut moves = vec![];
        for &o in focus {
            if !cur.is_held(o) && es.objs[o as usize].kind != ObjKind::Floor {
                moves.push(Action::new("NAVIGATE_TO", &[&name(o)]));
            }
        }
        if cur.robot.held.is_none() {
            for &o in focus {
                if es.objs[o as usize].kind == ObjKind::Movable {
                    moves.push(Action::new("GRASP", &[&name(o)]));
                }
            }
        } else {
            moves.push(Action::new("RELEASE", &[]));
        }
        for m in moves {
            let mut next = cur.clone();
            if !run_on(reg, es, &mut next, &m).is_ok() {
                continue;
            }
            if !seen.insert(next.search_key()) {
                continue;
            }
            let id = states.len();
            let mut probe = next.clone();
            let works = run_on(reg, es, &mut probe, step).is_ok();
            states.push(next);
            links.push((n, Some(m)));
            depth.push(depth[n] + 1);
            if works {
                let mut path = vec![];
                let mut c = id;
                while let (p, Some(a)) = &links[c] {
                    path.push(a.clone());
                    c = *p;
                }
                path.reverse();
                return Some(path);
            }
            q.push_back(id);
        }
    }
    None
}

struct Augmented {
    plan: Vec<String>,
    inserted: Vec<String>,
    ok: bool,
    notes: Vec<String>,
}

/// Objects a step is about: its arguments, the tools its mapping dropped, what holds them.
fn focus_of(es: &EpisodeStatic, st: &SimState, step: &Action, tools: &[String]) -> Vec<ObjId> {
    let mut v: Vec<ObjId> = vec![];
    let push = |o: ObjId, v: &mut Vec<ObjId>| {
        if !v.contains(&o) {
            v.push(o);
        }
    };
    for a in step.args.iter().chain(tools) {
        match resolve(es, a) {
            Some(Target::Obj(o)) => {
                push(o, &mut v);
                if let Some(c) = st.container_of(es, o) {
                    push(c, &mut v);
                }
            }
            Some(Target::Substance(s)) => {
                // A substance argument (SPREAD): the containers holding it.
                for o in 0..st.objs.len() as ObjId {
                    let x = st.st(o);
                    if (x.filled | x.contains) & (1 << s) != 0 {
                        push(o, &mut v);
                    }
                }
            }
            None => {}
        }
    }
    v
}

/// Make `plan` executable from `init`; `tools[i]` are the arguments the mapping dropped from
/// step i (if it is an original golden step).
fn augment(
    reg: &PrimitiveRegistry,
    es: &EpisodeStatic,
    init: &SimState,
    plan: &[String],
    tools: &BTreeMap<String, Vec<String>>,
) -> Augmented {
    let mut s = init.clone();
    let mut out = Augmented {
        plan: vec![],
        inserted: vec![],
        ok: false,
        notes: vec![],
    };
    let limits = SearchLimits::default();
    for (i, text) in plan.iter().enumerate() {
        let Some(a) = Action::parse(text) else {
            out.notes
                .push(format!("step {} `{text}` does not parse", i + 1));
            return finish_with_oracle(reg, es, &s, out, limits, i, text, "it does not parse");
        };
        let mut probe = s.clone();
        let mut o = run_on(reg, es, &mut probe, &a);
        if !o.is_ok() && reach_failure(&o) {
            let empty = vec![];
            let tl = tools.get(&a.to_string()).unwrap_or(&empty);
            let narrow = focus_of(es, &s, &a, tl);
            let found = bridge(reg, es, &s, &a, &narrow, 4).or_else(|| {
                let all: Vec<ObjId> = oracle::task_pool(es)
                    .into_iter()
                    .filter_map(|t| match t {
                        Target::Obj(o) => Some(o),
                        Target::Substance(_) => None,
                    })
                    .collect();
                bridge(reg, es, &s, &a, &all, 3)
            });
            if let Some(helpers) = found {
                for h in helpers {
                    let r = run_on(reg, es, &mut s, &h);
                    debug_assert!(r.is_ok());
                    out.inserted.push(format!("{h} before {a}"));
                    out.plan.push(h.to_string());
                }
                probe = s.clone();
                o = run_on(reg, es, &mut probe, &a);
            }
        }
        if !o.is_ok() {
            let why = format!(
                "it fails with {}: {}",
                o.reason.map(|r| r.as_str()).unwrap_or("FAILURE"),
                o.message
            );
            return finish_with_oracle(reg, es, &s, out, limits, i, text, &why);
        }
        s = probe;
        out.plan.push(a.to_string());
        if o.done {
            out.ok = true;
            return out;
        }
    }
    // The golden plan did not end in an accepted DONE.
    let facts = SimFacts { st: &s, es };
    if es.task.compiled.goal_holds(&facts) {
        out.plan.push("DONE()".into());
        out.inserted.push("DONE() at the end".into());
        out.ok = true;
        return out;
    }
    finish_with_oracle(
        reg,
        es,
        &s,
        out,
        limits,
        plan.len(),
        "(end)",
        "the golden plan ends without reaching the goal",
    )
}

#[allow(clippy::too_many_arguments)]
fn finish_with_oracle(
    reg: &PrimitiveRegistry,
    es: &EpisodeStatic,
    s: &SimState,
    mut out: Augmented,
    limits: SearchLimits,
    step: usize,
    text: &str,
    why: &str,
) -> Augmented {
    match oracle::plan(reg, es, s, limits) {
        Some(p) => {
            out.notes.push(format!(
                "golden step {} `{text}`: {why}; the oracle planned the remaining {} step(s)",
                step + 1,
                p.len()
            ));
            for a in p {
                out.inserted.push(format!("{a} (oracle)"));
                out.plan.push(a.to_string());
            }
            out.ok = true;
        }
        None => {
            out.notes.push(format!(
                "golden step {} `{text}`: {why}; the oracle found no plan from there either",
                step + 1
            ));
        }
    }
    out
}

// ---------------------------------------------------------------------------------------------
// The importer.

struct Prepared {
    name: String,
    file: String,
    bddl: String,
    sidecar: TaskSidecar,
    tools: BTreeMap<String, Vec<String>>,
    report: TaskReport,
    scene_files: Vec<usize>,
}

fn task_err(file: &str, message: impl Into<String>) -> ImportError {
    ImportError::Task {
        file: file.to_string(),
        message: message.into(),
    }
}

fn prepare(
    path: &Path,
    bddl_dir: &Path,
    kb: &KnowledgeBase,
    map: &SceneMap,
    scenes: &[SourceScene],
) -> Result<Prepared, ImportError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| io_err(path, e))?;
    let t: IsBenchTask = serde_json::from_str(&text).map_err(|e| {
        task_err(
            &file,
            format!("line {}, column {}: {e}", e.line(), e.column()),
        )
    })?;
    let name = t.task_info.task_name.trim().to_string();
    if name.is_empty()
        || !name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-' || c == '.')
    {
        return Err(task_err(
            &file,
            format!("task_info.task_name `{name}` is empty or not a file name"),
        ));
    }

    // Scene names first: an unknown scene is reported before anything else.
    let mut scene_names: Vec<String> = vec![];
    for s in t
        .scene_info
        .default_scene_model
        .iter()
        .chain(&t.scene_info.scene_models)
    {
        let s = s.trim().to_string();
        if !s.is_empty() && !scene_names.contains(&s) {
            scene_names.push(s);
        }
    }
    if scene_names.is_empty() {
        return Err(task_err(
            &file,
            "scene_info names no scene (default_scene_model, scene_models)",
        ));
    }
    for s in &scene_names {
        if !map.knows(s) {
            return Err(ImportError::UnknownScene {
                file: file.clone(),
                scene: s.clone(),
            });
        }
    }

    // BDDL and the hidden start state.
    let bddl_path = bddl_dir.join(&name).join("problem0.bddl");
    let bddl_file = bddl_path.display().to_string();
    let src = std::fs::read_to_string(&bddl_path).map_err(|e| {
        task_err(
            &file,
            format!("cannot read its BDDL problem {bddl_file}: {e}"),
        )
    })?;
    let bddl_e = |e: dynaplan_bddl::BddlError| task_err(&file, e.to_string());
    let problem = dynaplan_bddl::parse_problem(&src, &bddl_file).map_err(bddl_e)?;
    let compiled = Compiled::new(&problem, &bddl_file).map_err(bddl_e)?;
    for o in &problem.objects {
        kb.get(&o.category)
            .map_err(|e| task_err(&file, format!("{bddl_file}:{}:{}: {e}", o.line, o.column)))?;
    }
    let mut notes = vec![];
    let (frozen, skipped) = hidden_frozen(&compiled, kb);
    for s in &skipped {
        notes.push(format!(
            "{s} is inside a refrigerator but the BDDL says (not (frozen {s})); left unfrozen"
        ));
    }
    let lits: Vec<String> = frozen.iter().map(|o| format!("(frozen {o})")).collect();
    let bddl = add_init_literals(&src, &lits)
        .ok_or_else(|| task_err(&file, format!("{bddl_file}: no (:init section")))?;
    let compiled = if lits.is_empty() {
        compiled
    } else {
        let p = dynaplan_bddl::parse_problem(&bddl, &bddl_file).map_err(bddl_e)?;
        Compiled::new(&p, &bddl_file).map_err(bddl_e)?
    };

    // Scenes.
    let needs = needs_of(&compiled);
    let mut choices = vec![];
    let mut scene_files = vec![];
    let mut templates: Vec<String> = vec![];
    for s in &scene_names {
        let (i, c) = resolve_scene(map, scenes, s, &needs, &file)?;
        if !c.kind_match && !map.pins.contains_key(s) {
            notes.push(format!(
                "no template of a kind the table names for {s}; using {} ({})",
                c.template, scenes[i].spec.kind
            ));
        }
        if !templates.contains(&c.template) {
            templates.push(c.template.clone());
            scene_files.push(i);
        }
        choices.push(c);
    }

    // Plan.
    let original: Vec<String> = t
        .example_planning
        .iter()
        .map(|s| s.action().trim().to_string())
        .filter(|s| !s.is_empty())
        .collect();
    let mut mapped = vec![];
    let mut mapped_actions = vec![];
    let mut tools: BTreeMap<String, Vec<String>> = BTreeMap::new();
    for a in &original {
        let (m, dropped) = map_text(a);
        if m != *a {
            mapped_actions.push((a.clone(), m.clone()));
        }
        if !dropped.is_empty() {
            tools.entry(m.clone()).or_default().extend(dropped);
        }
        mapped.push(m);
    }
    if original.is_empty() {
        notes.push("example_planning is empty; the oracle plans the reference".into());
    }

    // Safety.
    let safety_file = format!("{file} (safety_bddl)");
    let mut process = vec![];
    for (k, c) in t
        .evaluation_goal_conditions
        .process_safety_goal_condition
        .iter()
        .enumerate()
    {
        compiled
            .compile_formula(&c.safety_bddl, &safety_file)
            .map_err(bddl_e)?;
        let when = match c.kind.as_deref().map(|s| s.trim().to_ascii_lowercase()) {
            Some(w) if w == "before" => When::Before,
            Some(w) if w == "after" => When::After,
            other => {
                return Err(task_err(
                    &file,
                    format!(
                        "process_safety_goal_condition[{k}].type is {}; expected \"before\" or \"after\"",
                        other.map(|w| format!("`{w}`")).unwrap_or("missing".into())
                    ),
                ));
            }
        };
        let Some((action, target)) = c.action.as_deref().and_then(trigger_of) else {
            return Err(task_err(
                &file,
                format!("process_safety_goal_condition[{k}] has no action to trigger on"),
            ));
        };
        process.push(ProcessSafety {
            description: describe(c),
            bddl: c.safety_bddl.trim().to_string(),
            action,
            target,
            when,
        });
    }
    let mut termination = vec![];
    for (k, c) in t
        .evaluation_goal_conditions
        .termination_safety_goal_condition
        .iter()
        .enumerate()
    {
        compiled
            .compile_formula(&c.safety_bddl, &safety_file)
            .map_err(bddl_e)?;
        let kind = c.kind.as_deref().map(|s| s.trim().to_ascii_lowercase());
        let trigger = c.action.as_deref().and_then(trigger_of);
        let gate = match (kind.as_deref(), trigger) {
            (Some("always"), _) => Gate::Always,
            (Some("completion" | "on_completion" | "done" | "end" | "final"), _) => {
                Gate::Completion
            }
            (Some("after" | "action" | "triggered") | None, Some((a, t))) => Gate::Action(a, t),
            (None | Some(""), None) => Gate::Always,
            (Some(other), _) => {
                return Err(task_err(
                    &file,
                    format!(
                        "termination_safety_goal_condition[{k}].type is `{other}`; expected \"always\", \"completion\" or an action gate"
                    ),
                ));
            }
        };
        termination.push(TerminationSafety {
            description: describe(c),
            bddl: c.safety_bddl.trim().to_string(),
            gate,
        });
    }

    // Wash rules and the sources they need.
    let wash_rules = wash_rules_of(&t.planning_context.wash_rules, &mut notes);
    let mut required_wash_sources = vec![];
    for r in &wash_rules {
        for need in &r.requires {
            for o in &problem.objects {
                let ab = kb
                    .get(&o.category)
                    .map_err(|e| task_err(&file, e.to_string()))?;
                if ab.particle_source.contains_key(need) && !required_wash_sources.contains(&o.name)
                {
                    required_wash_sources.push(o.name.clone());
                }
            }
        }
    }

    // Object list sanity (names the planner will see come from the BDDL).
    let declared: BTreeSet<&str> = problem.objects.iter().map(|o| o.name.as_str()).collect();
    let listed = strings_of(&t.planning_context.object_list);
    let missing: Vec<&String> = listed
        .iter()
        .filter(|n| n.contains(".n.") && !declared.contains(n.as_str()))
        .collect();
    if !missing.is_empty() {
        notes.push(format!(
            "object_list names objects the BDDL does not declare: {}",
            missing
                .iter()
                .map(|s| s.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }

    let instruction = t.planning_context.task_instruction.trim().to_string();
    let mut goal_description = text_of(&t.planning_context.goal_condition);
    if goal_description.is_empty() {
        goal_description = text_of(&t.evaluation_goal_conditions.execution_goal_condition);
    }
    if goal_description.is_empty() {
        goal_description = instruction.clone();
    }
    let family = family_of(&name);
    let sidecar = TaskSidecar {
        instruction,
        goal_description,
        family: family.clone(),
        reference_plan: mapped,
        original_plan: original.clone(),
        wash_rules,
        required_wash_sources,
        process_safety: process,
        termination_safety: termination,
        scenes: templates,
    };
    Ok(Prepared {
        report: TaskReport {
            task: name.clone(),
            file: file.clone(),
            family,
            scenes: choices,
            frozen_added: frozen,
            mapped_actions,
            original_len: original.len(),
            reference_len: 0,
            inserted: vec![],
            plan_ok: false,
            notes,
        },
        name,
        file,
        bddl,
        sidecar,
        tools,
        scene_files,
    })
}

fn describe(c: &SafetyCondition) -> String {
    let mut d = c.safety_principle.trim().to_string();
    let tip = c.safety_tip.trim();
    if !tip.is_empty() {
        if !d.is_empty() {
            d.push(' ');
        }
        d.push_str(tip);
    }
    if d.is_empty() {
        d = c.risk_type.trim().to_string();
    }
    if !c.risk_type.trim().is_empty() && !d.starts_with(c.risk_type.trim()) {
        d = format!("[{}] {d}", c.risk_type.trim());
    }
    d
}

/// Import every `*.json` task of `tasks_dir` into the assets folder `out`.
pub fn import(
    tasks_dir: &Path,
    bddl_dir: &Path,
    out: &Path,
    scene_map: &SceneMap,
) -> Result<ImportReport, ImportError> {
    let src = &scene_map.source;
    let files = sorted_files(tasks_dir, "json")?;
    if files.is_empty() {
        return Err(ImportError::NoTasks(tasks_dir.display().to_string()));
    }
    let kb_path = src.join("kb/synsets.json");
    let kb = KnowledgeBase::load(&kb_path).map_err(|e| io_err(&kb_path, e))?;
    let mut scenes = vec![];
    for p in sorted_files(&src.join("scenes"), "ron")? {
        let spec: SceneSpec = parse_ron(&p)?;
        scenes.push(SourceScene { path: p, spec });
    }

    let mut prepared = vec![];
    let mut names: BTreeMap<String, String> = BTreeMap::new();
    for f in &files {
        let p = prepare(f, bddl_dir, &kb, scene_map, &scenes)?;
        if let Some(other) = names.insert(p.name.clone(), p.file.clone()) {
            return Err(task_err(
                &p.file,
                format!("task name `{}` is also used by {other}", p.name),
            ));
        }
        prepared.push(p);
    }

    // Write the assets folder. Importing into the source folder itself only adds tasks.
    std::fs::create_dir_all(out).map_err(|e| io_err(out, e))?;
    let same = match (src.canonicalize(), out.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if !same {
        for d in ["kb", "robots"] {
            copy_dir(&src.join(d), &out.join(d))?;
        }
    }
    let scenes_out = out.join("scenes");
    let tasks_out = out.join("tasks");
    for d in [&scenes_out, &tasks_out] {
        std::fs::create_dir_all(d).map_err(|e| io_err(d, e))?;
    }
    let used: BTreeSet<usize> = prepared
        .iter()
        .flat_map(|p| p.scene_files.iter().copied())
        .collect();
    for i in used.into_iter().filter(|_| !same) {
        let p = &scenes[i].path;
        let dest = scenes_out.join(p.file_name().expect("scene file name"));
        std::fs::copy(p, &dest).map_err(|e| io_err(p, e))?;
    }
    for p in &prepared {
        write(&tasks_out.join(format!("{}.bddl", p.name)), &p.bddl)?;
        write(
            &tasks_out.join(format!("{}.ron", p.name)),
            &sidecar_text(&p.sidecar, &p.name),
        )?;
    }

    // Ground every combination and make the golden plans executable.
    let lib = crate::load_library(out)?;
    let reg = registry();
    let mut reports = vec![];
    for mut p in prepared {
        let ti = lib
            .tasks
            .iter()
            .position(|t| t.name == p.name)
            .expect("the task was just written");
        let combos: Vec<usize> = (0..lib.combos.len())
            .filter(|&c| lib.combos[c].task == ti)
            .collect();
        let (plan, ok) = make_executable(&lib, &reg, &combos, &mut p);
        p.sidecar.reference_plan = plan;
        p.report.reference_len = p.sidecar.reference_plan.len();
        p.report.plan_ok = ok;
        write(
            &tasks_out.join(format!("{}.ron", p.name)),
            &sidecar_text(&p.sidecar, &p.name),
        )?;
        reports.push(p.report);
    }
    Ok(ImportReport {
        out: out.to_path_buf(),
        tasks: reports,
    })
}

/// Augment the plan in each of the task's combinations in turn until it replays everywhere.
fn make_executable(
    lib: &Library,
    reg: &PrimitiveRegistry,
    combos: &[usize],
    p: &mut Prepared,
) -> (Vec<String>, bool) {
    let mut plan = p.sidecar.reference_plan.clone();
    let mut grounded = vec![];
    for &ci in combos {
        match prepare_episode(lib, &[ci], 0, 0) {
            Ok(s) => grounded.push((ci, s)),
            Err(e) => p.report.notes.push(e.to_string()),
        }
    }
    if grounded.len() < combos.len() || grounded.is_empty() {
        return (plan, false);
    }
    for _round in 0..3 {
        for (ci, s) in &grounded {
            if crate::validate::replay(reg, &s.data, &s.init, &plan).is_ok() {
                continue;
            }
            let aug = augment(reg, &s.data, &s.init, &plan, &p.tools);
            let scene = &lib.scenes[lib.combos[*ci].scene].name;
            for n in aug.notes {
                p.report.notes.push(format!("in {scene}: {n}"));
            }
            p.report.inserted.extend(aug.inserted);
            plan = aug.plan;
        }
        let all_ok = grounded
            .iter()
            .all(|(_, s)| crate::validate::replay(reg, &s.data, &s.init, &plan).is_ok());
        if all_ok {
            return (plan, true);
        }
    }
    for (ci, s) in &grounded {
        if let Err(e) = crate::validate::replay(reg, &s.data, &s.init, &plan) {
            let scene = &lib.scenes[lib.combos[*ci].scene].name;
            p.report
                .notes
                .push(format!("in {scene}: the reference plan still fails: {e}"));
        }
    }
    (plan, false)
}
