//! Per-object dynamic state and the per-episode kernel snapshot that primitives run on.
//!
//! The truth lives in ECS components ([`ObjectState`], [`Pose`] on object entities and
//! [`RobotState`] on the episode). Before executing, the engine gathers them into a [`SimState`]
//! (a few hundred bytes), primitives and planners work on that snapshot, and changed entries are
//! scattered back. The oracle clones snapshots freely for its search.

use crate::geom::{Aabb, BodyGeom, Pose};
use crate::model::EpisodeStatic;
pub use crate::robot::{RobotState, hand_point};
use bevy_ecs::prelude::*;
use serde::{Deserialize, Serialize};

pub use crate::ids::ObjId;

/// Unary symbolic flags that are stored (kinematic relations are derived, thermal states follow
/// from temperature).
pub mod flags {
    pub const OPEN: u16 = 1 << 0;
    pub const TOGGLED_ON: u16 = 1 << 1;
    pub const COOKED: u16 = 1 << 2;
    pub const BURNT: u16 = 1 << 3;
    pub const BROKEN: u16 = 1 << 4;
    pub const SLICED: u16 = 1 << 5;
    /// Not in the world yet (BDDL `future`): parked below the floor until a transition (e.g.
    /// cutting) brings it into being; `real` is its negation.
    pub const FUTURE: u16 = 1 << 6;
    /// A cloth-like object folded up (BDDL `folded`; `unfolded` is its negation for cloth).
    pub const FOLDED: u16 = 1 << 7;
}

/// Ambient room temperature (°C).
pub const AMBIENT_C: f32 = 23.0;
/// An object is frozen at or below this temperature (°C).
pub const FREEZE_C: f32 = 0.0;
/// An object is hot at or above this temperature (°C).
pub const HOT_C: f32 = 50.0;

/// Symbolic state of one object. Written by the Execute set (primitives, time) and by DynaPerturb;
/// plain fields, never inserted/removed marker components.
#[derive(Component, Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ObjectState {
    pub flags: u16,
    /// Temperature in °C (Frozen and Hot are derived from it).
    pub temperature: f32,
    /// Bit i set: covered by substance i of the episode.
    pub covered: u16,
    pub saturated: u16,
    pub filled: u16,
    pub contains: u16,
}

impl ObjectState {
    pub fn ambient() -> Self {
        Self {
            temperature: AMBIENT_C,
            ..Default::default()
        }
    }
    pub fn has(&self, f: u16) -> bool {
        self.flags & f != 0
    }
    pub fn set(&mut self, f: u16, on: bool) {
        if on {
            self.flags |= f
        } else {
            self.flags &= !f
        }
    }
    pub fn frozen(&self) -> bool {
        self.temperature <= FREEZE_C
    }
    pub fn hot(&self) -> bool {
        self.temperature >= HOT_C
    }
}

/// One object in a snapshot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObjDyn {
    pub pose: Pose,
    pub state: ObjectState,
}

/// Kernel snapshot of one episode.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SimState {
    pub objs: Vec<ObjDyn>,
    pub robot: RobotState,
    /// Simulated time in ticks since the episode started.
    pub ticks: u32,
}

impl SimState {
    pub fn geom(&self, es: &EpisodeStatic, o: ObjId) -> BodyGeom {
        crate::riders::geom_at(es, o, &self.objs[o as usize].pose)
    }

    pub fn aabb(&self, es: &EpisodeStatic, o: ObjId) -> Aabb {
        Aabb::from_pose(&self.objs[o as usize].pose, &es.objs[o as usize].half)
    }

    pub fn st(&self, o: ObjId) -> &ObjectState {
        &self.objs[o as usize].state
    }

    pub fn st_mut(&mut self, o: ObjId) -> &mut ObjectState {
        &mut self.objs[o as usize].state
    }

    pub fn is_held(&self, o: ObjId) -> bool {
        self.robot.held == Some(o)
    }

    pub fn on_top(&self, es: &EpisodeStatic, a: ObjId, b: ObjId) -> bool {
        a != b
            && !self.is_held(a)
            && !self.is_held(b)
            && crate::geom::on_top(&self.geom(es, a), &self.geom(es, b))
    }

    pub fn inside(&self, es: &EpisodeStatic, a: ObjId, b: ObjId) -> bool {
        a != b && !self.is_held(a) && crate::geom::inside(&self.geom(es, a), &self.geom(es, b))
    }

