use super::*;
use crate::fixture;
use crate::observe::{ObservationMemory, visible};
use dynaplan_core::world::ObjKind;

const CAM: Sight = Sight::Camera {
    width: 224,
    height: 224,
    min_pixels: DEFAULT_MIN_PIXELS,
};
const RAYS: Sight = Sight::Rays {
    width: 224,
    height: 224,
    min_pixels: DEFAULT_MIN_PIXELS,
};

fn seen(es: &EpisodeStatic, st: &SimState, sight: Sight, o: ObjId) -> bool {
    look(es, st, sight).expect("a camera sight").seen[o as usize]
}

/// Stand `o` on the floor at (x, y), upright.
fn stand(es: &EpisodeStatic, st: &mut SimState, o: ObjId, x: f32, y: f32) {
    st.objs[o as usize].pose = Pose::at(x, y, es.objs[o as usize].half.z);
}

/// The stage (an empty room 0, robot in its middle looking along +x) and a movable.
fn stage() -> (std::sync::Arc<EpisodeStatic>, SimState, ObjId) {
    let (es, st0) = fixture::episode();
    let st = fixture::stage(&es, &st0);
    let m = fixture::find(&es, |s| {
        s.kind == ObjKind::Movable && s.interior.is_none() && s.half.max() < 0.2
    });
    (es, st, m)
}

#[test]
fn an_object_outside_the_field_of_view_or_behind_a_fixture_is_not_seen() {
    let (es, mut st, m) = stage();
    let (x, y) = (st.robot.x, st.robot.y);
    let r = &es.scene.rooms[0];
    let d = (r.max.0 - x)
        .min(x - r.min.0)
        .min(r.max.1 - y)
        .min(y - r.min.1)
        - 0.3;
    assert!(d > 1.2, "room 0 is large enough for the test ({d} m)");
    for (dx, dy, ahead) in [(d, 0.0, true), (0.0, d, false), (-d, 0.0, false)] {
        stand(&es, &mut st, m, x + dx, y + dy);
        assert!(visible(&es, &st)[m as usize], "the room rule sees it");
        for sight in [CAM, RAYS] {
            assert_eq!(seen(&es, &st, sight, m), ahead, "{dx},{dy} {sight:?}");
        }
    }
    // A fridge between the camera and the object hides it.
    let fridge = fixture::synset(&es, "electric_refrigerator.n.01");
    stand(&es, &mut st, m, x + d, y);
    let fh = es.objs[fridge as usize].half;
    st.objs[fridge as usize].pose = Pose::at(x + d / 2.0, y, fh.z);
    st.st_mut(fridge).set(flags::OPEN, false);
    for sight in [CAM, RAYS] {
        assert!(!seen(&es, &st, sight, m), "behind the fridge, {sight:?}");
        assert!(seen(&es, &st, sight, fridge), "{sight:?}");
    }
    assert!(visible(&es, &st)[m as usize], "the room rule still sees it");
}

#[test]
fn an_object_behind_a_wall_is_not_seen() {
    let (es, st0) = fixture::episode();
    let st0 = fixture::stage(&es, &st0);
    let m = stage().2;
    let mut checked = 0;
    for w in &es.walls {
        let (sx, sy) = (w.max.x - w.min.x, w.max.y - w.min.y);
        // A wall segment running along y, long enough to stand behind its middle.
        if sx > sy || sy < 1.0 {
            continue;
        }
        let cy = (w.min.y + w.max.y) / 2.0;
        let (front, back) = (w.min.x - 1.6, w.max.x + 0.5);
        let (rf, rb) = (
            crate::spatial::room_at(&es, front, cy),
            crate::spatial::room_at(&es, back, cy),
        );
        if rf.is_none() || rb.is_none() {
            continue;
        }
        let mut st = st0.clone();
        (st.robot.x, st.robot.y, st.robot.yaw) = (front, cy, 0.0);
        stand(&es, &mut st, m, back, cy);
        for sight in [CAM, RAYS] {
            assert!(
                !seen(&es, &st, sight, m),
                "behind the wall at x={}",
                w.min.x
            );
        }
        // The same object on the near side of the wall is seen.
        stand(&es, &mut st, m, w.min.x - 0.5, cy);
        for sight in [CAM, RAYS] {
            assert!(seen(&es, &st, sight, m), "before the wall at x={}", w.min.x);
        }
        checked += 1;
    }
    assert!(checked > 0, "the fixture scene has an inner wall along y");
}

#[test]
fn an_open_container_facing_the_camera_shows_its_contents_a_closed_one_hides_them() {
    let (es, mut st, m) = stage();
    let fridge = fixture::synset(&es, "electric_refrigerator.n.01");
    let (x, y) = (st.robot.x, st.robot.y);
    let fh = es.objs[fridge as usize].half;
    st.objs[fridge as usize].pose = Pose::at(x + 1.0 + fh.x, y, fh.z);
    let cavity = st.geom(&es, fridge).interior.expect("cavity");
    let c = cavity.center();
    st.objs[m as usize].pose =
        Pose::at(c.x, c.y, cavity.min.z + es.objs[m as usize].half.z + 0.005);
    assert!(st.inside(&es, m, fridge));
    for sight in [CAM, RAYS] {
        st.st_mut(fridge).set(flags::OPEN, false);
        assert!(!seen(&es, &st, sight, m), "closed: {sight:?}");
        st.st_mut(fridge).set(flags::OPEN, true);
        assert!(seen(&es, &st, sight, m), "open: {sight:?}");
        // Seen from the other side too: the open side is the one facing the camera.
        let mut back = st.clone();
        (back.robot.x, back.robot.yaw) = (x + 2.0 * (1.0 + fh.x), std::f32::consts::PI);
        assert!(seen(&es, &back, sight, m), "open, from behind: {sight:?}");
    }
    let l = look(&es, &st, CAM).unwrap();
    assert!(l.pixels[m as usize] >= DEFAULT_MIN_PIXELS);
    assert!(l.image.is_some());
}

