//! The first-person view from the head camera: a small CPU rasterizer of flat-shaded boxes
//! with a z-buffer and near-plane clipping.

use crate::image::RgbImage;
use crate::style::{self, Rgb};
use dynaplan_core::geom::{Aabb, Pose, Vec3};
use dynaplan_core::state::{ObjId, SimState};
use dynaplan_core::world::EpisodeStatic;
use nalgebra::UnitQuaternion;

/// Downward pitch of the head camera (degrees).
pub const PITCH_DEG: f32 = 20.0;
/// Horizontal field of view (degrees).
pub const HFOV_DEG: f32 = 90.0;
/// Near clipping plane (metres in front of the camera).
pub const NEAR: f32 = 0.05;
/// Direction toward the light (world frame, unnormalised).
const LIGHT: [f32; 3] = [0.4, 0.6, 1.0];

/// The head camera: position and orthonormal axes in the world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub pos: Vec3,
    pub right: Vec3,
    pub up: Vec3,
    pub forward: Vec3,
}

impl Camera {
    /// The camera of the robot in `st`: base pose plus the model's camera offset, looking along
    /// the yaw, pitched down by [`PITCH_DEG`].
    pub fn head(es: &EpisodeStatic, st: &SimState) -> Self {
        let r = &st.robot;
        let off = es.robot.camera;
        let (s, c) = r.yaw.sin_cos();
        let pos = Vec3::new(
            r.x + c * off.x - s * off.y,
            r.y + s * off.x + c * off.y,
            off.z,
        );
        let (sp, cp) = PITCH_DEG.to_radians().sin_cos();
        let forward = Vec3::new(c * cp, s * cp, -sp);
        let right = Vec3::new(s, -c, 0.0);
        let up = right.cross(&forward);
        Self {
            pos,
            right,
            up,
            forward,
        }
    }

    /// A world point in camera coordinates (x right, y up, z depth along the view).
    pub fn to_cam(&self, p: &Vec3) -> Vec3 {
        let d = p - self.pos;
        Vec3::new(d.dot(&self.right), d.dot(&self.up), d.dot(&self.forward))
    }
}

/// Flat shading of a face with world normal `n`.
pub fn shade(c: Rgb, n: &Vec3) -> Rgb {
    let l = Vec3::new(LIGHT[0], LIGHT[1], LIGHT[2]).normalize();
    let k = 0.55 + 0.45 * n.dot(&l).max(0.0);
    [
        (c[0] as f32 * k).round().min(255.0) as u8,
        (c[1] as f32 * k).round().min(255.0) as u8,
        (c[2] as f32 * k).round().min(255.0) as u8,
    ]
}

/// The colours a box of colour `c` and rotation `rot` can show (one per face).
pub fn face_colours(c: Rgb, rot: &UnitQuaternion<f32>) -> Vec<Rgb> {
    FACES.iter().map(|f| shade(c, &(rot * f.0))).collect()
}

/// Faces of a unit box: outward normal and corner indices (corner bit 0 = +x, 1 = +y, 2 = +z).
static FACES: [(Vec3, [usize; 4]); 6] = [
    (Vec3::new(1.0, 0.0, 0.0), [1, 3, 7, 5]),
    (Vec3::new(-1.0, 0.0, 0.0), [0, 4, 6, 2]),
    (Vec3::new(0.0, 1.0, 0.0), [2, 6, 7, 3]),
    (Vec3::new(0.0, -1.0, 0.0), [0, 1, 5, 4]),
    (Vec3::new(0.0, 0.0, 1.0), [4, 5, 7, 6]),
    (Vec3::new(0.0, 0.0, -1.0), [0, 2, 3, 1]),
];

pub(crate) struct Raster {
    w: usize,
    h: usize,
    focal: f32,
    cx: f32,
    cy: f32,
    color: Vec<Rgb>,
    /// Object id buffer: 0 for the background and walls, `o + 1` for object `o` (see
    /// [`Frame`]).
    ids: Vec<u32>,
    /// 1 / depth; 0 is infinitely far.
    inv_z: Vec<f32>,
    /// Row spans of the triangle being filled (kept to reuse the allocation).
    runs: Vec<Run>,
    /// Walk two rows at a time (the default); false walks one row after the other, as the
    /// tests' reference does. Both write the same pixels and depths.
    interleave: bool,
}

/// One row's span of a triangle: first pixel index, pixel count, the edge functions and 1/z at
/// the first pixel centre.
#[derive(Clone, Copy, Debug)]
struct Run {
    start: usize,
    len: usize,
    w: [f32; 3],
    z: f32,
}

