//! The top-down semantic map: rooms, walls, objects by category with state cues, labels and
//! the agent's pose.

use crate::font;
use crate::image::RgbImage;
use crate::observe::ObservationMemory;
use crate::style::{self, Rgb};
use dynaplan_core::state::{ObjId, SimState, flags};
use dynaplan_core::world::{EpisodeStatic, ObjKind};
use tiny_skia::{Color, FillRule, Paint, PathBuilder, Pixmap, Rect, Stroke, Transform};

/// Margin around the scene, in pixels.
const MARGIN: f32 = 3.0;
/// Smallest side of a drawn object, in pixels.
const MIN_MOVABLE_PX: f32 = 3.0;
const MIN_FIXTURE_PX: f32 = 2.0;

/// World-to-pixel mapping of the map.
#[derive(Clone, Copy, Debug)]
pub struct MapFrame {
    pub width: u32,
    pub height: u32,
    /// Pixels per metre.
    pub scale: f32,
    pub x0: f32,
    pub y1: f32,
}

impl MapFrame {
    /// Fit the scene (rooms and walls) so that its longer side spans `size` pixels.
    pub fn fit(es: &EpisodeStatic, size: u32) -> Self {
        let size = size.max(16) as f32;
        let (mut x0, mut y0, mut x1, mut y1) = (f32::MAX, f32::MAX, f32::MIN, f32::MIN);
        for r in &es.scene.rooms {
            x0 = x0.min(r.min.0);
            y0 = y0.min(r.min.1);
            x1 = x1.max(r.max.0);
            y1 = y1.max(r.max.1);
        }
        for w in &es.walls {
            x0 = x0.min(w.min.x);
            y0 = y0.min(w.min.y);
            x1 = x1.max(w.max.x);
            y1 = y1.max(w.max.y);
        }
        if x0 > x1 {
            (x0, y0, x1, y1) = (0.0, 0.0, 1.0, 1.0);
        }
        let (w, h) = ((x1 - x0).max(0.1), (y1 - y0).max(0.1));
        let scale = (size - 2.0 * MARGIN) / w.max(h);
        let side = |len: f32| ((len * scale + 2.0 * MARGIN).ceil() as u32).clamp(1, size as u32);
        let (width, height) = if w >= h {
            (size as u32, side(h))
        } else {
            (side(w), size as u32)
        };
        Self {
            width,
            height,
            scale,
            x0,
            y1,
        }
    }

    /// Pixel coordinates of a world point (x right, y up in the world; rows go down).
    pub fn px(&self, x: f32, y: f32) -> (f32, f32) {
        (
            MARGIN + (x - self.x0) * self.scale,
            MARGIN + (self.y1 - y) * self.scale,
        )
    }

    /// Pixel rectangle (left, top, right, bottom) of a world rectangle.
    fn rect(&self, min: (f32, f32), max: (f32, f32)) -> (f32, f32, f32, f32) {
        let (l, b) = self.px(min.0, min.1);
        let (r, t) = self.px(max.0, max.1);
        (l, t, r, b)
    }
}

fn paint(c: Rgb, aa: bool) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color_rgba8(c[0], c[1], c[2], 255);
    p.anti_alias = aa;
    p
}

/// tiny-skia's non-anti-aliased fill of an opaque rectangle, drawn directly: the same pixels
/// (edges rounded as `Rect::round` does, at least one pixel wide and high, clipped to the
/// image) without building a raster pipeline per call. Images wider or higher than tiny-skia's
/// tiling limit go through tiny-skia itself. The tests compare both.
fn fill_rect(pm: &mut Pixmap, (l, t, r, b): (f32, f32, f32, f32), c: Rgb) {
    const TILING_LIMIT: u32 = 8191;
    if pm.width() > TILING_LIMIT || pm.height() > TILING_LIMIT {
        skia_fill_rect(pm, (l, t, r, b), c);
        return;
    }
    // Rect::from_ltrb: finite, ordered, with finite sides.
    let drawable = l.is_finite()
        && t.is_finite()
        && r.is_finite()
        && b.is_finite()
        && l <= r
        && t <= b
        && (r - l).is_finite()
        && (b - t).is_finite();
    if !drawable {
        return;
    }
    // `i32::saturate_round` of tiny-skia: floor, add a half, truncate within the f32-exact range.
    let round = |x: f32| {
        const MAX: f32 = 2_147_483_520.0;
        (x.floor() + 0.5).clamp(-MAX, MAX) as i32
    };
    let (li, ti, ri, bi) = (round(l), round(t), round(r), round(b));
    let w = ri.saturating_sub(li).max(1) as i64;
    let h = bi.saturating_sub(ti).max(1) as i64;
    let (li, ti) = (li as i64, ti as i64);
    if li + w > i32::MAX as i64 || ti + h > i32::MAX as i64 {
        return;
    }
    let (x0, y0) = (li.max(0), ti.max(0));
    let (x1, y1) = (
        (li + w).min(pm.width() as i64),
        (ti + h).min(pm.height() as i64),
    );
    if x1 <= x0 || y1 <= y0 {
        return;
    }
    let px = tiny_skia::PremultipliedColorU8::from_rgba(c[0], c[1], c[2], 255)
        .expect("opaque colours are premultiplied");
    let stride = pm.width() as usize;
    let pixels = pm.pixels_mut();
    for y in y0 as usize..y1 as usize {
        pixels[y * stride + x0 as usize..y * stride + x1 as usize].fill(px);
    }
}

