//! Placing a grounding attempt's movables per `:init`: on or in their supports, parents first,
//! then the ones with only a `nextto` beside their neighbour; every spot reachable by the robot.

use super::ground::{Attempt, Draw, larg};
use super::instantiate::{Attempted, PLACING, bound_obj};
use super::{Binding, EpisodeStatic, ObjKind};
use crate::geom::{Aabb, Pose, Vec3};
use crate::rng::Rng;
use crate::state::{ObjId, SimState, flags};
use std::collections::BTreeSet;

/// An `:init` placement of a movable: `(movable, support, inside)`.
type OnSupport = (ObjId, ObjId, bool);

/// Place the movables following their ontop/inside (and hung, draped, attached) literals,
/// parents first, then those with only a `nextto`; `future` objects are flagged instead.
/// Movables in `packed_ids` are filled corner first.
pub(super) fn place_movables(
    at: &Attempted,
    es: &EpisodeStatic,
    st: &mut SimState,
    future: &BTreeSet<usize>,
    packed_ids: &BTreeSet<ObjId>,
    rng: &mut Rng,
) -> Result<(), Attempt> {
    let pending = on_supports(at, es);
    let mut placed: Vec<bool> = es.objs.iter().map(|o| o.kind != ObjKind::Movable).collect();
    for &bi in future {
        if let Binding::Obj(o) = es.bindings[bi] {
            placed[o as usize] = true;
            st.st_mut(o).set(flags::FUTURE, true);
        }
    }
    // Movables with only a `nextto` go beside their neighbour (after everything else).
    let beside = beside_only(at, es, &pending);
    place_on_supports(at, es, st, pending, &mut placed, packed_ids, rng)?;
    for (a, b) in beside {
        if placed[a as usize] || !placed[b as usize] {
            continue;
        }
        let Some(pose) = spot_beside(st, es, a, b, rng) else {
            return Err(at.hard(format!(
                "cannot ground (nextto {} {}): no free spot beside it",
                es.objs[a as usize].name, es.objs[b as usize].name
            )));
        };
        st.objs[a as usize].pose = pose;
        placed[a as usize] = true;
    }
    if let Some(i) = placed.iter().position(|p| !p) {
        return Err(at.hard(format!(
            "cannot ground {}: :init gives it no ontop, inside or nextto",
            es.objs[i].name
        )));
    }
    Ok(())
}

/// The movables `:init` puts on or in a support, in literal order.
fn on_supports(at: &Attempted, es: &EpisodeStatic) -> Vec<OnSupport> {
    let mut pending = vec![];
    for lit in at.task.compiled.init_literals() {
        // A hung, draped or spread object rests on its support; an attached one inside it
        // when the partner has a cavity or holds things (a hanger in a wardrobe).
        if !lit.positive || !PLACING.contains(&lit.predicate.as_str()) {
            continue;
        }
        let (Some(a), Some(b)) = (bound_obj(es, larg(lit, 0)), bound_obj(es, larg(lit, 1))) else {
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
    pending
}

/// The movables whose only placement is a `nextto`, with their neighbours.
fn beside_only(at: &Attempted, es: &EpisodeStatic, pending: &[OnSupport]) -> Vec<(ObjId, ObjId)> {
    let mut beside = vec![];
    for lit in at.task.compiled.init_literals() {
        if !lit.positive || lit.predicate != "nextto" {
            continue;
        }
        let (Some(a), Some(b)) = (bound_obj(es, larg(lit, 0)), bound_obj(es, larg(lit, 1))) else {
            continue;
        };
        if es.objs[a as usize].kind == ObjKind::Movable && !pending.iter().any(|p| p.0 == a) {
            beside.push((a, b));
        }
    }
    beside
}

/// Place `pending` in rounds: each round, the movables whose support is placed already.
fn place_on_supports(
    at: &Attempted,
    es: &EpisodeStatic,
    st: &mut SimState,
    mut pending: Vec<OnSupport>,
    placed: &mut [bool],
    packed_ids: &BTreeSet<ObjId>,
    rng: &mut Rng,
) -> Result<(), Attempt> {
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
                crate::place::ground_spots(st, es, b, a, ins)
                    .into_iter()
                    .find(|p| es.nav.reachable_from_somewhere(&es.robot, &probe(p)))
            } else {
                reachable_spot(st, es, b, a, ins, at.draw, rng, probe)
            };
            let Some(pose) = spot else {
                return Err(at.soft(format!(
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
            return Err(at.hard(format!(
                "cannot ground {}: its placement forms a cycle",
                es.objs[rest[0].0 as usize].name
            )));
        }
        pending = rest;
    }
    Ok(())
}

/// A free spot for `obj` on (or inside) `dest` such that `probe(spot)` is in the robot's reach
/// from some free cell of the main component: drawn at random (rejection sampling), or for
/// [`Draw::Authored`] the one nearest the middle of `dest`.
#[allow(clippy::too_many_arguments)]
pub(super) fn reachable_spot(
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