/// Per-pixel steps of a triangle: edge function and 1/z increments along x, edge tolerances,
/// colour.
#[derive(Clone, Copy)]
struct Steps {
    dw: [f32; 3],
    dz: f32,
    tol: [f32; 3],
    col: Rgb,
    id: u32,
}

impl Raster {
    pub(crate) fn new(w: u32, h: u32, background: Rgb) -> Self {
        let (w, h) = (w.max(1) as usize, h.max(1) as usize);
        let focal = (w as f32 / 2.0) / (HFOV_DEG.to_radians() / 2.0).tan();
        Self {
            w,
            h,
            focal,
            cx: w as f32 / 2.0,
            cy: h as f32 / 2.0,
            color: vec![background; w * h],
            ids: vec![0; w * h],
            inv_z: vec![0.0; w * h],
            runs: vec![],
            interleave: true,
        }
    }

    /// Draw a box given its pose and half extents.
    fn draw_box(&mut self, cam: &Camera, pose: &Pose, half: &Vec3, c: Rgb) {
        self.draw_box_id(cam, pose, half, c, 0);
    }

    /// Draw a box writing `id` into the id buffer where it is visible.
    pub(crate) fn draw_box_id(&mut self, cam: &Camera, pose: &Pose, half: &Vec3, c: Rgb, id: u32) {
        let mut corners = [Vec3::zeros(); 8];
        for (i, corner) in corners.iter_mut().enumerate() {
            let local = Vec3::new(
                if i & 1 != 0 { half.x } else { -half.x },
                if i & 2 != 0 { half.y } else { -half.y },
                if i & 4 != 0 { half.z } else { -half.z },
            );
            *corner = pose.pos + pose.rot * local;
        }
        let cam_pts = corners.map(|p| cam.to_cam(&p));
        // Frustum culling: skip boxes entirely beyond one side of the view.
        let tx = self.cx / self.focal * 1.01;
        let ty = self.cy / self.focal * 1.01;
        if cam_pts.iter().all(|p| p.z < NEAR)
            || cam_pts.iter().all(|p| p.x > p.z * tx)
            || cam_pts.iter().all(|p| p.x < -p.z * tx)
            || cam_pts.iter().all(|p| p.y > p.z * ty)
            || cam_pts.iter().all(|p| p.y < -p.z * ty)
        {
            return;
        }
        for (n, idx) in &FACES {
            let n = pose.rot * n;
            let centre = (corners[idx[0]] + corners[idx[2]]) * 0.5;
            // Back faces (pointing away from the camera) are never visible on a closed box.
            if n.dot(&(centre - cam.pos)) >= 0.0 {
                continue;
            }
            let col = shade(c, &n);
            let q = idx.map(|i| cam_pts[i]);
            self.triangle([q[0], q[1], q[2]], col, id);
            self.triangle([q[0], q[2], q[3]], col, id);
        }
    }

    /// The colour image and the id buffer.
    pub(crate) fn into_parts(self) -> (RgbImage, Vec<u32>) {
        (
            RgbImage {
                width: self.w as u32,
                height: self.h as u32,
                data: self.color.as_flattened().to_vec(),
            },
            self.ids,
        )
    }

    fn draw_aabb(&mut self, cam: &Camera, b: &Aabb, c: Rgb) {
        let pose = Pose {
            pos: b.center(),
            rot: UnitQuaternion::identity(),
        };
        self.draw_box(cam, &pose, &((b.max - b.min) * 0.5), c);
    }

    /// Clip a camera-space triangle against the near plane and rasterize what is left.
    fn triangle(&mut self, v: [Vec3; 3], c: Rgb, id: u32) {
        let mut poly = [Vec3::zeros(); 4];
        let mut n = 0;
        for i in 0..3 {
            let (a, b) = (v[i], v[(i + 1) % 3]);
            let (ain, bin) = (a.z >= NEAR, b.z >= NEAR);
            if ain {
                poly[n] = a;
                n += 1;
            }
            if ain != bin {
                let t = (NEAR - a.z) / (b.z - a.z);
                poly[n] = a + (b - a) * t;
                n += 1;
            }
        }
        if n < 3 {
            return;
        }
        let p = |q: &Vec3| {
            [
                self.cx + self.focal * q.x / q.z,
                self.cy - self.focal * q.y / q.z,
                1.0 / q.z,
            ]
        };
        let mut s = [[0.0f32; 3]; 4];
        for (d, q) in s.iter_mut().zip(&poly[..n]) {
            *d = p(q);
        }
        for k in 1..n - 1 {
            self.fill(s[0], s[k], s[k + 1], c, id);
        }
    }