/// The rectangle fill through tiny-skia (reference of [`fill_rect`]).
fn skia_fill_rect(pm: &mut Pixmap, (l, t, r, b): (f32, f32, f32, f32), c: Rgb) {
    if let Some(rect) = Rect::from_ltrb(l, t, r, b) {
        pm.fill_rect(rect, &paint(c, false), Transform::identity(), None);
    }
}

/// Snap to whole pixels and grow to at least `min` pixels around the centre.
fn snap(r: (f32, f32, f32, f32), min: f32) -> (f32, f32, f32, f32) {
    let (mut l, mut t, mut rr, mut b) = r;
    if rr - l < min {
        let c = (l + rr) / 2.0;
        l = c - min / 2.0;
        rr = c + min / 2.0;
    }
    if b - t < min {
        let c = (t + b) / 2.0;
        t = c - min / 2.0;
        b = c + min / 2.0;
    }
    let (l, t) = (l.round(), t.round());
    let rr = rr.round().max(l + min.floor());
    let b = b.round().max(t + min.floor());
    (l, t, rr, b)
}

fn luminance(c: Rgb) -> f32 {
    0.299 * c[0] as f32 + 0.587 * c[1] as f32 + 0.114 * c[2] as f32
}

fn put_px(pm: &mut Pixmap, x: i32, y: i32, c: Rgb) {
    let (w, h) = (pm.width() as i32, pm.height() as i32);
    if x < 0 || y < 0 || x >= w || y >= h {
        return;
    }
    let i = (y as usize * w as usize + x as usize) * 4;
    pm.data_mut()[i..i + 4].copy_from_slice(&[c[0], c[1], c[2], 255]);
}

fn draw_text(pm: &mut Pixmap, text: &str, x: i32, y: i32, c: Rgb) {
    font::for_each_pixel(text, x, y, |px, py| put_px(pm, px, py, c));
}

/// Render the semantic map into an RGB image whose longer side is `size` pixels.
pub fn semantic_map_image(es: &EpisodeStatic, st: &SimState, size: u32) -> RgbImage {
    semantic_map_image_of(es, st, &vec![true; es.objs.len()], size)
}

/// The semantic map of what the robot has seen: the floor plan and fixtures (prior map) with
/// their states as last seen, movables where they were last seen (never-seen or missing ones are
/// not drawn), the robot where it is.
pub fn observed_semantic_map_image(
    es: &EpisodeStatic,
    st: &SimState,
    mem: &ObservationMemory,
    size: u32,
) -> RgbImage {
    semantic_map_image_of(es, &mem.snapshot(st), &mem.known(es), size)
}

/// [`observed_semantic_map_image`] as PNG bytes.
pub fn observed_semantic_map_png(
    es: &EpisodeStatic,
    st: &SimState,
    mem: &ObservationMemory,
    size: u32,
) -> Vec<u8> {
    observed_semantic_map_image(es, st, mem, size).to_png()
}

/// Label candidates: (text, positions to try, colour, backdrop?) for movables and fixtures.
type Candidate = (String, Vec<(i32, i32)>, Rgb, bool);

/// A pixel rectangle (left, top, right, bottom).
type PxRect = (i32, i32, i32, i32);

/// The labels the objects want, and the rectangles of the movables (labels keep clear of them).
#[derive(Default)]
struct Labels {
    movables: Vec<Candidate>,
    fixtures: Vec<Candidate>,
    movable_rects: Vec<PxRect>,
}

