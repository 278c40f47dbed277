//! What the head camera sees (`--observability observed`): an object is seen at a step when at
//! least N of its pixels are visible in the first-person view.
//!
//! The scene is the set of boxes the episode's rapier colliders are built from
//! (`dynaplan_physics::build_world`; `tests/sight_colliders.rs` checks they agree): walls,
//! floors, solid fixtures and movables, and containers as hollow shells, a floor, four walls and
//! a lid unless open-topped, of the physics wall thickness. Two things the colliders do not
//! model are applied here: an openable container that is closed is drawn solid (its door is
//! shut), and an open one has no wall on the side facing the camera (its door opens toward the
//! robot, which is how the robot looks into it); objects shut in a closed container are not in
//! the scene at all (as in [`crate::view::in_closed_container`]). The held object is always
//! seen.
//!
//! Two ways to look, as the run has images or not ([`Sight`]):
//! - [`Sight::Camera`]: the first-person view's rasteriser (same camera, resolution, depth
//!   test) writes an object-id buffer next to the colours; the pixels of each object are
//!   counted. The colour image of the same pass is the first-person view of the context.
//! - [`Sight::Rays`]: one ray per [`RAY_STRIDE`]×[`RAY_STRIDE`] block of pixels of the same
//!   frustum (through the block's top-left pixel centre), cast against the same boxes; a hit
//!   stands for `RAY_STRIDE²` pixels. Objects covering fewer than a few blocks can be missed
//!   or caught by the sampling where the id buffer counts them exactly (the tolerance the
//!   agreement test states).
//!
//! [`Look::place_in_view`] answers whether a point is in view with nothing in front of it, so
//! the memory can notice that an object is gone from where it was last seen.

use crate::image::RgbImage;
use crate::style;
use crate::view::{Camera, NEAR, Raster};
use dynaplan_core::geom::{Aabb, BodyGeom, Pose, Vec3};
use dynaplan_core::state::{ObjId, SimState, flags};
use dynaplan_core::world::{CONTAINER_WALL, EpisodeStatic, ObjKind};
use nalgebra::UnitQuaternion;

/// Pixels per ray along each axis in [`Sight::Rays`].
pub const RAY_STRIDE: u32 = 2;

/// Visible pixels an object needs to count as seen, unless a run sets
/// `--min-visible-pixels`.
pub const DEFAULT_MIN_PIXELS: u32 = 4;

/// How the observation memory decides what the robot sees.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Sight {
    /// The room rule of [`crate::observe::visible`] (`--observability room`).
    #[default]
    Room,
    /// The head camera's object-id buffer, `width` × `height` pixels: seen with at least
    /// `min_pixels` visible pixels.
    Camera {
        width: u32,
        height: u32,
        min_pixels: u32,
    },
    /// Ray casts over the same frustum (see the module docs), for runs without images.
    Rays {
        width: u32,
        height: u32,
        min_pixels: u32,
    },
}

/// One box of the scene: its pose, half extents and id (0: a wall; `o + 1`: object `o`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Part {
    pub pose: Pose,
    pub half: Vec3,
    pub id: u32,
}

/// The boxes object `o` shows the camera at `eye` (none when it is shut in a closed
/// container); see the module docs.
pub fn object_parts(
    es: &EpisodeStatic,
    st: &SimState,
    geoms: &[BodyGeom],
    o: ObjId,
    eye: &Vec3,
    out: &mut Vec<Part>,
) {
    if crate::view::shut_in(es, st, o, |c| st.container_in(es, geoms, c)) {
        return;
    }
    let s = &es.objs[o as usize];
    let id = o as u32 + 1;
    let pose = st.objs[o as usize].pose;
    let closed = s.abilities.openable && !st.st(o).has(flags::OPEN);
    match (s.kind, s.interior) {
        (ObjKind::Movable, Some(t)) if !closed => {
            // Floor and four walls, open at the top (the physics vessel).
            let local = dynaplan_core::geom::vessel_shell(s.half, t);
            for (c, e) in local {
                out.push(Part {
                    pose: Pose {
                        pos: pose.pos + pose.rot * c,
                        rot: pose.rot,
                    },
                    half: e,
                    id,
                });
            }
        }
        (ObjKind::Fixture, Some(t)) if !closed => {
            let a = st.aabb(es, o);
            fixture_shell(&a, t, s.open_top, s.abilities.openable, eye, id, out);
        }
        _ => out.push(Part {
            pose,
            half: s.half,
            id,
        }),
    }
}

