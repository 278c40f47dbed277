//! One grounding attempt: the scene's fixtures and floors, the task's objects bound to them or
//! created, movables placed per `:init` (parents first, [`super::placement`]), symbolic states
//! set, the robot put in its room, clutter added, and the `:init` checked.

use super::ground::{Attempt, Draw, larg, verify_init};
use super::placement::{place_movables, reachable_spot};
use super::{
    Binding, CONTAINER_WALL, EpisodeStatic, ObjKind, ObjStatic, err, scene_walls, split_instance,
};
use crate::assets::{Library, SceneSpec, TaskDef};
use crate::geom::{Aabb, Pose, Vec3};
use crate::kb::{Abilities, SubstanceKind};
use crate::nav::NavGrid;
use crate::rng::Rng;
use crate::state::{ObjDyn, ObjId, ObjectState, RobotState, SimState, flags};
use dynaplan_bddl::Arg;
use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;

/// `:init` predicates that put a movable on (or in) another object.
pub(crate) const PLACING: &[&str] = &["ontop", "inside", "attached", "draped", "overlaid"];

/// What one attempt grounds, how it draws, and how it fails.
pub(super) struct Attempted<'a> {
    pub(super) lib: &'a Library,
    pub(super) task: &'a TaskDef,
    pub(super) scene: &'a SceneSpec,
    pub(super) draw: Draw,
}

impl Attempted<'_> {
    /// A failure no other draw can help with.
    pub(super) fn hard(&self, m: String) -> Attempt {
        Attempt {
            error: err(self.task, self.scene, m),
            structural: true,
        }
    }

    /// A failure another draw may not have.
    pub(super) fn soft(&self, m: String) -> Attempt {
        Attempt {
            error: err(self.task, self.scene, m),
            structural: false,
        }
    }
}

/// The episode's objects while they are being bound: static and dynamic halves side by side.
struct Objects {
    objs: Vec<ObjStatic>,
    dyns: Vec<ObjDyn>,
    fixture_ids: Vec<ObjId>,
    floor_ids: Vec<ObjId>,
}

/// The task's BDDL objects bound to scene objects, substances or new movables.
struct Bound {
    bindings: Vec<Binding>,
    substances: Vec<String>,
    substance_names: Vec<String>,
    /// Movables grown by the packing fallback.
    packed_ids: BTreeSet<ObjId>,
}

pub(super) fn ground_once(
    lib: &Library,
    task: Arc<TaskDef>,
    scene: Arc<SceneSpec>,
    nav: Arc<NavGrid>,
    rng: &mut Rng,
    draw: Draw,
    pack: bool,
) -> Result<(EpisodeStatic, SimState), Attempt> {
    let at = Attempted {
        lib,
        task: &task,
        scene: &scene,
        draw,
    };
    let mut objects = scene_objects(&at)?;
    let future = future_objects(&task);
    let bound = bind_objects(&at, &mut objects, rng, pack)?;
    // A remover's default conditions, resolved for this episode's substances.
    let kinds = substance_kinds(lib, &bound.substances);
    for o in objects.objs.iter_mut() {
        if let Some(a) = o.abilities.with_remover_defaults(&kinds) {
            o.abilities = Arc::new(a);
        }
    }
    let mut next_k = name_unbound(&task, &mut objects.objs);
    let fixture_ids = std::mem::take(&mut objects.fixture_ids);
    let (mut es, mut st) = assemble(lib, &task, &scene, nav, objects, &bound, &future);
    place_movables(&at, &es, &mut st, &future, &bound.packed_ids, rng)?;
    set_init_states(&task, &es, &mut st);
    place_robot(&at, &es, &mut st, rng)?;
    let n_task = es.objs.len();
    add_clutter(
        &at,
        &mut es,
        &mut st,
        &fixture_ids,
        &mut next_k,
        &kinds,
        rng,
    )?;
    let mut checked = verify_init(&es, &st, &task.compiled);
    if checked.is_err() && es.objs.len() > n_task {
        for o in es.objs.drain(n_task..) {
            es.by_name.remove(&o.name);
        }
        st.objs.truncate(n_task);
        checked = verify_init(&es, &st, &task.compiled);
    }
    checked.map_err(|m| at.soft(m))?;
    Ok((es, st))
}

