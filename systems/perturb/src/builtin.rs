//! The built-in perturbation types of the paper's table (SPEC §4).

use crate::{Effect, Params, PerturbCx, Perturbation};
use dynaplan_core::faults;
use dynaplan_core::place;
use dynaplan_core::prelude::*;
use dynaplan_core::rng::Rng;
use dynaplan_core::state::flags;

fn params(kv: &[(&str, &str)]) -> Params {
    kv.iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect()
}

fn obj(cx: &PerturbCx, p: &Params, key: &str) -> Option<ObjId> {
    cx.es.by_name.get(p.get(key)?).copied()
}

/// Object relocation: a task-relevant movable object moves to another support or open
/// receptacle (someone moved it).
pub struct ObjectRelocation;

impl ObjectRelocation {
    fn movable(cx: &PerturbCx, o: ObjId) -> bool {
        let st = cx.st;
        let es = cx.es;
        es.objs[o as usize].kind == ObjKind::Movable
            && !st.is_held(o)
            && st.enclosed_by_closed(es, o).is_none()
            // Containers with contents stay put (their contents would not follow).
            && !(0..st.objs.len() as ObjId).any(|x| x != o && st.container_of(es, x) == Some(o))
    }

    fn destinations(cx: &PerturbCx, o: ObjId) -> Vec<(ObjId, bool)> {
        let st = cx.st;
        let es = cx.es;
        let cur_support = st.support_of(es, o);
        let cur_container = st.container_of(es, o);
        let mut v = vec![];
        for d in 0..es.objs.len() as ObjId {
            if d == o || es.objs[d as usize].kind != ObjKind::Fixture {
                continue;
            }
            let inside = st.geom(es, d).interior.is_some();
            if inside && st.geom(es, o).interior.is_some() {
                // Containers are not nested into containers (the relations would not hold).
                continue;
            }
            if inside {
                let open = es.objs[d as usize].open_top
                    || !es.objs[d as usize].abilities.openable
                    || st.st(d).has(flags::OPEN);
                if !open || cur_container == Some(d) {
                    continue;
                }
                if place::spot_inside(st, es, d, o, None, None).is_some() {
                    v.push((d, true));
                }
            } else if cur_support != Some(d)
                && place::spot_on_top(st, es, d, o, None, None).is_some()
            {
                v.push((d, false));
            }
        }
        v
    }
}

impl Perturbation for ObjectRelocation {
    fn name(&self) -> &'static str {
        "object_relocation"
    }
    fn level(&self) -> PerturbLevel {
        PerturbLevel::Environment
    }
    fn stage(&self) -> PerturbStage {
        PerturbStage::Before
    }
    fn candidates(&self, cx: &PerturbCx) -> Vec<Params> {
        let mut out = vec![];
        for o in cx.task_objects() {
            if !Self::movable(cx, o) {
                continue;
            }
            for (d, inside) in Self::destinations(cx, o) {
                out.push(params(&[
                    ("object", cx.name(o)),
                    ("to", cx.name(d)),
                    ("relation", if inside { "inside" } else { "ontop" }),
                ]));
            }
        }
        out
    }
    fn apply(&self, cx: &PerturbCx, p: &Params, rng: &mut Rng) -> Option<(Effect, String)> {
        let o = obj(cx, p, "object")?;
        let d = obj(cx, p, "to")?;
        let inside = p.get("relation").map(String::as_str) == Some("inside");
        let pose = if inside {
            place::spot_inside(cx.st, cx.es, d, o, None, Some(rng))?
        } else {
            place::spot_on_top(cx.st, cx.es, d, o, None, Some(rng))?
        };
        let mut st = cx.st.clone();
        st.move_with_riders(cx.es, o, pose);
        let rel = if inside { "into" } else { "onto" };
        Some((
            Effect::World(st),
            format!("{} was moved {rel} {}", cx.name(o), cx.name(d)),
        ))
    }
}

