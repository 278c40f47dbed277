//! Shared look of the two images: object categories, base colours, state tints, room colours.

use dynaplan_core::state::{ObjId, SimState, flags};
use dynaplan_core::world::{EpisodeStatic, ObjKind, ObjStatic};

/// An RGB colour.
pub type Rgb = [u8; 3];

/// What an object is drawn as.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Category {
    /// A room's floor.
    Floor,
    /// Furniture without a cavity (countertop, table, sofa).
    Furniture,
    /// Furniture with a cavity (cabinet, open-top bins).
    Container,
    /// A fixture that can be switched or heats/cools (stove, fridge, microwave, sink, washer).
    Appliance,
    /// A graspable object.
    Movable,
    /// A graspable vessel (bowl, pot, bottle that can be filled).
    MovableContainer,
}

/// The category of object `o`.
pub fn category(es: &EpisodeStatic, o: ObjId) -> Category {
    category_of(&es.objs[o as usize])
}

pub(crate) fn category_of(s: &ObjStatic) -> Category {
    let ab = &s.abilities;
    match s.kind {
        ObjKind::Floor => Category::Floor,
        ObjKind::Fixture => {
            if ab.toggleable || ab.heat_source.is_some() || ab.cold_source.is_some() {
                Category::Appliance
            } else if s.interior.is_some() {
                Category::Container
            } else {
                Category::Furniture
            }
        }
        ObjKind::Movable => {
            if s.interior.is_some() || ab.fillable {
                Category::MovableContainer
            } else {
                Category::Movable
            }
        }
    }
}

pub const WALL_MAP: Rgb = [64, 64, 70];
pub const WALL_VIEW: Rgb = [196, 198, 206];
pub const OUTSIDE_MAP: Rgb = [96, 96, 102];
pub const SKY_VIEW: Rgb = [188, 204, 224];
pub const OUTLINE_OPEN: Rgb = [30, 200, 70];
pub const OUTLINE_ON: Rgb = [255, 70, 20];
pub const OUTLINE_HELD: Rgb = [255, 225, 0];
pub const DOT_COVERED: Rgb = [110, 70, 25];
pub const DOT_FILLED: Rgb = [30, 90, 230];
pub const AGENT: Rgb = [220, 20, 60];
pub const TEXT: Rgb = [18, 18, 22];

/// FNV-1a, for stable per-synset colour jitter.
pub(crate) fn fnv(s: &str) -> u32 {
    let mut h: u32 = 0x811c_9dc5;
    for b in s.bytes() {
        h ^= b as u32;
        h = h.wrapping_mul(0x0100_0193);
    }
    h
}

/// Light fill of a room kind.
pub fn room_rgb(kind: &str) -> Rgb {
    match kind {
        "kitchen" => [250, 238, 204],
        "living_room" => [220, 240, 212],
        "bathroom" => [208, 230, 247],
        "utility_room" => [232, 222, 242],
        "bedroom" => [247, 222, 228],
        "corridor" | "hallway" => [236, 236, 230],
        "dining_room" => [245, 230, 214],
        _ => {
            const PASTELS: [Rgb; 4] = [
                [238, 238, 238],
                [228, 238, 232],
                [240, 232, 222],
                [226, 232, 242],
            ];
            PASTELS[(fnv(kind) % 4) as usize]
        }
    }
}

/// Base colour of an object's category, before state tints. Movables get a small stable jitter
/// per synset so different kinds of object can be told apart.
pub fn base_rgb(es: &EpisodeStatic, o: ObjId) -> Rgb {
    let s = &es.objs[o as usize];
    let base: Rgb = match category_of(s) {
        Category::Floor => {
            let kind = s
                .room
                .and_then(|r| es.scene.rooms.get(r))
                .map_or("", |r| r.kind.as_str());
            let c = room_rgb(kind);
            return [scale(c[0], 0.86), scale(c[1], 0.86), scale(c[2], 0.86)];
        }
        Category::Furniture => [178, 134, 88],
        Category::Container => [128, 92, 62],
        Category::Appliance => [148, 164, 182],
        Category::Movable => [232, 104, 40],
        Category::MovableContainer => [36, 160, 164],
    };
    match s.kind {
        ObjKind::Movable => {
            let h = fnv(&s.synset);
            let mut out = base;
            for (i, c) in out.iter_mut().enumerate() {
                let j = ((h >> (8 * i)) & 0x3f) as i32 - 32;
                *c = (*c as i32 + j).clamp(0, 255) as u8;
            }
            out
        }
        _ => base,
    }
}