    /// Fill a screen-space triangle (x, y, 1/z), testing pixel centres and the depth buffer.
    fn fill(&mut self, a: [f32; 3], mut b: [f32; 3], mut c: [f32; 3], col: Rgb, id: u32) {
        let mut area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
        // The bounding box does not depend on the vertex order.
        let min_x = a[0].min(b[0]).min(c[0]).floor().max(0.0);
        let max_x = a[0].max(b[0]).max(c[0]).ceil().min(self.w as f32 - 1.0);
        let min_y = a[1].min(b[1]).min(c[1]).floor().max(0.0);
        let max_y = a[1].max(b[1]).max(c[1]).ceil().min(self.h as f32 - 1.0);
        if area.abs() < 1e-9 || min_x > max_x || min_y > max_y {
            return;
        }
        if area < 0.0 {
            std::mem::swap(&mut b, &mut c);
            area = -area;
        }
        // Edge functions e(p) = A x + B y + C, positive inside.
        let edge = |p: [f32; 3], q: [f32; 3]| {
            let ea = -(q[1] - p[1]);
            let eb = q[0] - p[0];
            let ec = -(ea * p[0] + eb * p[1]);
            (ea, eb, ec)
        };
        let e0 = edge(b, c); // weight of a
        let e1 = edge(c, a); // weight of b
        let e2 = edge(a, b); // weight of c
        // Accept pixel centres up to 1/1000 px outside an edge, so that the two triangles of a
        // quad never leave a crack along their shared diagonal through rounding.
        let tol = |e: (f32, f32, f32)| -1e-3 * (e.0 * e.0 + e.1 * e.1).sqrt();
        let (t0, t1, t2) = (tol(e0), tol(e1), tol(e2));
        let inv = 1.0 / area;
        // 1/z as a plane over the screen: z(x, y) = zx * x + zy * y + z0.
        let zx = (e0.0 * a[2] + e1.0 * b[2] + e2.0 * c[2]) * inv;
        let zy = (e0.1 * a[2] + e1.1 * b[2] + e2.1 * c[2]) * inv;
        let z0 = (e0.2 * a[2] + e1.2 * b[2] + e2.2 * c[2]) * inv;
        let (bx0, bx1) = (min_x as i64, max_x as i64);
        let mut runs = std::mem::take(&mut self.runs);
        runs.clear();
        for y in min_y as usize..=max_y as usize {
            let py = y as f32 + 0.5;
            // The row's span from the three edges (one pixel of slack each side; the exact
            // test below decides), so that clipped triangles with huge screen extents cost
            // only the pixels they cover.
            let (mut lo, mut hi) = (bx0 as f32, bx1 as f32);
            for (e, t) in [(e0, t0), (e1, t1), (e2, t2)] {
                let rest = e.1 * py + e.2;
                if e.0 > 0.0 {
                    lo = lo.max((t - rest) / e.0 - 1.5);
                } else if e.0 < 0.0 {
                    hi = hi.min((t - rest) / e.0 + 0.5);
                } else if rest < t {
                    hi = lo - 1.0;
                }
            }
            if lo.is_nan() || hi.is_nan() || lo > hi {
                continue;
            }
            let x0 = (lo.ceil() as i64).clamp(bx0, bx1) as usize;
            let x1 = (hi.floor() as i64).clamp(bx0, bx1) as usize;
            if x1 < x0 {
                continue;
            }
            let row = y * self.w;
            let px0 = x0 as f32 + 0.5;
            runs.push(Run {
                start: row + x0,
                len: x1 - x0 + 1,
                w: [
                    e0.0 * px0 + e0.1 * py + e0.2,
                    e1.0 * px0 + e1.1 * py + e1.2,
                    e2.0 * px0 + e2.1 * py + e2.2,
                ],
                z: zx * px0 + zy * py + z0,
            });
        }
        let steps = Steps {
            dw: [e0.0, e1.0, e2.0],
            dz: zx,
            tol: [t0, t1, t2],
            col,
            id,
        };
        if self.interleave {
            // Two rows at a time: their additions are independent chains, so the processor
            // overlaps them (each row's values are still summed pixel by pixel, in order, and
            // the rows of one triangle never share a pixel).
            let mut pairs = runs.chunks_exact(2);
            for p in &mut pairs {
                let (a, b) = self.walk2(p[0], p[1], &steps);
                self.walk(a, &steps);
                self.walk(b, &steps);
            }
            for r in pairs.remainder() {
                self.walk(*r, &steps);
            }
        } else {
            for r in &runs {
                self.walk(*r, &steps);
            }
        }
        self.runs = runs;
    }

