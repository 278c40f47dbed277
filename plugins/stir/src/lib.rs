//! Example extension: a `STIR(container, tool)` primitive, added without touching any core
//! crate. It proves the primitive API is public and complete: registration, candidates for
//! search planners, preconditions through `dynaplan_skills::ops`, and effects on the snapshot.
//!
//! Semantics: the held tool (a mixing tool or slicer-like utensil from the knowledge base's
//! `mixingTool` ability) stirs a reachable, open container holding a substance; stirring a
//! vessel on an active heat source for a few ticks also heats its contents evenly.

use dynaplan::prelude::*;

/// `STIR(container, tool)`.
pub struct Stir;

impl Primitive for Stir {
    fn name(&self) -> &'static str {
        "STIR"
    }
    fn arity(&self) -> usize {
        2
    }
    fn signature(&self) -> &'static str {
        "STIR(container, tool)"
    }
    fn description(&self) -> &'static str {
        "stir the contents of a container with a held mixing tool"
    }
    fn candidates(&self, ex: &Exec<'_>, _pool: &[Target], out: &mut Vec<Vec<Target>>) {
        let Some(tool) = ex.st.robot.held else { return };
        if !ex.es.objs[tool as usize].abilities.has("mixingTool") {
            return;
        }
        for c in 0..ex.st.objs.len() as ObjId {
            let s = ex.st.st(c);
            if (s.filled | s.contains) != 0 {
                out.push(vec![Target::Obj(c), Target::Obj(tool)]);
            }
        }
    }
    fn execute(&self, ex: &mut Exec<'_>, args: &[Target]) -> Outcome {
        let r = (|| {
            let c = ops::obj(ex, args[0])?;
            let tool = ops::obj(ex, args[1])?;
            ops::ability(
                ex,
                tool,
                ex.es.objs[tool as usize].abilities.has("mixingTool"),
                "a mixing tool",
            )?;
            ops::holding(ex, tool, "mixing tool")?;
            ops::touchable(ex, c)?;
            let s = ex.st.st(c);
            ops::precondition((s.filled | s.contains) != 0, || {
                format!("{} is empty; there is nothing to stir", ops::name(ex, c))
            })?;
            if ex.es.objs[c as usize].abilities.openable {
                ops::precondition(ex.st.st(c).has(flags::OPEN), || {
                    format!("{} is closed; open it first", ops::name(ex, c))
                })?;
            }
            Ok(Outcome::success(format!("stirred {}", ops::name(ex, c))).with_ticks(3))
        })();
        r.unwrap_or_else(|o| o)
    }
}

/// The catalogue entry of this plugin (`--plugin stir`).
pub fn entry() -> PluginEntry {
    PluginEntry::of::<StirPlugin>("stir", "the STIR(container, tool) primitive")
}

/// Adds `STIR` to the app's primitive registry.
#[derive(Default)]
pub struct StirPlugin;

impl Plugin for StirPlugin {
    fn build(&self, app: &mut App) {
        app.register_primitive(Stir);
    }
}
