//! From a planner context (SPEC §4 JSON) to the model's input tokens.
//!
//! Only fields of the context are read, and every one of them is optional: a missing or
//! differently shaped field contributes no token instead of an error. The sequence is
//!
//! 1. `CLS` (carries the task instruction's words),
//! 2. one `OBJ` token per `object_list` entry, in list order (the argument pointers score these
//!    positions; an entry's slot id is its list index, so every later mention of the object
//!    carries the same slot embedding),
//! 3. `GOAL` atoms of the BDDL goal (`(pred a b)`, negation as a word),
//! 4. `HIST` steps of `execution_history_tail` (primitive, status, reason, age, argument slots),
//! 5. `HAND` (the held object), `AGENT` (the room the scene graph puts the robot in),
//! 6. `REL` scene-graph relations touching a task object (at most [`MAX_RELATIONS`]),
//! 7. `SAFETY` obligations (the primitive they apply to and its target slot).
//!
//! Words are lower-case alphanumeric pieces of names and values (`apple.n.01_1` → `apple`);
//! digits and synset markers are dropped, so instance identity lives in the slot ids.

use serde_json::Value;
use std::collections::BTreeSet;

/// Flags per token (a small dense vector projected into the embedding).
pub const NUM_FLAGS: usize = 16;
/// Words kept per token (the rest are dropped).
pub const MAX_WORDS: usize = 12;
/// Relation tokens kept per context.
pub const MAX_RELATIONS: usize = 40;
/// History steps read from the tail (the newest ones).
pub const MAX_HISTORY: usize = 8;

/// Objects a context may list in `object_list`: attention memory grows with the square of
/// the token count, so `serve` answers a larger context with 422 and `train` refuses it.
pub const MAX_OBJECTS: usize = 512;
/// Tokens a context may encode to (the same bound for the other token kinds, e.g. goal atoms).
pub const MAX_TOKENS: usize = 1024;

/// Whether a context is within [`MAX_OBJECTS`] and [`MAX_TOKENS`]; the reason when not.
pub fn check_bounds(ctx: &Value) -> Result<(), String> {
    encode_bounded(ctx).map(|_| ())
}

/// [`encode`], refusing a context over [`MAX_OBJECTS`] (before encoding) or [`MAX_TOKENS`].
pub fn encode_bounded(ctx: &Value) -> Result<Encoded, String> {
    let n = ctx["object_list"].as_array().map_or(0, Vec::len);
    if n > MAX_OBJECTS {
        return Err(format!(
            "the context lists {n} objects in `object_list`; DynaPlanner-small accepts at most {MAX_OBJECTS}"
        ));
    }
    let e = encode(ctx);
    let t = e.tokens.len();
    if t > MAX_TOKENS {
        return Err(format!(
            "the context encodes to {t} tokens; DynaPlanner-small accepts at most {MAX_TOKENS}"
        ));
    }
    Ok(e)
}

/// Token kinds (embedding rows).
pub mod kind {
    pub const CLS: u32 = 0;
    pub const OBJ: u32 = 1;
    pub const GOAL: u32 = 2;
    pub const HIST: u32 = 3;
    pub const HAND: u32 = 4;
    pub const AGENT: u32 = 5;
    pub const REL: u32 = 6;
    pub const SAFETY: u32 = 7;
    pub const COUNT: usize = 8;
}

/// One input token before vocabulary lookup.
#[derive(Clone, Debug, PartialEq)]
pub struct Token {
    pub kind: u32,
    pub words: Vec<String>,
    /// Object slots (0 = none, i + 1 = `object_list[i]`).
    pub slots: [u32; 2],
    pub flags: [f32; NUM_FLAGS],
}

impl Token {
    fn new(kind: u32) -> Self {
        Self {
            kind,
            words: vec![],
            slots: [0, 0],
            flags: [0.0; NUM_FLAGS],
        }
    }
}

/// A context as tokens; `objects` is its `object_list` (tokens 1..=objects.len() are theirs).
#[derive(Clone, Debug, PartialEq)]
pub struct Encoded {
    pub objects: Vec<String>,
    pub tokens: Vec<Token>,
}