/// The id buffer and the ray casts agree on which objects are seen, up to the sampling: an
/// object the rays see has visible pixels in the id buffer, and an object with at least
/// `TOLERANCE` visible pixels (8 blocks of rays) is seen by the rays. Checked from the middle
/// of every room of the fixture scene at eight headings.
#[test]
fn id_buffer_and_ray_casts_agree_on_the_fixture_scene() {
    const TOLERANCE: u32 = 8 * RAY_STRIDE * RAY_STRIDE;
    let (es, st0) = fixture::episode();
    let (mut both, mut cam_only, mut ray_only, mut looked) = (0, 0, 0, 0);
    for r in &es.scene.rooms {
        for k in 0..8 {
            let mut st = st0.clone();
            st.robot.x = (r.min.0 + r.max.0) / 2.0;
            st.robot.y = (r.min.1 + r.max.1) / 2.0;
            st.robot.yaw = k as f32 * std::f32::consts::FRAC_PI_4;
            let c = look(&es, &st, CAM).unwrap();
            let ra = look(&es, &st, RAYS).unwrap();
            for o in 0..es.objs.len() {
                let name = &es.objs[o].name;
                if ra.seen[o] {
                    assert!(
                        c.pixels[o] > 0,
                        "{name}: rays see it, the id buffer has no pixel"
                    );
                }
                if c.pixels[o] >= TOLERANCE {
                    assert!(ra.seen[o], "{name}: {} pixels, no ray", c.pixels[o]);
                }
                match (c.seen[o], ra.seen[o]) {
                    (true, true) => both += 1,
                    (true, false) => cam_only += 1,
                    (false, true) => ray_only += 1,
                    _ => {}
                }
            }
            looked += 1;
        }
    }
    eprintln!("{looked} looks: both {both}, id buffer only {cam_only}, rays only {ray_only}");
    assert!(
        both > 10 * looked / 2,
        "the looks see things ({both} in {looked} looks)"
    );
    // Disagreements are rare (objects at the threshold).
    assert!(
        (cam_only + ray_only) * 20 <= both,
        "agree on {both}, id buffer only {cam_only}, rays only {ray_only}"
    );
}

#[test]
fn the_view_of_a_look_is_the_first_person_view_where_no_container_is_open() {
    // With every container closed or absent the shells are not drawn: the look's image is
    // the legacy view pixel for pixel.
    let (es, st) = fixture::episode();
    let mut st = st;
    for o in 0..es.objs.len() {
        let s = &es.objs[o];
        if s.interior.is_some() && !s.abilities.openable {
            st.objs[o].pose.pos.z = -10.0;
        }
        st.objs[o].state.set(flags::OPEN, false);
    }
    let l = look(&es, &st, CAM).unwrap();
    assert_eq!(
        l.image.unwrap(),
        crate::view::egocentric_image(&es, &st, 224, 224)
    );
}

#[test]
fn memory_notices_an_object_gone_from_a_place_in_view_and_not_out_of_view() {
    let (es, mut st, m) = stage();
    let (x, y) = (st.robot.x, st.robot.y);
    stand(&es, &mut st, m, x + 1.5, y);
    let mut mem = ObservationMemory::observed_with(CAM, &es, &st, 0);
    assert_eq!(mem.objs[m as usize].last_seen_step, Some(0));
    assert!(mem.objs[m as usize].room.is_some());
    // Turned away, the object is taken: the memory keeps it where it was.
    let mut away = st.clone();
    away.robot.yaw = std::f32::consts::PI;
    away.objs[m as usize].pose.pos.z = -10.0;
    mem.observe(&es, &away, 1);
    assert!(
        mem.objs[m as usize].room.is_some(),
        "not looked at its place"
    );
    // Facing its place again: gone.
    let mut back = away.clone();
    back.robot.yaw = 0.0;
    mem.observe(&es, &back, 2);
    let e = &mem.objs[m as usize];
    assert_eq!((e.last_seen_step, e.room), (Some(0), None));
    // Something standing in front of the place: cannot tell.
    let mut mem = ObservationMemory::observed_with(CAM, &es, &st, 0);
    let fridge = fixture::synset(&es, "electric_refrigerator.n.01");
    let mut hidden = away.clone();
    hidden.robot.yaw = 0.0;
    let fh = es.objs[fridge as usize].half;
    hidden.objs[fridge as usize].pose = Pose::at(x + 0.7, y, fh.z);
    mem.observe(&es, &hidden, 1);
    assert!(mem.objs[m as usize].room.is_some(), "its place is hidden");
    assert!(!mem.seen_now(&es, &hidden)[m as usize]);
}
