//! The facts view of a snapshot that BDDL formulas are evaluated against.

use super::{Binding, EpisodeStatic, ObjKind};
use crate::geom::Vec3;
use crate::state::{ObjId, SimState, flags};
use dynaplan_bddl::{Arg, Facts};

/// The predicates [`SimFacts`] models; any other holds nowhere.
pub const SUPPORTED_PREDICATES: &[&str] = &[
    "ontop",
    "onfloor",
    "inside",
    "nextto",
    "under",
    "touching",
    "open",
    "toggled_on",
    "cooked",
    "burnt",
    "broken",
    "sliced",
    "diced",
    "frozen",
    "hot",
    "covered",
    "saturated",
    "filled",
    "contains",
    "insource",
    "inroom",
    "real",
    "future",
    "attached",
    "draped",
    "overlaid",
    "folded",
    "unfolded",
];

/// Whether `o` is cloth-like (BEHAVIOR's `cloth` or `drapeable`): it can be folded, draped
/// over a support and spread over a surface.
pub fn is_cloth(es: &EpisodeStatic, o: ObjId) -> bool {
    let ab = &es.objs[o as usize].abilities;
    ab.has("cloth") || ab.has("drapeable")
}

/// Facts view of a snapshot for BDDL evaluation.
pub struct SimFacts<'a> {
    pub st: &'a SimState,
    pub es: &'a EpisodeStatic,
}

impl SimFacts<'_> {
    fn obj(&self, a: &Arg<'_>) -> Option<ObjId> {
        match a {
            Arg::Obj(i) => match self.es.bindings.get(*i)? {
                Binding::Obj(o) => Some(*o),
                _ => None,
            },
            Arg::Word(_) => None,
        }
    }
    fn sub(&self, a: &Arg<'_>) -> Option<u8> {
        match a {
            Arg::Obj(i) => match self.es.bindings.get(*i)? {
                Binding::Substance(s) => Some(*s),
                _ => None,
            },
            Arg::Word(w) => self
                .es
                .substances
                .iter()
                .position(|s| s == w)
                .map(|s| s as u8),
        }
    }
}

impl Facts for SimFacts<'_> {
    fn holds(&self, predicate: &str, args: &[Arg<'_>]) -> bool {
        let (st, es) = (self.st, self.es);
        let o1 = || args.first().and_then(|a| self.obj(a));
        let pair = || Some((self.obj(args.first()?)?, self.obj(args.get(1)?)?));
        let with_sub = || Some((self.obj(args.first()?)?, self.sub(args.get(1)?)?));
        match predicate {
            "ontop" | "onfloor" => {
                // The agent stands on the floor of its room.
                if let (Some(Arg::Obj(i)), Some(b)) = (args.first(), args.get(1))
                    && es.bindings.get(*i) == Some(&Binding::Agent)
                {
                    return self.obj(b).is_some_and(|f| {
                        es.objs[f as usize].kind == ObjKind::Floor
                            && st
                                .aabb(es, f)
                                .contains_xy(&Vec3::new(st.robot.x, st.robot.y, 0.0))
                    });
                }
                pair().is_some_and(|(a, b)| st.on_top(es, a, b))
            }
            "inside" => pair().is_some_and(|(a, b)| st.inside(es, a, b)),
            // An attachable object hung on or mounted in an attachable partner (a hanger in a
            // wardrobe, a poster on a wall nail, a bulb in a lamp): resting on or inside it.
            "attached" => pair().is_some_and(|(a, b)| {
                let at = |o: ObjId| es.objs[o as usize].abilities.has("attachable");
                at(a) && at(b) && (st.on_top(es, a, b) || st.inside(es, a, b))
            }),
            // A cloth hung over a support (a towel over a rack, a shirt on a hanger).
            "draped" => pair().is_some_and(|(a, b)| is_cloth(es, a) && st.on_top(es, a, b)),
            // A cloth spread (unfolded) over a surface (a tablecloth on a table).
            "overlaid" => pair().is_some_and(|(a, b)| {
                is_cloth(es, a) && !st.st(a).has(flags::FOLDED) && st.on_top(es, a, b)
            }),
            "folded" => o1().is_some_and(|o| is_cloth(es, o) && st.st(o).has(flags::FOLDED)),
            "unfolded" => o1().is_some_and(|o| is_cloth(es, o) && !st.st(o).has(flags::FOLDED)),
            "nextto" => pair().is_some_and(|(a, b)| st.next_to(es, a, b)),
            "under" => pair().is_some_and(|(a, b)| st.under(es, a, b)),
            "touching" => pair().is_some_and(|(a, b)| st.touching(es, a, b)),
            "open" => o1().is_some_and(|o| st.st(o).has(flags::OPEN)),
            "toggled_on" => o1().is_some_and(|o| st.st(o).has(flags::TOGGLED_ON)),
            "cooked" => o1().is_some_and(|o| st.st(o).has(flags::COOKED)),
            "burnt" => o1().is_some_and(|o| st.st(o).has(flags::BURNT)),
            "broken" => o1().is_some_and(|o| st.st(o).has(flags::BROKEN)),
            "sliced" | "diced" => o1().is_some_and(|o| st.st(o).has(flags::SLICED)),
            "frozen" => o1().is_some_and(|o| st.st(o).frozen()),
            "hot" => o1().is_some_and(|o| st.st(o).hot()),
            "covered" => with_sub().is_some_and(|(o, s)| st.st(o).covered & (1 << s) != 0),
            "saturated" => with_sub().is_some_and(|(o, s)| st.st(o).saturated & (1 << s) != 0),
            "filled" => with_sub().is_some_and(|(o, s)| st.st(o).filled & (1 << s) != 0),
            "contains" => with_sub().is_some_and(|(o, s)| {
                st.st(o).contains & (1 << s) != 0 || st.st(o).filled & (1 << s) != 0
            }),
            // A source producing the substance, or an applier (atomizer, shaker) holding it.
            "insource" => with_sub().is_some_and(|(o, s)| {
                let ab = &es.objs[o as usize].abilities;
                let sub = &es.substances[s as usize];
                ab.particle_source.contains_key(sub) || ab.particle_applier.contains_key(sub)
            }),
            "inroom" => {
                let (Some(o), Some(Arg::Word(room))) = (o1(), args.get(1)) else {
                    return false;
                };
                let c = st.aabb(es, o).center();
                es.scene.rooms.iter().any(|r| {
                    (r.kind == *room || r.name == *room)
                        && c.x >= r.min.0
                        && c.x <= r.max.0
                        && c.y >= r.min.1
                        && c.y <= r.max.1
                })
            }
            // An object is real unless it is still to come; a substance is real once some
            // object holds, is covered with or soaked in it.
            "real" | "future" => {
                let real = match args.first() {
                    Some(Arg::Obj(i)) => match es.bindings.get(*i) {
                        Some(Binding::Obj(o)) => !st.st(*o).has(flags::FUTURE),
                        Some(Binding::Substance(s)) => st.objs.iter().any(|d| {
                            let m = d.state.covered
                                | d.state.saturated
                                | d.state.filled
                                | d.state.contains;
                            m & (1 << s) != 0
                        }),
                        Some(Binding::Agent) => true,
                        None => false,
                    },
                    _ => false,
                };
                real == (predicate == "real")
            }
            _ => false,
        }
    }
}
