//! Seeded scene variants: one template becomes many scenes.
//!
//! A variant is a pure function of (template, [`SceneVariation`], variant id):
//! - **layout jitter** moves furniture. Fixtures that touch or stand on each other (a kitchen
//!   run of counter, sink and stove; a microwave on the counter) move together as one group;
//!   a group against a wall slides only along it; no group may come closer than 5 cm to
//!   another, leave its room or move into a door's clearance. The whole layout is kept only if
//!   the robot can still drive between every room and reach every fixture, else the next draw
//!   is tried and, after a few, the authored layout is used;
//! - **clutter** adds distractor objects (not named by the task) on furniture surfaces, drawn
//!   from the room kind's pool in `kb/clutter.ron`. They are placed when an episode is grounded
//!   (free, reachable spots; never a category the task names) and appear in the scene graph,
//!   images and physics like any other object.
//!
//! A run's episode `i` uses variant id [`variant_id`]`(seed, i)`, so variants are independent
//! of batching and threads, and two runs with the same seed see the same scenes.

use crate::geom::{Aabb, Pose, Vec3};
use crate::nav::NavGrid;
use crate::rng::{Rng, mix};
use crate::robot::RobotModel;
use crate::robot::RobotState;
use crate::spec::{ClutterSpec, SceneSpec};
use crate::walls::{WALL_THICKNESS, scene_walls};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::sync::Arc;

/// How seeded variants differ from their template. The default (0, 0) is the template itself.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SceneVariation {
    /// Largest furniture displacement along x and y, in metres.
    #[serde(default)]
    pub jitter: f32,
    /// Distractor objects added on furniture surfaces.
    #[serde(default)]
    pub clutter: u32,
}

impl SceneVariation {
    /// True when variants equal their template.
    pub fn is_none(&self) -> bool {
        self.jitter <= 0.0 && self.clutter == 0
    }
}

/// Distractor pools per room kind and the furniture they may stand on (`kb/clutter.ron`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ClutterPools {
    /// Fixture synsets whose top may carry clutter.
    pub surfaces: Vec<String>,
    /// Object synsets per room kind.
    pub rooms: BTreeMap<String, Vec<String>>,
    /// Pool of room kinds not listed.
    pub default: Vec<String>,
}

impl ClutterPools {
    pub fn pool(&self, room_kind: &str) -> &[String] {
        self.rooms
            .get(room_kind)
            .map(|v| v.as_slice())
            .unwrap_or(&self.default)
    }
}

/// The variant id of episode `i` of a run with `seed`.
pub fn variant_id(seed: u64, episode: u64) -> u32 {
    (mix(mix(seed ^ 0x5CE4_E5B9_0000_0001).wrapping_add(episode)) >> 32) as u32
}

/// Random stream of a variant (independent of the episode streams).
fn variant_rng(variant: u32) -> Rng {
    Rng::new(variant as u64, 0, crate::rng::stream::SCENE)
}

/// Stand pose of fixture `fi` (box centre), from the template's numbers.
pub fn fixture_pose(scene: &SceneSpec, fi: usize) -> Pose {
    let f = &scene.fixtures[fi];
    let base_z = match f.on {
        Some(j) if j < fi => scene.fixtures[j].size.2,
        _ => 0.0,
    };
    Pose::at(f.at.0, f.at.1, base_z + f.size.2 / 2.0)
}

/// Footprint box of fixture `fi`.
pub fn fixture_aabb(scene: &SceneSpec, fi: usize) -> Aabb {
    let s = scene.fixtures[fi].size;
    Aabb::from_pose(
        &fixture_pose(scene, fi),
        &Vec3::new(s.0 / 2.0, s.1 / 2.0, s.2 / 2.0),
    )
}

/// The free-space grid of a scene (fixtures and walls are obstacles).
pub fn scene_nav(scene: &SceneSpec, robot: &RobotModel) -> NavGrid {
    let mut obstacles: Vec<Aabb> = (0..scene.fixtures.len())
        .map(|fi| fixture_aabb(scene, fi))
        .collect();
    obstacles.extend(scene_walls(scene));
    let rooms: Vec<(f32, f32, f32, f32)> = scene
        .rooms
        .iter()
        .map(|r| (r.min.0, r.min.1, r.max.0, r.max.1))
        .collect();
    NavGrid::build(&rooms, &obstacles, robot.base_radius)
}

