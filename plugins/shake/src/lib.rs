//! Example extension with both kinds of plugin content, written against `dynaplan::prelude`
//! only: a `SHAKE(object)` primitive and a `dust_settles` perturbation that makes it useful.
//!
//! - `dust_settles` (environment level, stage `Before`): dust settles on a task object that
//!   lies out in the open (a movable task object, not in the hand, not inside a container),
//!   when the episode has a dust substance and the object is not dusty yet. The planner is
//!   not told; it sees the object covered the next time it looks at it.
//! - `SHAKE(object)`: shake the held object; loose particles on it (dust, crumbs, lint, sand,
//!   ash, hair) fall off, so it is no longer covered by them. Liquids and stains stay (they
//!   need `WIPE`). It fails when the object is not in the hand or has nothing loose on it.
//!
//! The binary offers the plugin as `--plugin shake` through one catalogue line
//! (`.with(dynaplan_plugin_shake::entry())`); the perturbation is enabled like every opt-in
//! type, e.g. `enabled_types: []` (all registered types) in a `--perturb` file.

use dynaplan::prelude::*;

/// The `noise_type` of the perturbation.
pub const DUST_SETTLES: &str = "dust_settles";

/// Lemmas (synset names before the first dot) of the loose particles `SHAKE` removes.
pub const LOOSE_PARTICLES: [&str; 6] = ["dust", "crumb", "lint", "sand", "ash", "hair"];

fn lemma(synset: &str) -> &str {
    synset.split('.').next().unwrap_or(synset)
}

/// The substance bits of the episode that are loose particles.
pub fn loose_mask(es: &EpisodeStatic) -> u16 {
    es.substances
        .iter()
        .enumerate()
        .filter(|(_, s)| LOOSE_PARTICLES.contains(&lemma(s)))
        .fold(0, |m, (i, _)| m | 1 << i)
}

/// The substance index of the episode's dust, if it has one.
pub fn dust_index(es: &EpisodeStatic) -> Option<u8> {
    es.substances
        .iter()
        .position(|s| lemma(s) == "dust")
        .map(|i| i as u8)
}

/// `SHAKE(object)`.
pub struct Shake;

impl Primitive for Shake {
    fn name(&self) -> &'static str {
        "SHAKE"
    }
    fn arity(&self) -> usize {
        1
    }
    fn signature(&self) -> &'static str {
        "SHAKE(object)"
    }
    fn description(&self) -> &'static str {
        "shake the held object so loose dust, crumbs or sand fall off it"
    }
    fn justify(&self, args: &[String]) -> Option<String> {
        let o = args.first()?;
        Some(format!("{o} is in the hand and has loose dust on it"))
    }
    fn candidates(&self, ex: &Exec<'_>, _pool: &[Target], out: &mut Vec<Vec<Target>>) {
        if let Some(o) = ex.st.robot.held
            && ex.st.st(o).covered & loose_mask(ex.es) != 0
        {
            out.push(vec![Target::Obj(o)]);
        }
    }
    fn execute(&self, ex: &mut Exec<'_>, args: &[Target]) -> Outcome {
        let r = (|| {
            let o = ops::obj(ex, args[0])?;
            ops::holding(ex, o, "object to shake")?;
            let loose = ex.st.st(o).covered & loose_mask(ex.es);
            ops::precondition(loose != 0, || {
                format!("{} has nothing loose on it to shake off", ops::name(ex, o))
            })?;
            ex.st.st_mut(o).covered &= !loose;
            Ok(Outcome::success(format!("shook {} clean", ops::name(ex, o))).with_ticks(2))
        })();
        r.unwrap_or_else(|o| o)
    }
}

/// Whether dust can settle on `o` now: a movable task object in the open (not held, not in
/// a container) that is not dusty yet.
pub fn dust_can_settle(es: &EpisodeStatic, st: &SimState, o: ObjId, dust: u8) -> bool {
    let s = &es.objs[o as usize];
    s.task_object
        && s.kind == ObjKind::Movable
        && !st.is_held(o)
        && st.container_of(es, o).is_none()
        && st.st(o).covered & (1 << dust) == 0
}

/// The `dust_settles` perturbation type.
#[derive(Clone, Copy, Debug, Default)]
pub struct DustSettles;

impl Perturbation for DustSettles {
    fn name(&self) -> &'static str {
        DUST_SETTLES
    }
    fn level(&self) -> PerturbLevel {
        PerturbLevel::Environment
    }
    fn stage(&self) -> PerturbStage {
        PerturbStage::Before
    }
    fn candidates(&self, cx: &PerturbCx) -> Vec<Params> {
        let Some(dust) = dust_index(cx.es) else {
            return vec![];
        };
        (0..cx.es.objs.len() as ObjId)
            .filter(|&o| dust_can_settle(cx.es, cx.st, o, dust))
            .map(|o| Params::from([("object".to_string(), cx.name(o).to_string())]))
            .collect()
    }
    fn apply(&self, cx: &PerturbCx, params: &Params, _rng: &mut Rng) -> Option<(Effect, String)> {
        let dust = dust_index(cx.es)?;
        let name = params.get("object")?;
        let o = (0..cx.es.objs.len() as ObjId).find(|&o| cx.name(o) == name)?;
        // The world may have changed since the candidate was listed.
        if !dust_can_settle(cx.es, cx.st, o, dust) {
            return None;
        }
        let mut st = cx.st.clone();
        st.st_mut(o).covered |= 1 << dust;
        Some((Effect::World(st), format!("dust settled on {name}")))
    }
}

/// Adds `SHAKE` and `dust_settles` to the app's registries.
#[derive(Clone, Copy, Debug, Default)]
pub struct ShakePlugin;

impl Plugin for ShakePlugin {
    fn build(&self, app: &mut App) {
        app.register_primitive(Shake);
        app.register_perturbation(DustSettles);
    }
}

/// The catalogue entry of this plugin (`--plugin shake`).
pub fn entry() -> PluginEntry {
    PluginEntry::of::<ShakePlugin>(
        "shake",
        "the SHAKE(object) primitive and the dust_settles perturbation",
    )
}
