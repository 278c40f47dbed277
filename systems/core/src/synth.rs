//! Scene synthesis from BDDL `:init`: a scene for tasks whose scene is not in the library
//! (IS-Bench's OmniGibson scenes, every BEHAVIOR-1K activity).
//!
//! The `inroom` facts of one or more problems say which rooms exist and which fixtures stand in
//! them. A synthesized scene has, per room kind, as many rooms as the most demanding problem has
//! floors there (at least one) and, per fixture category, as many fixtures as the most demanding
//! problem names in that room kind. Fixture sizes come from `kb/fixture_sizes.ron`
//! ([`FixtureSizes`]); their abilities from the knowledge base, like any fixture.
//!
//! Floor plan: the rooms stand side by side along x, all of one depth, each joined to the next
//! by a door in the middle of the shared wall, so the plan is connected by construction. In a
//! room the fixtures line its two long walls (two rows, balanced by width, in a seeded order
//! with seeded gaps), leaving a corridor along the middle that runs through every door. The
//! layout is accepted only if the free-space grid passes the same check as scene variants
//! ([`crate::variant::check_layout`]: every room joined to the main free component, every
//! fixture in reach); otherwise gaps and corridor widen and the next draw is tried.
//!
//! Objects are then placed per `:init` by the ordinary grounding ([`crate::world`]), which
//! also verifies that every `:init` literal holds. The result is a plain [`SceneSpec`]: it can
//! be written out as scene RON and loads back like a hand-authored template.

use crate::kb::KnowledgeBase;
use crate::rng::{Rng, mix};
use crate::robot::RobotModel;
use crate::spec::{DoorSpec, FixtureSpec, RoomSpec, SceneSpec};
use dynaplan_bddl::{Arg, Compiled};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Size (x along the wall, y depth, z height) in metres.
pub type Size3 = (f32, f32, f32);

/// The fixture size table (`kb/fixture_sizes.ron`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FixtureSizes {
    pub default: Size3,
    /// By ability kind: container (openable), appliance (toggleable), source (particle
    /// source), surface (anything else).
    #[serde(default)]
    pub kinds: BTreeMap<String, Size3>,
    /// By room kind, for synsets neither listed nor of a listed kind.
    #[serde(default)]
    pub rooms: BTreeMap<String, Size3>,
    #[serde(default)]
    pub synsets: BTreeMap<String, Size3>,
}

impl Default for FixtureSizes {
    fn default() -> Self {
        Self {
            default: (0.8, 0.6, 0.9),
            kinds: BTreeMap::new(),
            rooms: BTreeMap::new(),
            synsets: BTreeMap::new(),
        }
    }
}

impl FixtureSizes {
    /// Size of a `synset` fixture standing in a `room_kind` room.
    pub fn size(&self, kb: &KnowledgeBase, synset: &str, room_kind: &str) -> Size3 {
        if let Some(s) = self.synsets.get(synset) {
            return *s;
        }
        if let Ok(ab) = kb.get(synset) {
            let kind = if ab.openable {
                "container"
            } else if ab.toggleable {
                "appliance"
            } else if !ab.particle_source.is_empty() {
                "source"
            } else {
                "surface"
            };
            if let Some(s) = self.kinds.get(kind) {
                return *s;
            }
        }
        self.rooms.get(room_kind).copied().unwrap_or(self.default)
    }
}

/// What the problems ask of one room kind.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RoomNeed {
    /// Rooms of this kind (the most floors any one problem places there, at least 1).
    pub rooms: usize,
    /// Fixtures per category (the most any one problem names in this room kind).
    pub fixtures: BTreeMap<String, usize>,
    /// Per category, the largest footprint (m²) of objects any one problem puts directly on or
    /// in one fixture of it (the fixture is widened to hold them).
    pub load: BTreeMap<String, f32>,
}

/// The assets synthesis reads.
#[derive(Clone, Copy)]
pub struct SynthAssets<'a> {
    pub kb: &'a KnowledgeBase,
    pub fixtures: &'a FixtureSizes,
    pub objects: &'a crate::spec::ObjectGeomTable,
    pub robot: &'a RobotModel,
}

/// Room kinds (in first-seen order) and what each needs, over all `problems`; `geoms` sizes
/// the movables for the fixtures' load.
pub fn requirements(
    problems: &[&Compiled],
    geoms: &crate::spec::ObjectGeomTable,
) -> Vec<(String, RoomNeed)> {
    requirements_with(problems, geoms, None)
}