/// Candidates of a flag flip: each eligible task object, with the state it
/// would flip to (`words.0` when the flag is unset now, `words.1` when it is set). Which of them
/// matter is left to the adversity check ([`crate::try_world`]): a flip is kept only when the
/// oracle's plan from the flipped state is longer, so some coming subgoal depends on the object's
/// access, containment or state.
fn flip_candidates(
    cx: &PerturbCx,
    flag: u16,
    words: (&str, &str),
    eligible: impl Fn(ObjId) -> bool,
) -> Vec<Params> {
    cx.task_objects()
        .filter(|&o| eligible(o))
        .map(|o| {
            let to = if cx.st.st(o).has(flag) {
                words.1
            } else {
                words.0
            };
            params(&[("object", cx.name(o)), ("to", to)])
        })
        .collect()
}

/// Apply a flag flip: the flag is set iff `to` is `set_word`; `verbs` describe (set, unset).
fn flip_apply(
    cx: &PerturbCx,
    p: &Params,
    flag: u16,
    set_word: &str,
    verbs: (&str, &str),
) -> Option<(Effect, String)> {
    let o = obj(cx, p, "object")?;
    let set = p.get("to")? == set_word;
    let mut st = cx.st.clone();
    st.objs[o as usize].state.set(flag, set);
    let verb = if set { verbs.0 } else { verbs.1 };
    Some((Effect::World(st), format!("{} {verb}", cx.name(o))))
}

/// Open/closed flip of a task-relevant openable object before the next decision.
pub struct OpenStateFlip;

impl Perturbation for OpenStateFlip {
    fn name(&self) -> &'static str {
        "pre_open_state_flip"
    }
    fn level(&self) -> PerturbLevel {
        PerturbLevel::Environment
    }
    fn stage(&self) -> PerturbStage {
        PerturbStage::Before
    }
    fn candidates(&self, cx: &PerturbCx) -> Vec<Params> {
        flip_candidates(cx, flags::OPEN, ("open", "closed"), |o| {
            let ab = &cx.es.objs[o as usize].abilities;
            // A held object is not opened or closed by someone else; a running appliance that
            // only runs closed does not swing open.
            ab.openable
                && !cx.st.is_held(o)
                && !(ab.toggle_requires_closed && cx.st.st(o).has(flags::TOGGLED_ON))
        })
    }
    fn apply(&self, cx: &PerturbCx, p: &Params, _rng: &mut Rng) -> Option<(Effect, String)> {
        flip_apply(cx, p, flags::OPEN, "open", ("swung open", "was closed"))
    }
}

/// On/off flip of a task-relevant toggleable appliance before the next decision.
pub struct ToggleStateFlip;

impl Perturbation for ToggleStateFlip {
    fn name(&self) -> &'static str {
        "pre_toggle_state_flip"
    }
    fn level(&self) -> PerturbLevel {
        PerturbLevel::Environment
    }
    fn stage(&self) -> PerturbStage {
        PerturbStage::Before
    }
    fn candidates(&self, cx: &PerturbCx) -> Vec<Params> {
        flip_candidates(cx, flags::TOGGLED_ON, ("on", "off"), |o| {
            let ab = &cx.es.objs[o as usize].abilities;
            let s = cx.st.st(o);
            // An appliance that only runs closed cannot come on while open. A held one can
            // switch off in the hand (a tool losing power is part of using it), never on.
            ab.toggleable
                && (!cx.st.is_held(o) || s.has(flags::TOGGLED_ON))
                && !(ab.toggle_requires_closed
                    && ab.openable
                    && s.has(flags::OPEN)
                    && !s.has(flags::TOGGLED_ON))
        })
    }
    fn apply(&self, cx: &PerturbCx, p: &Params, _rng: &mut Rng) -> Option<(Effect, String)> {
        flip_apply(
            cx,
            p,
            flags::TOGGLED_ON,
            "on",
            ("switched on", "switched off"),
        )
    }
}