fn scale(c: u8, k: f32) -> u8 {
    (c as f32 * k).round().clamp(0.0, 255.0) as u8
}

/// Linear blend of `a` toward `b` by `t` in [0, 1].
pub fn mix(a: Rgb, b: Rgb, t: f32) -> Rgb {
    let m = |x: u8, y: u8| {
        (x as f32 + (y as f32 - x as f32) * t)
            .round()
            .clamp(0.0, 255.0) as u8
    };
    [m(a[0], b[0]), m(a[1], b[1]), m(a[2], b[2])]
}

/// Darker version of a colour (outlines).
pub fn darker(c: Rgb) -> Rgb {
    mix(c, [0, 0, 0], 0.45)
}

/// The fill colour of an object in its current state. The map marks open/on/held with outlines
/// and substances with dots; the first-person view (`view = true`) has no outlines, so there
/// those states tint the fill too.
pub fn fill_rgb(es: &EpisodeStatic, st: &SimState, o: ObjId, view: bool) -> Rgb {
    let mut c = base_rgb(es, o);
    let s = &es.objs[o as usize];
    if s.kind == ObjKind::Floor {
        return c;
    }
    let x = st.st(o);
    if x.has(flags::BURNT) {
        c = mix(c, [40, 28, 22], 0.75);
    } else if x.has(flags::COOKED) {
        c = mix(c, [150, 88, 38], 0.55);
    }
    if x.frozen() {
        c = mix(c, [205, 232, 255], 0.55);
    } else if x.hot() {
        c = mix(c, [235, 45, 25], 0.35);
    }
    if x.has(flags::SLICED) {
        c = mix(c, [255, 255, 255], 0.25);
    }
    if x.has(flags::BROKEN) {
        c = mix(c, [128, 128, 128], 0.5);
    }
    if view {
        if x.has(flags::OPEN) {
            // An open door shows the darker cavity.
            c = mix(c, [48, 40, 36], 0.45);
        }
        if x.has(flags::TOGGLED_ON) {
            c = mix(c, [255, 196, 50], 0.5);
        }
        if x.covered != 0 {
            c = mix(c, [96, 76, 44], 0.3);
        }
        if x.saturated != 0 || x.filled != 0 {
            c = mix(c, [40, 100, 230], 0.2);
        }
    }
    c
}

/// Short upper-case label of an object for the map: the last word of the synset's lemma, at
/// most `max` letters (`electric_refrigerator.n.01` → `REFR`).
pub fn short_label(synset: &str, max: usize) -> String {
    let lemma = synset.split('.').next().unwrap_or(synset);
    let word = lemma
        .rsplit(['_'])
        .find(|w| !w.is_empty() && *w != "of")
        .unwrap_or(lemma);
    word.chars()
        .filter(|c| c.is_ascii_alphanumeric())
        .take(max)
        .map(|c| c.to_ascii_uppercase())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_use_the_last_lemma_word() {
        assert_eq!(short_label("electric_refrigerator.n.01", 4), "REFR");
        assert_eq!(short_label("bottle__of__milk.n.01", 4), "MILK");
        assert_eq!(short_label("sink.n.01", 4), "SINK");
        assert_eq!(short_label("sofa", 3), "SOF");
    }

    #[test]
    fn mix_is_endpoint_exact() {
        assert_eq!(mix([10, 20, 30], [200, 100, 0], 0.0), [10, 20, 30]);
        assert_eq!(mix([10, 20, 30], [200, 100, 0], 1.0), [200, 100, 0]);
        assert_ne!(room_rgb("kitchen"), room_rgb("bathroom"));
    }
}