/// [`requirements`], with the fixtures' load counting the movables at the size grounding's
/// packing fallback gives them ([`crate::place::packed`]) when `kb` is given, so that a bowl
/// grown to hold a dozen eggs still fits in the fridge.
pub fn requirements_with(
    problems: &[&Compiled],
    geoms: &crate::spec::ObjectGeomTable,
    kb: Option<&KnowledgeBase>,
) -> Vec<(String, RoomNeed)> {
    let mut order: Vec<String> = vec![];
    let mut need: BTreeMap<String, RoomNeed> = BTreeMap::new();
    for c in problems {
        let packed = kb
            .map(|kb| crate::place::packed(c, geoms, kb))
            .unwrap_or_default();
        let mut floors: BTreeMap<String, usize> = BTreeMap::new();
        let mut fixtures: BTreeMap<(String, String), usize> = BTreeMap::new();
        // Footprint put on or in each object.
        let mut load: BTreeMap<usize, f32> = BTreeMap::new();
        for lit in c.init_literals() {
            if lit.positive
                && ["ontop", "inside", "attached", "draped", "overlaid"]
                    .contains(&lit.predicate.as_str())
                && lit.args.len() == 2
                && let (Arg::Obj(a), Arg::Obj(b)) = (lit.arg(0), lit.arg(1))
                && c.objects()[a].category != "agent.n.01"
            {
                let size = packed
                    .get(&a)
                    .map_or_else(|| geoms.get(&c.objects()[a].category).size, |p| p.size);
                *load.entry(b).or_default() += size.0 * size.1;
            }
        }
        let mut room_of: BTreeMap<usize, String> = BTreeMap::new();
        for lit in c.init_literals() {
            if lit.predicate != "inroom" || !lit.positive || lit.args.len() != 2 {
                continue;
            }
            let (Arg::Obj(o), Arg::Word(room)) = (lit.arg(0), lit.arg(1)) else {
                continue;
            };
            if !order.iter().any(|r| r == room) {
                order.push(room.to_string());
            }
            let cat = &c.objects()[o].category;
            room_of.insert(o, room.to_string());
            if cat == "floor.n.01" {
                *floors.entry(room.to_string()).or_default() += 1;
            } else {
                *fixtures.entry((room.to_string(), cat.clone())).or_default() += 1;
            }
        }
        for room in &order {
            let n = need.entry(room.clone()).or_default();
            n.rooms = n.rooms.max(floors.get(room).copied().unwrap_or(0)).max(1);
        }
        for ((room, cat), k) in fixtures {
            let e = need
                .entry(room)
                .or_default()
                .fixtures
                .entry(cat)
                .or_default();
            *e = (*e).max(k);
        }
        for (o, room) in room_of {
            if let Some(&l) = load.get(&o) {
                let cat = c.objects()[o].category.clone();
                let e = need.entry(room).or_default().load.entry(cat).or_default();
                *e = e.max(l);
            }
        }
    }
    order
        .into_iter()
        .map(|r| {
            let n = need.remove(&r).unwrap_or_default();
            (r, n)
        })
        .collect()
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("synthesizing scene {scene}: {message}")]
pub struct SynthError {
    pub scene: String,
    pub message: String,
}

/// Gap between the rows of fixtures: the robot's corridor (metres), before widening.
const CORRIDOR: f32 = 1.7;
/// Door width between neighbouring rooms.
const DOOR_WIDTH: f32 = 1.2;
/// Clearance between a row's ends and the side walls (doors sit in the side walls).
const END_MARGIN: f32 = 0.6;
/// Smallest room width.
const MIN_WIDTH: f32 = 3.0;
/// Fixtures stand this far off the wall line (clear of the wall's thickness).
const WALL_GAP: f32 = 0.06;
/// Layout draws before giving up.
const ATTEMPTS: u32 = 6;

/// Random stream of a synthesized scene: a function of the scene name and the seed.
fn synth_rng(name: &str, seed: u64) -> Rng {
    let h = xxhash_rust::xxh3::xxh3_64(name.as_bytes());
    Rng::new(mix(seed ^ h), 0, crate::rng::stream::SCENE)
}

