//! Scene names. IS-Bench names OmniGibson scenes (`Rs_int`, `Beechwood_0_int`, ...), none of
//! which is a template here. By default a task keeps those names as its scenes (grounding
//! reports them as not in the library until a scene is synthesized for them). A [`SceneMap`]
//! can stand templates in for them: exact pins (`--map NAME=TEMPLATE`) and, opt-in
//! (`--stand-ins`), the built-in table of template kinds per IS-Bench scene: among the source
//! templates that can host the task (every `inroom` fixture exists in a room of that kind) the
//! best-ranked kind wins, ties broken by a hash of the IS-Bench name, so one IS-Bench scene keeps
//! mapping to the same template.

use dynaplan_bddl::{Arg, Compiled};
use dynaplan_core::assets::SceneSpec;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::PathBuf;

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

/// How IS-Bench scene names become this project's scenes.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneMap {
    /// Assets folder the templates (and `kb/`, `robots/`) are taken from.
    pub source: PathBuf,
    /// IS-Bench scene name → template kinds (`SceneSpec::kind`), best first.
    pub kinds: BTreeMap<String, Vec<String>>,
    /// IS-Bench scene name → exact template name; checked first.
    pub pins: BTreeMap<String, String>,
    /// Stand a template in for every scene of the kind table that is not pinned (otherwise the
    /// task keeps the IS-Bench name).
    pub stand_ins: bool,
}

impl SceneMap {
    /// Names kept as they are, the built-in kind table ready for [`SceneMap::stand_ins`].
    pub fn builtin(source: impl Into<PathBuf>) -> Self {
        Self {
            source: source.into(),
            kinds: BUILTIN_SCENES
                .iter()
                .map(|(n, ks)| (n.to_string(), ks.iter().map(|k| k.to_string()).collect()))
                .collect(),
            pins: BTreeMap::new(),
            stand_ins: false,
        }
    }

    /// Map every scene the kind table knows to a template of its kind.
    pub fn stand_ins(mut self, on: bool) -> Self {
        self.stand_ins = on;
        self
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
}

/// What an IS-Bench scene became.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct SceneChoice {
    pub isbench: String,
    /// The scene name the task is combined with: a template, or the IS-Bench name kept.
    pub scene: String,
    /// A template stands in for the IS-Bench scene (pinned or by kind).
    pub template: bool,
    /// The template's kind is one the table names for this scene (false: a fallback of
    /// another kind, a pin, or no template).
    pub kind_match: bool,
}

/// Fixtures (by synset and room kind) and rooms the task's `inroom` literals need.
pub struct Needs {
    fixtures: BTreeMap<(String, String), usize>,
    floors: BTreeMap<String, usize>,
}

pub fn needs_of(c: &Compiled) -> Needs {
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
pub fn hosts(scene: &SceneSpec, needs: &Needs) -> Result<(), String> {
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

pub struct SourceScene {
    pub path: PathBuf,
    pub spec: SceneSpec,
}

/// Resolve one IS-Bench scene: `Ok((Some(template index), choice))` when a template stands in,
/// `Ok((None, choice))` when the name is kept; Err says why a requested template cannot host
/// the task.
pub fn resolve_scene(
    map: &SceneMap,
    scenes: &[SourceScene],
    name: &str,
    needs: &Needs,
) -> Result<(Option<usize>, SceneChoice), String> {
    let choice = |scene: &str, template: bool, kind_match: bool| SceneChoice {
        isbench: name.to_string(),
        scene: scene.to_string(),
        template,
        kind_match,
    };
    if let Some(t) = map.pins.get(name) {
        let i = scenes
            .iter()
            .position(|s| &s.spec.name == t)
            .ok_or_else(|| {
                format!(
                    "scene {name} is pinned to template `{t}`, which is not in {}/scenes",
                    map.source.display()
                )
            })?;
        hosts(&scenes[i].spec, needs)
            .map_err(|m| format!("scene {name} is pinned to template `{t}`, but {m}"))?;
        return Ok((Some(i), choice(t, true, false)));
    }
    let kinds = match map.kinds.get(name) {
        Some(k) if map.stand_ins => k,
        _ => return Ok((None, choice(name, false, false))),
    };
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
                    Some(i),
                    choice(&scenes[i].spec.name, true, rank < kinds.len()),
                ));
            }
            Err(m) => {
                first_err.get_or_insert(m);
            }
        }
    }
    Err(format!(
        "no template in {}/scenes can stand in for scene {name} ({})",
        map.source.display(),
        first_err.unwrap_or_else(|| "there are no templates".into())
    ))
}
