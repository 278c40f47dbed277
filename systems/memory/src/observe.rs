//! The observation model: what the robot has seen, as it was when it saw it.
//!
//! How the memory looks is its [`Sight`]: the head camera ([`crate::sight`], `observed`: an
//! object is seen with at least N visible pixels of the first-person view, or by ray casts over
//! the same frustum without images), or the room rule below (`room`, the memory's default).
//!
//! Room rule ([`visible`]): the robot sees the objects of the room it stands in, except those hidden
//! inside a container: the contents of an openable container are seen only while it is open and
//! within the robot's reach, those of an open-topped or non-openable container whenever the
//! container itself is seen (nested containers apply the rule at every level). The held object is
//! always seen. Fixtures, floors and the floor plan are a prior map: known from the start with
//! their static room and pose, but their dynamic states (open, toggled on, dirty, ...) are only
//! known as last seen.
//!
//! [`ObservationMemory`] keeps, per object, the step it was last seen at, its pose, room, symbolic
//! state and the relations it was the subject of, all as seen then. Objects out of view keep their
//! old entry, so a change made out of view stays unknown until the robot looks again. One kind of
//! absence is noticed: when the robot looks at the place it last saw a movable object (camera:
//! that place is in the field of view with nothing in front of it; room rule: same room, not
//! inside something that hides it now) and the object is not there, the entry loses its room
//! and relations (it is known to be elsewhere) but keeps its last seen step and states.

use crate::image::RgbImage;
use crate::sight::{self, Sight};
use crate::spatial::{object_room, relation_ids, room_at};
use dynaplan_core::geom::Pose;
use dynaplan_core::state::{ObjId, ObjectState, SimState, flags};
use dynaplan_core::world::{EpisodeStatic, ObjKind};

/// Deepest container nesting the visibility rule follows.
const MAX_NESTING: usize = 8;

/// Which objects the robot sees in `st`, by object index (see the module docs for the rule).
pub fn visible(es: &EpisodeStatic, st: &SimState) -> Vec<bool> {
    let here = room_at(es, st.robot.x, st.robot.y);
    (0..es.objs.len() as ObjId)
        .map(|o| sees(es, st, here, o, 0))
        .collect()
}

fn sees(es: &EpisodeStatic, st: &SimState, here: Option<usize>, o: ObjId, depth: usize) -> bool {
    if st.is_held(o) {
        return true;
    }
    if here.is_none() || object_room(es, st, o) != here {
        return false;
    }
    if es.objs[o as usize].kind != ObjKind::Movable {
        return true;
    }
    match st.container_of(es, o) {
        None => true,
        Some(_) if depth >= MAX_NESTING => false,
        Some(c) => contents_seen(es, st, here, c, depth),
    }
}

/// Whether the robot sees into container `c` (it must see `c` itself first).
fn contents_seen(
    es: &EpisodeStatic,
    st: &SimState,
    here: Option<usize>,
    c: ObjId,
    depth: usize,
) -> bool {
    if !sees(es, st, here, c, depth + 1) {
        return false;
    }
    let cs = &es.objs[c as usize];
    if !cs.abilities.openable {
        return true;
    }
    st.st(c).has(flags::OPEN) && es.robot.reaches(&st.robot, &st.aabb(es, c))
}

/// What the robot remembers of one object.
#[derive(Clone, Debug, PartialEq)]
pub struct Seen {
    /// Step count when it was last seen (0: at the start); None: never seen.
    pub last_seen_step: Option<u32>,
    /// Pose as last seen (fixtures and floors: the prior map).
    pub pose: Pose,
    /// Symbolic state as last seen (meaningless while never seen).
    pub state: ObjectState,
    /// Room as last seen (fixtures and floors: their static room). None for a movable that was
    /// not where it was last seen.
    pub room: Option<usize>,
    /// Held by the robot when last seen.
    pub held: bool,
    /// Relations it was the subject of when last seen, in [`crate::graph::relations`] order.
    pub relations: Vec<(&'static str, ObjId)>,
}

/// Per-episode observation memory (see the module docs).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ObservationMemory {
    /// One entry per object of the episode (empty until the first observation).
    pub objs: Vec<Seen>,
    /// (step, state digest) of the last observation, so an unchanged world is not looked at
    /// twice.
    last: Option<(u32, u64)>,
    /// How it looks (the room rule unless set).
    sight: Sight,
    /// What the last look saw, by object index (camera sights).
    now: Vec<bool>,
    /// The first-person view of the last look ([`Sight::Camera`]).
    frame: Option<RgbImage>,
}

