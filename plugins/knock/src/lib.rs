//! Example perturbation plugin: `knock_to_floor`, a new DynaPerturb type written against the
//! public API of `dynaplan_perturb` and `dynaplan_core` only. No engine crate knows about it.
//!
//! # What it does
//!
//! Before the planner's next decision, a task-relevant movable object that rests on an elevated
//! fixture (a counter, table, shelf, stove...) is knocked off and lands on the floor of that
//! fixture's room, at the free spot nearest the fixture's centre, i.e. right beside it. The
//! planner is not told; it finds out from what it observes next (or from a failing step) and
//! has to pick the object up again.
//!
//! An object qualifies when it is a task object of kind [`ObjKind::Movable`], is not in the
//! hand, is not inside any container (the knock is about things lying *on* surfaces; objects
//! inside a closed container could not be reached anyway), is not a container with other
//! objects in it and does not carry other objects on top (those would be left floating), and
//! rests on a [`ObjKind::Fixture`] whose top is at least [`MIN_DROP`] above the floor. The
//! landing spot must be free and must not be inside the humanoid's base footprint.
//!
//! # Writing a perturbation plugin
//!
//! 1. Implement [`dynaplan_perturb::Perturbation`] for a unit struct:
//!    - `name()` is the `noise_type` written into trajectories and accepted by
//!      `PerturbConfig::enabled_types` / `preferred_*_noise_types`.
//!    - `level()` picks the budget class: [`PerturbLevel::Environment`] types change the world
//!      and count against `red_max_planner`; [`PerturbLevel::Execution`] types change the
//!      outcome of a step and count against `red_max_step`.
//!    - `stage()` says when it acts. Execution types are `During` (the step about to run fails
//!      with the [`Effect::Inject`]ed reason) or `After` (the world is changed right after the
//!      step that just ran, e.g. `placement_regression`). Environment types are `Before`: they
//!      run after step *t* executed and before step *t + 1* is decided.
//!    - `candidates(cx)` lists every parameter set ([`Params`], a string map) that applies to
//!      the world in [`PerturbCx`] (`cx.st`, with the static description in `cx.es`), in a
//!      deterministic order. Only return task-relevant, physically plausible candidates.
//!    - `apply(cx, params, rng)` turns one candidate into an [`Effect`] plus a one-line
//!      summary, or `None` if it does not apply after all. A world change is returned as
//!      `Effect::World(new_state)`: a modified clone of `cx.st`. Use the [`Rng`] passed in for
//!      any randomness so runs stay reproducible.
//! 2. Register it from a bevy [`Plugin`] with
//!    [`RegisterPerturbation::register_perturbation`], and add that plugin to the app after
//!    `dynaplan::DynaplanPlugins` (in a run: through `RunConfig::setup`).
//!
//! What the engine does for you: it draws the per-episode budget and the step of each slot from
//! the episode seed ([`dynaplan_perturb::PerturbPlan`]), picks a type among the enabled ones that
//! have candidates (preferred types weigh more), tries up to three of its candidates in a seeded
//! order and keeps the first world change from which the privileged oracle can still solve the
//! task (recoverability), writes the new state back into the episode, lets the physics stage
//! settle every moved object in the same tick, and logs the perturbation as a
//! [`PerturbEvent`] (`noise_type`, `applied_stage`, `level`, `params`, `summary`) on the step it
//! affects. The perturbation itself never has to touch ECS components.
//!
//! ```no_run
//! use dynaplan_plugin_knock::KnockPlugin;
//! use dynaplan::prelude::*;
//! let app = build_app_with(ExecMode::Symbolic, |app| {
//!     app.add_plugins(KnockPlugin);
//! });
//! ```

use dynaplan::prelude::*;

/// The `noise_type` of this perturbation.
pub const NAME: &str = "knock_to_floor";

/// A support counts as elevated when its top is at least this far (m) above the floor's top.
pub const MIN_DROP: f32 = 0.2;

/// Clearance (m) kept between a landing spot and the humanoid's base footprint.
const ROBOT_CLEARANCE: f32 = 0.05;

/// One possible knock: what falls, from where, onto which floor, and where it lands.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Knock {
    pub object: ObjId,
    pub from: ObjId,
    pub floor: ObjId,
    pub pose: Pose,
}

/// The `knock_to_floor` perturbation type (environment level, stage `Before`).
#[derive(Clone, Copy, Debug, Default)]
pub struct KnockToFloor;

/// The floor an object knocked off `support` lands on: the floor under the support's centre,
/// else the floor of the support's room, else the first floor.
fn floor_below(es: &EpisodeStatic, st: &SimState, support: ObjId) -> Option<ObjId> {
    let centre = st.aabb(es, support).center();
    let room = es.objs[support as usize].room;
    (0..es.objs.len() as ObjId)
        .filter(|&f| es.objs[f as usize].kind == ObjKind::Floor)
        .min_by_key(|&f| {
            let under = st.aabb(es, f).contains_xy(&centre);
            let same_room = room.is_some() && es.objs[f as usize].room == room;
            (!under as u8, !same_room as u8)
        })
}