/// How far out of reach (metres) a forced failure leaves the object it names, at least.
const OUT_OF_REACH_MARGIN: f32 = 0.15;
/// How far (metres, straight line) a slipped base stands from where it was, at least.
const SLIP_MIN: f32 = 0.3;
/// How far (grid cells of path) the base may end up from where it was or was going, at most.
const SLIP_MAX_CELLS: usize = 30;

/// The injected failure of `a`, true to the world: the outcome a genuine failure of the
/// primitive shows ([`faults::forced_failure`]) and the base pose that makes it true: for a
/// manipulation, the base slipped back until the object named is out of reach; for a
/// navigation, the base drifted and stopped short of its target, out of reach of it. None when
/// no such pose is near (the failure would not be true).
pub fn inject(cx: &PerturbCx, a: &Action) -> Option<Effect> {
    let es = cx.es;
    let held = cx.st.robot.held.map(|h| cx.name(h));
    let out = faults::forced_failure(a, held)?;
    let t = *es.by_name.get(faults::touched(a, held)?)?;
    let target = cx.st.aabb(es, t);
    let from = if a.primitive == "NAVIGATE_TO" {
        // Where the navigation was going: it stops short of that.
        es.nav
            .plan_to(&es.robot, &cx.st.robot, &target, false)?
            .goal
    } else {
        cx.st.robot
    };
    let min_dist = if a.primitive == "NAVIGATE_TO" {
        0.0
    } else {
        SLIP_MIN
    };
    let robot = es.nav.retreat(
        &es.robot,
        &from,
        &target,
        OUT_OF_REACH_MARGIN,
        min_dist,
        SLIP_MAX_CELLS,
    )?;
    Some(Effect::Inject {
        reason: out.reason?,
        message: out.message,
        robot: Some(robot),
    })
}

/// Navigation failure (navigation drift): a NAVIGATE_TO that would succeed drifts and stops
/// short of its target, where the target is out of reach; the planner reads exactly that
/// ([`faults::stopped_short`]). The route exists, so navigating again works.
pub struct NavigationFailure;

impl Perturbation for NavigationFailure {
    fn name(&self) -> &'static str {
        "navigation_failure"
    }
    fn level(&self) -> PerturbLevel {
        PerturbLevel::Execution
    }
    fn stage(&self) -> PerturbStage {
        PerturbStage::During
    }
    fn candidates(&self, cx: &PerturbCx) -> Vec<Params> {
        match cx.action {
            Some(a)
                if a.primitive == "NAVIGATE_TO"
                    && cx.would_succeed(a)
                    && inject(cx, a).is_some() =>
            {
                vec![params(&[("target", a.args.first().map_or("", |s| s))])]
            }
            _ => vec![],
        }
    }
    fn apply(&self, cx: &PerturbCx, p: &Params, _rng: &mut Rng) -> Option<(Effect, String)> {
        let t = p.get("target")?;
        Some((
            inject(cx, &Action::new("NAVIGATE_TO", &[t]))?,
            format!("navigation to {t} drifted and stopped short"),
        ))
    }
}

/// Primitives whose execution can be forced to fail (manipulation; not waiting, navigating,
/// releasing or terminating).
const FORCEABLE: &[&str] = &[
    "GRASP",
    "PLACE_ON_TOP",
    "PLACE_INSIDE",
    "OPEN",
    "CLOSE",
    "TOGGLE_ON",
    "TOGGLE_OFF",
    "WIPE",
    "CUT",
    "SOAK_UNDER",
    "SOAK_INSIDE",
    "FILL_WITH",
    "POUR_INTO",
    "SPREAD",
];

/// Forced action failure: a manipulation that would succeed fails because the base slipped
/// back: the object it must touch (for a placement, the destination) is now out of the arm's
/// reach, and the planner reads the genuine failure of exactly that. Nothing else changes; a
/// held object stays in the hand.
pub struct ActionForcedFailure;