/// Lower-case alphanumeric pieces of a name or phrase, digits and synset markers dropped.
pub fn words(s: &str) -> Vec<String> {
    s.split(|c: char| !c.is_ascii_alphanumeric())
        .filter(|w| !w.is_empty() && !w.chars().all(|c| c.is_ascii_digit()) && *w != "n")
        .map(|w| w.to_ascii_lowercase())
        .collect()
}

/// An action string `NAME(a, b)` as (primitive, args).
pub fn parse_action(s: &str) -> (String, Vec<String>) {
    let s = s.trim();
    match (s.find('('), s.rfind(')')) {
        (Some(o), Some(c)) if c > o => {
            let args = s[o + 1..c]
                .split(',')
                .map(|a| a.trim().to_string())
                .filter(|a| !a.is_empty())
                .collect();
            (s[..o].trim().to_ascii_uppercase(), args)
        }
        _ => (s.to_ascii_uppercase(), vec![]),
    }
}

fn str_list(v: &Value) -> Vec<String> {
    v.as_array()
        .map(|a| {
            a.iter()
                .filter_map(|x| x.as_str().map(str::to_string))
                .collect()
        })
        .unwrap_or_default()
}

/// Atoms `(pred args...)` of a BDDL expression, each with whether it sits under a `not`.
fn goal_atoms(bddl: &str) -> Vec<(bool, Vec<String>)> {
    // Tokenise into parens and symbols, then walk with a stack of open lists.
    let mut toks = vec![];
    let mut cur = String::new();
    for c in bddl.chars() {
        if c == '(' || c == ')' || c.is_whitespace() {
            if !cur.is_empty() {
                toks.push(std::mem::take(&mut cur));
            }
            if c != ' ' && !c.is_whitespace() {
                toks.push(c.to_string());
            }
        } else {
            cur.push(c);
        }
    }
    if !cur.is_empty() {
        toks.push(cur);
    }
    let mut out = vec![];
    let mut stack: Vec<(Vec<String>, bool)> = vec![]; // (symbols, has a nested list)
    for t in toks {
        match t.as_str() {
            "(" => {
                if let Some(top) = stack.last_mut() {
                    top.1 = true;
                }
                stack.push((vec![], false));
            }
            ")" => {
                let Some((syms, nested)) = stack.pop() else {
                    continue;
                };
                if !nested && !syms.is_empty() {
                    let negated = stack
                        .last()
                        .is_some_and(|(s, _)| s.first().is_some_and(|h| h == "not"));
                    out.push((negated, syms));
                }
            }
            _ => {
                if let Some(top) = stack.last_mut() {
                    top.0.push(t);
                }
            }
        }
    }
    out
}

fn push_words(t: &mut Token, ws: impl IntoIterator<Item = String>) {
    for w in ws {
        if t.words.len() < MAX_WORDS {
            t.words.push(w);
        }
    }
}

/// What the tokens of a context are built from: its object list (slot `i + 1` is object `i`)
/// and the facts about them gathered from the other fields.
struct Facts<'a> {
    objects: Vec<String>,
    nearby: BTreeSet<String>,
    held: Option<String>,
    atoms: Vec<(bool, Vec<String>)>,
    in_goal: BTreeSet<u32>,
    /// The last [`MAX_HISTORY`] steps of the history tail, oldest first.
    tail: Vec<&'a Value>,
    now_step: u64,
    /// `in_view_now` (the compact encoding's list of what is in view at `current_step`, whose
    /// scene-graph entries have no `last_seen_step`) and that step.
    in_view: (BTreeSet<String>, Option<u64>),
    /// The last step's arguments and whether it failed.
    last: Option<(Vec<String>, bool)>,
    in_history: BTreeSet<u32>,
    agent_room: Option<String>,
    sg_objects: Vec<&'a Value>,
    relations: Vec<Vec<String>>,
    in_relation: BTreeSet<u32>,
    obligations: Vec<(String, Vec<String>)>,
    in_safety: BTreeSet<u32>,
}