/// Whether a box of half extents `half` at `pose` keeps clear of the humanoid's base.
fn clear_of_robot(es: &EpisodeStatic, st: &SimState, pose: &Pose, half: Vec3) -> bool {
    let a = Aabb::from_pose(pose, &half);
    let base = Vec3::new(st.robot.x, st.robot.y, a.min.z);
    let near = a.closest(&base);
    let d = ((near.x - base.x).powi(2) + (near.y - base.y).powi(2)).sqrt();
    d > es.robot.base_radius + ROBOT_CLEARANCE
}

/// The landing pose on `floor`, nearest to `support`'s centre and clear of the robot.
fn landing(
    es: &EpisodeStatic,
    st: &SimState,
    o: ObjId,
    support: ObjId,
    floor: ObjId,
) -> Option<Pose> {
    let centre = st.aabb(es, support).center();
    let half = es.objs[o as usize].half;
    let pose = place::spot_on_top(st, es, floor, o, Some(centre), None)?;
    if clear_of_robot(es, st, &pose, half) {
        return Some(pose);
    }
    // The nearest spot is where the humanoid stands: take the nearest one beside it.
    let mut spots: Vec<Pose> = place::free_spots(st, es, floor, o, false)
        .into_iter()
        .filter(|p| clear_of_robot(es, st, p, half))
        .collect();
    let d = |p: &Pose| (p.pos.xy() - centre.xy()).norm_squared();
    spots.sort_by(|a, b| d(a).total_cmp(&d(b)));
    spots.first().copied()
}

/// The knock of object `o` in state `st`, if `o` can be knocked to the floor now.
pub fn knock_of(es: &EpisodeStatic, st: &SimState, o: ObjId) -> Option<Knock> {
    let s = &es.objs[o as usize];
    if !s.task_object || s.kind != ObjKind::Movable || st.is_held(o) {
        return None;
    }
    if st.container_of(es, o).is_some() {
        return None;
    }
    let n = st.objs.len() as ObjId;
    // Contents or a stack on top would not follow the fall.
    if (0..n).any(|x| x != o && (st.container_of(es, x) == Some(o) || st.on_top(es, x, o))) {
        return None;
    }
    let from = st.support_of(es, o)?;
    if es.objs[from as usize].kind != ObjKind::Fixture {
        return None;
    }
    let floor = floor_below(es, st, from)?;
    if st.aabb(es, from).max.z - st.aabb(es, floor).max.z < MIN_DROP {
        return None;
    }
    let pose = landing(es, st, o, from, floor)?;
    Some(Knock {
        object: o,
        from,
        floor,
        pose,
    })
}

/// Every possible knock in `st`, in object order.
pub fn knocks(es: &EpisodeStatic, st: &SimState) -> Vec<Knock> {
    (0..es.objs.len() as ObjId)
        .filter_map(|o| knock_of(es, st, o))
        .collect()
}

fn object_named(es: &EpisodeStatic, name: &str) -> Option<ObjId> {
    es.by_name.get(name).copied().or_else(|| {
        es.objs
            .iter()
            .position(|o| o.name == name)
            .map(|i| i as ObjId)
    })
}

impl Perturbation for KnockToFloor {
    fn name(&self) -> &'static str {
        NAME
    }
    fn level(&self) -> PerturbLevel {
        PerturbLevel::Environment
    }
    fn stage(&self) -> PerturbStage {
        PerturbStage::Before
    }
    fn candidates(&self, cx: &PerturbCx) -> Vec<Params> {
        knocks(cx.es, cx.st)
            .into_iter()
            .map(|k| {
                Params::from([
                    ("object".to_string(), cx.name(k.object).to_string()),
                    ("from".to_string(), cx.name(k.from).to_string()),
                ])
            })
            .collect()
    }
    fn apply(&self, cx: &PerturbCx, params: &Params, _rng: &mut Rng) -> Option<(Effect, String)> {
        let o = object_named(cx.es, params.get("object")?)?;
        let from = object_named(cx.es, params.get("from")?)?;
        // The world may have changed since the candidate was listed.
        let k = knock_of(cx.es, cx.st, o).filter(|k| k.from == from)?;
        let mut st = cx.st.clone();
        st.objs[o as usize].pose = k.pose;
        Some((
            Effect::World(st),
            format!(
                "{} was knocked off {} onto the floor",
                cx.name(o),
                cx.name(from)
            ),
        ))
    }
}

/// Registers [`KnockToFloor`] in the app's `PerturbationRegistry`.
///
/// Add it after `dynaplan::DynaplanPlugins` (which includes `dynaplan_perturb::PerturbPlugin`,
/// the plugin that owns the sampler and the injection systems): the registry then lists the six
/// built-in types first and `knock_to_floor` after them. Without `PerturbPlugin` in the app the
/// type is registered but never sampled. Enable it like any opt-in type through
/// `PerturbConfig::enabled_types` (the default lists only the paper's three types; an empty list
/// enables every registered type).
#[derive(Clone, Copy, Debug, Default)]
pub struct KnockPlugin;

/// The catalogue entry of this plugin (`--plugin knock`).
pub fn entry() -> PluginEntry {
    PluginEntry::of::<KnockPlugin>("knock", "the knock_to_floor perturbation")
}

impl Plugin for KnockPlugin {
    fn build(&self, app: &mut App) {
        app.register_perturbation(KnockToFloor);
    }
}