    pub fn next_to(&self, es: &EpisodeStatic, a: ObjId, b: ObjId) -> bool {
        a != b
            && !self.is_held(a)
            && !self.is_held(b)
            && crate::geom::next_to(&self.geom(es, a), &self.geom(es, b))
    }

    /// Whether `o`'s state meets every source, applier or remover condition the engine
    /// checks (`toggled_on`, `open`; others hold), as the primitives read them.
    pub fn meets(&self, o: ObjId, conds: &[crate::kb::Condition]) -> bool {
        conds.iter().all(|c| match c.state.as_str() {
            "toggled_on" => self.st(o).has(flags::TOGGLED_ON) == (c.arg == "true"),
            "open" => self.st(o).has(flags::OPEN) == (c.arg == "true"),
            _ => true,
        })
    }

    pub fn under(&self, es: &EpisodeStatic, a: ObjId, b: ObjId) -> bool {
        a != b && crate::geom::under(&self.geom(es, a), &self.geom(es, b))
    }

    pub fn touching(&self, es: &EpisodeStatic, a: ObjId, b: ObjId) -> bool {
        a != b && crate::geom::touching(&self.geom(es, a), &self.geom(es, b))
    }

    /// The container whose cavity holds `o`, if any (innermost by volume).
    pub fn container_of(&self, es: &EpisodeStatic, o: ObjId) -> Option<ObjId> {
        self.container_with(es, o, |c| self.geom(es, c))
    }

    /// The object `o` rests on, if any (highest support).
    pub fn support_of(&self, es: &EpisodeStatic, o: ObjId) -> Option<ObjId> {
        self.support_with(o, |s| self.geom(es, s))
    }

    /// Every object's geometry in id order: for many [`SimState::support_in`] /
    /// [`SimState::container_in`] queries on one state (each object's geometry computed once).
    pub fn geoms(&self, es: &EpisodeStatic) -> Vec<BodyGeom> {
        (0..self.objs.len() as ObjId)
            .map(|o| self.geom(es, o))
            .collect()
    }

    /// [`SimState::container_of`] with the geometries of [`SimState::geoms`].
    pub fn container_in(&self, es: &EpisodeStatic, geoms: &[BodyGeom], o: ObjId) -> Option<ObjId> {
        self.container_with(es, o, |c| geoms[c as usize])
    }

    /// [`SimState::support_of`] with the geometries of [`SimState::geoms`].
    pub fn support_in(&self, geoms: &[BodyGeom], o: ObjId) -> Option<ObjId> {
        self.support_with(o, |s| geoms[s as usize])
    }

    /// [`SimState::container_of`] with each object's geometry from `geom`.
    pub(crate) fn container_with(
        &self,
        es: &EpisodeStatic,
        o: ObjId,
        geom: impl Fn(ObjId) -> BodyGeom,
    ) -> Option<ObjId> {
        // `inside` with `o`'s geometry computed once.
        if self.is_held(o) {
            return None;
        }
        let go = geom(o);
        let mut best: Option<(f32, ObjId)> = None;
        for c in 0..self.objs.len() as ObjId {
            if c == o || es.objs[c as usize].interior.is_none() {
                continue;
            }
            let gc = geom(c);
            if crate::geom::inside(&go, &gc) {
                let a = gc.aabb;
                let v = (a.max - a.min).product();
                if best.is_none_or(|(bv, _)| v < bv) {
                    best = Some((v, c));
                }
            }
        }
        best.map(|(_, c)| c)
    }

    /// [`SimState::support_of`] with each object's geometry from `geom`.
    pub(crate) fn support_with(&self, o: ObjId, geom: impl Fn(ObjId) -> BodyGeom) -> Option<ObjId> {
        // `on_top` with `o`'s geometry computed once.
        if self.is_held(o) {
            return None;
        }
        let go = geom(o);
        let mut best: Option<(f32, ObjId)> = None;
        for s in 0..self.objs.len() as ObjId {
            if s == o || self.is_held(s) {
                continue;
            }
            let gs = geom(s);
            if crate::geom::on_top(&go, &gs) {
                let top = gs.aabb.max.z;
                if best.is_none_or(|(bt, _)| top > bt) {
                    best = Some((top, s));
                }
            }
        }
        best.map(|(_, s)| s)
    }

