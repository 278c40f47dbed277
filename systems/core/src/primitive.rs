//! Primitives: the public extension point for skills. The 21 built-ins of `dynaplan_skills` and
//! any plugin's primitives register through [`PrimitiveRegistry`] the same way.

use crate::model::EpisodeStatic;
use crate::state::{ObjId, SimState};
use bevy_ecs::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::sync::Arc;

/// Execution status of a step (SPEC §3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Status {
    Success,
    DegradedSuccess,
    Failure,
}

/// Failure reasons (SPEC §3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "SCREAMING_SNAKE_CASE")]
pub enum Reason {
    InvalidAction,
    ParseError,
    /// The agent's output was cut at its token limit before it held a usable action (a
    /// reasoning model that used its budget thinking, or a limit too low for the answer).
    Truncated,
    Precondition,
    Affordance,
    OutOfRange,
    NavFailed,
    SamplingFailed,
    ExecutionFailed,
    PostconditionFailed,
    PrematureDone,
}

impl Reason {
    pub fn as_str(&self) -> &'static str {
        match self {
            Reason::InvalidAction => "INVALID_ACTION",
            Reason::ParseError => "PARSE_ERROR",
            Reason::Truncated => "TRUNCATED",
            Reason::Precondition => "PRECONDITION",
            Reason::Affordance => "AFFORDANCE",
            Reason::OutOfRange => "OUT_OF_RANGE",
            Reason::NavFailed => "NAV_FAILED",
            Reason::SamplingFailed => "SAMPLING_FAILED",
            Reason::ExecutionFailed => "EXECUTION_FAILED",
            Reason::PostconditionFailed => "POSTCONDITION_FAILED",
            Reason::PrematureDone => "PREMATURE_DONE",
        }
    }
}

/// Which precondition of a primitive was not met (the structured code behind a PRECONDITION
/// failure, for the evaluator's error taxonomy; the planner reads only the message).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Unmet {
    /// The target is out of the robot's reach (reason OUT_OF_RANGE).
    OutOfReach,
    /// The target, or the container it is in, is closed.
    Closed,
    /// The hand already holds something (or holds the destination).
    HandFull,
    /// The hand does not hold what the primitive needs.
    NotHeld,
    /// Any other state the primitive needs (already open, not dirty, not on a heat source...).
    WrongState,
}

impl Unmet {
    pub const ALL: [Unmet; 5] = [
        Self::OutOfReach,
        Self::Closed,
        Self::HandFull,
        Self::NotHeld,
        Self::WrongState,
    ];

    pub fn as_str(&self) -> &'static str {
        match self {
            Self::OutOfReach => "out_of_reach",
            Self::Closed => "closed",
            Self::HandFull => "hand_full",
            Self::NotHeld => "not_held",
            Self::WrongState => "wrong_state",
        }
    }
}

/// The relation a placement must still satisfy after physics settles it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Relation {
    OnTop(ObjId, ObjId),
    Inside(ObjId, ObjId),
}

/// Result of executing a primitive.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    pub status: Status,
    pub reason: Option<Reason>,
    pub message: String,
    /// The precondition a PRECONDITION failure did not meet (None: not a precondition failure,
    /// or one whose primitive gives no code: counted as `wrong_state`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unmet: Option<Unmet>,
    /// Objects whose pose the primitive set and that physics must settle, with the relation
    /// to check afterwards.
    #[serde(skip)]
    pub settle: Vec<(ObjId, Option<Relation>)>,
    /// An accepted DONE.
    pub done: bool,
    /// Time the primitive took, in ticks (the engine advances the world clock by this).
    pub ticks: u32,
}

