//! The episode model: what an episode's objects are and everything about an episode that does
//! not change while it runs ([`EpisodeStatic`]), built by grounding ([`crate::world`]) and read by
//! every layer above it (state, placement, primitives, transitions).

use crate::geom::{Aabb, Vec3};
use crate::ids::ObjId;
use crate::kb::{Abilities, DEFAULT_COOK_C, KnowledgeBase};
use crate::nav::NavGrid;
use crate::robot::RobotModel;
use crate::spec::{SceneSpec, TaskDef};
use std::collections::BTreeMap;
use std::sync::Arc;

/// What an object is in the scene.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObjKind {
    /// Furniture or appliance: static collider.
    Fixture,
    /// Graspable: dynamic body.
    Movable,
    /// A room's floor.
    Floor,
}

/// Immutable description of one object of an episode.
#[derive(Clone, Debug)]
pub struct ObjStatic {
    pub name: String,
    pub synset: String,
    pub abilities: Arc<Abilities>,
    pub half: Vec3,
    pub kind: ObjKind,
    /// Wall thickness of the cavity if the object is a container.
    pub interior: Option<f32>,
    /// Cavity open at the top (bowls, pots, bins).
    pub open_top: bool,
    /// Room index (fixtures and floors).
    pub room: Option<usize>,
    /// Named in the task's BDDL.
    pub task_object: bool,
}

/// What a BDDL object instance denotes in the episode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Binding {
    Obj(ObjId),
    Substance(u8),
    Agent,
}

/// Everything about an episode that does not change while it runs.
#[derive(Clone, Debug)]
pub struct EpisodeStatic {
    pub task: Arc<TaskDef>,
    pub scene: Arc<SceneSpec>,
    pub objs: Vec<ObjStatic>,
    /// Substance synsets (bit i of the substance masks).
    pub substances: Vec<String>,
    /// BDDL instance name of each substance.
    pub substance_names: Vec<String>,
    /// Binding of each BDDL object (index = position in the problem's `:objects`).
    pub bindings: Vec<Binding>,
    pub walls: Vec<Aabb>,
    pub nav: Arc<NavGrid>,
    pub robot: Arc<RobotModel>,
    /// Objects the planner may name (task objects first, then other fixtures).
    pub by_name: BTreeMap<String, ObjId>,
    /// What cooking, melting and cutting bring into being (see [`crate::transition`]).
    pub transitions: Transitions,
}

/// Container wall thickness.
pub const CONTAINER_WALL: f32 = 0.04;

/// The transitions of one episode (computed once at grounding).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Transitions {
    /// `(from, to, temperature)`: a vessel at or above `temperature` turns the substance it
    /// holds (contains / filled) from `from` into `to`.
    pub cook: Vec<(u8, u8, f32)>,
    /// `(object, substance)`: a hot object melts; its vessel then contains the substance.
    pub melt: Vec<(ObjId, u8)>,
    /// `(object, halves)`: cutting the object makes the halves real in its place.
    pub slice: Vec<(ObjId, Vec<ObjId>)>,
    /// `(object, substance)`: cutting the object dices it into the substance.
    pub dice: Vec<(ObjId, u8)>,
    /// `(object, substance)`: the object's halves dice into the substance, and the task
    /// declares no half objects: the first cut halves it (it stays one object, sliced), the
    /// second dices the halves.
    pub dice_halved: Vec<(ObjId, u8)>,
    /// The knowledge base's recipes among this episode's objects (bound and fired by
    /// `crate::recipe`; grounding fills them in).
    pub recipes: Vec<EpRecipe>,
    /// The substances that are liquids (bits of the substance table): a cleaning tool that
    /// can take one up (its remover conditions hold) is soaked with it when it is spread on
    /// the tool or wiped off something with it, as a rag absorbs what it wipes.
    pub liquids: u16,
}

/// One recipe of an episode (see `crate::recipe`).
#[derive(Clone, Debug, PartialEq)]
pub struct EpRecipe {
    pub name: String,
    pub kind: crate::kb::RecipeKind,
    /// Input substances (bits of the episode's substance table).
    pub subs_in: u16,
    /// Input objects: the episode's objects of each input synset, with how many it takes.
    pub objs_in: Vec<(Vec<ObjId>, u32)>,
    /// Output substances.
    pub subs_out: u16,
    /// Output objects (future objects of the output synsets) that come into being.
    pub objs_out: Vec<ObjId>,
    /// Where it may happen: the machines or containers it names, or (empty) any vessel.
    pub vessels: Vec<ObjId>,
}

impl Transitions {
    /// The transitions among the objects and substances of an episode: `objs` (with BDDL
    /// `bindings` and `future` object indices) and `substances`.
    pub fn build(
        kb: &KnowledgeBase,
        objs: &[ObjStatic],
        bindings: &[Binding],
        substances: &[String],
        future_objs: &[ObjId],
    ) -> Self {
        let sub = |name: &Option<String>| {
            name.as_ref()
                .and_then(|n| substances.iter().position(|s| s == n))
                .map(|i| i as u8)
        };
        let mut t = Transitions::default();
        for (i, s) in substances.iter().enumerate().take(16) {
            if kb.get(s).is_ok_and(|ab| ab.liquid) {
                t.liquids |= 1 << i;
            }
        }
        for (i, s) in substances.iter().enumerate() {
            if let Ok(ab) = kb.get(s)
                && let Some(to) = sub(&ab.cooked_into)
            {
                let temp = ab.cook_temperature.unwrap_or(DEFAULT_COOK_C);
                t.cook.push((i as u8, to, temp));
            }
        }
        let mut halves_left: Vec<ObjId> = future_objs.to_vec();
        for b in bindings {
            let Binding::Obj(o) = *b else { continue };
            let os = &objs[o as usize];
            if os.kind != ObjKind::Movable || future_objs.contains(&o) {
                continue;
            }
            let ab = &os.abilities;
            if let Some(m) = sub(&ab.melts_into) {
                t.melt.push((o, m));
            }
            if let Some(h) = &ab.sliced_into {
                let mine: Vec<ObjId> = halves_left
                    .iter()
                    .copied()
                    .filter(|&f| objs[f as usize].synset == *h)
                    .take(2)
                    .collect();
                if !mine.is_empty() {
                    halves_left.retain(|f| !mine.contains(f));
                    t.slice.push((o, mine));
                    continue;
                }
                if let Some(d) = kb.get(h).ok().and_then(|hb| sub(&hb.diced_into)) {
                    t.dice_halved.push((o, d));
                    continue;
                }
            }
            if let Some(d) = sub(&ab.diced_into) {
                t.dice.push((o, d));
            }
        }
        t
    }

    pub fn is_empty(&self) -> bool {
        self.cook.is_empty()
            && self.melt.is_empty()
            && self.slice.is_empty()
            && self.dice.is_empty()
            && self.dice_halved.is_empty()
            && self.recipes.is_empty()
    }
}
