//! The knowledge base's recipes ([`crate::kb::Recipe`]) bound to one episode, and their firing.
//!
//! A recipe is bound when every input is in the episode (a substance of the task, or objects of
//! the input's synset), some output is (a substance or `future` objects of its synset) and, for
//! a machine or a cooking container, one such vessel is. It fires after a primitive (and
//! after time passed) in a vessel that holds every input substance and has every input object
//! inside, when its condition holds: a mixing tool in or on it (mixing), the machine switched
//! on, the vessel hot enough to cook (heat_cook), the vessel hot with boiling water in it
//! (water cooking). The inputs are used up, the output substances fill the vessel and the
//! output objects come into being inside it (cooked, for heat_cook).

use crate::kb::{DEFAULT_COOK_C, KnowledgeBase, RecipeKind};
pub use crate::model::EpRecipe;
use crate::model::{EpisodeStatic, ObjKind, ObjStatic};
use crate::state::{HOT_C, ObjId, SimState, flags};

fn synset_is(kb: &KnowledgeBase, o: &ObjStatic, synset: &str) -> bool {
    o.synset == synset || kb.resolve(&o.synset) == Some(synset)
}

/// The recipes of `kb` among an episode's objects and substances (see the module doc).
pub fn bind(
    kb: &KnowledgeBase,
    objs: &[ObjStatic],
    substances: &[String],
    future_objs: &[ObjId],
) -> Vec<EpRecipe> {
    let sub = |n: &str| substances.iter().position(|s| s == n).map(|i| i as u8);
    let of = |synset: &str, future: bool| -> Vec<ObjId> {
        (0..objs.len() as ObjId)
            .filter(|o| future_objs.contains(o) == future)
            .filter(|&o| synset_is(kb, &objs[o as usize], synset))
            .collect()
    };
    let mut out = vec![];
    'recipes: for r in kb.recipes() {
        let mut e = EpRecipe {
            name: r.name.clone(),
            kind: r.kind,
            subs_in: 0,
            objs_in: vec![],
            subs_out: 0,
            objs_out: vec![],
            vessels: vec![],
        };
        for (synset, &n) in &r.inputs {
            if let Some(s) = sub(synset) {
                e.subs_in |= 1 << s;
                continue;
            }
            let cands = of(synset, false);
            if cands.is_empty() {
                continue 'recipes;
            }
            e.objs_in.push((cands, n));
        }
        for (synset, &n) in &r.outputs {
            match sub(synset) {
                Some(s) => e.subs_out |= 1 << s,
                None => e
                    .objs_out
                    .extend(of(synset, true).into_iter().take(n as usize)),
            }
        }
        if e.subs_out == 0 && e.objs_out.is_empty() {
            continue;
        }
        if !r.vessels.is_empty() {
            e.vessels = (0..objs.len() as ObjId)
                .filter(|&o| {
                    r.vessels
                        .iter()
                        .any(|v| synset_is(kb, &objs[o as usize], v))
                })
                .collect();
            if e.vessels.is_empty() {
                continue;
            }
        }
        out.push(e);
    }
    out
}

/// Whether `v` can hold the inputs of a recipe that names no vessel.
fn is_vessel(es: &EpisodeStatic, v: ObjId) -> bool {
    let o = &es.objs[v as usize];
    o.abilities.fillable || o.interior.is_some()
}

/// Whether the inputs of `r` are all in `v`: its substances held, enough of each input object
/// inside (as many as the rule asks, or every one the episode has if fewer).
pub fn inputs_in(st: &SimState, es: &EpisodeStatic, r: &EpRecipe, v: ObjId) -> bool {
    let m = st.st(v);
    (m.contains | m.filled) & r.subs_in == r.subs_in
        && r.objs_in.iter().all(|(cands, n)| {
            let want = (*n as usize).min(cands.len());
            let here = cands
                .iter()
                .filter(|&&o| !st.st(o).has(flags::FUTURE) && st.container_of(es, o) == Some(v))
                .count();
            here >= want
        })
}

/// Whether the condition that sets `r` off holds at vessel `v`.
pub fn triggered(st: &SimState, es: &EpisodeStatic, r: &EpRecipe, v: ObjId) -> bool {
    match r.kind {
        RecipeKind::Mixing => (0..st.objs.len() as ObjId).any(|t| {
            t != v
                && es.objs[t as usize].abilities.has("mixingTool")
                && !st.st(t).has(flags::FUTURE)
                && !st.is_held(t)
                && (st.container_of(es, t) == Some(v) || st.support_of(es, t) == Some(v))
        }),
        RecipeKind::Machine => st.st(v).has(flags::TOGGLED_ON),
        RecipeKind::HeatCook => st.st(v).temperature + 1.0 >= DEFAULT_COOK_C,
        RecipeKind::WaterCook => st.st(v).temperature >= HOT_C,
    }
}

/// The vessels `r` may happen in.
pub fn vessels<'a>(es: &'a EpisodeStatic, r: &'a EpRecipe) -> impl Iterator<Item = ObjId> + 'a {
    let any = r.vessels.is_empty();
    let all = (0..es.objs.len() as ObjId).filter(move |&v| any && is_vessel(es, v));
    r.vessels.iter().copied().chain(all)
}

/// Fire every recipe whose inputs are together in a vessel that sets it off; returns what came
/// into being (for an outcome message), empty when nothing fired.
pub fn apply(st: &mut SimState, es: &EpisodeStatic) -> Vec<String> {
    let mut made = vec![];
    for r in &es.transitions.recipes {
        let fire = vessels(es, r).find(|&v| {
            es.objs[v as usize].kind != ObjKind::Floor
                && !st.st(v).has(flags::FUTURE)
                && inputs_in(st, es, r, v)
                && triggered(st, es, r, v)
        });
        if let Some(v) = fire {
            made.push(fire_in(st, es, r, v));
        }
    }
    made
}

fn fire_in(st: &mut SimState, es: &EpisodeStatic, r: &EpRecipe, v: ObjId) -> String {
    for (cands, n) in &r.objs_in {
        let used: Vec<ObjId> = cands
            .iter()
            .copied()
            .filter(|&o| !st.st(o).has(flags::FUTURE) && st.container_of(es, o) == Some(v))
            .take(*n as usize)
            .collect();
        for o in used {
            crate::transition::consume(st, o);
        }
    }
    let m = st.st_mut(v);
    m.contains &= !r.subs_in;
    m.filled &= !r.subs_in;
    m.contains |= r.subs_out;
    for &o in &r.objs_out {
        if !st.st(o).has(flags::FUTURE) {
            continue;
        }
        st.st_mut(o).set(flags::FUTURE, false);
        if r.kind == RecipeKind::HeatCook {
            st.st_mut(o).set(flags::COOKED, true);
        }
        let spot = crate::place::free_spots(st, es, v, o, true)
            .into_iter()
            .next();
        let at = st.objs[v as usize].pose;
        st.objs[o as usize].pose = spot.unwrap_or(at);
    }
    format!("{} is made in {}", r.name, es.objs[v as usize].name)
}
