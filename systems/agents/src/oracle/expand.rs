//! The oracle's successor function ([`Expander`]) and the relational state key
//! ([`abstract_key`]), with the geometry and relations they share between states.

use super::*;

/// The search's successor function with its per-search scratch: every candidate of every
/// primitive (but DONE) over a pool, executed symbolically from a state with the time it takes
/// passing, that succeeds and breaks no process-safety condition, with its [`abstract_key`].
/// Each successor is exactly what executing the primitive, [`dynaplan_core::thermal::advance`]
/// and [`dynaplan_core::recipe::apply`] give (as [`PrimitiveRegistry::run`]); the expander only computes it with less work: the root's geometry is copied where a
/// pose is unchanged (fixtures never move), a successor's supports and containers are derived
/// from its parent's where few objects changed (see [`Relations::derive`]), the same relations
/// serve the heat transfer and the key, and buffers are reused.
pub struct Expander<'a> {
    reg: &'a PrimitiveRegistry,
    es: &'a EpisodeStatic,
    georef: GeomRef,
    sources: Vec<(ObjId, &'a dynaplan_core::kb::ThermalSource)>,
    melt: Vec<ObjId>,
    /// The relations of the state being expanded, and of the successor at hand.
    parent: Relations,
    rel: Relations,
    changed: Vec<ObjId>,
    keybuf: Vec<u8>,
    view: SimState,
    next: SimState,
    cands: Vec<Vec<Target>>,
}

impl<'a> Expander<'a> {
    /// An expander for the states of a search from `root`.
    pub fn new(reg: &'a PrimitiveRegistry, es: &'a EpisodeStatic, root: &SimState) -> Self {
        Self {
            reg,
            es,
            georef: GeomRef::new(es, root),
            sources: dynaplan_core::thermal::sources(es),
            melt: es.transitions.melt.iter().map(|&(o, _)| o).collect(),
            parent: Relations::default(),
            rel: Relations::default(),
            changed: vec![],
            keybuf: vec![],
            view: SimState::default(),
            next: SimState::default(),
            cands: vec![],
        }
    }

    /// Every successor of `cur` naming objects of `pool`, in the search's order (primitives in
    /// registry order, each one's candidates in its order): `f(primitive, args, state, key)`.
    /// `f` may take the state (`std::mem::take`); `Break` stops the expansion.
    pub fn expand(
        &mut self,
        cur: &SimState,
        pool: &[Target],
        mut f: impl FnMut(&dyn Primitive, &[Target], &mut SimState, u64) -> ControlFlow<()>,
    ) {
        let (reg, es) = (self.reg, self.es);
        self.view.clone_from(cur);
        self.parent.compute(es, cur, Some(&self.georef));
        for p in reg.iter() {
            if p.name() == "DONE" {
                continue;
            }
            self.cands.clear();
            p.candidates(
                &Exec {
                    st: &mut self.view,
                    es,
                    mode: ExecMode::Symbolic,
                },
                pool,
                &mut self.cands,
            );
            let mut cands = std::mem::take(&mut self.cands);
            for args in cands.drain(..) {
                let first = args.first().map(|t| target_name(es, t));
                if violates(&es.task, es, cur, p.name(), first, When::Before) {
                    continue;
                }
                let next = &mut self.next;
                next.clone_from(cur);
                let out = p.execute(
                    &mut Exec {
                        st: next,
                        es,
                        mode: ExecMode::Symbolic,
                    },
                    &args,
                );
                // A failed step is dropped whatever time does after it.
                if !out.is_ok() {
                    continue;
                }
                // The relations (and geometry) of the state after the step, read by the heat
                // transfer and hashed into the key. Time passing changes neither, unless a
                // melting object is taken out of the world (then they are computed again).
                if !self
                    .rel
                    .derive(es, cur, &self.parent, next, &mut self.changed)
                {
                    self.rel.compute(es, next, Some(&self.georef));
                }
                if out.ticks > 0 {
                    let held = next.robot.held;
                    let melt_poses: Vec<dynaplan_core::geom::Pose> = self
                        .melt
                        .iter()
                        .map(|&o| next.objs[o as usize].pose)
                        .collect();
                    let rel = &self.rel;
                    dynaplan_core::thermal::advance_in(
                        next,
                        es,
                        out.ticks,
                        &self.sources,
                        &rel.geoms,
                        |o| rel.vessel(o),
                    );
                    if next.robot.held != held
                        || self
                            .melt
                            .iter()
                            .zip(&melt_poses)
                            .any(|(&o, b)| !same_pose(&next.objs[o as usize].pose, b))
                    {
                        self.rel.compute(es, next, Some(&self.georef));
                    }
                }
                // What a recipe makes after the step, as `PrimitiveRegistry::run` does.
                if !es.transitions.recipes.is_empty()
                    && !dynaplan_core::recipe::apply(next, es).is_empty()
                {
                    self.rel.compute(es, next, Some(&self.georef));
                }
                if violates(&es.task, es, next, p.name(), first, When::After) {
                    continue;
                }
                let key = self.rel.key(es, next, &mut self.keybuf);
                if f(&**p, &args, next, key).is_break() {
                    return;
                }
            }
            self.cands = cands;
        }
    }

