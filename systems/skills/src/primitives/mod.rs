//! The 21 built-in primitives of SPEC §3, registered through the same public API as plugins,
//! one module per family: [`navigation`], [`handling`], [`state_control`], [`temporal`],
//! [`tools`], [`fluids`] and [`done`].

use crate::ops::Check;
use dynaplan_core::prelude::*;

pub mod done;
pub mod fluids;
pub mod handling;
pub mod navigation;
pub mod state_control;
pub mod temporal;
pub mod tools;

pub use done::Done;
pub use fluids::{FillWith, PourInto, SoakInside, SoakUnder, Spread};
pub use handling::{Grasp, PlaceInside, PlaceOnTop, Release};
pub use navigation::NavigateTo;
pub use state_control::{Close, Open, ToggleOff, ToggleOn};
pub use temporal::{WAIT_FOR_CAP, WAIT_TICKS, Wait, WaitForCooked, WaitForFrozen, WaitForWashed};
pub use tools::{Cut, Wipe, can_remove};

pub(crate) fn run(f: impl FnOnce() -> Check<Outcome>) -> Outcome {
    f().unwrap_or_else(|o| o)
}

pub(crate) fn objs_where(ex: &Exec<'_>, pool: &[Target], f: impl Fn(ObjId) -> bool) -> Vec<ObjId> {
    pool.iter()
        .filter_map(|t| match t {
            Target::Obj(o) if f(*o) => Some(*o),
            _ => None,
        })
        .filter(|&o| (o as usize) < ex.st.objs.len())
        .collect()
}

pub(crate) fn unary(out: &mut Vec<Vec<Target>>, xs: Vec<ObjId>) {
    out.extend(xs.into_iter().map(|o| vec![Target::Obj(o)]));
}

pub(crate) fn binary(out: &mut Vec<Vec<Target>>, xs: &[ObjId], ys: &[ObjId]) {
    for &a in xs {
        for &b in ys {
            if a != b {
                out.push(vec![Target::Obj(a), Target::Obj(b)]);
            }
        }
    }
}

macro_rules! meta {
    ($name:literal, $arity:literal, $sig:literal, $desc:literal) => {
        fn name(&self) -> &'static str {
            $name
        }
        fn arity(&self) -> usize {
            $arity
        }
        fn signature(&self) -> &'static str {
            $sig
        }
        fn description(&self) -> &'static str {
            $desc
        }
    };
}

/// The guard's explanation of an action of this primitive ([`Primitive::justify`]): `x` and `y`
/// are its first two arguments (empty when absent).
macro_rules! justify {
    (|$x:ident, $y:ident| $text:expr) => {
        fn justify(&self, args: &[String]) -> Option<String> {
            let $x = args.first().map(String::as_str).unwrap_or("");
            let $y = args.get(1).map(String::as_str).unwrap_or("");
            Some($text)
        }
    };
}

pub(crate) fn is_movable(ex: &Exec<'_>, o: ObjId) -> bool {
    ex.es.objs[o as usize].kind == ObjKind::Movable
}

pub(crate) use {justify, meta};

/// Register the 21 built-ins.
pub fn register_builtins(reg: &mut PrimitiveRegistry) {
    reg.register(Grasp);
    reg.register(PlaceOnTop);
    reg.register(PlaceInside);
    reg.register(NavigateTo);
    reg.register(Release);
    reg.register(Open);
    reg.register(Close);
    reg.register(ToggleOn);
    reg.register(ToggleOff);
    reg.register(Wait);
    reg.register(WaitForCooked);
    reg.register(WaitForWashed);
    reg.register(WaitForFrozen);
    reg.register(Wipe);
    reg.register(Cut);
    reg.register(SoakUnder);
    reg.register(SoakInside);
    reg.register(FillWith);
    reg.register(PourInto);
    reg.register(Spread);
    reg.register(Done);
}