/// A fixture container's shell (the physics walls of `build_world`); an open door (openable)
/// is the side wall facing `eye`.
fn fixture_shell(
    a: &Aabb,
    t: f32,
    open_top: bool,
    door: bool,
    eye: &Vec3,
    id: u32,
    out: &mut Vec<Part>,
) {
    let t = t.max(CONTAINER_WALL);
    let (mn, mx) = (a.min, a.max);
    let c = a.center();
    let mut walls: Vec<(Vec3, Vec3)> = vec![(mn, Vec3::new(mx.x, mx.y, mn.z + t))];
    if !open_top {
        walls.push((Vec3::new(mn.x, mn.y, mx.z - t), mx));
    }
    // The four sides with their outward normals.
    let sides = [
        (
            (mn, Vec3::new(mn.x + t, mx.y, mx.z)),
            Vec3::new(-1.0, 0.0, 0.0),
        ),
        (
            (Vec3::new(mx.x - t, mn.y, mn.z), mx),
            Vec3::new(1.0, 0.0, 0.0),
        ),
        (
            (mn, Vec3::new(mx.x, mn.y + t, mx.z)),
            Vec3::new(0.0, -1.0, 0.0),
        ),
        (
            (Vec3::new(mn.x, mx.y - t, mn.z), mx),
            Vec3::new(0.0, 1.0, 0.0),
        ),
    ];
    let toward = Vec3::new(eye.x - c.x, eye.y - c.y, 0.0);
    let facing = door.then(|| {
        (0..4)
            .max_by(|&i, &j| sides[i].1.dot(&toward).total_cmp(&sides[j].1.dot(&toward)))
            .expect("four sides")
    });
    for (i, (w, _)) in sides.iter().enumerate() {
        if Some(i) != facing {
            walls.push(*w);
        }
    }
    for (lo, hi) in walls {
        let half = (hi - lo) * 0.5;
        if half.x > 0.0 && half.y > 0.0 && half.z > 0.0 {
            out.push(Part {
                pose: Pose {
                    pos: (lo + hi) * 0.5,
                    rot: UnitQuaternion::identity(),
                },
                half,
                id,
            });
        }
    }
}

/// Every box of the scene as the camera `cam` sees it: walls (id 0), then each object's parts.
pub fn scene_parts(es: &EpisodeStatic, st: &SimState, cam: &Camera) -> Vec<Part> {
    let mut out: Vec<Part> = es
        .walls
        .iter()
        .map(|w| Part {
            pose: Pose {
                pos: w.center(),
                rot: UnitQuaternion::identity(),
            },
            half: (w.max - w.min) * 0.5,
            id: 0,
        })
        .collect();
    let geoms = st.geoms(es);
    for o in 0..es.objs.len() as ObjId {
        object_parts(es, st, &geoms, o, &cam.pos, &mut out);
    }
    out
}

/// What one look found.
#[derive(Clone, Debug, PartialEq)]
pub struct Look {
    /// Seen, by object index.
    pub seen: Vec<bool>,
    /// Visible pixels by object index (rays: hits × `RAY_STRIDE²`).
    pub pixels: Vec<u32>,
    /// The first-person view of the same pass ([`Sight::Camera`] only).
    pub image: Option<RgbImage>,
    cam: Camera,
    parts: Vec<Part>,
}

/// Look at `st` with `sight` (None for [`Sight::Room`], which needs no camera).
pub fn look(es: &EpisodeStatic, st: &SimState, sight: Sight) -> Option<Look> {
    let cam = Camera::head(es, st);
    let parts = scene_parts(es, st, &cam);
    let n = es.objs.len();
    let (pixels, image, min) = match sight {
        Sight::Room => return None,
        Sight::Camera {
            width,
            height,
            min_pixels,
        } => {
            let (img, ids) = render(es, st, &cam, &parts, width, height);
            let mut px = vec![0u32; n];
            for &id in &ids {
                if id > 0 {
                    px[id as usize - 1] += 1;
                }
            }
            (px, Some(img), min_pixels)
        }
        Sight::Rays {
            width,
            height,
            min_pixels,
        } => (cast_grid(&cam, &parts, width, height, n), None, min_pixels),
    };
    let seen = (0..n)
        .map(|o| st.is_held(o as ObjId) || pixels[o] >= min.max(1))
        .collect();
    Some(Look {
        seen,
        pixels,
        image,
        cam,
        parts,
    })
}