impl<'a> Facts<'a> {
    fn of(ctx: &'a Value) -> Self {
        let objects = str_list(&ctx["object_list"]);
        let slot = |name: &str| slot_in(&objects, name);
        let nearby: BTreeSet<String> = str_list(&ctx["nearby_task_objects"]).into_iter().collect();
        let held = ctx["current_hand_state"]["holding"]
            .as_str()
            .map(str::to_string);
        let goal = ctx["goal_condition"]["bddl"].as_str().unwrap_or_default();
        let atoms = goal_atoms(goal);
        let in_goal: BTreeSet<u32> = atoms
            .iter()
            .flat_map(|(_, s)| s.iter().map(|x| slot(x)))
            .filter(|&s| s > 0)
            .collect();
        let tail: Vec<&Value> = ctx["execution_history_tail"]
            .as_array()
            .map(|a| a.iter().collect())
            .unwrap_or_default();
        let tail = tail[tail.len().saturating_sub(MAX_HISTORY)..].to_vec();
        let now_step = tail.last().and_then(|s| s["step"].as_u64()).unwrap_or(0) + 1;
        let last = tail.last().map(|s| {
            let (_, args) = parse_action(s["action"].as_str().unwrap_or_default());
            let failed = s["status"].as_str().is_some_and(|x| x == "Failure");
            (args, failed)
        });
        let in_history: BTreeSet<u32> = tail
            .iter()
            .flat_map(|s| parse_action(s["action"].as_str().unwrap_or_default()).1)
            .map(|a| slot(&a))
            .filter(|&s| s > 0)
            .collect();
        let sg = &ctx["scene_graph"];
        let agent_room = sg["agent"]["room"].as_str().map(str::to_string);
        let sg_objects: Vec<&Value> = sg["objects"]
            .as_array()
            .map(|a| a.iter().collect())
            .unwrap_or_default();
        let relations: Vec<Vec<String>> = sg["relations"]
            .as_array()
            .map(|a| a.iter().map(str_list).filter(|r| r.len() == 3).collect())
            .unwrap_or_default();
        let in_relation: BTreeSet<u32> = relations
            .iter()
            .flat_map(|r| [slot(&r[0]), slot(&r[2])])
            .filter(|&s| s > 0)
            .collect();
        let obligations: Vec<(String, Vec<String>)> = ctx["process_safety_obligations"]
            .as_array()
            .map(|a| {
                a.iter()
                    .map(|o| parse_action(o["applies_to"].as_str().unwrap_or_default()))
                    .collect()
            })
            .unwrap_or_default();
        let in_safety: BTreeSet<u32> = obligations
            .iter()
            .flat_map(|(_, a)| a.iter().map(|x| slot(x)))
            .filter(|&s| s > 0)
            .collect();
        Self {
            objects,
            nearby,
            held,
            atoms,
            in_goal,
            tail,
            now_step,
            in_view: (
                str_list(&ctx["in_view_now"]).into_iter().collect(),
                ctx["current_step"].as_u64(),
            ),
            last,
            in_history,
            agent_room,
            sg_objects,
            relations,
            in_relation,
            obligations,
            in_safety,
        }
    }

    /// The slot of object `name` (0: not in the object list).
    fn slot(&self, name: &str) -> u32 {
        slot_in(&self.objects, name)
    }
}

/// The slot of `name` in `objects` (`?x` and padding ignored; 0: not there).
fn slot_in(objects: &[String], name: &str) -> u32 {
    let n = name.trim().trim_start_matches('?');
    objects
        .iter()
        .position(|o| o == n)
        .map_or(0, |i| i as u32 + 1)
}

