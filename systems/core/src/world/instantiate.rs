//! One grounding attempt: the scene's fixtures and floors, the task's objects bound to them or
//! created, movables placed per `:init` (parents first), symbolic states set, the robot put in
//! its room, clutter added, and the `:init` checked.

use super::ground::{Attempt, Draw, larg, verify_init};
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
use std::collections::BTreeMap;
use std::sync::Arc;

/// `:init` predicates that put a movable on (or in) another object.
pub(crate) const PLACING: &[&str] = &["ontop", "inside", "attached", "draped", "overlaid"];

pub(super) fn ground_once(
    lib: &Library,
    task: Arc<TaskDef>,
    scene: Arc<SceneSpec>,
    nav: Arc<NavGrid>,
    rng: &mut Rng,
    draw: Draw,
    pack: bool,
) -> Result<(EpisodeStatic, SimState), Attempt> {
    let p = &task.problem;
    let kb = &lib.kb;
    let e = |m: String| Attempt {
        error: err(&task, &scene, m),
        structural: true,
    };
    let soft = |m: String| Attempt {
        error: err(&task, &scene, m),
        structural: false,
    };

    let mut objs: Vec<ObjStatic> = vec![];
    let mut dyns: Vec<ObjDyn> = vec![];

    // Scene fixtures and floors, unnamed for now.
    let mut fixture_ids = vec![];
    for (fi, f) in scene.fixtures.iter().enumerate() {
        let ab = kb.get(&f.synset).map_err(|x| e(x.to_string()))?;
        let half = Vec3::new(f.size.0 / 2.0, f.size.1 / 2.0, f.size.2 / 2.0);
        if let Some(j) = f.on.filter(|&j| j >= fi) {
            return Err(e(format!("fixture {fi} stands on later fixture {j}")));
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
            pose: crate::variant::fixture_pose(&scene, fi),
            state: ObjectState::ambient(),
        });
        fixture_ids.push((objs.len() - 1) as ObjId);
    }
    let floor_ab = kb.get("floor.n.01").map_err(|x| e(x.to_string()))?;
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

    // inroom literals of the init.
    let mut inroom: BTreeMap<usize, String> = BTreeMap::new();
    for lit in task.compiled.init_literals() {
        if lit.predicate == "inroom"
            && lit.positive
            && let (Some(Arg::Obj(o)), Some(Arg::Word(w))) = (larg(lit, 0), larg(lit, 1))
        {
            inroom.insert(o, w.to_string());
        }
    }

    // Objects that come into being later (`future`): not placed, flagged until real.
    let future: std::collections::BTreeSet<usize> = task
        .compiled
        .init_literals()
        .iter()
        .filter(|l| l.predicate == "future" && l.positive)
        .filter_map(|l| match larg(l, 0) {
            Some(Arg::Obj(o)) => Some(o),
            _ => None,
        })
        .collect();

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

    // Bind BDDL objects.
    let mut bindings = vec![];
    let mut substances: Vec<String> = vec![];
    let mut substance_names = vec![];
    let mut used: Vec<bool> = vec![false; objs.len()];
    let mut movables: Vec<usize> = vec![];
    for (bi, od) in p.objects.iter().enumerate() {
        let ab = kb.get(&od.category).map_err(|x| e(x.to_string()))?;
        if od.category == "agent.n.01" {
            bindings.push(Binding::Agent);
        } else if ab.substance {
            if substances.len() >= 16 {
                return Err(e("more than 16 substances".into()));
            }
            substances.push(od.category.clone());
            substance_names.push(od.name.clone());
            bindings.push(Binding::Substance((substances.len() - 1) as u8));
        } else if let Some(room_kind) = inroom.get(&bi) {
            let pool: Vec<ObjId> = if od.category == "floor.n.01" {
                floor_ids.clone()
            } else {
                fixture_ids.clone()
            };
            let cands: Vec<ObjId> = pool
                .into_iter()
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
                return Err(e(format!(
                    "cannot ground (inroom {} {}): the scene has no free {} in a {}",
                    od.name, room_kind, od.category, room_kind
                )));
            }
            let o = match draw {
                Draw::Seeded => cands[rng.below(cands.len())],
                Draw::Authored => *cands
                    .iter()
                    .rev()
                    .max_by(|&&a, &&b| {
                        let area = |o: ObjId| objs[o as usize].half.x * objs[o as usize].half.y;
                        area(a).total_cmp(&area(b))
                    })
                    .expect("not empty"),
            };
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
            movables.push(bi);
            bindings.push(Binding::Obj((objs.len() - 1) as ObjId));
        }
    }

    let packed_ids: std::collections::BTreeSet<ObjId> = packed
        .keys()
        .filter_map(|&bi| match bindings[bi] {
            Binding::Obj(o) => Some(o),
            _ => None,
        })
        .collect();

    // A remover's default conditions, resolved for this episode's substances.
    let kinds: Vec<(String, SubstanceKind)> = substances
        .iter()
        .map(|s| {
            let k = kb
                .get(s)
                .map_or(SubstanceKind::NonFluid, |a| SubstanceKind::of(&a));
            (s.clone(), k)
        })
        .collect();
    for o in objs.iter_mut() {
        if let Some(a) = o.abilities.with_remover_defaults(&kinds) {
            o.abilities = Arc::new(a);
        }
    }

    // Names for unbound fixtures and floors: continue each synset's instance numbering.
    let mut next_k: BTreeMap<String, u32> = BTreeMap::new();
    for od in &p.objects {
        let (base, k) = split_instance(&od.name);
        let e = next_k.entry(base.to_string()).or_insert(0);
        *e = (*e).max(k.unwrap_or(0));
    }
    for o in objs.iter_mut().filter(|o| o.name.is_empty()) {
        let k = next_k.entry(o.synset.clone()).or_insert(0);
        *k += 1;
        o.name = format!("{}_{}", o.synset, k);
    }

    let future_objs: Vec<ObjId> = future
        .iter()
        .filter_map(|&bi| match bindings[bi] {
            Binding::Obj(o) => Some(o),
            _ => None,
        })
        .collect();
    let transitions =
        crate::transition::Transitions::build(kb, &objs, &bindings, &substances, &future_objs);
    let walls = scene_walls(&scene);
    let by_name = objs
        .iter()
        .enumerate()
        .map(|(i, o)| (o.name.clone(), i as ObjId))
        .collect();
    let mut es = EpisodeStatic {
        task: task.clone(),
        scene: scene.clone(),
        objs,
        substances,
        substance_names,
        bindings,
        walls,
        nav,
        robot: lib.robot.clone(),
        by_name,
        transitions,
    };
    let mut st = SimState {
        objs: dyns,
        robot: RobotState::default(),
        ticks: 0,
    };

    // Place movables following their ontop/inside literals, parents first.
    let obj_of = |a: Option<Arg<'_>>| match a {
        Some(Arg::Obj(i)) => match es.bindings[i] {
            Binding::Obj(o) => Some(o),
            _ => None,
        },
        _ => None,
    };
    let mut pending: Vec<(ObjId, ObjId, bool)> = vec![];
    for lit in task.compiled.init_literals() {
        // A hung, draped or spread object rests on its support; an attached one inside it
        // when the partner has a cavity or holds things (a hanger in a wardrobe).
        if !lit.positive || !PLACING.contains(&lit.predicate.as_str()) {
            continue;
        }
        let (Some(a), Some(b)) = (obj_of(larg(lit, 0)), obj_of(larg(lit, 1))) else {
            continue;
        };
        if es.objs[a as usize].kind == ObjKind::Movable {
            let bs = &es.objs[b as usize];
            let inside = lit.predicate == "inside"
                || (lit.predicate == "attached"
                    && (bs.interior.is_some() || bs.abilities.fillable));
            pending.push((a, b, inside));
        }
    }
    let mut placed: Vec<bool> = es.objs.iter().map(|o| o.kind != ObjKind::Movable).collect();
    for &bi in &future {
        if let Binding::Obj(o) = es.bindings[bi] {
            placed[o as usize] = true;
            st.st_mut(o).set(flags::FUTURE, true);
        }
    }
    // Movables with only a `nextto` go beside their neighbour (after everything else).
    let mut beside: Vec<(ObjId, ObjId)> = vec![];
    for lit in task.compiled.init_literals() {
        if !lit.positive || lit.predicate != "nextto" {
            continue;
        }
        let (Some(a), Some(b)) = (obj_of(larg(lit, 0)), obj_of(larg(lit, 1))) else {
            continue;
        };
        if es.objs[a as usize].kind == ObjKind::Movable && !pending.iter().any(|p| p.0 == a) {
            beside.push((a, b));
        }
    }
    while !pending.is_empty() {
        let before = pending.len();
        let mut rest = vec![];
        for (a, b, ins) in pending {
            if !placed[b as usize] {
                rest.push((a, b, ins));
                continue;
            }
            // A random free spot whose top centre the robot can reach from somewhere: things
            // put on or into it later are then in reach too.
            // On or in a grown movable, items fill it corner first (grid order), as its size
            // was computed for.
            let half = es.objs[a as usize].half;
            let probe = |p: &Pose| {
                let top = Vec3::new(p.pos.x, p.pos.y, p.pos.z + half.z);
                Aabb {
                    min: top - Vec3::new(0.02, 0.02, 0.02),
                    max: top + Vec3::new(0.02, 0.02, 0.0),
                }
            };
            let spot = if packed_ids.contains(&b) {
                crate::place::ground_spots(&st, &es, b, a, ins)
                    .into_iter()
                    .find(|p| es.nav.reachable_from_somewhere(&es.robot, &probe(p)))
            } else {
                reachable_spot(&st, &es, b, a, ins, draw, rng, probe)
            };
            let Some(pose) = spot else {
                return Err(soft(format!(
                    "cannot ground ({} {} {}): no free spot",
                    if ins { "inside" } else { "ontop" },
                    es.objs[a as usize].name,
                    es.objs[b as usize].name
                )));
            };
            st.objs[a as usize].pose = pose;
            placed[a as usize] = true;
        }
        if rest.len() == before {
            return Err(e(format!(
                "cannot ground {}: its placement forms a cycle",
                es.objs[rest[0].0 as usize].name
            )));
        }
        pending = rest;
    }
    for (a, b) in beside {
        if placed[a as usize] || !placed[b as usize] {
            continue;
        }
        let Some(pose) = spot_beside(&st, &es, a, b, rng) else {
            return Err(e(format!(
                "cannot ground (nextto {} {}): no free spot beside it",
                es.objs[a as usize].name, es.objs[b as usize].name
            )));
        };
        st.objs[a as usize].pose = pose;
        placed[a as usize] = true;
    }
    if let Some(i) = placed.iter().position(|p| !p) {
        return Err(e(format!(
            "cannot ground {}: :init gives it no ontop, inside or nextto",
            es.objs[i].name
        )));
    }

    // Symbolic init states.
    for lit in task.compiled.init_literals() {
        if !lit.positive {
            continue;
        }
        let a = obj_of(larg(lit, 0));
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

    // The robot starts on a free cell of the agent's room.
    let agent_room = task
        .compiled
        .init_literals()
        .iter()
        .find_map(|lit| {
            let (Some(Arg::Obj(i)), Some(b)) = (larg(lit, 0), larg(lit, 1)) else {
                return None;
            };
            (lit.predicate == "ontop" && es.bindings[i] == Binding::Agent)
                .then(|| obj_of(Some(b)))
                .flatten()
        })
        .and_then(|f| es.objs[f as usize].room)
        .unwrap_or(0);
    let r = &scene.rooms[agent_room];
    let cells: Vec<usize> = es
        .nav
        .free_cells_in(r.min.0, r.min.1, r.max.0, r.max.1)
        .into_iter()
        .filter(|&c| es.nav.in_main(c))
        .collect();
    if cells.is_empty() {
        return Err(e(format!("room {} has no free cell for the robot", r.name)));
    }
    let c = cells[rng.below(cells.len())];
    let (x, y) = es.nav.center(c);
    st.robot = RobotState {
        x,
        y,
        yaw: rng.f32() * std::f32::consts::TAU - std::f32::consts::PI,
        held: None,
    };

    // Clutter last, so the draws above do not depend on it.
    let n_task = es.objs.len();
    let named: std::collections::BTreeSet<&str> =
        p.objects.iter().map(|o| o.category.as_str()).collect();
    for c in &scene.clutter {
        if named.contains(c.synset.as_str()) {
            continue;
        }
        let ab = kb.get(&c.synset).map_err(|x| e(x.to_string()))?;
        let k = next_k.entry(c.synset.clone()).or_insert(0);
        *k += 1;
        let id = es.objs.len() as ObjId;
        let ab = match ab.with_remover_defaults(&kinds) {
            Some(a) => Arc::new(a),
            None => ab,
        };
        let (o, d) = new_movable(lib, format!("{}_{}", c.synset, k), &c.synset, ab, false);
        let half = o.half;
        es.objs.push(o);
        st.objs.push(d);
        let spot = reachable_spot(&st, &es, fixture_ids[c.on], id, false, draw, rng, |p| {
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

    let mut checked = verify_init(&es, &st, &task.compiled);
    if checked.is_err() && es.objs.len() > n_task {
        for o in es.objs.drain(n_task..) {
            es.by_name.remove(&o.name);
        }
        st.objs.truncate(n_task);
        checked = verify_init(&es, &st, &task.compiled);
    }
    checked.map_err(soft)?;
    Ok((es, st))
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

/// A free spot for `obj` on (or inside) `dest` such that `probe(spot)` is in the robot's reach
/// from some free cell of the main component: drawn at random (rejection sampling), or for
/// [`Draw::Authored`] the one nearest the middle of `dest`.
#[allow(clippy::too_many_arguments)]
fn reachable_spot(
    st: &SimState,
    es: &EpisodeStatic,
    dest: ObjId,
    obj: ObjId,
    inside: bool,
    draw: Draw,
    rng: &mut Rng,
    probe: impl Fn(&Pose) -> Aabb,
) -> Option<Pose> {
    let mut spots = crate::place::ground_spots(st, es, dest, obj, inside);
    if draw == Draw::Authored {
        let mid = st.aabb(es, dest).center();
        spots.sort_by(|a, b| {
            let d = |p: &Pose| (p.pos.xy() - mid.xy()).norm_squared();
            d(a).total_cmp(&d(b))
        });
        return spots
            .into_iter()
            .find(|p| es.nav.reachable_from_somewhere(&es.robot, &probe(p)));
    }
    while !spots.is_empty() {
        let p = spots.swap_remove(rng.below(spots.len()));
        if es.nav.reachable_from_somewhere(&es.robot, &probe(&p)) {
            return Some(p);
        }
    }
    None
}

/// A free, reachable resting spot for `a` beside `b`: on what `b` stands on (a fixture's or a
/// floor-standing object's neighbour goes on the floor of its room), nearest spots first.
fn spot_beside(
    st: &SimState,
    es: &EpisodeStatic,
    a: ObjId,
    b: ObjId,
    rng: &mut Rng,
) -> Option<Pose> {
    let bs = &es.objs[b as usize];
    let support = match bs.kind {
        ObjKind::Movable => st.support_of(es, b)?,
        _ => {
            let c = st.aabb(es, b).center();
            (0..es.objs.len() as ObjId).find(|&f| {
                es.objs[f as usize].kind == ObjKind::Floor
                    && st.aabb(es, f).contains_xy(&Vec3::new(c.x, c.y, 0.0))
            })?
        }
    };
    let half = es.objs[a as usize].half;
    let mut probe = st.clone();
    let mut spots: Vec<Pose> = crate::place::ground_spots(st, es, support, a, false)
        .into_iter()
        .filter(|p| {
            probe.objs[a as usize].pose = *p;
            probe.next_to(es, a, b)
        })
        .collect();
    while !spots.is_empty() {
        let p = spots.swap_remove(rng.below(spots.len()));
        if es
            .nav
            .reachable_from_somewhere(&es.robot, &Aabb::from_pose(&p, &half))
        {
            return Some(p);
        }
    }
    None
}