/// The scene's fixtures and floors, unnamed for now.
fn scene_objects(at: &Attempted) -> Result<Objects, Attempt> {
    let (lib, scene) = (at.lib, at.scene);
    let kb = &lib.kb;
    let mut objs: Vec<ObjStatic> = vec![];
    let mut dyns: Vec<ObjDyn> = vec![];
    let mut fixture_ids = vec![];
    for (fi, f) in scene.fixtures.iter().enumerate() {
        let ab = kb.get(&f.synset).map_err(|x| at.hard(x.to_string()))?;
        let half = Vec3::new(f.size.0 / 2.0, f.size.1 / 2.0, f.size.2 / 2.0);
        if let Some(j) = f.on.filter(|&j| j >= fi) {
            return Err(at.hard(format!("fixture {fi} stands on later fixture {j}")));
        }
        let room = scene.rooms.iter().position(|r| r.name == f.room);
        let geom = lib.geoms.get(&f.synset);
        let container = ab.openable || geom.open_top;
        objs.push(ObjStatic {
            name: String::new(),
            synset: f.synset.clone(),
            abilities: ab,
            half,
            kind: ObjKind::Fixture,
            interior: container.then_some(CONTAINER_WALL),
            open_top: geom.open_top,
            room,
            task_object: false,
        });
        dyns.push(ObjDyn {
            pose: crate::variant::fixture_pose(scene, fi),
            state: ObjectState::ambient(),
        });
        fixture_ids.push((objs.len() - 1) as ObjId);
    }
    let floor_ab = kb.get("floor.n.01").map_err(|x| at.hard(x.to_string()))?;
    let mut floor_ids = vec![];
    for (ri, r) in scene.rooms.iter().enumerate() {
        let half = Vec3::new((r.max.0 - r.min.0) / 2.0, (r.max.1 - r.min.1) / 2.0, 0.025);
        objs.push(ObjStatic {
            name: String::new(),
            synset: "floor.n.01".into(),
            abilities: floor_ab.clone(),
            half,
            kind: ObjKind::Floor,
            interior: None,
            open_top: false,
            room: Some(ri),
            task_object: false,
        });
        dyns.push(ObjDyn {
            pose: Pose::at((r.min.0 + r.max.0) / 2.0, (r.min.1 + r.max.1) / 2.0, -0.025),
            state: ObjectState::ambient(),
        });
        floor_ids.push((objs.len() - 1) as ObjId);
    }
    Ok(Objects {
        objs,
        dyns,
        fixture_ids,
        floor_ids,
    })
}

/// The room kind (or name) of each BDDL object an `inroom` literal of the init puts there.
fn inroom_literals(task: &TaskDef) -> BTreeMap<usize, String> {
    let mut inroom: BTreeMap<usize, String> = BTreeMap::new();
    for lit in task.compiled.init_literals() {
        if lit.predicate == "inroom"
            && lit.positive
            && let (Some(Arg::Obj(o)), Some(Arg::Word(w))) = (larg(lit, 0), larg(lit, 1))
        {
            inroom.insert(o, w.to_string());
        }
    }
    inroom
}

/// BDDL objects that come into being later (`future`): not placed, flagged until real.
fn future_objects(task: &TaskDef) -> BTreeSet<usize> {
    task.compiled
        .init_literals()
        .iter()
        .filter(|l| l.predicate == "future" && l.positive)
        .filter_map(|l| match larg(l, 0) {
            Some(Arg::Obj(o)) => Some(o),
            _ => None,
        })
        .collect()
}