/// Best reach margin (metres, negative: out of reach) from the main component to `target`.
fn best_margin(nav: &NavGrid, robot: &RobotModel, target: &Aabb) -> f32 {
    let reach = robot.max_horizontal_reach();
    let tc = target.center();
    nav.free_cells_in(
        target.min.x - reach,
        target.min.y - reach,
        target.max.x + reach,
        target.max.y + reach,
    )
    .into_iter()
    .filter(|&c| nav.in_main(c))
    .map(|c| {
        let (x, y) = nav.center(c);
        let pose = RobotState {
            x,
            y,
            yaw: (tc.y - y).atan2(tc.x - x),
            held: None,
        };
        robot.reach_margin(&pose, target)
    })
    .fold(f32::NEG_INFINITY, f32::max)
}

/// A 10 cm box at the middle of fixture `fi`'s top (where things are put on it).
fn top_centre(scene: &SceneSpec, fi: usize) -> Aabb {
    let a = fixture_aabb(scene, fi);
    let c = a.center();
    Aabb {
        min: Vec3::new(c.x - 0.05, c.y - 0.05, a.max.z),
        max: Vec3::new(c.x + 0.05, c.y + 0.05, a.max.z + 0.05),
    }
}

/// Reach margins of every fixture's top centre.
fn centre_margins(scene: &SceneSpec, nav: &NavGrid, robot: &RobotModel) -> Vec<f32> {
    (0..scene.fixtures.len())
        .map(|fi| best_margin(nav, robot, &top_centre(scene, fi)))
        .collect()
}

/// Whether the robot can drive between all rooms and reach every fixture in `nav`.
/// Err names what is cut off.
pub fn check_layout(scene: &SceneSpec, nav: &NavGrid, robot: &RobotModel) -> Result<(), String> {
    if nav.main == u32::MAX {
        return Err("no free space".into());
    }
    for r in &scene.rooms {
        if !nav
            .free_cells_in(r.min.0, r.min.1, r.max.0, r.max.1)
            .iter()
            .any(|&c| nav.in_main(c))
        {
            return Err(format!("room {} is cut off", r.name));
        }
    }
    for (fi, f) in scene.fixtures.iter().enumerate() {
        if best_margin(nav, robot, &fixture_aabb(scene, fi)) < 0.0 {
            return Err(format!("fixture {fi} ({}) is out of reach", f.synset));
        }
    }
    Ok(())
}

/// [`check_layout`], and every fixture whose top centre the template lets the robot reach
/// keeps at least half that reach margin (capped at 10 cm): a variant must not hide the middle
/// of a stove or table.
fn check_against(
    scene: &SceneSpec,
    nav: &NavGrid,
    robot: &RobotModel,
    template_margins: &[f32],
) -> Result<(), String> {
    check_layout(scene, nav, robot)?;
    let now = centre_margins(scene, nav, robot);
    for (fi, (&was, &is)) in template_margins.iter().zip(&now).enumerate() {
        if was >= 0.0 && is < 0.5 * was.min(0.1) {
            return Err(format!(
                "the top of fixture {fi} ({}) gets harder to reach ({was:.2} -> {is:.2} m)",
                scene.fixtures[fi].synset
            ));
        }
    }
    Ok(())
}

/// Groups of fixtures that move together: touching footprints (within 2 cm) and stacks.
fn groups(scene: &SceneSpec) -> Vec<Vec<usize>> {
    let n = scene.fixtures.len();
    let mut parent: Vec<usize> = (0..n).collect();
    fn find(p: &mut [usize], i: usize) -> usize {
        let mut r = i;
        while p[r] != r {
            r = p[r];
        }
        p[i] = r;
        r
    }
    let boxes: Vec<Aabb> = (0..n).map(|i| fixture_aabb(scene, i)).collect();
    for i in 0..n {
        for j in 0..i {
            let stacked = scene.fixtures[i].on == Some(j);
            if stacked || boxes[i].gap_xy(&boxes[j]) < 0.02 {
                let (a, b) = (find(&mut parent, i), find(&mut parent, j));
                parent[a.max(b)] = a.min(b);
            }
        }
    }
    let mut by_root: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
    for i in 0..n {
        let r = find(&mut parent, i);
        by_root.entry(r).or_default().push(i);
    }
    by_root.into_values().collect()
}

