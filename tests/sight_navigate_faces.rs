//! NAVIGATE_TO ends facing its target, so an object the camera did not see (the robot looked
//! away) is seen once the robot has navigated to it, by the id buffer and by the ray casts
//! (issue 29). Checked for every task object and fixture of the five tasks of `apartment_a`
//! that stands in the open (not inside a container) and that NAVIGATE_TO reaches.

mod primitives_support;

use dynaplan_memory::sight::{DEFAULT_MIN_PIXELS, Sight, look};
use primitives_support::*;

const SIGHTS: [Sight; 2] = [
    Sight::Camera {
        width: 224,
        height: 224,
        min_pixels: DEFAULT_MIN_PIXELS,
    },
    Sight::Rays {
        width: 224,
        height: 224,
        min_pixels: DEFAULT_MIN_PIXELS,
    },
];

/// The heading from the robot's base to the centre of `o`.
fn bearing(s: &Sim, o: ObjId) -> f32 {
    let c = s.st.aabb(&s.es, o).center();
    (c.y - s.st.robot.y).atan2(c.x - s.st.robot.x)
}

fn angle_between(a: f32, b: f32) -> f32 {
    let d = (a - b).rem_euclid(std::f32::consts::TAU);
    d.min(std::f32::consts::TAU - d)
}

#[test]
fn navigate_to_faces_its_target_and_the_camera_then_sees_it() {
    let mut checked = 0;
    for task in TASKS {
        let base = Sim::task(task);
        let names: Vec<String> = base.es.by_name.keys().cloned().collect();
        for name in names {
            let mut s = Sim::task(task);
            let o = s.id(&name);
            let kind = s.es.objs[o as usize].kind;
            if kind == ObjKind::Floor || s.st.container_of(&s.es, o).is_some() {
                continue;
            }
            // Look away from it first: not seen.
            s.st.robot.yaw = bearing(&s, o) + std::f32::consts::PI;
            for sight in SIGHTS {
                let l = look(&s.es, &s.st, sight).unwrap();
                assert!(
                    !l.seen[o as usize],
                    "{task}: {name} behind the robot ({sight:?})"
                );
            }
            let out = s.run(&format!("NAVIGATE_TO({name})"));
            if out.status == Status::Failure {
                continue;
            }
            let off = angle_between(s.st.robot.yaw, bearing(&s, o));
            assert!(
                off < 1e-3,
                "{task}: {name}: facing {off} rad off its centre"
            );
            for sight in SIGHTS {
                let l = look(&s.es, &s.st, sight).unwrap();
                assert!(
                    l.seen[o as usize],
                    "{task}: after NAVIGATE_TO({name}) it is not seen ({} px, {sight:?})",
                    l.pixels[o as usize]
                );
            }
            checked += 1;
        }
    }
    assert!(checked >= 20, "checked {checked} targets");
}