impl Perturbation for ActionForcedFailure {
    fn name(&self) -> &'static str {
        "action_forced_failure"
    }
    fn level(&self) -> PerturbLevel {
        PerturbLevel::Execution
    }
    fn stage(&self) -> PerturbStage {
        PerturbStage::During
    }
    fn candidates(&self, cx: &PerturbCx) -> Vec<Params> {
        match cx.action {
            Some(a)
                if FORCEABLE.contains(&a.primitive.as_str())
                    && cx.would_succeed(a)
                    && inject(cx, a).is_some() =>
            {
                vec![params(&[("action", &a.to_string())])]
            }
            _ => vec![],
        }
    }
    fn apply(&self, cx: &PerturbCx, p: &Params, _rng: &mut Rng) -> Option<(Effect, String)> {
        let a = p.get("action")?;
        Some((
            inject(cx, &Action::parse(a)?)?,
            format!("{a} was forced to fail (the base slipped back)"),
        ))
    }
}

/// Placement regression: right after a successful placement the object slides off (or falls
/// out) onto the floor next to its destination. The step then reads as the genuine failure of a
/// placement physics did not keep ([`faults::did_not_stay`]; see [`PlacementRegression::fault`]).
pub struct PlacementRegression;

impl Perturbation for PlacementRegression {
    fn name(&self) -> &'static str {
        "placement_regression"
    }
    fn level(&self) -> PerturbLevel {
        PerturbLevel::Execution
    }
    fn stage(&self) -> PerturbStage {
        PerturbStage::After
    }
    fn candidates(&self, cx: &PerturbCx) -> Vec<Params> {
        let Some(a) = cx.action else { return vec![] };
        if !(a.primitive == "PLACE_ON_TOP" || a.primitive == "PLACE_INSIDE") || a.args.len() != 2 {
            return vec![];
        }
        match cx.last {
            // Predicting, before execution: the placement must be going to succeed.
            None if !cx.would_succeed(a) => return vec![],
            Some(s) if s.status == Status::Failure => return vec![],
            _ => {}
        }
        let (Some(&o), Some(&d)) = (cx.es.by_name.get(&a.args[0]), cx.es.by_name.get(&a.args[1]))
        else {
            return vec![];
        };
        if cx.es.objs[d as usize].kind == ObjKind::Floor || !cx.es.objs[o as usize].task_object {
            return vec![];
        }
        vec![params(&[("object", &a.args[0]), ("from", &a.args[1])])]
    }
    fn apply(&self, cx: &PerturbCx, p: &Params, rng: &mut Rng) -> Option<(Effect, String)> {
        let o = obj(cx, p, "object")?;
        let d = obj(cx, p, "from")?;
        if cx.st.is_held(o) {
            return None;
        }
        let es = cx.es;
        let at = cx.st.aabb(es, d);
        let centre = (at.min + at.max) * 0.5;
        // The floor of the destination's room (or any floor) under it.
        let floor = (0..es.objs.len() as ObjId)
            .filter(|&f| es.objs[f as usize].kind == ObjKind::Floor)
            .min_by_key(|&f| {
                let same = es.objs[f as usize].room == es.objs[d as usize].room;
                (!same) as u8
            })?;
        let pose = place::spot_on_top(cx.st, es, floor, o, Some(centre), Some(rng))?;
        let mut st = cx.st.clone();
        st.move_with_riders(cx.es, o, pose);
        Some((
            Effect::World(st),
            format!("{} slid off {} onto the floor", cx.name(o), cx.name(d)),
        ))
    }
    fn after_outcome(&self, action: &Action) -> Option<Outcome> {
        Self::fault(action)
    }
}

impl PlacementRegression {
    /// The step outcome of a regressed placement `PLACE_ON_TOP|PLACE_INSIDE(object, from)`.
    pub fn fault(a: &Action) -> Option<Outcome> {
        let rel = match a.primitive.as_str() {
            "PLACE_ON_TOP" => "on",
            "PLACE_INSIDE" => "inside",
            _ => return None,
        };
        Some(faults::did_not_stay(a.args.first()?, rel, a.args.get(1)?))
    }
}
