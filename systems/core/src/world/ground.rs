//! Grounding entry points: a task in a scene with a seed, retried over seeded draws and a
//! deterministic fallback; and the check that every `:init` literal holds afterwards.

use super::instantiate::ground_once;
use super::{EpisodeStatic, GroundError, SimFacts};
use crate::assets::{Library, SceneSpec, TaskDef};
use crate::nav::NavGrid;
use crate::rng::Rng;
use crate::state::SimState;
use dynaplan_bddl::{Arg, Compiled, Facts, GroundLiteral};
use std::sync::Arc;

/// Ground one combination with a seed, in the scene template as authored.
pub fn ground(
    lib: &Library,
    task_idx: usize,
    scene_idx: usize,
    rng: &mut Rng,
) -> Result<(EpisodeStatic, SimState), GroundError> {
    let nav = lib.template_nav(scene_idx);
    ground_in(lib, task_idx, lib.scenes[scene_idx].clone(), nav, rng)
}

/// Seeded draws a grounding tries before its deterministic fallback.
pub const GROUND_DRAWS: usize = 8;

/// How a grounding attempt chooses fixtures and spots.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Draw {
    /// Seeded: random fixture of the room, random reachable free spot.
    Seeded,
    /// The fallback: the largest fixture of the room (scene order among equals), and the
    /// reachable free spot nearest the middle of the support.
    Authored,
}

/// Ground a task in `scene` (a template or a seeded variant of one) whose free-space grid is
/// `nav`. Task objects are placed first; the scene's clutter then takes free, reachable spots
/// on its fixtures (items of a category the task names are left out, and so is clutter that
/// would break an `:init` literal).
///
/// A draw that leaves an object without a free spot (or breaks an `:init` literal) is retried
/// with the next draws of the same generator, up to [`GROUND_DRAWS`] times, then once with the
/// deterministic placement ([`Draw::Authored`]). When all of them fail, the same draws are
/// tried once more with the packing fallback ([`crate::place::packed`]: movables grown to hold
/// what `:init` puts on or in them, fixtures given the cavity `:init` puts things in), if it
/// changes anything; the error of the last attempt is returned when all of them fail. The
/// first draw is the one a grounding always used, so episodes that grounded before are
/// unchanged.
pub fn ground_in(
    lib: &Library,
    task_idx: usize,
    scene: Arc<SceneSpec>,
    nav: Arc<NavGrid>,
    rng: &mut Rng,
) -> Result<(EpisodeStatic, SimState), GroundError> {
    ground_task(lib, lib.tasks[task_idx].clone(), scene, nav, rng)
}

/// [`ground_in`] for a task that need not be in the library (e.g. a BEHAVIOR activity loaded
/// on its own; see [`crate::synth`]).
pub fn ground_task(
    lib: &Library,
    task: Arc<TaskDef>,
    scene: Arc<SceneSpec>,
    nav: Arc<NavGrid>,
    rng: &mut Rng,
) -> Result<(EpisodeStatic, SimState), GroundError> {
    let mut last: Option<GroundError> = None;
    let mut tries = 0;
    // As authored first; then, if that leaves something without a spot, the packing fallback.
    for pack in [false, true] {
        if pack && !packing_changes(lib, &task) {
            break;
        }
        for draw in [Draw::Seeded; GROUND_DRAWS]
            .into_iter()
            .chain([Draw::Authored])
        {
            tries += 1;
            match ground_once(
                lib,
                task.clone(),
                scene.clone(),
                nav.clone(),
                rng,
                draw,
                pack,
            ) {
                Ok(g) => return Ok(g),
                Err(e) if e.structural => return Err(e.error),
                Err(e) => {
                    last = Some(match last {
                        None => e.error,
                        Some(first) => GroundError {
                            message: format!(
                                "{} ({tries} seeded, deterministic and packed placements failed; first: {})",
                                e.error.message,
                                first.message.split(" (").next().unwrap_or(&first.message)
                            ),
                            ..e.error
                        },
                    })
                }
            }
        }
    }
    Err(last.expect("at least one attempt"))
}

/// Whether the packing fallback would change anything for `task`: a movable grows or gains a
/// cavity, or a fixture holds things inside.
fn packing_changes(lib: &Library, task: &TaskDef) -> bool {
    !crate::place::packed(&task.compiled, &lib.geoms, &lib.kb).is_empty()
        || !crate::place::holds_inside(&task.compiled, &lib.kb).is_empty()
}

/// A failed attempt: `structural` when no other draw can help (unknown synset, no fixture of
/// the category in the room, a placement cycle).
pub(super) struct Attempt {
    pub(super) error: GroundError,
    pub(super) structural: bool,
}

/// Check every init literal against the grounded state; the error names the first that fails.
pub fn verify_init(es: &EpisodeStatic, st: &SimState, c: &Compiled) -> Result<(), String> {
    let facts = SimFacts { st, es };
    for lit in c.init_literals() {
        if lit.predicate == "inroom" && !lit.positive {
            continue;
        }
        let args: Vec<Arg<'_>> = lit.arg_iter().collect();
        if facts.holds(&lit.predicate, &args) != lit.positive {
            return Err(format!(
                "init literal {} (line {}) does not hold after grounding",
                literal_text(lit, c),
                lit.span.line
            ));
        }
    }
    Ok(())
}

pub(super) fn larg<'a>(lit: &'a GroundLiteral, i: usize) -> Option<Arg<'a>> {
    (i < lit.args.len()).then(|| lit.arg(i))
}

/// `(pred a b)` or `(not (pred a b))` with object names.
pub fn literal_text(lit: &GroundLiteral, c: &Compiled) -> String {
    let args: Vec<String> = lit
        .arg_iter()
        .map(|a| match a {
            Arg::Obj(i) => c.object_name(i).to_string(),
            Arg::Word(w) => w.to_string(),
        })
        .collect();
    let atom = format!("({} {})", lit.predicate, args.join(" "));
    if lit.positive {
        atom
    } else {
        format!("(not {atom})")
    }
}