/// Bind the task's BDDL objects: the agent, substances, `inroom` objects to free scene
/// fixtures or floors of their room (drawn per `draw`), the rest to new movables (grown by the
/// packing fallback when `pack`).
fn bind_objects(
    at: &Attempted,
    objects: &mut Objects,
    rng: &mut Rng,
    pack: bool,
) -> Result<Bound, Attempt> {
    let (lib, task) = (at.lib, at.task);
    let kb = &lib.kb;
    let inroom = inroom_literals(task);
    // The packing fallback (see [`crate::place::packed`]): grown movables, fixtures that hold
    // things inside.
    let (packed, holds_inside) = if pack {
        (
            crate::place::packed(&task.compiled, &lib.geoms, kb),
            crate::place::holds_inside(&task.compiled, kb),
        )
    } else {
        Default::default()
    };
    let Objects {
        objs,
        dyns,
        fixture_ids,
        floor_ids,
    } = objects;
    let mut bindings = vec![];
    let mut substances: Vec<String> = vec![];
    let mut substance_names = vec![];
    let mut used: Vec<bool> = vec![false; objs.len()];
    for (bi, od) in task.problem.objects.iter().enumerate() {
        let ab = kb.get(&od.category).map_err(|x| at.hard(x.to_string()))?;
        if od.category == "agent.n.01" {
            bindings.push(Binding::Agent);
        } else if ab.substance {
            if substances.len() >= 16 {
                return Err(at.hard("more than 16 substances".into()));
            }
            substances.push(od.category.clone());
            substance_names.push(od.name.clone());
            bindings.push(Binding::Substance((substances.len() - 1) as u8));
        } else if let Some(room_kind) = inroom.get(&bi) {
            let o = bind_in_room(
                at,
                objs,
                &used,
                (&floor_ids[..], &fixture_ids[..]),
                od,
                room_kind,
                rng,
            )?;
            used[o as usize] = true;
            objs[o as usize].name = od.name.clone();
            objs[o as usize].task_object = true;
            if pack && holds_inside.contains(&bi) && objs[o as usize].interior.is_none() {
                objs[o as usize].interior = Some(CONTAINER_WALL);
            }
            bindings.push(Binding::Obj(o));
        } else {
            let (mut o, d) = new_movable(lib, od.name.clone(), &od.category, ab, true);
            if let Some(pk) = packed.get(&bi) {
                o.half = Vec3::new(pk.size.0 / 2.0, pk.size.1 / 2.0, pk.size.2 / 2.0);
                if pk.cavity && o.interior.is_none() {
                    o.interior = Some(0.01);
                    o.open_top = !o.abilities.openable;
                }
            }
            objs.push(o);
            dyns.push(d);
            used.push(true);
            bindings.push(Binding::Obj((objs.len() - 1) as ObjId));
        }
    }
    // The undeclared substances a transition toward what the task declares passes through
    // (named like BDDL instances, `<synset>_1`).
    let categories: Vec<String> = task
        .problem
        .objects
        .iter()
        .map(|o| o.category.clone())
        .collect();
    let room = 16 - substances.len();
    for w in super::intermediates::intermediates(kb, &categories, &substances, room) {
        substance_names.push(format!("{w}_1"));
        substances.push(w);
    }
    let packed_ids = packed
        .keys()
        .filter_map(|&bi| match bindings[bi] {
            Binding::Obj(o) => Some(o),
            _ => None,
        })
        .collect();
    Ok(Bound {
        bindings,
        substances,
        substance_names,
        packed_ids,
    })
}

/// The free scene object an `inroom` BDDL object `od` is bound to: a fixture (or a floor, for
/// `floor.n.01`) of its synset in a room of kind (or name) `room_kind`, drawn per the attempt.
fn bind_in_room(
    at: &Attempted,
    objs: &[ObjStatic],
    used: &[bool],
    (floor_ids, fixture_ids): (&[ObjId], &[ObjId]),
    od: &dynaplan_bddl::ObjectDecl,
    room_kind: &str,
    rng: &mut Rng,
) -> Result<ObjId, Attempt> {
    let scene = at.scene;
    let pool: &[ObjId] = if od.category == "floor.n.01" {
        floor_ids
    } else {
        fixture_ids
    };
    let cands: Vec<ObjId> = pool
        .iter()
        .copied()
        .filter(|&o| {
            let s = &objs[o as usize];
            !used[o as usize]
                && s.synset == od.category
                && s.room.is_some_and(|r| {
                    scene.rooms[r].kind == *room_kind || scene.rooms[r].name == *room_kind
                })
        })
        .collect();
    if cands.is_empty() {
        return Err(at.hard(format!(
            "cannot ground (inroom {} {}): the scene has no free {} in a {}",
            od.name, room_kind, od.category, room_kind
        )));
    }
    Ok(match at.draw {
        Draw::Seeded => cands[rng.below(cands.len())],
        Draw::Authored => *cands
            .iter()
            .rev()
            .max_by(|&&a, &&b| {
                let area = |o: ObjId| objs[o as usize].half.x * objs[o as usize].half.y;
                area(a).total_cmp(&area(b))
            })
            .expect("not empty"),
    })
}