impl Outcome {
    pub fn success(message: impl Into<String>) -> Self {
        Self {
            status: Status::Success,
            reason: None,
            message: message.into(),
            unmet: None,
            settle: vec![],
            done: false,
            ticks: 1,
        }
    }
    pub fn degraded(message: impl Into<String>) -> Self {
        Self {
            status: Status::DegradedSuccess,
            ..Self::success(message)
        }
    }
    pub fn fail(reason: Reason, message: impl Into<String>) -> Self {
        Self {
            status: Status::Failure,
            reason: Some(reason),
            ..Self::success(message)
        }
    }
    /// A PRECONDITION failure with its structured code.
    pub fn unmet(unmet: Unmet, message: impl Into<String>) -> Self {
        Self {
            unmet: Some(unmet),
            ..Self::fail(Reason::Precondition, message)
        }
    }
    pub fn with_settle(mut self, obj: ObjId, rel: Option<Relation>) -> Self {
        self.settle.push((obj, rel));
        self
    }
    pub fn with_ticks(mut self, ticks: u32) -> Self {
        self.ticks = ticks;
        self
    }
    pub fn is_ok(&self) -> bool {
        self.status != Status::Failure
    }
}

/// An argument after name resolution: an object of the episode or a substance.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Target {
    Obj(ObjId),
    Substance(u8),
}

/// How much of the world a primitive execution realises.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ExecMode {
    /// Poses are set analytically; no physics settles them (search, symbolic benchmarks).
    Symbolic,
    /// Poses are set and then settled by the physics stage.
    Physical,
}

/// What a primitive executes against: one episode's snapshot and its static data.
pub struct Exec<'a> {
    pub st: &'a mut SimState,
    pub es: &'a EpisodeStatic,
    pub mode: ExecMode,
}

/// A high-level skill. Implement this and register it with [`RegisterPrimitive`].
pub trait Primitive: Send + Sync + 'static {
    /// Upper-case name, e.g. `GRASP`.
    fn name(&self) -> &'static str;
    /// Argument count.
    fn arity(&self) -> usize;
    /// Signature for prompts, e.g. `GRASP(object)`.
    fn signature(&self) -> &'static str;
    /// One-line description for prompts and `dynaplan list primitives`.
    fn description(&self) -> &'static str;
    /// Why this action (with `args`) is the right next step, in terms the robot could observe
    /// (the guard's explanations of the actions it suggests). `None`: the guard says it is
    /// the next step the scene allows. Every built-in gives one.
    fn justify(&self, _args: &[String]) -> Option<String> {
        None
    }
    /// Argument tuples worth trying from `st` (used by search planners). The default proposes
    /// every tuple over `pool`; override to prune by affordance.
    fn candidates(&self, ex: &Exec<'_>, pool: &[Target], out: &mut Vec<Vec<Target>>) {
        let _ = ex;
        match self.arity() {
            0 => out.push(vec![]),
            1 => out.extend(pool.iter().map(|&a| vec![a])),
            2 => {
                for &a in pool {
                    for &b in pool {
                        if a != b {
                            out.push(vec![a, b]);
                        }
                    }
                }
            }
            _ => {}
        }
    }
    /// Check preconditions and apply effects to the snapshot.
    fn execute(&self, ex: &mut Exec<'_>, args: &[Target]) -> Outcome;
}

/// All registered primitives, in registration order.
#[derive(Resource, Clone, Default)]
pub struct PrimitiveRegistry {
    list: Vec<Arc<dyn Primitive>>,
    by_name: HashMap<&'static str, usize>,
}

impl PrimitiveRegistry {
    /// Add a primitive; a later registration with the same name replaces the earlier one.
    pub fn register(&mut self, p: impl Primitive) {
        let p: Arc<dyn Primitive> = Arc::new(p);
        match self.by_name.get(p.name()) {
            Some(&i) => self.list[i] = p,
            None => {
                self.by_name.insert(p.name(), self.list.len());
                self.list.push(p);
            }
        }
    }
    pub fn get(&self, name: &str) -> Option<&Arc<dyn Primitive>> {
        self.by_name.get(name).map(|&i| &self.list[i])
    }
    pub fn iter(&self) -> impl Iterator<Item = &Arc<dyn Primitive>> {
        self.list.iter()
    }
    pub fn len(&self) -> usize {
        self.list.len()
    }
    pub fn is_empty(&self) -> bool {
        self.list.is_empty()
    }