fn union(boxes: impl Iterator<Item = Aabb>) -> Option<Aabb> {
    boxes.reduce(|a, b| Aabb {
        min: Vec3::new(a.min.x.min(b.min.x), a.min.y.min(b.min.y), 0.0),
        max: Vec3::new(
            a.max.x.max(b.max.x),
            a.max.y.max(b.max.y),
            a.max.z.max(b.max.z),
        ),
    })
}

fn shifted(a: &Aabb, dx: f32, dy: f32) -> Aabb {
    Aabb {
        min: Vec3::new(a.min.x + dx, a.min.y + dy, a.min.z),
        max: Vec3::new(a.max.x + dx, a.max.y + dy, a.max.z),
    }
}

/// Clearance kept free in front of and behind each door.
fn door_zones(scene: &SceneSpec, robot: &RobotModel) -> Vec<Aabb> {
    scene
        .doors
        .iter()
        .map(|d| {
            let along = d.width / 2.0 + robot.base_radius;
            let across = 0.8;
            // A door on a horizontal wall (y fixed) opens along x, and vice versa.
            let horizontal = scene.rooms.iter().any(|r| {
                ((r.min.1 - d.at.1).abs() < 0.2 || (r.max.1 - d.at.1).abs() < 0.2)
                    && d.at.0 >= r.min.0
                    && d.at.0 <= r.max.0
            });
            let (hx, hy) = if horizontal {
                (along, across)
            } else {
                (across, along)
            };
            Aabb {
                min: Vec3::new(d.at.0 - hx, d.at.1 - hy, 0.0),
                max: Vec3::new(d.at.0 + hx, d.at.1 + hy, 3.0),
            }
        })
        .collect()
}

/// One jittered layout draw (fixture positions only).
fn jitter_layout(scene: &SceneSpec, jitter: f32, robot: &RobotModel, rng: &mut Rng) -> SceneSpec {
    let mut out = scene.clone();
    let doors = door_zones(scene, robot);
    let groups = groups(scene);
    let against = 0.15;
    let margin = WALL_THICKNESS / 2.0 + 0.02;
    let clearance: f32 = 0.05;
    // Current footprint of every group (updated as groups move).
    let mut placed: Vec<Aabb> = groups
        .iter()
        .map(|g| union(g.iter().map(|&i| fixture_aabb(scene, i))).expect("non-empty group"))
        .collect();
    for (gi, g) in groups.iter().enumerate() {
        let Some(room) = scene
            .rooms
            .iter()
            .find(|r| r.name == scene.fixtures[g[0]].room)
        else {
            continue;
        };
        let b = placed[gi];
        let touch_x = b.min.x - room.min.0 < against || room.max.0 - b.max.x < against;
        let touch_y = b.min.y - room.min.1 < against || room.max.1 - b.max.y < against;
        // Allowed extent: inside the room, never closer to a wall than authored or `margin`.
        let lo_x = (room.min.0 + margin).min(b.min.x);
        let hi_x = (room.max.0 - margin).max(b.max.x);
        let lo_y = (room.min.1 + margin).min(b.min.y);
        let hi_y = (room.max.1 - margin).max(b.max.y);
        let was_in_door: Vec<bool> = doors.iter().map(|z| z.overlaps_xy(&b)).collect();
        for _ in 0..12 {
            // Centimetre steps keep printed variants readable.
            let draw = |rng: &mut Rng| ((rng.f32() * 2.0 - 1.0) * jitter * 100.0).round() / 100.0;
            let dx = if touch_x { 0.0 } else { draw(rng) };
            let dy = if touch_y { 0.0 } else { draw(rng) };
            let nb = shifted(&b, dx, dy);
            let inside =
                nb.min.x >= lo_x && nb.max.x <= hi_x && nb.min.y >= lo_y && nb.max.y <= hi_y;
            // Never closer to another group than `clearance` (or than authored, if closer).
            let free = placed.iter().enumerate().all(|(oj, o)| {
                oj == gi || (!o.overlaps_xy(&nb) && o.gap_xy(&nb) >= clearance.min(o.gap_xy(&b)))
            });
            let doors_ok = doors
                .iter()
                .zip(&was_in_door)
                .all(|(z, &was)| was || !z.overlaps_xy(&nb));
            if inside && free && doors_ok {
                for &i in g {
                    let f = &mut out.fixtures[i];
                    let round = |v: f32| (v * 1000.0).round() / 1000.0;
                    f.at = (round(f.at.0 + dx), round(f.at.1 + dy));
                }
                placed[gi] = nb;
                break;
            }
        }
    }
    out
}

