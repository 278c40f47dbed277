//! Syntax tree of a BDDL problem, as written (names not yet resolved).

use std::fmt;

use crate::BddlError;

/// A 1-based source position (column counted in characters).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Span {
    pub line: usize,
    pub column: usize,
}

/// A parsed `(define (problem ...) ...)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    pub name: String,
    pub domain: String,
    pub objects: Vec<ObjectDecl>,
    /// Ground literals: each is `Formula::Atom` or `Formula::Not(Formula::Atom)`.
    pub init: Vec<Formula>,
    pub goal: Formula,
    /// Non-fatal findings (e.g. extra formulas after the first one in `:goal`,
    /// which the reference parser silently ignores).
    pub warnings: Vec<BddlError>,
}

/// One object instance from `:objects` (`inst1 inst2 - category`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ObjectDecl {
    pub name: String,
    pub category: String,
    pub line: usize,
    pub column: usize,
}

/// A goal-style formula.
#[derive(Debug, Clone, PartialEq)]
pub enum Formula {
    Atom(Atom),
    Not(Box<Formula>),
    And(Vec<Formula>),
    Or(Vec<Formula>),
    Imply(Box<Formula>, Box<Formula>),
    ForAll(Quant),
    Exists(Quant),
    /// Exactly N bindings satisfy the body.
    ForN(usize, Quant),
    ForPairs(PairQuant),
    ForNPairs(usize, PairQuant),
}

/// `(predicate term...)`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Atom {
    pub predicate: String,
    pub args: Vec<Term>,
    pub span: Span,
}

/// An atom argument as written.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Term {
    /// The name without a leading `?`.
    pub name: String,
    /// Whether it was written with a leading `?` (instance reference or variable).
    pub question: bool,
    pub span: Span,
}

/// `(?var - category)`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Binding {
    /// Variable name without the leading `?`.
    pub var: String,
    pub category: String,
    pub span: Span,
    pub category_span: Span,
}

/// Body of `forall`, `exists` and `forn`.
#[derive(Debug, Clone, PartialEq)]
pub struct Quant {
    pub binding: Binding,
    pub body: Box<Formula>,
    /// Position of the quantifier's opening parenthesis.
    pub span: Span,
}

/// Body of `forpairs` and `fornpairs`.
#[derive(Debug, Clone, PartialEq)]
pub struct PairQuant {
    pub first: Binding,
    pub second: Binding,
    pub body: Box<Formula>,
    pub span: Span,
}

impl fmt::Display for Term {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.question {
            write!(f, "?{}", self.name)
        } else {
            f.write_str(&self.name)
        }
    }
}

impl fmt::Display for Atom {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "({}", self.predicate)?;
        for a in &self.args {
            write!(f, " {a}")?;
        }
        f.write_str(")")
    }
}

impl fmt::Display for Binding {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "(?{} - {})", self.var, self.category)
    }
}

/// Prints the formula back as a single-line BDDL s-expression.
impl fmt::Display for Formula {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fn list(f: &mut fmt::Formatter<'_>, head: &str, kids: &[Formula]) -> fmt::Result {
            write!(f, "({head}")?;
            for k in kids {
                write!(f, " {k}")?;
            }
            f.write_str(")")
        }
        match self {
            Formula::Atom(a) => write!(f, "{a}"),
            Formula::Not(x) => write!(f, "(not {x})"),
            Formula::And(k) => list(f, "and", k),
            Formula::Or(k) => list(f, "or", k),
            Formula::Imply(a, b) => write!(f, "(imply {a} {b})"),
            Formula::ForAll(q) => write!(f, "(forall {} {})", q.binding, q.body),
            Formula::Exists(q) => write!(f, "(exists {} {})", q.binding, q.body),
            Formula::ForN(n, q) => write!(f, "(forn ({n}) {} {})", q.binding, q.body),
            Formula::ForPairs(p) => {
                write!(f, "(forpairs {} {} {})", p.first, p.second, p.body)
            }
            Formula::ForNPairs(n, p) => {
                write!(f, "(fornpairs ({n}) {} {} {})", p.first, p.second, p.body)
            }
        }
    }
}