/// The first-person view and its object-id buffer (0 = background or wall, `o + 1` = object
/// `o`), from one rasterisation of `parts`.
pub fn render(
    es: &EpisodeStatic,
    st: &SimState,
    cam: &Camera,
    parts: &[Part],
    width: u32,
    height: u32,
) -> (RgbImage, Vec<u32>) {
    let mut r = Raster::new(width, height, style::SKY_VIEW);
    let mut colour = (u32::MAX, style::WALL_VIEW);
    for p in parts {
        if p.id != colour.0 {
            let c = match p.id {
                0 => style::WALL_VIEW,
                id => style::fill_rgb(es, st, (id - 1) as ObjId, true),
            };
            colour = (p.id, c);
        }
        r.draw_box_id(cam, &p.pose, &p.half, colour.1, p.id);
    }
    r.into_parts()
}

/// The camera-space direction (depth 1) through pixel centre (`px`, `py`) of a
/// `width`-pixel-wide view, as a world vector.
fn pixel_dir(cam: &Camera, focal: f32, cx: f32, cy: f32, px: f32, py: f32) -> Vec3 {
    let x = (px + 0.5 - cx) / focal;
    let y = -(py + 0.5 - cy) / focal;
    cam.right * x + cam.up * y + cam.forward
}

/// Entry distance of the ray `o + t d` into a box, when it enters in front of `t_min`.
fn ray_box(o: &Vec3, d: &Vec3, p: &Part, t_min: f32) -> Option<f32> {
    let inv = p.pose.rot.inverse();
    slab(&(inv * (o - p.pose.pos)), &(inv * d), &p.half, t_min)
}

/// [`ray_box`] in the box's frame: origin `lo`, direction `ld`, half extents `h`.
#[inline]
fn slab(lo: &Vec3, ld: &Vec3, h: &Vec3, t_min: f32) -> Option<f32> {
    let (mut t0, mut t1) = (f32::NEG_INFINITY, f32::INFINITY);
    for k in 0..3 {
        if ld[k].abs() < 1e-12 {
            if lo[k].abs() > h[k] {
                return None;
            }
            continue;
        }
        let inv = 1.0 / ld[k];
        let a = (-h[k] - lo[k]) * inv;
        let b = (h[k] - lo[k]) * inv;
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
    }
    // Entering behind the near plane (or from inside) shows nothing of the box: the
    // rasteriser clips its front faces there and culls its back faces.
    (t0 <= t1 && t0 >= t_min).then_some(t0)
}

/// The screen rectangle (pixel coordinates, inclusive) a part may cover, or None when it is
/// entirely outside the frustum. Parts crossing the near plane get the whole view.
fn screen_rect(cam: &Camera, p: &Part, focal: f32, w: f32, h: f32) -> Option<[f32; 4]> {
    let (cx, cy) = (w / 2.0, h / 2.0);
    let mut pts = [Vec3::zeros(); 8];
    for (i, q) in pts.iter_mut().enumerate() {
        let l = Vec3::new(
            if i & 1 != 0 { p.half.x } else { -p.half.x },
            if i & 2 != 0 { p.half.y } else { -p.half.y },
            if i & 4 != 0 { p.half.z } else { -p.half.z },
        );
        *q = cam.to_cam(&(p.pose.pos + p.pose.rot * l));
    }
    let (tx, ty) = (cx / focal * 1.01, cy / focal * 1.01);
    if pts.iter().all(|q| q.z < NEAR)
        || pts.iter().all(|q| q.x > q.z * tx)
        || pts.iter().all(|q| q.x < -q.z * tx)
        || pts.iter().all(|q| q.y > q.z * ty)
        || pts.iter().all(|q| q.y < -q.z * ty)
    {
        return None;
    }
    if pts.iter().any(|q| q.z < NEAR) {
        return Some([0.0, 0.0, w - 1.0, h - 1.0]);
    }
    let (mut x0, mut y0, mut x1, mut y1) = (f32::MAX, f32::MAX, f32::MIN, f32::MIN);
    for q in &pts {
        let (sx, sy) = (cx + focal * q.x / q.z, cy - focal * q.y / q.z);
        x0 = x0.min(sx);
        x1 = x1.max(sx);
        y0 = y0.min(sy);
        y1 = y1.max(sy);
    }
    Some([x0.floor() - 1.0, y0.floor() - 1.0, x1.ceil(), y1.ceil()])
}