/// Pick clutter items for a layout: surfaces from the pools' list, objects from the room's pool.
fn pick_clutter(
    scene: &SceneSpec,
    n: u32,
    pools: &ClutterPools,
    rng: &mut Rng,
) -> Vec<ClutterSpec> {
    let surfaces: Vec<usize> = scene
        .fixtures
        .iter()
        .enumerate()
        .filter(|(_, f)| pools.surfaces.contains(&f.synset))
        .filter(|(_, f)| {
            scene
                .rooms
                .iter()
                .find(|r| r.name == f.room)
                .is_some_and(|r| !pools.pool(&r.kind).is_empty())
        })
        .map(|(i, _)| i)
        .collect();
    let mut out = vec![];
    if surfaces.is_empty() {
        return out;
    }
    for _ in 0..n {
        let on = surfaces[rng.below(surfaces.len())];
        let kind = &scene
            .rooms
            .iter()
            .find(|r| r.name == scene.fixtures[on].room)
            .expect("checked above")
            .kind;
        let pool = pools.pool(kind);
        out.push(ClutterSpec {
            synset: pool[rng.below(pool.len())].clone(),
            on,
        });
    }
    out
}

/// A seeded variant of `template` (whose free-space grid is `template_nav`) and the variant's
/// grid (the template's when the layout did not change).
pub fn vary(
    template: &SceneSpec,
    template_nav: &Arc<NavGrid>,
    variation: &SceneVariation,
    variant: u32,
    robot: &RobotModel,
    pools: &ClutterPools,
) -> (SceneSpec, Arc<NavGrid>) {
    let mut rng = variant_rng(variant);
    let mut layout = None;
    if variation.jitter > 0.0 {
        let margins = centre_margins(template, template_nav, robot);
        for _ in 0..4 {
            let s = jitter_layout(template, variation.jitter, robot, &mut rng);
            let nav = scene_nav(&s, robot);
            if check_against(&s, &nav, robot, &margins).is_ok() {
                layout = Some((s, Arc::new(nav)));
                break;
            }
        }
    }
    let (mut scene, nav) = layout.unwrap_or_else(|| (template.clone(), template_nav.clone()));
    let extra = pick_clutter(&scene, variation.clutter, pools, &mut rng);
    scene.clutter.extend(extra);
    scene.variant = Some(variant);
    (scene, nav)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::{DoorSpec, FixtureSpec, RoomSpec};

    fn robot() -> RobotModel {
        crate::robot::tests::model()
    }

    fn scene() -> SceneSpec {
        let fx =
            |synset: &str, at: (f32, f32), size: (f32, f32, f32), on: Option<usize>| FixtureSpec {
                synset: synset.into(),
                room: if at.0 < 5.0 { "a".into() } else { "b".into() },
                at,
                size,
                on,
            };
        SceneSpec {
            name: "t".into(),
            kind: "house".into(),
            rooms: vec![
                RoomSpec {
                    name: "a".into(),
                    kind: "kitchen".into(),
                    min: (0.0, 0.0),
                    max: (5.0, 4.0),
                },
                RoomSpec {
                    name: "b".into(),
                    kind: "living_room".into(),
                    min: (5.0, 0.0),
                    max: (10.0, 4.0),
                },
            ],
            doors: vec![DoorSpec {
                at: (5.0, 2.0),
                width: 1.2,
            }],
            fixtures: vec![
                fx("countertop.n.01", (1.6, 0.35), (2.6, 0.7, 0.9), None),
                fx("sink.n.01", (3.3, 0.35), (0.8, 0.7, 0.9), None),
                fx("microwave.n.02", (0.6, 0.35), (0.5, 0.4, 0.3), Some(0)),
                fx("table.n.02", (2.5, 2.2), (1.2, 0.8, 0.75), None),
                fx("sofa.n.01", (7.5, 3.5), (2.0, 0.8, 0.8), None),
                fx("coffee_table.n.01", (7.5, 2.0), (1.2, 0.6, 0.45), None),
            ],
            clutter: vec![],
            variant: None,
        }
    }

    fn nav() -> Arc<NavGrid> {
        Arc::new(scene_nav(&scene(), &robot()))
    }

    fn pools() -> ClutterPools {
        ClutterPools {
            surfaces: vec![
                "table.n.02".into(),
                "coffee_table.n.01".into(),
                "countertop.n.01".into(),
            ],
            rooms: [("kitchen".to_string(), vec!["mug.n.04".to_string()])].into(),
            default: vec!["book.n.02".into()],
        }
    }

    #[test]
    fn no_variation_is_the_template() {
        let (s, _) = vary(
            &scene(),
            &nav(),
            &SceneVariation::default(),
            7,
            &robot(),
            &pools(),
        );
        let mut t = scene();
        t.variant = Some(7);
        assert_eq!(s, t);
    }

    #[test]
    fn variants_are_deterministic_and_differ() {
        let v = SceneVariation {
            jitter: 0.4,
            clutter: 3,
        };
        let (a, _) = vary(&scene(), &nav(), &v, 1, &robot(), &pools());
        let (b, _) = vary(&scene(), &nav(), &v, 1, &robot(), &pools());
        assert_eq!(a, b);
        let distinct: std::collections::BTreeSet<String> = (0..20)
            .map(|k| {
                format!(
                    "{:?}",
                    vary(&scene(), &nav(), &v, k, &robot(), &pools()).0.fixtures
                )
            })
            .collect();
        assert!(
            distinct.len() > 10,
            "only {} distinct layouts",
            distinct.len()
        );
    }

    #[test]
    fn groups_move_together_and_walls_hold() {
        let v = SceneVariation {
            jitter: 0.5,
            clutter: 0,
        };
        let t = scene();
        for k in 0..50 {
            let (s, nav) = vary(&t, &nav(), &v, k, &robot(), &pools());
            // The counter run keeps its relative layout and stays against its wall.
            let d0 = (
                s.fixtures[0].at.0 - t.fixtures[0].at.0,
                s.fixtures[0].at.1 - t.fixtures[0].at.1,
            );
            for i in [1, 2] {
                let d = (
                    s.fixtures[i].at.0 - t.fixtures[i].at.0,
                    s.fixtures[i].at.1 - t.fixtures[i].at.1,
                );
                assert!(
                    (d.0 - d0.0).abs() < 1e-5 && (d.1 - d0.1).abs() < 1e-5,
                    "variant {k}"
                );
            }
            assert_eq!(
                s.fixtures[0].at.1, t.fixtures[0].at.1,
                "variant {k} left the wall"
            );
            check_layout(&s, &nav, &robot()).unwrap();
            for (i, f) in s.fixtures.iter().enumerate() {
                assert!((f.at.0 - t.fixtures[i].at.0).abs() <= 0.5 + 1e-5);
                assert!((f.at.1 - t.fixtures[i].at.1).abs() <= 0.5 + 1e-5);
            }
        }
    }

    #[test]
    fn clutter_uses_surfaces_and_room_pools() {
        let v = SceneVariation {
            jitter: 0.0,
            clutter: 12,
        };
        let (s, _) = vary(&scene(), &nav(), &v, 3, &robot(), &pools());
        assert_eq!(s.clutter.len(), 12);
        for c in &s.clutter {
            let f = &s.fixtures[c.on];
            assert!(pools().surfaces.contains(&f.synset));
            let want = if f.room == "a" {
                "mug.n.04"
            } else {
                "book.n.02"
            };
            assert_eq!(c.synset, want);
        }
    }

    #[test]
    fn variant_ids_depend_on_seed_and_episode() {
        assert_eq!(variant_id(1, 2), variant_id(1, 2));
        assert_ne!(variant_id(1, 2), variant_id(1, 3));
        assert_ne!(variant_id(1, 2), variant_id(2, 2));
    }
}