    /// Whether `o` is inside a closed container (cannot be reached through it).
    pub fn enclosed_by_closed(&self, es: &EpisodeStatic, o: ObjId) -> Option<ObjId> {
        let c = self.container_of(es, o)?;
        let cs = &es.objs[c as usize];
        (cs.abilities.openable && !self.st(c).has(flags::OPEN)).then_some(c)
    }

    /// A stable digest of the state: quantised poses (1 mm), temperatures (0.1 °C), flags, masks,
    /// the robot and the clock. Equal states hash equal on every platform.
    pub fn digest(&self) -> u64 {
        // 42 bytes per object and 18 for the robot and the clock, each object's as one
        // fixed-size record streamed into the hash (the same digest as hashing the whole
        // buffer at once, without allocating it).
        const OBJ: usize = 42;
        let mut h = xxhash_rust::xxh3::Xxh3Default::new();
        let q = |v: f32| round_i32(v * 1000.0).to_le_bytes();
        for o in &self.objs {
            let (p, r, s) = (&o.pose.pos, &o.pose.rot.coords, &o.state);
            let mut rec = [0u8; OBJ];
            // Constant offsets, so every copy is a plain store.
            rec[0..4].copy_from_slice(&q(p[0]));
            rec[4..8].copy_from_slice(&q(p[1]));
            rec[8..12].copy_from_slice(&q(p[2]));
            rec[12..16].copy_from_slice(&q(r[0]));
            rec[16..20].copy_from_slice(&q(r[1]));
            rec[20..24].copy_from_slice(&q(r[2]));
            rec[24..28].copy_from_slice(&q(r[3]));
            rec[28..30].copy_from_slice(&s.flags.to_le_bytes());
            rec[30..34].copy_from_slice(&round_i32(s.temperature * 10.0).to_le_bytes());
            rec[34..36].copy_from_slice(&s.covered.to_le_bytes());
            rec[36..38].copy_from_slice(&s.saturated.to_le_bytes());
            rec[38..40].copy_from_slice(&s.filled.to_le_bytes());
            rec[40..42].copy_from_slice(&s.contains.to_le_bytes());
            h.update(&rec);
        }
        let r = &self.robot;
        let mut tail = [0u8; 18];
        tail[0..4].copy_from_slice(&q(r.x));
        tail[4..8].copy_from_slice(&q(r.y));
        tail[8..12].copy_from_slice(&q(r.yaw));
        tail[12..14].copy_from_slice(&r.held.map_or(u16::MAX, |h| h).to_le_bytes());
        tail[14..18].copy_from_slice(&self.ticks.to_le_bytes());
        h.update(&tail);
        h.digest()
    }

    /// A coarser key for search: like [`digest`](Self::digest) but temperatures bucketed into the
    /// symbolic bands (frozen, cold, ambient, hot) and without the clock.
    pub fn search_key(&self) -> u64 {
        let mut h = xxhash_rust::xxh3::Xxh3::new();
        let q = |v: f32| round_i32(v * 200.0);
        for o in &self.objs {
            let s = &o.state;
            let band: u8 = if s.temperature <= FREEZE_C {
                0
            } else if s.temperature < 15.0 {
                1
            } else if s.temperature < HOT_C {
                2
            } else {
                3
            };
            let mut b = [0u8; 23];
            for i in 0..3 {
                b[i * 4..i * 4 + 4].copy_from_slice(&q(o.pose.pos[i]).to_le_bytes());
            }
            b[12] = band;
            b[13..15].copy_from_slice(&s.flags.to_le_bytes());
            for (k, m) in [s.covered, s.saturated, s.filled, s.contains]
                .iter()
                .enumerate()
            {
                b[15 + 2 * k..17 + 2 * k].copy_from_slice(&m.to_le_bytes());
            }
            h.update(&b);
        }
        let r = &self.robot;
        h.update(&q(r.x).to_le_bytes());
        h.update(&q(r.y).to_le_bytes());
        h.update(&r.held.map_or(u16::MAX, |h| h).to_le_bytes());
        h.digest()
    }
}
/// `v.round() as i32` (half away from zero, saturating, NaN to 0) without the libm call: the
/// truncation is exact and so is the fraction it leaves, so the result has the same bits.
#[inline]
pub fn round_i32(v: f32) -> i32 {
    let t = v as i32;
    let frac = v - t as f32;
    if frac >= 0.5 {
        t.saturating_add(1)
    } else if frac <= -0.5 {
        t.saturating_sub(1)
    } else {
        t
    }
}