    /// Every successor of `cur` (see [`Expander::expand`]) as (action, state, key).
    pub fn successors(&mut self, cur: &SimState, pool: &[Target]) -> Vec<(Action, SimState, u64)> {
        let es = self.es;
        let mut out = vec![];
        self.expand(cur, pool, |p, args, next, key| {
            let a = action_of(es, p, args);
            out.push((a, next.clone(), key));
            ControlFlow::Continue(())
        });
        out
    }
}

/// A relational abstraction of the state: what the oracle's cached plan depends on. If the
/// world after a step differs from the prediction here, the plan is recomputed.
pub fn abstract_key(es: &EpisodeStatic, st: &SimState) -> u64 {
    // Every object's geometry once (not once per movable and candidate), and the bytes
    // hashed in one buffer sized up front.
    let mut rel = Relations::default();
    rel.compute(es, st, None);
    rel.key(es, st, &mut Vec::new())
}

/// Whether two poses have the same bits: then they give the same geometry
/// ([`SimState::geom`] is a function of the pose and the episode's static data).
fn same_pose(a: &dynaplan_core::geom::Pose, b: &dynaplan_core::geom::Pose) -> bool {
    let (p, q) = (&a.pos, &b.pos);
    let (r, t) = (&a.rot.coords, &b.rot.coords);
    p.x.to_bits() == q.x.to_bits()
        && p.y.to_bits() == q.y.to_bits()
        && p.z.to_bits() == q.z.to_bits()
        && r.x.to_bits() == t.x.to_bits()
        && r.y.to_bits() == t.y.to_bits()
        && r.z.to_bits() == t.z.to_bits()
        && r.w.to_bits() == t.w.to_bits()
}

/// The geometry of one state, kept for the states a search derives from it: an object whose
/// pose has the same bits in a derived state has the same geometry (fixtures never move, and a
/// step moves few movables), so it is copied instead of computed from the pose again.
struct GeomRef {
    poses: Vec<dynaplan_core::geom::Pose>,
    geoms: Vec<BodyGeom>,
}

impl GeomRef {
    fn new(es: &EpisodeStatic, st: &SimState) -> Self {
        Self {
            poses: st.objs.iter().map(|o| o.pose).collect(),
            geoms: st.geoms(es),
        }
    }
}

/// Every object's geometry, and each movable's support and container, of one state: what
/// [`abstract_key`] hashes and [`dynaplan_core::thermal::advance_in`] reads. Reused from
/// state to state (no allocation once grown).
#[derive(Default)]
struct Relations {
    geoms: Vec<BodyGeom>,
    /// Per object: (support, container) for a movable not held, else (None, None).
    rel: Vec<(Option<ObjId>, Option<ObjId>)>,
    /// Every box is finite (then tops and volumes are totally ordered, which
    /// [`Relations::derive`] relies on).
    finite: bool,
}

/// A box whose tops and volumes compare as real numbers (no NaN, no infinity).
fn finite_box(g: &BodyGeom) -> bool {
    let a = &g.aabb;
    a.min.iter().chain(a.max.iter()).all(|v| v.abs() < 1.0e6)
}

impl Relations {
    /// The relations of `st`, with geometry copied from `reference` where the pose is the same.
    fn compute(&mut self, es: &EpisodeStatic, st: &SimState, reference: Option<&GeomRef>) {
        self.geoms.clear();
        match reference {
            Some(r) => self.geoms.extend(st.objs.iter().enumerate().map(|(o, d)| {
                if same_pose(&r.poses[o], &d.pose) {
                    r.geoms[o]
                } else {
                    st.geom(es, o as ObjId)
                }
            })),
            None => self
                .geoms
                .extend((0..st.objs.len() as ObjId).map(|o| st.geom(es, o))),
        }
        self.finite = self.geoms.iter().all(finite_box);
        self.rel.clear();
        let geoms = &self.geoms;
        self.rel.extend((0..st.objs.len() as ObjId).map(|o| {
            if es.objs[o as usize].kind == ObjKind::Movable && !st.is_held(o) {
                (st.support_in(geoms, o), st.container_in(es, geoms, o))
            } else {
                (None, None)
            }
        }));
    }

