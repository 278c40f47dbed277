//! The walls of a scene: a thin box along every room edge, with gaps at the doors.

use crate::geom::{Aabb, Vec3};
use crate::spec::SceneSpec;

pub const WALL_THICKNESS: f32 = 0.1;
pub const WALL_HEIGHT: f32 = 2.5;

/// Walls along every room edge, with gaps at doors.
pub fn scene_walls(scene: &SceneSpec) -> Vec<Aabb> {
    let mut out = vec![];
    let t = WALL_THICKNESS / 2.0;
    for r in &scene.rooms {
        let (x0, y0) = r.min;
        let (x1, y1) = r.max;
        // (fixed coordinate, from, to, horizontal?)
        for (c, a, b, horiz) in [
            (y0, x0, x1, true),
            (y1, x0, x1, true),
            (x0, y0, y1, false),
            (x1, y0, y1, false),
        ] {
            let mut cuts: Vec<(f32, f32)> = scene
                .doors
                .iter()
                .filter_map(|d| {
                    let (along, across) = if horiz {
                        (d.at.0, d.at.1)
                    } else {
                        (d.at.1, d.at.0)
                    };
                    ((across - c).abs() < 0.2 && along >= a && along <= b)
                        .then(|| (along - d.width / 2.0, along + d.width / 2.0))
                })
                .collect();
            cuts.sort_by(|p, q| p.0.total_cmp(&q.0));
            let mut start = a;
            let mut segs = vec![];
            for (ca, cb) in cuts {
                if ca > start {
                    segs.push((start, ca));
                }
                start = start.max(cb);
            }
            if b > start {
                segs.push((start, b));
            }
            for (sa, sb) in segs {
                let aabb = if horiz {
                    Aabb {
                        min: Vec3::new(sa, c - t, 0.0),
                        max: Vec3::new(sb, c + t, WALL_HEIGHT),
                    }
                } else {
                    Aabb {
                        min: Vec3::new(c - t, sa, 0.0),
                        max: Vec3::new(c + t, sb, WALL_HEIGHT),
                    }
                };
                out.push(aabb);
            }
        }
    }
    out
}