/// Hits per object (× `RAY_STRIDE²`) of one ray per block of the `width` × `height` frustum:
/// each part is tested against the rays of its screen rectangle, the nearest hit of each ray
/// kept.
fn cast_grid(cam: &Camera, parts: &[Part], width: u32, height: u32, n: usize) -> Vec<u32> {
    let (w, h) = (width.max(1), height.max(1));
    let focal = (w as f32 / 2.0) / (crate::view::HFOV_DEG.to_radians() / 2.0).tan();
    let s = RAY_STRIDE;
    let (gw, gh) = (w.div_ceil(s) as usize, h.div_ceil(s) as usize);
    let mut best = vec![(f32::INFINITY, 0u32); gw * gh];
    let dirs: Vec<Vec3> = (0..gw * gh)
        .map(|k| {
            let (i, j) = ((k % gw) as u32 * s, (k / gw) as u32 * s);
            let (cx, cy) = (w as f32 / 2.0, h as f32 / 2.0);
            pixel_dir(cam, focal, cx, cy, i as f32, j as f32)
        })
        .collect();
    for p in parts {
        let Some([x0, y0, x1, y1]) = screen_rect(cam, p, focal, w as f32, h as f32) else {
            continue;
        };
        let gi = |v: f32, n: usize| ((v / s as f32).ceil().max(0.0) as usize).min(n);
        let (i0, i1) = (gi(x0, gw), gi(x1 + 1.0, gw));
        let (j0, j1) = (gi(y0, gh), gi(y1 + 1.0, gh));
        // The camera in the part's frame (axis-aligned parts need no rotation per ray).
        let inv = p.pose.rot.inverse();
        let aligned = p.pose.rot == UnitQuaternion::identity();
        let lo = inv * (cam.pos - p.pose.pos);
        for j in j0..j1 {
            for i in i0..i1 {
                let k = j * gw + i;
                let ld = if aligned { dirs[k] } else { inv * dirs[k] };
                // The direction has depth 1 along the view, so t is the depth.
                if let Some(t) = slab(&lo, &ld, &p.half, NEAR)
                    && t < best[k].0
                {
                    best[k] = (t, p.id);
                }
            }
        }
    }
    let mut hits = vec![0u32; n];
    for (_, id) in best {
        if id > 0 {
            hits[id as usize - 1] += s * s;
        }
    }
    hits
}

impl Look {
    /// Whether point `p` is inside the view with nothing in front of it: the segment from the
    /// camera to `p` meets no box (within `margin` metres of `p`) except object `o`'s own.
    /// `Some(true)`: in view and clear; `Some(false)`: in view, `o` itself is there; None: out
    /// of view or hidden behind something else.
    pub fn place_in_view(&self, o: ObjId, p: &Vec3, width: u32, height: u32) -> Option<bool> {
        let q = self.cam.to_cam(p);
        let focal = (width.max(1) as f32 / 2.0) / (crate::view::HFOV_DEG.to_radians() / 2.0).tan();
        let (tx, ty) = (width as f32 / 2.0 / focal, height as f32 / 2.0 / focal);
        if q.z < NEAR || q.x.abs() > q.z * tx || q.y.abs() > q.z * ty {
            return None;
        }
        let d = p - self.cam.pos;
        let len = d.norm();
        let margin = 0.03 / len.max(1e-6);
        let first = self
            .parts
            .iter()
            .filter_map(|part| ray_box(&self.cam.pos, &d, part, NEAR / q.z).map(|t| (t, part.id)))
            .filter(|&(t, _)| t < 1.0 - margin)
            .min_by(|a, b| a.0.total_cmp(&b.0));
        match first {
            None => Some(true),
            Some((_, id)) if id == o as u32 + 1 => Some(false),
            Some(_) => None,
        }
    }

    /// The camera the look was taken with.
    pub fn camera(&self) -> &Camera {
        &self.cam
    }
}

#[cfg(test)]
mod tests;