    /// Resolve names and execute `action`, then advance the world clock by the ticks it took.
    /// Unknown primitives, wrong arity and unknown objects are INVALID_ACTION.
    pub fn run(&self, ex: &mut Exec<'_>, action: &Action) -> Outcome {
        let Some(p) = self.get(&action.primitive) else {
            return Outcome::fail(
                Reason::InvalidAction,
                format!("unknown primitive `{}`", action.primitive),
            )
            .with_ticks(0);
        };
        if action.args.len() != p.arity() {
            return Outcome::fail(
                Reason::InvalidAction,
                format!(
                    "{} takes {} argument(s), got {}",
                    p.signature(),
                    p.arity(),
                    action.args.len()
                ),
            )
            .with_ticks(0);
        }
        let mut args = Vec::with_capacity(action.args.len());
        for a in &action.args {
            match resolve(ex.es, a) {
                Some(t) => args.push(t),
                None => {
                    return Outcome::fail(
                        Reason::InvalidAction,
                        format!("unknown object `{a}`: not in the object list"),
                    )
                    .with_ticks(0);
                }
            }
        }
        let mut out = p.execute(ex, &args);
        crate::thermal::advance(ex.st, ex.es, out.ticks);
        if !ex.es.transitions.recipes.is_empty() {
            let made = crate::recipe::apply(ex.st, ex.es);
            if !made.is_empty() {
                out.message = format!("{}; {}", out.message, made.join("; "));
            }
        }
        out
    }
}

/// A primitive call by name, as planners emit it.
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Action {
    pub primitive: String,
    pub args: Vec<String>,
}

impl Action {
    pub fn new(primitive: &str, args: &[&str]) -> Self {
        Self {
            primitive: primitive.to_string(),
            args: args.iter().map(|s| s.to_string()).collect(),
        }
    }

    /// Parse `NAME(a, b)`; the name is upper-cased. None if it is not of that shape.
    pub fn parse(text: &str) -> Option<Self> {
        let t = text.trim();
        let open = t.find('(')?;
        let close = t.rfind(')')?;
        if close < open {
            return None;
        }
        let name = t[..open].trim();
        if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
            return None;
        }
        let inner = t[open + 1..close].trim();
        let args = if inner.is_empty() {
            vec![]
        } else {
            inner
                .split(',')
                .map(|s| s.trim().trim_matches(|c| c == '"' || c == '\'').to_string())
                .collect()
        };
        Some(Self {
            primitive: name.to_ascii_uppercase(),
            args,
        })
    }
}

impl std::fmt::Display for Action {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}({})", self.primitive, self.args.join(", "))
    }
}

/// Resolve an object or substance name: exact instance name first, then a unique match on the
/// synset or lemma (`rag`, `rag.n.01`).
pub fn resolve(es: &EpisodeStatic, name: &str) -> Option<Target> {
    let name = name.trim().trim_start_matches('?');
    if let Some(&o) = es.by_name.get(name) {
        return Some(Target::Obj(o));
    }
    if let Some(i) = es.substance_names.iter().position(|s| s == name) {
        return Some(Target::Substance(i as u8));
    }
    if let Some(i) = es.substances.iter().position(|s| s == name) {
        return Some(Target::Substance(i as u8));
    }
    let lemma = |s: &str| s.split('.').next().unwrap_or(s).to_string();
    let want = lemma(name).to_ascii_lowercase();
    let mut hits = es
        .objs
        .iter()
        .enumerate()
        .filter(|(_, o)| o.task_object && (o.synset == name || lemma(&o.synset) == want));
    match (hits.next(), hits.next()) {
        (Some((i, _)), None) => return Some(Target::Obj(i as ObjId)),
        (Some(_), Some(_)) => return None,
        _ => {}
    }
    let mut subs = es
        .substances
        .iter()
        .enumerate()
        .filter(|(_, s)| lemma(s) == want);
    match (subs.next(), subs.next()) {
        (Some((i, _)), None) => Some(Target::Substance(i as u8)),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_calls() {
        let a = Action::parse(" grasp( rag.n.01_1 ) ").unwrap();
        assert_eq!(a, Action::new("GRASP", &["rag.n.01_1"]));
        assert_eq!(Action::parse("DONE()").unwrap().args.len(), 0);
        assert_eq!(
            Action::parse("WIPE(table.n.02_1, \"rag.n.01_1\")")
                .unwrap()
                .args,
            vec!["table.n.02_1", "rag.n.01_1"]
        );
        assert!(Action::parse("no call").is_none());
        assert_eq!(a.to_string(), "GRASP(rag.n.01_1)");
    }
}