/// Encode a context. Never fails: unknown shapes give fewer tokens.
pub fn encode(ctx: &Value) -> Encoded {
    let f = Facts::of(ctx);
    let mut tokens = vec![];
    // CLS: the instruction.
    let mut cls = Token::new(kind::CLS);
    push_words(
        &mut cls,
        words(ctx["task_instruction"].as_str().unwrap_or_default()),
    );
    cls.flags[0] = 1.0;
    tokens.push(cls);
    for (i, name) in f.objects.iter().enumerate() {
        tokens.push(obj_token(ctx, &f, i, name));
    }
    for (negated, syms) in &f.atoms {
        tokens.push(goal_token(&f, *negated, syms));
    }
    // HIST steps, oldest first; age 0 = the last step.
    let n = f.tail.len();
    for (i, s) in f.tail.iter().enumerate() {
        tokens.push(hist_token(&f, n - 1 - i, s));
    }
    // HAND and AGENT.
    let mut t = Token::new(kind::HAND);
    match f.held.as_deref() {
        Some(h) => {
            t.slots[0] = f.slot(h);
            push_words(&mut t, words(h));
            t.flags[0] = 1.0;
        }
        None => push_words(&mut t, ["hand_empty".to_string()]),
    }
    tokens.push(t);
    if let Some(room) = &f.agent_room {
        let mut t = Token::new(kind::AGENT);
        push_words(&mut t, words(room).into_iter().map(|w| format!("room_{w}")));
        tokens.push(t);
    }

    // REL triples touching a task object.
    for r in f
        .relations
        .iter()
        .filter(|r| f.slot(&r[0]) > 0 || f.slot(&r[2]) > 0)
        .take(MAX_RELATIONS)
    {
        let mut t = Token::new(kind::REL);
        push_words(&mut t, [format!("rel_{}", r[1].to_lowercase())]);
        for (k, x) in [&r[0], &r[2]].into_iter().enumerate() {
            t.slots[k] = f.slot(x);
            if t.slots[k] == 0 {
                push_words(&mut t, words(x));
            }
        }
        tokens.push(t);
    }

    // SAFETY obligations.
    for (prim, args) in &f.obligations {
        let mut t = Token::new(kind::SAFETY);
        push_words(&mut t, [format!("prim_{prim}")]);
        if let Some(a) = args.first() {
            t.slots[0] = f.slot(a);
        }
        tokens.push(t);
    }

    Encoded {
        objects: f.objects,
        tokens,
    }
}

/// The OBJ token of object `i`: its words and abilities, its scene-graph states, and flags
/// for what the other fields say about it.
fn obj_token(ctx: &Value, f: &Facts, i: usize, name: &str) -> Token {
    let s = i as u32 + 1;
    let mut t = Token::new(kind::OBJ);
    t.slots = [s, 0];
    push_words(&mut t, words(name));
    let abilities = str_list(&ctx["object_abilities"][name]);
    push_words(
        &mut t,
        abilities.iter().map(|a| format!("ab_{}", a.to_lowercase())),
    );
    let node = f
        .sg_objects
        .iter()
        .find(|o| o["name"].as_str() == Some(name));
    if let Some(node) = node {
        t.flags[2] = 1.0;
        if let Some(states) = node["states"].as_object() {
            for (k, v) in states {
                let w = match v {
                    Value::Bool(b) => format!("st_{}_{}", k.to_lowercase(), *b as u8),
                    Value::Array(a) if !a.is_empty() => {
                        let sub = a
                            .first()
                            .and_then(|x| x.as_str())
                            .map(|x| words(x).join("_"))
                            .unwrap_or_default();
                        format!("st_{}_{}", k.to_lowercase(), sub)
                    }
                    _ => continue,
                };
                push_words(&mut t, [w]);
            }
        }
        if let (Some(r), Some(a)) = (node["room"].as_str(), f.agent_room.as_deref()) {
            t.flags[9] = (r == a) as u8 as f32;
        }
        let in_view = f.in_view.0.contains(name).then_some(f.in_view.1).flatten();
        if let Some(seen) = node["last_seen_step"].as_u64().or(in_view) {
            t.flags[8] = ((f.now_step.saturating_sub(seen)) as f32 / 10.0).min(1.0);
        }
    }
    t.flags[0] = f.nearby.contains(name) as u8 as f32;
    t.flags[1] = (f.held.as_deref() == Some(name)) as u8 as f32;
    t.flags[3] = f.in_goal.contains(&s) as u8 as f32;
    if let Some((args, failed)) = &f.last {
        let hit = args.iter().any(|a| f.slot(a) == s);
        t.flags[4] = hit as u8 as f32;
        t.flags[5] = (hit && *failed) as u8 as f32;
    }
    t.flags[6] = f.in_history.contains(&s) as u8 as f32;
    t.flags[7] = abilities.iter().any(|a| a == "substance") as u8 as f32;
    t.flags[10] = f.in_relation.contains(&s) as u8 as f32;
    t.flags[11] = f.in_safety.contains(&s) as u8 as f32;
    t
}