impl ObservationMemory {
    /// A memory that has looked once, at `st` on step `step`, by the room rule.
    pub fn observed(es: &EpisodeStatic, st: &SimState, step: u32) -> Self {
        Self::observed_with(Sight::Room, es, st, step)
    }

    /// A memory that has looked once with `sight`.
    pub fn observed_with(sight: Sight, es: &EpisodeStatic, st: &SimState, step: u32) -> Self {
        let mut m = Self::with_sight(sight);
        m.observe(es, st, step);
        m
    }

    /// An empty memory that will look with `sight`.
    pub fn with_sight(sight: Sight) -> Self {
        Self {
            sight,
            ..Default::default()
        }
    }

    /// Look with `sight` from now on (a new sight forgets the last look's key, so the next
    /// observation looks again).
    pub fn set_sight(&mut self, sight: Sight) {
        if self.sight != sight {
            self.sight = sight;
            self.last = None;
        }
    }

    /// How it looks.
    pub fn sight(&self) -> Sight {
        self.sight
    }

    /// What the robot sees in `st`, which the memory looked at last: the room rule applied to
    /// `st`, or what the camera saw at the last look.
    pub fn seen_now(&self, es: &EpisodeStatic, st: &SimState) -> Vec<bool> {
        match self.sight {
            Sight::Room => visible(es, st),
            _ => self.now.clone(),
        }
    }

    /// The first-person view of the last look, if it was of `st` on step `step` and taken by
    /// the camera ([`Sight::Camera`]).
    pub fn frame_of(&self, st: &SimState, step: u32) -> Option<&RgbImage> {
        self.frame
            .as_ref()
            .filter(|_| self.last == Some((step, st.digest())))
    }

    /// Whether the memory has looked at all.
    pub fn is_empty(&self) -> bool {
        self.objs.is_empty()
    }

    /// Step of the last observation.
    pub fn last_step(&self) -> Option<u32> {
        self.last.map(|(s, _)| s)
    }

    /// Look at `st` on step `step`: update every visible object's entry, mark movables missing
    /// from where they were last seen. Returns false (nothing done) when this step and state were
    /// already observed.
    pub fn observe(&mut self, es: &EpisodeStatic, st: &SimState, step: u32) -> bool {
        let key = (step, st.digest());
        if self.last == Some(key) && self.objs.len() == es.objs.len() {
            return false;
        }
        self.last = Some(key);
        if self.objs.len() != es.objs.len() {
            self.objs = es
                .objs
                .iter()
                .enumerate()
                .map(|(i, s)| Seen {
                    last_seen_step: None,
                    // Prior map: fixtures and floors are where the floor plan has them.
                    pose: if s.kind == ObjKind::Movable {
                        Pose::default()
                    } else {
                        st.objs[i].pose
                    },
                    state: ObjectState::ambient(),
                    room: if s.kind == ObjKind::Movable {
                        None
                    } else {
                        s.room
                    },
                    held: false,
                    relations: vec![],
                })
                .collect();
        }
        let vis = match sight::look(es, st, self.sight) {
            None => {
                let vis = visible(es, st);
                self.mark_absent_in_room(es, st, &vis);
                vis
            }
            Some(look) => {
                self.mark_absent_in_view(es, st, &look);
                self.frame = look.image;
                self.now = look.seen;
                self.now.clone()
            }
        };
        self.record(es, st, step, &vis);
        true
    }