/// A scene named `name` in which every problem of `problems` can ground: see the module
/// documentation. Same inputs and `seed` give the same scene.
pub fn synthesize(
    name: &str,
    problems: &[&Compiled],
    assets: SynthAssets<'_>,
    seed: u64,
) -> Result<SceneSpec, SynthError> {
    let SynthAssets {
        kb,
        fixtures: sizes,
        robot,
        ..
    } = assets;
    let err = |message: String| SynthError {
        scene: name.to_string(),
        message,
    };
    let mut need = requirements_with(problems, assets.objects, Some(kb));
    if need.is_empty() {
        // A problem without inroom facts still needs somewhere to stand.
        need.push((
            "living_room".into(),
            RoomNeed {
                rooms: 1,
                ..Default::default()
            },
        ));
    }
    for (room, n) in &need {
        for cat in n.fixtures.keys() {
            let ab = kb
                .get(cat)
                .map_err(|e| err(format!("fixture of {room}: {e}")))?;
            if ab.substance {
                return Err(err(format!(
                    "{cat} is a substance; it cannot stand in {room} as a fixture"
                )));
            }
        }
    }
    let mut rng = synth_rng(name, seed);
    let mut last = String::new();
    for attempt in 0..ATTEMPTS {
        let widen = attempt as f32 * 0.25;
        let scene = layout(name, &need, kb, sizes, &mut rng, widen);
        let nav = crate::variant::scene_nav(&scene, robot);
        match crate::variant::check_layout(&scene, &nav, robot) {
            Ok(()) => return Ok(scene),
            Err(m) => last = m,
        }
    }
    Err(err(format!(
        "no layout passed the reach and navigation checks in {ATTEMPTS} draws (last: {last})"
    )))
}

/// One seeded layout (see the module documentation); `widen` adds to gaps and the corridor.
fn layout(
    name: &str,
    need: &[(String, RoomNeed)],
    kb: &KnowledgeBase,
    sizes: &FixtureSizes,
    rng: &mut Rng,
    widen: f32,
) -> SceneSpec {
    struct Planned {
        name: String,
        kind: String,
        rows: [Vec<(String, Size3, f32)>; 2],
        width: f32,
    }
    // Rooms: `n.rooms` of each kind; all of a kind's fixtures stand in its first room.
    let mut rooms: Vec<Planned> = vec![];
    let mut count: BTreeMap<&str, usize> = BTreeMap::new();
    for (kind, n) in need {
        for k in 0..n.rooms {
            let idx = count.entry(kind.as_str()).or_default();
            let mut items: Vec<(String, Size3)> = vec![];
            if k == 0 {
                for (cat, &m) in &n.fixtures {
                    let size = loaded(sizes.size(kb, cat, kind), n.load.get(cat).copied());
                    for _ in 0..m {
                        items.push((cat.clone(), size));
                    }
                }
            }
            // Seeded order, then the widest first into the shorter row.
            for i in (1..items.len()).rev() {
                items.swap(i, rng.below(i + 1));
            }
            let mut rows: [Vec<(String, Size3, f32)>; 2] = [vec![], vec![]];
            let mut len = [0.0f32; 2];
            let mut order: Vec<usize> = (0..items.len()).collect();
            order.sort_by(|&a, &b| items[b].1.0.total_cmp(&items[a].1.0));
            for i in order {
                let (cat, size) = items[i].clone();
                let gap = 0.15 + 0.3 * rng.f32() + widen;
                let r = if len[0] <= len[1] { 0 } else { 1 };
                len[r] += size.0 + gap;
                rows[r].push((cat, size, gap));
            }
            // Keep the seeded order inside a row (the sort only balanced the rows).
            for row in rows.iter_mut() {
                for i in (1..row.len()).rev() {
                    row.swap(i, rng.below(i + 1));
                }
            }
            let width = (len[0].max(len[1]) + 2.0 * END_MARGIN).max(MIN_WIDTH);
            rooms.push(Planned {
                name: format!("{kind}_{idx}"),
                kind: kind.clone(),
                rows,
                width,
            });
            *idx += 1;
        }
    }
    let row_depth =
        |p: &Planned, r: usize| p.rows[r].iter().map(|(_, s, _)| s.1).fold(0.0f32, f32::max);
    let depth = rooms
        .iter()
        .map(|p| row_depth(p, 0) + row_depth(p, 1))
        .fold(0.0f32, f32::max)
        + CORRIDOR
        + 2.0 * WALL_GAP
        + widen;
    let depth = (depth * 10.0).ceil() / 10.0;

    let mut out_rooms = vec![];
    let mut doors = vec![];
    let mut fixtures = vec![];
    let mut x0 = 0.0f32;
    for (i, p) in rooms.iter().enumerate() {
        let width = (p.width * 10.0).ceil() / 10.0;
        let x1 = x0 + width;
        out_rooms.push(RoomSpec {
            name: p.name.clone(),
            kind: p.kind.clone(),
            min: (x0, 0.0),
            max: (x1, depth),
        });
        if i + 1 < rooms.len() {
            doors.push(DoorSpec {
                at: (x1, depth / 2.0),
                width: DOOR_WIDTH,
            });
        }
        for (r, row) in p.rows.iter().enumerate() {
            let used: f32 = row.iter().map(|(_, s, g)| s.0 + g).sum();
            // Spread the slack: start somewhere between the margin and the far end.
            let slack = (width - 2.0 * END_MARGIN - used).max(0.0);
            let mut x = x0 + END_MARGIN + slack * rng.f32();
            for (cat, size, gap) in row {
                let cx = x + gap / 2.0 + size.0 / 2.0;
                let cy = if r == 0 {
                    WALL_GAP + size.1 / 2.0
                } else {
                    depth - WALL_GAP - size.1 / 2.0
                };
                fixtures.push(FixtureSpec {
                    synset: cat.clone(),
                    room: p.name.clone(),
                    at: (round(cx), round(cy)),
                    size: *size,
                    on: None,
                });
                x += size.0 + gap;
            }
        }
        x0 = x1;
    }
    SceneSpec {
        name: name.to_string(),
        kind: "synthesized".into(),
        rooms: out_rooms,
        doors,
        fixtures,
        clutter: vec![],
        variant: None,
    }
}