/// The GOAL token of one goal atom.
fn goal_token(f: &Facts, negated: bool, syms: &[String]) -> Token {
    let mut t = Token::new(kind::GOAL);
    let mut k = 0;
    if negated {
        push_words(&mut t, ["not".to_string()]);
    }
    for (j, s) in syms.iter().enumerate() {
        let sl = f.slot(s);
        if sl > 0 && k < 2 {
            t.slots[k] = sl;
            k += 1;
        } else if j == 0 {
            push_words(&mut t, [format!("pred_{}", s.to_lowercase())]);
        } else {
            push_words(&mut t, words(s));
        }
    }
    t
}

/// The HIST token of one history step, `age` steps before the last.
fn hist_token(f: &Facts, age: usize, s: &Value) -> Token {
    let mut t = Token::new(kind::HIST);
    let (prim, args) = parse_action(s["action"].as_str().unwrap_or_default());
    push_words(
        &mut t,
        [format!(
            "prim_{}",
            if prim.is_empty() { "none" } else { &prim }
        )],
    );
    if let Some(st) = s["status"].as_str() {
        push_words(&mut t, [format!("status_{}", st.to_lowercase())]);
    }
    if let Some(r) = s["reason"].as_str() {
        push_words(&mut t, [format!("reason_{}", r.to_lowercase())]);
    }
    for (k, a) in args.iter().take(2).enumerate() {
        t.slots[k] = f.slot(a);
        if t.slots[k] == 0 {
            push_words(&mut t, words(a));
        }
    }
    t.flags[age.min(MAX_HISTORY - 1)] = 1.0;
    let st = s["status"].as_str().unwrap_or_default();
    t.flags[8] = (st == "Success") as u8 as f32;
    t.flags[9] = (st == "Failure") as u8 as f32;
    t.flags[10] = (st == "DegradedSuccess") as u8 as f32;
    let msg = s["message"]
        .as_str()
        .unwrap_or_default()
        .to_ascii_lowercase();
    t.flags[11] = msg.contains("inject") as u8 as f32;
    t
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn words_drop_digits_and_synset_markers() {
        assert_eq!(words("apple.n.01_1"), vec!["apple"]);
        assert_eq!(words("Boil the WATER"), vec!["boil", "the", "water"]);
    }

    #[test]
    fn goal_atoms_mark_negation() {
        let a = goal_atoms("(and (open fridge.n.01_1) (not (toggled_on stove.n.01_1)))");
        assert_eq!(
            a,
            vec![
                (false, vec!["open".into(), "fridge.n.01_1".into()]),
                (true, vec!["toggled_on".into(), "stove.n.01_1".into()]),
            ]
        );
    }

    #[test]
    fn empty_and_odd_contexts_encode_without_panic() {
        let e = encode(&json!({}));
        assert!(e.objects.is_empty());
        assert_eq!(e.tokens[0].kind, kind::CLS);
        let e = encode(&json!({"object_list": "not a list", "scene_graph": 3}));
        assert!(e.objects.is_empty());
    }

    #[test]
    fn objects_come_first_and_history_points_at_slots() {
        let ctx = json!({
            "task_instruction": "Put the apple in the fridge",
            "object_list": ["apple.n.01_1", "fridge.n.01_1"],
            "nearby_task_objects": ["apple.n.01_1"],
            "current_hand_state": {"holding": null},
            "execution_history_tail": [
                {"step": 1, "action": "GRASP(apple.n.01_1)", "status": "Failure",
                 "reason": "OUT_OF_RANGE", "message": "too far"}
            ],
        });
        let e = encode(&ctx);
        assert_eq!(e.tokens[1].kind, kind::OBJ);
        assert_eq!(e.tokens[1].slots[0], 1);
        assert_eq!(e.tokens[1].flags[0], 1.0, "nearby");
        assert_eq!(e.tokens[1].flags[5], 1.0, "failed in the last step");
        assert_eq!(e.tokens[2].flags[5], 0.0);
        let h = e.tokens.iter().find(|t| t.kind == kind::HIST).unwrap();
        assert_eq!(h.slots, [1, 0]);
        assert!(h.words.contains(&"reason_out_of_range".to_string()));
    }
}