    /// Test and write one pixel: inside all three edges and nearer than what is there.
    #[inline(always)]
    fn pixel(&mut self, i: usize, w: &[f32; 3], z: f32, s: &Steps) {
        if w[0] >= s.tol[0] && w[1] >= s.tol[1] && w[2] >= s.tol[2] && z > self.inv_z[i] {
            self.inv_z[i] = z;
            self.color[i] = s.col;
            self.ids[i] = s.id;
        }
    }

    /// Walk a row span pixel by pixel.
    fn walk(&mut self, r: Run, s: &Steps) {
        let (mut w, mut z) = (r.w, r.z);
        let depth = &mut self.inv_z[r.start..r.start + r.len];
        let colour = &mut self.color[r.start..r.start + r.len];
        let ids = &mut self.ids[r.start..r.start + r.len];
        for ((d, c), i) in depth.iter_mut().zip(colour.iter_mut()).zip(ids.iter_mut()) {
            if w[0] >= s.tol[0] && w[1] >= s.tol[1] && w[2] >= s.tol[2] && z > *d {
                *d = z;
                *c = s.col;
                *i = s.id;
            }
            w[0] += s.dw[0];
            w[1] += s.dw[1];
            w[2] += s.dw[2];
            z += s.dz;
        }
    }

    /// Walk two row spans side by side over their common length; returns what is left of each.
    fn walk2(&mut self, a: Run, b: Run, s: &Steps) -> (Run, Run) {
        let m = a.len.min(b.len);
        let (mut wa, mut za, mut wb, mut zb) = (a.w, a.z, b.w, b.z);
        for k in 0..m {
            self.pixel(a.start + k, &wa, za, s);
            self.pixel(b.start + k, &wb, zb, s);
            for j in 0..3 {
                wa[j] += s.dw[j];
                wb[j] += s.dw[j];
            }
            za += s.dz;
            zb += s.dz;
        }
        let rest = |r: Run, w: [f32; 3], z: f32| Run {
            start: r.start + m,
            len: r.len - m,
            w,
            z,
        };
        (rest(a, wa, za), rest(b, wb, zb))
    }
}

/// Whether `o` is shut inside a closed container, at any nesting depth. The camera cannot see
/// it, so it is not drawn (its container's box would hide it anyway; skipping it keeps the view
/// from depending on what is shut away even where boxes touch).
pub fn in_closed_container(es: &EpisodeStatic, st: &SimState, o: ObjId) -> bool {
    shut_in(es, st, o, |c| st.container_of(es, c))
}

/// [`in_closed_container`] with a container lookup (e.g. over precomputed geometries).
pub(crate) fn shut_in(
    es: &EpisodeStatic,
    st: &SimState,
    o: ObjId,
    container_of: impl Fn(ObjId) -> Option<ObjId>,
) -> bool {
    if es.objs[o as usize].kind != dynaplan_core::world::ObjKind::Movable || st.is_held(o) {
        return false;
    }
    let mut cur = o;
    for _ in 0..8 {
        let Some(c) = container_of(cur) else {
            return false;
        };
        if es.objs[c as usize].abilities.openable
            && !st.st(c).has(dynaplan_core::state::flags::OPEN)
        {
            return true;
        }
        cur = c;
    }
    false
}

/// Render the first-person view into an RGB image of `width` × `height` pixels.
pub fn egocentric_image(es: &EpisodeStatic, st: &SimState, width: u32, height: u32) -> RgbImage {
    let cam = Camera::head(es, st);
    let mut r = Raster::new(width, height, style::SKY_VIEW);
    for w in &es.walls {
        r.draw_aabb(&cam, w, style::WALL_VIEW);
    }
    // Every object's geometry once, for the containment tests of all movables.
    let geoms = st.geoms(es);
    for o in 0..es.objs.len() as ObjId {
        if shut_in(es, st, o, |c| st.container_in(es, &geoms, c)) {
            continue;
        }
        let c = style::fill_rgb(es, st, o, true);
        r.draw_box(
            &cam,
            &st.objs[o as usize].pose,
            &es.objs[o as usize].half,
            c,
        );
    }
    RgbImage {
        width: r.w as u32,
        height: r.h as u32,
        data: r.color.as_flattened().to_vec(),
    }
}

/// The first-person view as PNG bytes.
pub fn egocentric_png(es: &EpisodeStatic, st: &SimState, width: u32, height: u32) -> Vec<u8> {
    egocentric_image(es, st, width, height).to_png()
}

#[cfg(test)]
mod tests;