/// Free area per m² of objects a top or cavity needs (spots sit on a 5 cm grid, objects keep
/// margins, and reach limits the far side).
const PACKING: f32 = 2.5;
/// Widest and deepest a fixture is stretched to hold its load.
const MAX_WIDTH: f32 = 4.0;
const MAX_DEPTH: f32 = 0.9;

/// `size` widened along the wall (then deepened) until its top holds `load` m² of objects.
fn loaded(size: Size3, load: Option<f32>) -> Size3 {
    let Some(load) = load else { return size };
    let need = load * PACKING;
    let (mut x, mut y, z) = size;
    if x * y >= need {
        return size;
    }
    if y < MAX_DEPTH && y > 0.1 {
        y = y.max((need / x).min(MAX_DEPTH));
    }
    if x * y < need {
        x = (need / y).min(MAX_WIDTH.max(x));
    }
    ((x * 20.0).ceil() / 20.0, (y * 20.0).ceil() / 20.0, z)
}

fn round(v: f32) -> f32 {
    (v * 1000.0).round() / 1000.0
}

/// A task from a BDDL problem alone (no sidecar), e.g. a BEHAVIOR-1K activity: the instruction
/// is the activity name in words, no reference plan, no safety conditions, no scenes. Every
/// object category must be in the knowledge base.
pub fn bare_task(
    name: &str,
    path: &std::path::Path,
    text: &str,
    kb: &KnowledgeBase,
) -> Result<crate::spec::TaskDef, crate::spec::AssetError> {
    use crate::spec::{AssetError, TaskDef, TaskSidecar};
    let file = path.display().to_string();
    let located = |e: dynaplan_bddl::BddlError| AssetError::Located {
        file: e.file.clone(),
        line: e.line,
        column: e.column,
        message: e.message.clone(),
    };
    let problem = dynaplan_bddl::parse_problem(text, &file).map_err(located)?;
    let compiled = Compiled::new(&problem, &file).map_err(located)?;
    for o in &problem.objects {
        kb.get(&o.category).map_err(|e| AssetError::Located {
            file: file.clone(),
            line: o.line,
            column: o.column,
            message: e.to_string(),
        })?;
    }
    Ok(TaskDef {
        name: name.to_string(),
        bddl_path: path.to_path_buf(),
        problem,
        compiled: std::sync::Arc::new(compiled),
        sidecar: TaskSidecar {
            instruction: name.replace('_', " "),
            goal_description: String::new(),
            family: name.to_string(),
            reference_plan: vec![],
            original_plan: vec![],
            wash_rules: vec![],
            required_wash_sources: vec![],
            process_safety: vec![],
            termination_safety: vec![],
            scenes: vec![],
        },
        process: vec![],
        termination: vec![],
    })
}
