//! Where things are, as the memory describes it: the room of a point or an object, and the
//! spatial relations between objects.

use dynaplan_core::state::{ObjId, SimState};
use dynaplan_core::world::{EpisodeStatic, ObjKind};

/// Index of the room whose rectangle contains (x, y) (the first one on shared edges).
pub fn room_at(es: &EpisodeStatic, x: f32, y: f32) -> Option<usize> {
    es.scene
        .rooms
        .iter()
        .position(|r| x >= r.min.0 && x <= r.max.0 && y >= r.min.1 && y <= r.max.1)
}

/// The room an object is in: fixtures and floors by their static room, movables by where their
/// centre is (a held object is where the robot is).
pub fn object_room(es: &EpisodeStatic, st: &SimState, o: ObjId) -> Option<usize> {
    let s = &es.objs[o as usize];
    match s.kind {
        ObjKind::Fixture | ObjKind::Floor if s.room.is_some() => s.room,
        _ if st.is_held(o) => room_at(es, st.robot.x, st.robot.y),
        _ => {
            let c = st.aabb(es, o).center();
            room_at(es, c.x, c.y)
        }
    }
}

/// Live kinematic relations as `[a, rel, b]` triples, in object order (`ontop`, then `inside`,
/// then `nextto` for each subject). Floors are never subjects; `ontop floor` is listed only for
/// movables; `nextto` (symmetric, listed once with the lower index first) only for pairs with at
/// least one movable, so the static layout of the furniture does not drown the live facts.
/// Held objects are in no relation.
pub fn relations(es: &EpisodeStatic, st: &SimState) -> Vec<[String; 3]> {
    let name = |o: ObjId| es.objs[o as usize].name.clone();
    relation_ids(es, st)
        .into_iter()
        .map(|(a, r, b)| [name(a), r.to_string(), name(b)])
        .collect()
}

/// [`relations`] by object index: `(subject, "ontop" | "inside" | "nextto", object)`.
pub fn relation_ids(es: &EpisodeStatic, st: &SimState) -> Vec<(ObjId, &'static str, ObjId)> {
    let n = es.objs.len() as ObjId;
    let mut out = vec![];
    for a in 0..n {
        let sa = &es.objs[a as usize];
        if sa.kind == ObjKind::Floor || st.is_held(a) {
            continue;
        }
        let movable_a = sa.kind == ObjKind::Movable;
        for b in 0..n {
            let sb = &es.objs[b as usize];
            if b == a || st.is_held(b) {
                continue;
            }
            if (sb.kind != ObjKind::Floor || movable_a) && st.on_top(es, a, b) {
                out.push((a, "ontop", b));
            }
        }
        for b in 0..n {
            if b != a && es.objs[b as usize].interior.is_some() && st.inside(es, a, b) {
                out.push((a, "inside", b));
            }
        }
        for b in a + 1..n {
            let sb = &es.objs[b as usize];
            if sb.kind == ObjKind::Floor || st.is_held(b) {
                continue;
            }
            if (movable_a || sb.kind == ObjKind::Movable) && st.next_to(es, a, b) {
                out.push((a, "nextto", b));
            }
        }
    }
    out
}