/// The map of `st` drawing only the objects with `shown[o]` (floors' dirt cues included).
fn semantic_map_image_of(es: &EpisodeStatic, st: &SimState, shown: &[bool], size: u32) -> RgbImage {
    let f = MapFrame::fit(es, size);
    let mut pm = Pixmap::new(f.width, f.height).expect("map size is positive");
    let o = style::OUTSIDE_MAP;
    pm.fill(Color::from_rgba8(o[0], o[1], o[2], 255));
    draw_floor_plan(&mut pm, &f, es, st, shown);
    // Objects from low to high so that things on top stay visible.
    let mut order: Vec<(f32, ObjId)> = (0..es.objs.len() as ObjId)
        .filter(|&i| es.objs[i as usize].kind != ObjKind::Floor && shown[i as usize])
        .map(|i| (st.aabb(es, i).max.z, i))
        .collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut labels = Labels::default();
    for &(_, i) in &order {
        draw_object(&mut pm, &f, es, st, i, &mut labels);
    }
    place_labels(&mut pm, &f, &labels);
    draw_agent(&mut pm, &f, es, st);
    // Opaque premultiplied RGBA is plain RGBA: drop alpha.
    let mut data = vec![0u8; f.width as usize * f.height as usize * 3];
    for (dst, src) in data.chunks_exact_mut(3).zip(pm.data().chunks_exact(4)) {
        dst.copy_from_slice(&src[..3]);
    }
    RgbImage {
        width: f.width,
        height: f.height,
        data,
    }
}

/// Rooms, then walls; a dirty floor gets a dot in its room's corner.
fn draw_floor_plan(
    pm: &mut Pixmap,
    f: &MapFrame,
    es: &EpisodeStatic,
    st: &SimState,
    shown: &[bool],
) {
    for r in &es.scene.rooms {
        fill_rect(pm, f.rect(r.min, r.max), style::room_rgb(&r.kind));
    }
    for w in &es.walls {
        let r = snap(
            f.rect((w.min.x, w.min.y), (w.max.x, w.max.y)),
            MIN_FIXTURE_PX,
        );
        fill_rect(pm, r, style::WALL_MAP);
    }
    for (i, s) in es.objs.iter().enumerate() {
        if s.kind == ObjKind::Floor
            && shown[i]
            && st.st(i as ObjId).covered != 0
            && let Some(r) = s.room.and_then(|r| es.scene.rooms.get(r))
        {
            let (l, t, _, _) = f.rect(r.min, r.max);
            fill_rect(pm, (l + 3.0, t + 3.0, l + 6.0, t + 6.0), style::DOT_COVERED);
        }
    }
}

/// One object's box (outline by state, fill, dots for substances), and its label candidate.
fn draw_object(
    pm: &mut Pixmap,
    f: &MapFrame,
    es: &EpisodeStatic,
    st: &SimState,
    i: ObjId,
    labels: &mut Labels,
) {
    let s = &es.objs[i as usize];
    let x = st.st(i);
    let bb = st.aabb(es, i);
    let movable = s.kind == ObjKind::Movable;
    let r = snap(
        f.rect((bb.min.x, bb.min.y), (bb.max.x, bb.max.y)),
        if movable {
            MIN_MOVABLE_PX
        } else {
            MIN_FIXTURE_PX
        },
    );
    let fill = style::fill_rgb(es, st, i, false);
    let (outline, width) = if st.is_held(i) {
        (style::OUTLINE_HELD, 2.0)
    } else if x.has(flags::TOGGLED_ON) {
        (style::OUTLINE_ON, 2.0)
    } else if x.has(flags::OPEN) {
        (style::OUTLINE_OPEN, 2.0)
    } else {
        (style::darker(fill), 1.0)
    };
    let (l, t, rr, b) = r;
    let width: f32 = if rr - l < 6.0 || b - t < 6.0 {
        1.0
    } else {
        width
    };
    fill_rect(pm, r, outline);
    fill_rect(pm, (l + width, t + width, rr - width, b - width), fill);
    if x.covered != 0 || x.saturated != 0 {
        fill_rect(pm, (l - 1.0, t - 1.0, l + 2.0, t + 2.0), style::DOT_COVERED);
    }
    if x.filled != 0 || x.contains != 0 {
        fill_rect(
            pm,
            (rr - 2.0, t - 1.0, rr + 1.0, t + 2.0),
            style::DOT_FILLED,
        );
    }

    // Labels: fixtures inside their box when it fits, movables beside themselves.
    let text_c = if luminance(fill) < 110.0 {
        [250, 250, 250]
    } else {
        style::TEXT
    };
    let (bw, bh) = (rr - l, b - t);
    if movable {
        let label = style::short_label(&s.synset, 4);
        let tw = font::text_width(&label) as i32;
        let gh = font::GLYPH_H as i32;
        let (li, ti, ri, bi) = (l as i32, t as i32, rr as i32, b as i32);
        let cy = (ti + bi - gh) / 2;
        let cx = (li + ri - tw) / 2;
        labels.movable_rects.push((li, ti, ri, bi));
        labels.movables.push((
            label,
            vec![
                (ri + 2, cy),
                (li - 2 - tw, cy),
                (cx, ti - 2 - gh),
                (cx, bi + 2),
            ],
            style::TEXT,
            true,
        ));
    } else if bh >= font::GLYPH_H as f32 + 2.0 {
        for n in [5usize, 4, 3] {
            let label = style::short_label(&s.synset, n);
            let tw = font::text_width(&label) as f32;
            if tw + 2.0 <= bw {
                let tx = ((l + rr - tw) / 2.0).round() as i32;
                let ty = ((t + b - font::GLYPH_H as f32) / 2.0).round() as i32;
                labels.fixtures.push((label, vec![(tx, ty)], text_c, false));
                break;
            }
        }
    }
}