    /// Absence, by the room rule: a movable last seen in this room, not inside something that
    /// hides it now, that the robot does not see.
    fn mark_absent_in_room(&mut self, es: &EpisodeStatic, st: &SimState, vis: &[bool]) {
        let here = room_at(es, st.robot.x, st.robot.y);
        for o in 0..es.objs.len() {
            let e = &self.objs[o];
            if vis[o]
                || e.last_seen_step.is_none()
                || e.room.is_none()
                || e.room != here
                || es.objs[o].kind != ObjKind::Movable
            {
                continue;
            }
            let hidden_by = e.relations.iter().find_map(|&(r, c)| {
                (r == "inside" && !(vis[c as usize] && contents_seen(es, st, here, c, 0)))
                    .then_some(c)
            });
            if hidden_by.is_none() {
                let e = &mut self.objs[o];
                e.room = None;
                e.relations.clear();
                e.held = false;
            }
        }
    }

    /// Absence, by the camera: a movable the look does not see although the place it was last
    /// seen at (its centre then) is in view with nothing in front of it.
    fn mark_absent_in_view(&mut self, es: &EpisodeStatic, st: &SimState, look: &sight::Look) {
        let (w, h) = match self.sight {
            Sight::Camera { width, height, .. } | Sight::Rays { width, height, .. } => {
                (width, height)
            }
            Sight::Room => return,
        };
        for o in 0..es.objs.len() {
            let e = &self.objs[o];
            if look.seen[o]
                || e.last_seen_step.is_none()
                || e.room.is_none()
                || es.objs[o].kind != ObjKind::Movable
                || st.is_held(o as ObjId)
            {
                continue;
            }
            if look.place_in_view(o as ObjId, &e.pose.pos, w, h) == Some(true) {
                let e = &mut self.objs[o];
                e.room = None;
                e.relations.clear();
                e.held = false;
            }
        }
    }