    /// The relations of `next`, a successor of `cur` (whose relations are `parent`), derived
    /// from the parent's: only objects whose pose bits or held status differ (`changed`, filled
    /// here) get new geometry, and a movable that did not change keeps its support unless that
    /// support changed, compared only with the changed objects that now qualify (likewise its
    /// container). [`SimState::support_in`] takes the highest qualifying top, the lowest id
    /// among equal tops, i.e. the maximum of (top, -id), and the maximum over a set is the
    /// maximum of the maxima of its parts: the unchanged objects that qualify are the same as in
    /// the parent, their maximum the parent's support; the container is the minimum of
    /// (volume, id) in the same way. That needs totally ordered tops and volumes (finite boxes):
    /// returns false (nothing derived; compute instead) otherwise.
    fn derive(
        &mut self,
        es: &EpisodeStatic,
        cur: &SimState,
        parent: &Relations,
        next: &SimState,
        changed: &mut Vec<ObjId>,
    ) -> bool {
        if !parent.finite || cur.objs.len() != next.objs.len() {
            return false;
        }
        changed.clear();
        for (i, (a, b)) in cur.objs.iter().zip(&next.objs).enumerate() {
            if !same_pose(&a.pose, &b.pose) {
                changed.push(i as ObjId);
            }
        }
        if cur.robot.held != next.robot.held {
            changed.extend(cur.robot.held);
            changed.extend(next.robot.held);
            changed.sort_unstable();
            changed.dedup();
        }
        self.geoms.clone_from(&parent.geoms);
        for &x in changed.iter() {
            let g = next.geom(es, x);
            if !finite_box(&g) {
                return false;
            }
            self.geoms[x as usize] = g;
        }
        self.finite = true;
        let geoms = &self.geoms;
        let top = |s: ObjId| geoms[s as usize].aabb.max.z;
        let volume = |c: ObjId| {
            let a = geoms[c as usize].aabb;
            (a.max - a.min).product()
        };
        self.rel.clear();
        self.rel.extend((0..next.objs.len() as ObjId).map(|o| {
            if es.objs[o as usize].kind != ObjKind::Movable || next.is_held(o) {
                return (None, None);
            }
            let (sup, con) = parent.rel[o as usize];
            let moved = |x: Option<ObjId>| x.is_some_and(|x| changed.binary_search(&x).is_ok());
            if changed.binary_search(&o).is_ok() {
                return (next.support_in(geoms, o), next.container_in(es, geoms, o));
            }
            let go = &geoms[o as usize];
            let sup = if moved(sup) {
                next.support_in(geoms, o)
            } else {
                let mut best = sup.map(|s| (top(s), s));
                for &x in changed.iter() {
                    if x == o
                        || next.is_held(x)
                        || !dynaplan_core::geom::on_top(go, &geoms[x as usize])
                    {
                        continue;
                    }
                    let t = top(x);
                    if best.is_none_or(|(bt, b)| t > bt || (t == bt && x < b)) {
                        best = Some((t, x));
                    }
                }
                best.map(|(_, s)| s)
            };
            let con = if moved(con) {
                next.container_in(es, geoms, o)
            } else {
                let mut best = con.map(|c| (volume(c), c));
                for &x in changed.iter() {
                    if x == o
                        || es.objs[x as usize].interior.is_none()
                        || !dynaplan_core::geom::inside(go, &geoms[x as usize])
                    {
                        continue;
                    }
                    let v = volume(x);
                    if best.is_none_or(|(bv, b)| v < bv || (v == bv && x < b)) {
                        best = Some((v, x));
                    }
                }
                best.map(|(_, c)| c)
            };
            (sup, con)
        }));
        true
    }

    /// A movable's container, else its support (what heat reaches it through).
    fn vessel(&self, o: ObjId) -> Option<ObjId> {
        let (sup, con) = self.rel[o as usize];
        con.or(sup)
    }

    /// [`abstract_key`] of `st` (whose relations these are), hashed in `buf`.
    fn key(&self, es: &EpisodeStatic, st: &SimState, buf: &mut Vec<u8>) -> u64 {
        // Each object's bytes: (support, container) of a movable, flags, frozen, hot, the
        // four substance masks, little-endian; then the robot's cell and held object.
        buf.clear();
        buf.resize(st.objs.len() * 16 + 10, 0);
        let mut w = 0;
        for o in 0..st.objs.len() as ObjId {
            if es.objs[o as usize].kind == ObjKind::Movable {
                let (sup, con) = self.rel[o as usize];
                buf[w..w + 2].copy_from_slice(&sup.map_or(u16::MAX, |x| x).to_le_bytes());
                buf[w + 2..w + 4].copy_from_slice(&con.map_or(u16::MAX, |x| x).to_le_bytes());
                w += 4;
            }
            let s = st.st(o);
            buf[w..w + 2].copy_from_slice(&s.flags.to_le_bytes());
            buf[w + 2] = s.frozen() as u8;
            buf[w + 3] = s.hot() as u8;
            for (j, m) in [s.covered, s.saturated, s.filled, s.contains]
                .into_iter()
                .enumerate()
            {
                buf[w + 4 + 2 * j..w + 6 + 2 * j].copy_from_slice(&m.to_le_bytes());
            }
            w += 12;
        }
        buf.truncate(w);
        let cell = es.nav.cell_of(st.robot.x, st.robot.y).unwrap_or(usize::MAX);
        buf.extend_from_slice(&(cell as u64).to_le_bytes());
        buf.extend_from_slice(&st.robot.held.map_or(u16::MAX, |x| x).to_le_bytes());
        xxhash_rust::xxh3::xxh3_64(buf)
    }
}