/// Each substance of the episode with its kind.
fn substance_kinds(lib: &Library, substances: &[String]) -> Vec<(String, SubstanceKind)> {
    substances
        .iter()
        .map(|s| {
            let k = lib
                .kb
                .get(s)
                .map_or(SubstanceKind::NonFluid, |a| SubstanceKind::of(&a));
            (s.clone(), k)
        })
        .collect()
}

/// Names for unbound fixtures and floors: each synset's instance numbering continued past the
/// task's names. Returns the last number of each synset (clutter continues it).
fn name_unbound(task: &TaskDef, objs: &mut [ObjStatic]) -> BTreeMap<String, u32> {
    let mut next_k: BTreeMap<String, u32> = BTreeMap::new();
    for od in &task.problem.objects {
        let (base, k) = split_instance(&od.name);
        let e = next_k.entry(base.to_string()).or_insert(0);
        *e = (*e).max(k.unwrap_or(0));
    }
    for o in objs.iter_mut().filter(|o| o.name.is_empty()) {
        let k = next_k.entry(o.synset.clone()).or_insert(0);
        *k += 1;
        o.name = format!("{}_{}", o.synset, k);
    }
    next_k
}

/// The episode's static data and its state before anything is placed.
fn assemble(
    lib: &Library,
    task: &Arc<TaskDef>,
    scene: &Arc<SceneSpec>,
    nav: Arc<NavGrid>,
    objects: Objects,
    bound: &Bound,
    future: &BTreeSet<usize>,
) -> (EpisodeStatic, SimState) {
    let Objects { objs, dyns, .. } = objects;
    let future_objs: Vec<ObjId> = future
        .iter()
        .filter_map(|&bi| match bound.bindings[bi] {
            Binding::Obj(o) => Some(o),
            _ => None,
        })
        .collect();
    let mut transitions = crate::transition::Transitions::build(
        &lib.kb,
        &objs,
        &bound.bindings,
        &bound.substances,
        &future_objs,
    );
    transitions.recipes = crate::recipe::bind(&lib.kb, &objs, &bound.substances, &future_objs);
    let walls = scene_walls(scene);
    let by_name = objs
        .iter()
        .enumerate()
        .map(|(i, o)| (o.name.clone(), i as ObjId))
        .collect();
    let es = EpisodeStatic {
        task: task.clone(),
        scene: scene.clone(),
        objs,
        substances: bound.substances.clone(),
        substance_names: bound.substance_names.clone(),
        bindings: bound.bindings.clone(),
        walls,
        nav,
        robot: lib.robot.clone(),
        by_name,
        transitions,
    };
    let st = SimState {
        objs: dyns,
        robot: RobotState::default(),
        ticks: 0,
    };
    (es, st)
}

/// The scene object BDDL argument `a` is bound to, if it is one.
pub(super) fn bound_obj(es: &EpisodeStatic, a: Option<Arg<'_>>) -> Option<ObjId> {
    match a {
        Some(Arg::Obj(i)) => match es.bindings[i] {
            Binding::Obj(o) => Some(o),
            _ => None,
        },
        _ => None,
    }
}

/// Symbolic init states (open, toggled on, cooked, hot, covered by a substance, ...).
fn set_init_states(task: &TaskDef, es: &EpisodeStatic, st: &mut SimState) {
    for lit in task.compiled.init_literals() {
        if !lit.positive {
            continue;
        }
        let a = bound_obj(es, larg(lit, 0));
        let sub = match larg(lit, 1) {
            Some(Arg::Obj(i)) => match es.bindings[i] {
                Binding::Substance(s) => Some(s),
                _ => None,
            },
            _ => None,
        };
        let Some(a) = a else { continue };
        let s = st.st_mut(a);
        match (lit.predicate.as_str(), sub) {
            ("open", _) => s.set(flags::OPEN, true),
            ("toggled_on", _) => s.set(flags::TOGGLED_ON, true),
            ("cooked", _) => s.set(flags::COOKED, true),
            ("burnt", _) => s.set(flags::BURNT, true),
            ("broken", _) => s.set(flags::BROKEN, true),
            ("sliced", _) | ("diced", _) => s.set(flags::SLICED, true),
            ("folded", _) => s.set(flags::FOLDED, true),
            ("frozen", _) => s.temperature = -18.0,
            ("hot", _) => s.temperature = 70.0,
            ("covered", Some(b)) => s.covered |= 1 << b,
            ("saturated", Some(b)) => s.saturated |= 1 << b,
            ("filled", Some(b)) => s.filled |= 1 << b,
            ("contains", Some(b)) => s.contains |= 1 << b,
            _ => {}
        }
    }
}