/// Place labels greedily, movables first: a label goes to the first candidate position where
/// it stays inside the image and clear of other labels and of movables.
fn place_labels(pm: &mut Pixmap, f: &MapFrame, labels: &Labels) {
    let mut placed: Vec<PxRect> = vec![];
    let overlaps = |a: PxRect, b: &PxRect| a.0 < b.2 && b.0 < a.2 && a.1 < b.3 && b.1 < a.3;
    for (k, (text, spots, c, backdrop)) in labels
        .movables
        .iter()
        .chain(labels.fixtures.iter())
        .enumerate()
    {
        let tw = font::text_width(text) as i32;
        let own = labels.movable_rects.get(k);
        let spot = spots.iter().find(|&&(x, y)| {
            let r = (x - 1, y - 1, x + tw + 1, y + font::GLYPH_H as i32 + 1);
            r.0 >= 0
                && r.1 >= 0
                && r.2 <= f.width as i32
                && r.3 <= f.height as i32
                && !placed.iter().any(|p| overlaps(r, p))
                && !labels
                    .movable_rects
                    .iter()
                    .any(|m| Some(m) != own && overlaps(r, m))
        });
        if let Some(&(x, y)) = spot {
            let r = (x - 1, y - 1, x + tw + 1, y + font::GLYPH_H as i32 + 1);
            if *backdrop {
                let rf = (r.0 as f32, r.1 as f32, r.2 as f32, r.3 as f32);
                fill_rect(pm, rf, [250, 250, 244]);
            }
            draw_text(pm, text, x, y, *c);
            placed.push(r);
        }
    }
}

/// The agent: a triangle pointing along its heading.
fn draw_agent(pm: &mut Pixmap, f: &MapFrame, es: &EpisodeStatic, st: &SimState) {
    let r = &st.robot;
    let (cx, cy) = f.px(r.x, r.y);
    let rad = (es.robot.base_radius * f.scale * 1.5).max(7.0);
    let pt = |a: f32, k: f32| (cx + k * rad * a.cos(), cy - k * rad * a.sin());
    let tip = pt(r.yaw, 1.0);
    let left = pt(r.yaw + 2.6, 0.8);
    let right = pt(r.yaw - 2.6, 0.8);
    let mut pb = PathBuilder::new();
    pb.move_to(tip.0, tip.1);
    pb.line_to(left.0, left.1);
    let notch = pt(r.yaw + std::f32::consts::PI, 0.3);
    pb.line_to(notch.0, notch.1);
    pb.line_to(right.0, right.1);
    pb.close();
    if let Some(path) = pb.finish() {
        pm.fill_path(
            &path,
            &paint(style::AGENT, true),
            FillRule::Winding,
            Transform::identity(),
            None,
        );
        let stroke = Stroke {
            width: 1.0,
            ..Default::default()
        };
        pm.stroke_path(
            &path,
            &paint(style::darker(style::AGENT), true),
            &stroke,
            Transform::identity(),
            None,
        );
    }
}