    /// Update the entries of the objects in `vis` from `st`.
    fn record(&mut self, es: &EpisodeStatic, st: &SimState, step: u32, vis: &[bool]) {
        let mut rels: Vec<Vec<(&'static str, ObjId)>> = vec![vec![]; es.objs.len()];
        for (a, r, b) in relation_ids(es, st) {
            if vis[a as usize] && vis[b as usize] {
                rels[a as usize].push((r, b));
            }
        }
        for (o, rel) in rels.into_iter().enumerate() {
            if !vis[o] {
                continue;
            }
            let id = o as ObjId;
            let e = &mut self.objs[o];
            e.last_seen_step = Some(step);
            e.pose = st.objs[o].pose;
            e.state = st.objs[o].state;
            e.room = object_room(es, st, id);
            e.held = st.is_held(id);
            e.relations = rel;
        }
    }

    /// The remembered world as a snapshot: remembered poses and states, the true robot (its own
    /// pose and hand are proprioception). Never-seen movables keep a placeholder pose; use
    /// [`ObservationMemory::known`] to leave them out.
    pub fn snapshot(&self, st: &SimState) -> SimState {
        SimState {
            objs: self
                .objs
                .iter()
                .map(|e| dynaplan_core::state::ObjDyn {
                    pose: e.pose,
                    state: e.state,
                })
                .collect(),
            robot: st.robot,
            ticks: st.ticks,
        }
    }

    /// Objects the memory places somewhere: fixtures and floors (prior map) and movables seen at
    /// a place they were not since found missing from.
    pub fn known(&self, es: &EpisodeStatic) -> Vec<bool> {
        self.objs
            .iter()
            .zip(&es.objs)
            .map(|(e, s)| {
                s.kind != ObjKind::Movable || (e.last_seen_step.is_some() && e.room.is_some())
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixture;
    use dynaplan_core::geom::Pose;

    /// A closed openable container with an interior, and a movable to put in it.
    fn fridge_and_item(es: &EpisodeStatic) -> (ObjId, ObjId) {
        let fridge = fixture::synset(es, "electric_refrigerator.n.01");
        assert!(es.objs[fridge as usize].abilities.openable);
        assert!(es.objs[fridge as usize].interior.is_some());
        (fridge, fixture::movable(es))
    }

    /// Put `o` in the middle of `c`'s cavity (resting on its floor).
    fn put_inside(es: &EpisodeStatic, st: &mut SimState, o: ObjId, c: ObjId) {
        let g = st.geom(es, c);
        let i = g.interior.expect("cavity");
        let h = es.objs[o as usize].half;
        let p = i.center();
        st.objs[o as usize].pose = Pose::at(p.x, p.y, i.min.z + h.z + 0.005);
        assert!(st.inside(es, o, c), "placed inside");
    }

    /// Stand the robot right in front of `c`, within reach, facing it.
    fn stand_by(es: &EpisodeStatic, st: &mut SimState, c: ObjId) {
        let room = es.objs[c as usize].room.expect("fixture room");
        let bb = st.aabb(es, c);
        let r = &es.scene.rooms[room];
        let centre = ((r.min.0 + r.max.0) / 2.0, (r.min.1 + r.max.1) / 2.0);
        let cc = bb.center();
        // Walk from the room centre towards the fixture until it is in reach.
        for k in 0..=100 {
            let t = k as f32 / 100.0;
            st.robot.x = centre.0 + (cc.x - centre.0) * t;
            st.robot.y = centre.1 + (cc.y - centre.1) * t;
            st.robot.yaw = (cc.y - st.robot.y).atan2(cc.x - st.robot.x);
            if es.robot.reaches(&st.robot, &bb) {
                return;
            }
        }
        panic!(
            "no standing point within reach of {}",
            es.objs[c as usize].name
        );
    }

    #[test]
    fn contents_of_a_closed_container_are_hidden_and_of_an_open_one_in_reach_seen() {
        let (es, st0) = fixture::episode();
        let (fridge, item) = fridge_and_item(&es);
        let mut st = st0.clone();
        put_inside(&es, &mut st, item, fridge);
        stand_by(&es, &mut st, fridge);
        st.st_mut(fridge).set(flags::OPEN, false);
        let v = visible(&es, &st);
        assert!(v[fridge as usize], "the fridge itself is seen");
        assert!(!v[item as usize], "closed: contents hidden");
        st.st_mut(fridge).set(flags::OPEN, true);
        assert!(visible(&es, &st)[item as usize], "open and in reach: seen");
        // Open but out of reach: back at the far side of the room.
        let room = es.objs[fridge as usize].room.unwrap();
        let r = &es.scene.rooms[room];
        let bb = st.aabb(&es, fridge);
        let far = [
            (r.min.0 + 0.3, r.min.1 + 0.3),
            (r.max.0 - 0.3, r.min.1 + 0.3),
            (r.min.0 + 0.3, r.max.1 - 0.3),
            (r.max.0 - 0.3, r.max.1 - 0.3),
        ]
        .into_iter()
        .find(|&(x, y)| {
            let mut s = st.clone();
            s.robot.x = x;
            s.robot.y = y;
            !es.robot.reaches(&s.robot, &bb)
        })
        .expect("a corner out of reach");
        st.robot.x = far.0;
        st.robot.y = far.1;
        let v = visible(&es, &st);
        assert!(
            v[fridge as usize] && !v[item as usize],
            "open, out of reach"
        );
    }

    #[test]
    fn objects_of_other_rooms_are_unseen_fixtures_of_this_room_seen_held_always() {
        let (es, st0) = fixture::episode();
        assert!(es.scene.rooms.len() >= 2, "fixture scene has several rooms");
        let mut st = st0.clone();
        let centre = |r: usize| {
            let r = &es.scene.rooms[r];
            ((r.min.0 + r.max.0) / 2.0, (r.min.1 + r.max.1) / 2.0)
        };
        (st.robot.x, st.robot.y) = centre(0);
        // One movable in another room.
        let far = fixture::movable(&es);
        let (x, y) = centre(1);
        st.objs[far as usize].pose = Pose::at(x, y, es.objs[far as usize].half.z);
        let v = visible(&es, &st);
        for (o, s) in es.objs.iter().enumerate() {
            let room = object_room(&es, &st, o as ObjId);
            if room != Some(0) {
                assert!(!v[o], "{} is in another room", s.name);
            } else if s.kind != ObjKind::Movable {
                assert!(v[o], "{} is a fixture of this room", s.name);
            } else if st.container_of(&es, o as ObjId).is_none() {
                assert!(v[o], "{} stands in the open here", s.name);
            }
        }
        assert!(!v[far as usize]);
        // Held: seen wherever it is.
        st.robot.held = Some(far);
        assert!(visible(&es, &st)[far as usize]);
    }

    #[test]
    fn memory_keeps_what_went_out_of_view_and_notices_absence_in_view() {
        let (es, st0) = fixture::episode();
        let o = fixture::find(&es, |s| s.kind == ObjKind::Movable);
        let o = (o..es.objs.len() as ObjId)
            .find(|&i| {
                es.objs[i as usize].kind == ObjKind::Movable && st0.container_of(&es, i).is_none()
            })
            .expect("a movable in the open");
        let home = object_room(&es, &st0, o).expect("room");
        let other = (0..es.scene.rooms.len()).find(|&r| r != home).unwrap();
        let centre = |r: usize| {
            let r = &es.scene.rooms[r];
            ((r.min.0 + r.max.0) / 2.0, (r.min.1 + r.max.1) / 2.0)
        };
        let mut st = st0.clone();
        (st.robot.x, st.robot.y) = centre(home);
        let mut m = ObservationMemory::observed(&es, &st, 0);
        assert_eq!(m.objs[o as usize].last_seen_step, Some(0));
        assert_eq!(m.objs[o as usize].room, Some(home));
        let seen_pose = m.objs[o as usize].pose;
        // Walk away, then the object is moved: the memory keeps the old place.
        (st.robot.x, st.robot.y) = centre(other);
        assert!(m.observe(&es, &st, 1));
        assert!(
            !m.observe(&es, &st, 1),
            "same step and state: nothing to do"
        );
        st.objs[o as usize].pose.pos.x += 0.05;
        m.observe(&es, &st, 2);
        assert_eq!(m.objs[o as usize].last_seen_step, Some(0));
        assert_eq!(m.objs[o as usize].pose, seen_pose);
        assert_eq!(m.objs[o as usize].room, Some(home));
        // Back home, it is seen again where it now is.
        (st.robot.x, st.robot.y) = centre(home);
        m.observe(&es, &st, 3);
        assert_eq!(m.objs[o as usize].last_seen_step, Some(3));
        assert_eq!(m.objs[o as usize].pose, st.objs[o as usize].pose);
        // Taken to the other room while the robot looks at where it was: known missing.
        let (x, y) = centre(other);
        st.objs[o as usize].pose = Pose::at(x, y, es.objs[o as usize].half.z);
        m.observe(&es, &st, 4);
        let e = &m.objs[o as usize];
        assert_eq!((e.last_seen_step, e.room), (Some(3), None));
        assert!(e.relations.is_empty());
        assert!(!m.known(&es)[o as usize]);
    }

    #[test]
    fn fixture_states_are_as_last_seen() {
        let (es, st0) = fixture::episode();
        let fridge = fixture::synset(&es, "electric_refrigerator.n.01");
        let room = es.objs[fridge as usize].room.unwrap();
        let other = (0..es.scene.rooms.len()).find(|&r| r != room).unwrap();
        let mut st = st0.clone();
        let r = &es.scene.rooms[other];
        (st.robot.x, st.robot.y) = ((r.min.0 + r.max.0) / 2.0, (r.min.1 + r.max.1) / 2.0);
        let mut m = ObservationMemory::observed(&es, &st, 0);
        let e = &m.objs[fridge as usize];
        assert_eq!(e.last_seen_step, None, "never seen");
        assert_eq!(e.room, Some(room), "prior map");
        assert_eq!(e.pose, st.objs[fridge as usize].pose);
        st.st_mut(fridge).set(flags::OPEN, true);
        m.observe(&es, &st, 1);
        assert!(!m.objs[fridge as usize].state.has(flags::OPEN));
        let r = &es.scene.rooms[room];
        (st.robot.x, st.robot.y) = ((r.min.0 + r.max.0) / 2.0, (r.min.1 + r.max.1) / 2.0);
        m.observe(&es, &st, 2);
        assert!(m.objs[fridge as usize].state.has(flags::OPEN));
        assert_eq!(m.objs[fridge as usize].last_seen_step, Some(2));
    }
}
