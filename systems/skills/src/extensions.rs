//! Primitives beyond the 21 of SPEC §3, for the BEHAVIOR-1K states the built-ins cannot reach:
//! FOLD and UNFOLD, a cloth-like object's `folded` / `unfolded` state. They are registered
//! only where asked for ([`register_extensions`]; `dynaplan behavior solve` does), so the
//! registry of episodes, prompts and the schema of chat planners keep the 21 built-ins.

use crate::ops::{self, name};
use crate::primitives::{meta, objs_where, run, unary};
use dynaplan_core::prelude::*;
use dynaplan_core::world::is_cloth;

/// Extension primitive `Fold`.
pub struct Fold;
/// Extension primitive `Unfold`.
pub struct Unfold;

/// Something rests on `o` (a folded cloth must be bare).
fn loaded(ex: &Exec<'_>, o: ObjId) -> Option<ObjId> {
    (0..ex.st.objs.len() as ObjId).find(|&x| x != o && ex.st.on_top(ex.es, x, o))
}

fn fold_candidates(ex: &Exec<'_>, pool: &[Target], out: &mut Vec<Vec<Target>>, fold: bool) {
    unary(
        out,
        objs_where(ex, pool, |o| {
            is_cloth(ex.es, o) && ex.st.st(o).has(flags::FOLDED) != fold
        }),
    );
}

fn set_folded(ex: &mut Exec<'_>, args: &[Target], fold: bool) -> Outcome {
    run(|| {
        let o = ops::obj(ex, args[0])?;
        ops::ability(ex, o, is_cloth(ex.es, o), "cloth-like (foldable)")?;
        ops::touchable(ex, o)?;
        let folded = ex.st.st(o).has(flags::FOLDED);
        ops::precondition(folded != fold, || {
            format!(
                "{} is already {}",
                name(ex, o),
                if fold { "folded" } else { "unfolded" }
            )
        })?;
        if let Some(x) = loaded(ex, o) {
            return Err(Outcome::unmet(
                Unmet::WrongState,
                format!("{} lies on {}; take it off first", name(ex, x), name(ex, o)),
            ));
        }
        ex.st.st_mut(o).set(flags::FOLDED, fold);
        Ok(Outcome::success(format!(
            "{} is {}",
            name(ex, o),
            if fold { "folded" } else { "unfolded" }
        ))
        .with_ticks(3))
    })
}

impl Primitive for Fold {
    meta!(
        "FOLD",
        1,
        "FOLD(object)",
        "fold a cloth-like object (in the hand or within reach, nothing on it)"
    );
    fn candidates(&self, ex: &Exec<'_>, pool: &[Target], out: &mut Vec<Vec<Target>>) {
        fold_candidates(ex, pool, out, true);
    }
    fn execute(&self, ex: &mut Exec<'_>, args: &[Target]) -> Outcome {
        set_folded(ex, args, true)
    }
}

impl Primitive for Unfold {
    meta!(
        "UNFOLD",
        1,
        "UNFOLD(object)",
        "unfold (spread out) a folded cloth-like object"
    );
    fn candidates(&self, ex: &Exec<'_>, pool: &[Target], out: &mut Vec<Vec<Target>>) {
        fold_candidates(ex, pool, out, false);
    }
    fn execute(&self, ex: &mut Exec<'_>, args: &[Target]) -> Outcome {
        set_folded(ex, args, false)
    }
}

/// Register the extension primitives (after the built-ins).
pub fn register_extensions(reg: &mut PrimitiveRegistry) {
    reg.register(Fold);
    reg.register(Unfold);
}