/// The semantic map as PNG bytes; `size` is the longer side in pixels (224 by default).
pub fn semantic_map_png(es: &EpisodeStatic, st: &SimState, size: u32) -> Vec<u8> {
    semantic_map_image(es, st, size).to_png()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixture;

    #[test]
    fn longer_side_is_the_requested_size() {
        let (es, st) = fixture::episode();
        for size in [56, 100, 224, 300] {
            let bytes = semantic_map_png(&es, &st, size);
            let (w, h, px) = fixture::decode(&bytes);
            assert_eq!(w.max(h), size);
            assert!(w.min(h) > size / 3);
            assert_eq!(px, semantic_map_image(&es, &st, size).data);
        }
    }

    #[test]
    fn state_cues_change_the_map() {
        let (es, st) = fixture::episode();
        let base = semantic_map_png(&es, &st, 224);
        assert_eq!(base, semantic_map_png(&es, &st.clone(), 224));
        let fridge = fixture::synset(&es, "electric_refrigerator.n.01");
        let stove = fixture::synset(&es, "stove.n.01");
        let mut open = st.clone();
        open.st_mut(fridge).set(flags::OPEN, true);
        let mut on = st.clone();
        on.st_mut(stove).set(flags::TOGGLED_ON, true);
        let mut dirty = st.clone();
        dirty.st_mut(fridge).covered = 1;
        let mut moved = st.clone();
        moved.robot.yaw += 1.0;
        let imgs: Vec<Vec<u8>> = [&open, &on, &dirty, &moved]
            .iter()
            .map(|s| semantic_map_png(&es, s, 224))
            .collect();
        for (i, a) in imgs.iter().enumerate() {
            assert_ne!(*a, base, "variant {i}");
            for b in &imgs[i + 1..] {
                assert_ne!(a, b);
            }
        }
        // The open fridge's outline is green, the stove's is orange-red.
        let f = MapFrame::fit(&es, 224);
        let edge = |s: &SimState, o: ObjId| {
            let bb = s.aabb(&es, o);
            let (l, t, _, b) = snap(
                f.rect((bb.min.x, bb.min.y), (bb.max.x, bb.max.y)),
                MIN_FIXTURE_PX,
            );
            (l as u32, ((t + b) / 2.0) as u32)
        };
        let (x, y) = edge(&open, fridge);
        assert_eq!(
            semantic_map_image(&es, &open, 224).get(x, y),
            style::OUTLINE_OPEN
        );
        let (x, y) = edge(&on, stove);
        assert_eq!(
            semantic_map_image(&es, &on, 224).get(x, y),
            style::OUTLINE_ON
        );
    }

    #[test]
    fn direct_rectangle_fill_matches_tiny_skia() {
        // Fractional, negative, degenerate, inverted, huge and off-image rectangles.
        let mut x: u64 = 0x2545_f491_4f6c_dd1d;
        let mut next = |span: f32| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            ((x >> 11) as f32 / (1u64 << 53) as f32 - 0.3) * span
        };
        let mut special = vec![
            (0.0, 0.0, 0.0, 0.0),
            (-0.5, -0.5, 0.5, 0.5),
            (-1.5, -2.5, -1.2, -0.4),
            (2.5, 2.5, 2.5, 2.5),
            (3.49, 1.5, 3.51, 1.5),
            (-1e9, -1e9, 1e9, 1e9),
            (5.0, 5.0, 4.0, 6.0),
            (f32::NAN, 0.0, 3.0, 3.0),
            (-3e38, 0.0, 3e38, 2.0),
            (30.5, 20.5, 80.5, 21.0),
            (96.6, 70.2, 200.0, 100.0),
        ];
        for _ in 0..3000 {
            let (l, t) = (next(120.0), next(90.0));
            special.push((l, t, l + next(40.0) + 5.0, t + next(30.0) + 4.0));
        }
        let (mut a, mut b) = (Pixmap::new(97, 71).unwrap(), Pixmap::new(97, 71).unwrap());
        for (i, &r) in special.iter().enumerate() {
            let c = [
                (i * 37 % 256) as u8,
                (i * 91 % 256) as u8,
                (i * 13 % 256) as u8,
            ];
            fill_rect(&mut a, r, c);
            skia_fill_rect(&mut b, r, c);
            assert!(a.data() == b.data(), "rectangle {i}: {r:?}");
        }
    }

    #[test]
    fn agent_is_drawn_where_the_robot_is() {
        let (es, mut st) = fixture::episode();
        let f = MapFrame::fit(&es, 224);
        st.robot.x = 2.5;
        st.robot.y = 2.0;
        let img = semantic_map_image(&es, &st, 224);
        let (x, y) = f.px(st.robot.x, st.robot.y);
        assert_eq!(img.get(x as u32, y as u32), style::AGENT);
    }
}