impl SimState {
    /// [`crate::riders::riders_with`] in this state (the held object rides on nothing but
    /// may carry riders).
    pub fn riders(&self, es: &EpisodeStatic, o: ObjId) -> Vec<ObjId> {
        let held = self.robot.held.filter(|&h| h != o);
        crate::riders::riders_with(es, o, held, |r| self.objs[r as usize].pose)
    }

    /// Move `o` to `to`, and its riders (found where `o` is now) by the same rigid motion.
    pub fn move_with_riders(&mut self, es: &EpisodeStatic, o: ObjId, to: Pose) {
        let riders = self.riders(es, o);
        let from = self.objs[o as usize].pose;
        self.objs[o as usize].pose = to;
        let turn = to.rot * from.rot.inverse();
        for r in riders {
            let p = &mut self.objs[r as usize].pose;
            p.pos = to.pos + turn * (p.pos - from.pos);
            p.rot = turn * p.rot;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The digest as first written: the whole buffer built, then hashed at once.
    fn digest_by_buffer(st: &SimState) -> u64 {
        let mut buf: Vec<u8> = vec![];
        let q = |v: f32| (v * 1000.0).round() as i32;
        for o in &st.objs {
            for i in 0..3 {
                buf.extend_from_slice(&q(o.pose.pos[i]).to_le_bytes());
            }
            let r = o.pose.rot.coords;
            for i in 0..4 {
                buf.extend_from_slice(&q(r[i]).to_le_bytes());
            }
            let s = &o.state;
            buf.extend_from_slice(&s.flags.to_le_bytes());
            buf.extend_from_slice(&((s.temperature * 10.0).round() as i32).to_le_bytes());
            for m in [s.covered, s.saturated, s.filled, s.contains] {
                buf.extend_from_slice(&m.to_le_bytes());
            }
        }
        let r = &st.robot;
        for v in [r.x, r.y, r.yaw] {
            buf.extend_from_slice(&q(v).to_le_bytes());
        }
        buf.extend_from_slice(&r.held.map_or(u16::MAX, |h| h).to_le_bytes());
        buf.extend_from_slice(&st.ticks.to_le_bytes());
        xxhash_rust::xxh3::xxh3_64(&buf)
    }

    #[test]
    fn streamed_digest_equals_the_buffered_one() {
        // Object counts around the hasher's internal block sizes, varied poses and states.
        for n in [0usize, 1, 2, 3, 5, 6, 7, 12, 25, 30, 61, 100, 257] {
            let objs = (0..n)
                .map(|i| {
                    let f = i as f32;
                    ObjDyn {
                        pose: Pose::with_yaw(f * 0.137 - 2.0, 1.0 - f * 0.0005, f * 0.01, f * 0.3),
                        state: ObjectState {
                            flags: (i * 37 % 65_536) as u16,
                            temperature: 20.0 + f * 1.55,
                            covered: i as u16,
                            saturated: (i * 3) as u16,
                            filled: (i * 5) as u16,
                            contains: (i * 7) as u16,
                        },
                    }
                })
                .collect();
            let st = SimState {
                objs,
                robot: RobotState {
                    x: 1.2345,
                    y: -0.5,
                    yaw: 3.0,
                    held: (n % 2 == 0).then_some(n as ObjId),
                },
                ticks: n as u32 * 11,
            };
            assert_eq!(st.digest(), digest_by_buffer(&st), "{n} objects");
        }
    }

    #[test]
    fn round_i32_matches_round_then_cast() {
        let mut edge = vec![
            0.0f32,
            -0.0,
            0.5,
            -0.5,
            1.5,
            -1.5,
            2.5,
            0.499_999_97,
            -0.499_999_97,
            8_388_607.5,
            8_388_608.0,
            16_777_217.0,
            2_147_483_520.0,
            2_147_483_648.0,
            -2_147_483_648.0,
            3.0e9,
            -3.0e9,
            f32::MAX,
            f32::MIN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            f32::MIN_POSITIVE,
            f32::EPSILON,
        ];
        // Every float in a few dense ranges, and a sweep of bit patterns.
        for i in -20_000..20_000 {
            edge.push(i as f32 * 0.25);
            edge.push(i as f32 * 0.001);
        }
        for b in (0..u32::MAX).step_by(65_521) {
            edge.push(f32::from_bits(b));
        }
        for v in edge {
            assert_eq!(round_i32(v), v.round() as i32, "{v:e} ({:#x})", v.to_bits());
        }
    }
}
