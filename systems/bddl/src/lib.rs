//! `dynaplan_bddl`: parser, compiler and evaluator for BEHAVIOR-style BDDL
//! problem files.
//!
//! ```
//! use dynaplan_bddl::{parse_problem, Arg, Compiled};
//!
//! let src = "(define (problem p) (:domain omnigibson)
//!   (:objects apple.n.01_1 apple.n.01_2 - apple.n.01 table.n.02_1 - table.n.02)
//!   (:init (ontop apple.n.01_1 table.n.02_1))
//!   (:goal (and (forall (?apple.n.01 - apple.n.01) (ontop ?apple.n.01 ?table.n.02_1)))))";
//! let problem = parse_problem(src, "p.bddl").unwrap();
//! let compiled = Compiled::new(&problem, "p.bddl").unwrap();
//! // Facts: only apple 1 is on the table.
//! let facts = |pred: &str, args: &[Arg<'_>]| pred == "ontop" && args[0] == Arg::Obj(0);
//! assert!(!compiled.goal_holds(&facts));
//! assert_eq!(compiled.goal_conjuncts(), 1);
//! ```
//!
//! Semantics follow the reference evaluator of the `bddl` package (3.6.0);
//! see the crate README for the details and the few deliberate deviations.

use std::fmt;
use std::path::Path;

mod ast;
mod check;
mod compile;
mod parse;
mod sexp;
#[cfg(test)]
mod tests;

pub use ast::{Atom, Binding, Formula, ObjectDecl, PairQuant, Problem, Quant, Span, Term};
pub use check::{CheckReport, check_paths};
pub use compile::{
    Compiled, CompiledFormula, GroundArg, GroundLiteral, MAX_ARITY, MAX_DEPTH,
    known_predicate_arity,
};
pub use parse::{parse_formula, parse_goal_section, parse_problem};
pub use sexp::MAX_NESTING;

/// A parse or compile error with its location. Displays as `file:line:column: message`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BddlError {
    pub file: String,
    /// 1-based; 0 when the error has no position (e.g. the file cannot be read).
    pub line: usize,
    /// 1-based, in characters; 0 when the error has no position.
    pub column: usize,
    pub message: String,
}

impl BddlError {
    pub(crate) fn at(file: &str, span: Span, message: impl Into<String>) -> Self {
        BddlError {
            file: file.to_string(),
            line: span.line,
            column: span.column,
            message: message.into(),
        }
    }

    pub(crate) fn io(path: &Path, message: impl Into<String>) -> Self {
        BddlError {
            file: path.display().to_string(),
            line: 0,
            column: 0,
            message: message.into(),
        }
    }
}

impl fmt::Display for BddlError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}:{}:{}: {}",
            self.file, self.line, self.column, self.message
        )
    }
}

impl std::error::Error for BddlError {}

/// An argument handed to [`Facts::holds`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Arg<'a> {
    /// Index into [`Problem::objects`] (and [`Compiled::objects`]).
    Obj(usize),
    /// A bare word that is not an object (the room of `inroom`).
    Word(&'a str),
}

/// The world state the evaluator queries: whether a ground atom is true.
pub trait Facts {
    fn holds(&self, predicate: &str, args: &[Arg<'_>]) -> bool;
}

impl<F> Facts for F
where
    F: Fn(&str, &[Arg<'_>]) -> bool,
{
    fn holds(&self, predicate: &str, args: &[Arg<'_>]) -> bool {
        self(predicate, args)
    }
}

/// Reads and parses a problem file.
pub fn parse_file(path: &Path) -> Result<Problem, BddlError> {
    let src = std::fs::read_to_string(path)
        .map_err(|e| BddlError::io(path, format!("cannot read file: {e}")))?;
    parse_problem(&src, &path.display().to_string())
}

/// Reads, parses and compiles a problem file.
pub fn compile_file(path: &Path) -> Result<(Problem, Compiled), BddlError> {
    let p = parse_file(path)?;
    let c = Compiled::new(&p, &path.display().to_string())?;
    Ok((p, c))
}

/// The folder of the BEHAVIOR `bddl` Python package that `python` imports (it holds
/// `activity_definitions/`), or why it was not found.
pub fn installed_package_dir(python: &std::path::Path) -> Result<std::path::PathBuf, String> {
    let out = std::process::Command::new(python)
        .args([
            "-c",
            "import os, bddl; print(os.path.dirname(os.path.abspath(bddl.__file__)))",
        ])
        .output()
        .map_err(|e| format!("cannot run {}: {e}", python.display()))?;
    if !out.status.success() {
        return Err(format!(
            "{} cannot import bddl (pip install bddl==3.6.0): {}",
            python.display(),
            String::from_utf8_lossy(&out.stderr)
                .lines()
                .last()
                .unwrap_or("")
        ));
    }
    let dir = std::path::PathBuf::from(String::from_utf8_lossy(&out.stdout).trim());
    if !dir.join("activity_definitions").is_dir() {
        return Err(format!("{} has no activity_definitions/", dir.display()));
    }
    Ok(dir)
}
