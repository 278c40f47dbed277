//! A placement that prefers a point picks the free spot nearest to it, the first of equals in
//! grid order — the spot a stable sort of every free spot by distance puts first — on every
//! support and container of every bundled combination (supports and containers in their
//! grounded state, preferred points spread over the scene).

mod support;

use dynaplan::runner::prepare_episode;
use dynaplan_core::place;
use dynaplan_core::prelude::*;

fn by_sort(spots: Vec<Pose>, p: Vec3) -> Option<Pose> {
    let mut s = spots;
    s.sort_by(|a, b| {
        let da = (a.pos.xy() - p.xy()).norm_squared();
        let db = (b.pos.xy() - p.xy()).norm_squared();
        da.total_cmp(&db)
    });
    s.first().copied()
}

#[test]
fn nearest_spot_equals_the_first_of_a_stable_sort() {
    let lib = support::lib();
    let mut checked = 0usize;
    let mut found = 0usize;
    for ci in 0..lib.combos.len() {
        let Ok(s) = prepare_episode(&lib, &[ci], 0, 0) else {
            continue;
        };
        let (es, st) = (&*s.data, &s.init);
        let Some(obj) =
            (0..es.objs.len() as ObjId).find(|&o| es.objs[o as usize].kind == ObjKind::Movable)
        else {
            continue;
        };
        for dest in 0..es.objs.len() as ObjId {
            if dest == obj {
                continue;
            }
            let c = st.aabb(es, dest).center();
            // The middle of the destination, a corner beyond it, and the robot.
            let points = [
                c,
                Vec3::new(c.x + 1.3, c.y - 0.7, c.z),
                Vec3::new(st.robot.x, st.robot.y, 1.0),
            ];
            for p in points {
                let on = place::spot_on_top(st, es, dest, obj, Some(p), None);
                assert_eq!(
                    on,
                    by_sort(place::free_spots(st, es, dest, obj, false), p),
                    "on top of {} in combination {ci}",
                    es.objs[dest as usize].name
                );
                let inside = place::spot_inside(st, es, dest, obj, Some(p), None);
                assert_eq!(
                    inside,
                    by_sort(place::free_spots(st, es, dest, obj, true), p),
                    "inside {} in combination {ci}",
                    es.objs[dest as usize].name
                );
                checked += 2;
                found += on.is_some() as usize + inside.is_some() as usize;
            }
        }
    }
    assert!(checked > 1000, "{checked} placements checked");
    assert!(found > 100, "{found} of {checked} placements found a spot");
}