/// The robot starts on a free cell of the agent's room, facing a random way.
fn place_robot(
    at: &Attempted,
    es: &EpisodeStatic,
    st: &mut SimState,
    rng: &mut Rng,
) -> Result<(), Attempt> {
    let agent_room = at
        .task
        .compiled
        .init_literals()
        .iter()
        .find_map(|lit| {
            let (Some(Arg::Obj(i)), Some(b)) = (larg(lit, 0), larg(lit, 1)) else {
                return None;
            };
            (lit.predicate == "ontop" && es.bindings[i] == Binding::Agent)
                .then(|| bound_obj(es, Some(b)))
                .flatten()
        })
        .and_then(|f| es.objs[f as usize].room)
        .unwrap_or(0);
    let r = &at.scene.rooms[agent_room];
    let cells: Vec<usize> = es
        .nav
        .free_cells_in(r.min.0, r.min.1, r.max.0, r.max.1)
        .into_iter()
        .filter(|&c| es.nav.in_main(c))
        .collect();
    if cells.is_empty() {
        return Err(at.hard(format!("room {} has no free cell for the robot", r.name)));
    }
    let c = cells[rng.below(cells.len())];
    let (x, y) = es.nav.center(c);
    st.robot = RobotState {
        x,
        y,
        yaw: rng.f32() * std::f32::consts::TAU - std::f32::consts::PI,
        held: None,
    };
    Ok(())
}

/// The scene's clutter, last, so the draws before do not depend on it: each piece on its
/// fixture at a reachable free spot, or left out when there is none. Synsets the task names
/// are left out too.
fn add_clutter(
    at: &Attempted,
    es: &mut EpisodeStatic,
    st: &mut SimState,
    fixture_ids: &[ObjId],
    next_k: &mut BTreeMap<String, u32>,
    kinds: &[(String, SubstanceKind)],
    rng: &mut Rng,
) -> Result<(), Attempt> {
    let named: BTreeSet<&str> = at
        .task
        .problem
        .objects
        .iter()
        .map(|o| o.category.as_str())
        .collect();
    for c in &at.scene.clutter {
        if named.contains(c.synset.as_str()) {
            continue;
        }
        let ab = at
            .lib
            .kb
            .get(&c.synset)
            .map_err(|x| at.hard(x.to_string()))?;
        let k = next_k.entry(c.synset.clone()).or_insert(0);
        *k += 1;
        let id = es.objs.len() as ObjId;
        let ab = match ab.with_remover_defaults(kinds) {
            Some(a) => Arc::new(a),
            None => ab,
        };
        let (o, d) = new_movable(at.lib, format!("{}_{}", c.synset, k), &c.synset, ab, false);
        let half = o.half;
        es.objs.push(o);
        st.objs.push(d);
        let spot = reachable_spot(st, es, fixture_ids[c.on], id, false, at.draw, rng, |p| {
            Aabb::from_pose(p, &half)
        });
        match spot {
            Some(p) => {
                st.objs[id as usize].pose = p;
                es.by_name.insert(es.objs[id as usize].name.clone(), id);
            }
            None => {
                es.objs.pop();
                st.objs.pop();
            }
        }
    }
    Ok(())
}

/// A movable object of `synset` (size from the geometry table), parked below the floor until
/// it is placed.
fn new_movable(
    lib: &Library,
    name: String,
    synset: &str,
    abilities: Arc<Abilities>,
    task_object: bool,
) -> (ObjStatic, ObjDyn) {
    let g = lib.geoms.get(synset);
    let o = ObjStatic {
        name,
        synset: synset.to_string(),
        interior: (g.open_top || abilities.openable).then_some(0.01),
        open_top: g.open_top,
        abilities,
        half: Vec3::new(g.size.0 / 2.0, g.size.1 / 2.0, g.size.2 / 2.0),
        kind: ObjKind::Movable,
        room: None,
        task_object,
    };
    let d = ObjDyn {
        pose: Pose::at(0.0, 0.0, -10.0),
        state: ObjectState::ambient(),
    };
    (o, d)
}
