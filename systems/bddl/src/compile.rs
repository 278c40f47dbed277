//! Name resolution and the allocation-free evaluator.
//!
//! A formula is compiled into a flat arena of nodes. Object references become
//! object indices, quantifier categories become index lists (copied into the
//! compiled formula), and bound variables become slots of a small fixed-size
//! environment array that lives on the stack during evaluation.

use std::collections::HashMap;

use crate::ast::{Binding, Formula, ObjectDecl, PairQuant, Problem, Quant, Span};
use crate::parse::parse_formula;
use crate::{Arg, BddlError, Facts};

mod build;
use build::{Builder, check_arity, word_allowed};

/// Largest number of arguments an atom may have.
pub const MAX_ARITY: usize = 8;
/// Largest number of simultaneously bound quantifier variables.
pub const MAX_DEPTH: usize = 32;

/// Arity of the predicates of the BEHAVIOR (OmniGibson) domain, plus the
/// `closed`/`empty` unaries known to the reference trivial backend.
/// Unknown predicates are accepted with any arity.
pub fn known_predicate_arity(predicate: &str) -> Option<usize> {
    match predicate {
        "cooked" | "frozen" | "open" | "folded" | "unfolded" | "toggled_on" | "hot" | "on_fire"
        | "future" | "real" | "broken" | "closed" | "empty" => Some(1),
        "saturated" | "covered" | "filled" | "contains" | "ontop" | "nextto" | "under"
        | "touching" | "inside" | "overlaid" | "attached" | "draped" | "insource" | "inroom"
        | "grasped" => Some(2),
        _ => None,
    }
}

/// `lemma.pos.NN` (e.g. `apple.n.01`): such a category is accepted in a
/// quantifier even when no object of it is declared (it then ranges over nothing).
fn is_synset_shaped(cat: &str) -> bool {
    let mut parts = cat.rsplitn(3, '.');
    let (Some(num), Some(pos), Some(lemma)) = (parts.next(), parts.next(), parts.next()) else {
        return false;
    };
    !num.is_empty()
        && num.bytes().all(|b| b.is_ascii_digit())
        && matches!(pos, "n" | "v" | "a" | "s" | "r")
        && !lemma.is_empty()
}

/// `name_<digits>`, the shape of an instance name such as `apple.n.01_1`.
fn is_instance_shaped(name: &str) -> bool {
    match name.rsplit_once('_') {
        Some((base, k)) => {
            !base.is_empty() && !k.is_empty() && k.bytes().all(|b| b.is_ascii_digit())
        }
        None => false,
    }
}

/// A ground argument of an init literal.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum GroundArg {
    /// Index into [`Problem::objects`].
    Obj(usize),
    /// A bare word that is not an object, e.g. the room of `inroom`.
    Word(String),
}

/// One ground literal of `:init`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GroundLiteral {
    pub predicate: String,
    pub args: Vec<GroundArg>,
    /// `false` for `(not (...))`.
    pub positive: bool,
    pub span: Span,
}

impl GroundLiteral {
    /// The `i`-th argument in the evaluator's borrowed form.
    pub fn arg(&self, i: usize) -> Arg<'_> {
        match &self.args[i] {
            GroundArg::Obj(o) => Arg::Obj(*o),
            GroundArg::Word(w) => Arg::Word(w),
        }
    }

    /// All arguments in the evaluator's borrowed form.
    pub fn arg_iter(&self) -> impl Iterator<Item = Arg<'_>> + '_ {
        (0..self.args.len()).map(|i| self.arg(i))
    }
}

#[derive(Debug, Clone, Copy)]
enum CArg {
    Obj(u32),
    Var(u16),
    Word(u32),
}

#[derive(Debug, Clone, Copy)]
struct Range {
    start: u32,
    len: u32,
}

impl Range {
    fn get<T>(self, v: &[T]) -> &[T] {
        &v[self.start as usize..(self.start + self.len) as usize]
    }
}

#[derive(Debug, Clone, Copy)]
struct QNode {
    slot: u16,
    members: Range,
    body: u32,
}

#[derive(Debug, Clone, Copy)]
struct PNode {
    slot1: u16,
    slot2: u16,
    first: Range,
    second: Range,
    /// Both bindings range over the same category: the second variable then
    /// skips the object bound to the first one (as the reference does).
    same: bool,
    body: u32,
}

#[derive(Debug, Clone, Copy)]
enum Node {
    Atom { pred: u32, args: Range },
    Not(u32),
    And(Range),
    Or(Range),
    Imply(u32, u32),
    ForAll(QNode),
    Exists(QNode),
    ForN(usize, QNode),
    ForPairs(PNode),
    ForNPairs(usize, PNode),
}

/// A formula compiled against the object table of one [`Compiled`] problem.
///
/// It is self-contained (category member lists are copied in), but its object
/// indices only make sense for the problem it was compiled with.
#[derive(Debug, Clone)]
pub struct CompiledFormula {
    nodes: Vec<Node>,
    kids: Vec<u32>,
    args: Vec<CArg>,
    members: Vec<u32>,
    preds: Vec<Box<str>>,
    words: Vec<Box<str>>,
    root: u32,
    conjuncts: Vec<u32>,
}

type Env = [u32; MAX_DEPTH];

impl CompiledFormula {
    /// Evaluates the whole formula.
    pub fn eval(&self, facts: &dyn Facts) -> bool {
        let mut env: Env = [0; MAX_DEPTH];
        self.ev(self.root, &mut env, facts)
    }

    /// Number of top-level conjuncts (children of a top-level `and`, else 1).
    pub fn conjuncts(&self) -> usize {
        self.conjuncts.len()
    }

    /// Evaluates top-level conjunct `i` (panics if out of range).
    pub fn conjunct_holds(&self, i: usize, facts: &dyn Facts) -> bool {
        let mut env: Env = [0; MAX_DEPTH];
        self.ev(self.conjuncts[i], &mut env, facts)
    }

    /// Object indices that top-level conjunct `i` names: the constants of its atoms and the
    /// category members its quantifiers range over, sorted and without duplicates (panics if
    /// `i` is out of range).
    pub fn conjunct_objects(&self, i: usize) -> Vec<usize> {
        let mut out = vec![];
        let mut todo = vec![self.conjuncts[i]];
        while let Some(id) = todo.pop() {
            match self.nodes[id as usize] {
                Node::Atom { args, .. } => {
                    out.extend(args.get(&self.args).iter().filter_map(|a| match a {
                        CArg::Obj(o) => Some(*o as usize),
                        _ => None,
                    }))
                }
                Node::Not(k) => todo.push(k),
                Node::And(r) | Node::Or(r) => todo.extend_from_slice(r.get(&self.kids)),
                Node::Imply(a, b) => todo.extend([a, b]),
                Node::ForAll(q) | Node::Exists(q) | Node::ForN(_, q) => {
                    out.extend(q.members.get(&self.members).iter().map(|&m| m as usize));
                    todo.push(q.body);
                }
                Node::ForPairs(p) | Node::ForNPairs(_, p) => {
                    out.extend(p.first.get(&self.members).iter().map(|&m| m as usize));
                    out.extend(p.second.get(&self.members).iter().map(|&m| m as usize));
                    todo.push(p.body);
                }
            }
        }
        out.sort_unstable();
        out.dedup();
        out
    }

    /// Number of satisfied top-level conjuncts.
    pub fn conjuncts_satisfied(&self, facts: &dyn Facts) -> usize {
        let mut env: Env = [0; MAX_DEPTH];
        self.conjuncts
            .iter()
            .filter(|&&c| self.ev(c, &mut env, facts))
            .count()
    }

    fn ev(&self, id: u32, env: &mut Env, facts: &dyn Facts) -> bool {
        match self.nodes[id as usize] {
            Node::Atom { pred, args } => {
                let mut buf = [Arg::Obj(0); MAX_ARITY];
                let cargs = args.get(&self.args);
                for (b, c) in buf.iter_mut().zip(cargs) {
                    *b = match *c {
                        CArg::Obj(o) => Arg::Obj(o as usize),
                        CArg::Var(s) => Arg::Obj(env[s as usize] as usize),
                        CArg::Word(w) => Arg::Word(&self.words[w as usize]),
                    };
                }
                facts.holds(&self.preds[pred as usize], &buf[..cargs.len()])
            }
            Node::Not(k) => !self.ev(k, env, facts),
            Node::And(r) => {
                for &k in r.get(&self.kids) {
                    if !self.ev(k, env, facts) {
                        return false;
                    }
                }
                true
            }
            Node::Or(r) => {
                for &k in r.get(&self.kids) {
                    if self.ev(k, env, facts) {
                        return true;
                    }
                }
                false
            }
            Node::Imply(a, b) => !self.ev(a, env, facts) || self.ev(b, env, facts),
            Node::ForAll(q) => {
                for &o in q.members.get(&self.members) {
                    env[q.slot as usize] = o;
                    if !self.ev(q.body, env, facts) {
                        return false;
                    }
                }
                true
            }
            Node::Exists(q) => {
                for &o in q.members.get(&self.members) {
                    env[q.slot as usize] = o;
                    if self.ev(q.body, env, facts) {
                        return true;
                    }
                }
                false
            }
            Node::ForN(n, q) => {
                let mut count = 0usize;
                for &o in q.members.get(&self.members) {
                    env[q.slot as usize] = o;
                    if self.ev(q.body, env, facts) {
                        count += 1;
                        if count > n {
                            return false;
                        }
                    }
                }
                count == n
            }
            Node::ForPairs(p) => {
                let rows = p.first.len as usize;
                let cols = self.pair_cols(&p);
                // The reference takes L = min(#rows, #columns of the first row).
                self.pairs_at_least(&p, rows.min(cols), env, facts)
            }
            Node::ForNPairs(n, p) => self.pairs_at_least(&p, n, env, facts),
        }
    }

    fn pair_cols(&self, p: &PNode) -> usize {
        if p.same {
            (p.second.len as usize).saturating_sub(1)
        } else {
            p.second.len as usize
        }
    }

    /// Reference semantics of `forpairs`/`fornpairs`: build the matrix
    /// `v[i][j]` = body(first_i, j-th second object other than first_i); the
    /// formula holds iff at least `need` rows contain a true entry AND at least
    /// `need` column positions contain a true entry. (This is not a matching
    /// check; column positions are positional, as in the reference.)
    fn pairs_at_least(&self, p: &PNode, need: usize, env: &mut Env, facts: &dyn Facts) -> bool {
        let first = p.first.get(&self.members);
        let second = p.second.get(&self.members);
        let cols = self.pair_cols(p);
        // Object at column position j of row i.
        let at = |i: usize, j: usize| -> u32 {
            if p.same && j >= i {
                second[j + 1]
            } else {
                second[j]
            }
        };
        if need == 0 {
            return true;
        }
        if first.len() < need || cols < need {
            return false;
        }
        let mut rows_hit = 0usize;
        for (i, &a) in first.iter().enumerate() {
            for j in 0..cols {
                env[p.slot1 as usize] = a;
                env[p.slot2 as usize] = at(i, j);
                if self.ev(p.body, env, facts) {
                    rows_hit += 1;
                    break;
                }
            }
            if rows_hit >= need {
                break;
            }
        }
        if rows_hit < need {
            return false;
        }
        let mut cols_hit = 0usize;
        for j in 0..cols {
            for (i, &a) in first.iter().enumerate() {
                env[p.slot1 as usize] = a;
                env[p.slot2 as usize] = at(i, j);
                if self.ev(p.body, env, facts) {
                    cols_hit += 1;
                    break;
                }
            }
            if cols_hit >= need {
                return true;
            }
        }
        false
    }
}

/// A problem with names resolved to object indices.
#[derive(Debug, Clone)]
pub struct Compiled {
    objects: Vec<ObjectDecl>,
    by_name: HashMap<String, usize>,
    categories: HashMap<String, Vec<usize>>,
    goal: CompiledFormula,
    init: Vec<GroundLiteral>,
}

impl Compiled {
    /// Resolves every name of `problem`. `file` is used in error messages.
    pub fn new(problem: &Problem, file: &str) -> Result<Compiled, BddlError> {
        let mut by_name = HashMap::with_capacity(problem.objects.len());
        let mut categories: HashMap<String, Vec<usize>> = HashMap::new();
        for (i, o) in problem.objects.iter().enumerate() {
            if by_name.insert(o.name.clone(), i).is_some() {
                return Err(BddlError::at(
                    file,
                    Span {
                        line: o.line,
                        column: o.column,
                    },
                    format!("object '{}' is declared twice", o.name),
                ));
            }
            categories.entry(o.category.clone()).or_default().push(i);
        }
        let mut c = Compiled {
            objects: problem.objects.clone(),
            by_name,
            categories,
            goal: CompiledFormula::empty(),
            init: Vec::new(),
        };
        c.init = c.compile_init(&problem.init, file)?;
        c.goal = c.compile_ast(&problem.goal, file)?;
        Ok(c)
    }

    /// Parses and compiles a standalone goal-style formula over this problem's objects.
    pub fn compile_formula(&self, src: &str, file: &str) -> Result<CompiledFormula, BddlError> {
        let f = parse_formula(src, file)?;
        self.compile_ast(&f, file)
    }

    /// Compiles an already parsed formula over this problem's objects.
    pub fn compile_ast(&self, formula: &Formula, file: &str) -> Result<CompiledFormula, BddlError> {
        let mut b = Builder {
            c: self,
            file,
            out: CompiledFormula::empty(),
            scope: Vec::new(),
            pred_ids: HashMap::new(),
            word_ids: HashMap::new(),
            member_ranges: HashMap::new(),
        };
        let root = b.formula(formula)?;
        let mut out = b.out;
        out.root = root;
        out.conjuncts = match (formula, out.nodes[root as usize]) {
            (Formula::And(_), Node::And(r)) => r.get(&out.kids).to_vec(),
            _ => vec![root],
        };
        Ok(out)
    }

    /// Evaluates the goal.
    pub fn goal_holds(&self, facts: &dyn Facts) -> bool {
        self.goal.eval(facts)
    }

    /// Number of top-level conjuncts of the goal (1 if the goal is not an `and`).
    pub fn goal_conjuncts(&self) -> usize {
        self.goal.conjuncts()
    }

    /// Truth of each top-level goal conjunct.
    pub fn conjunct_truths(&self, facts: &dyn Facts) -> Vec<bool> {
        (0..self.goal.conjuncts())
            .map(|i| self.goal.conjunct_holds(i, facts))
            .collect()
    }

    /// Number of satisfied top-level goal conjuncts (allocation-free).
    pub fn conjuncts_satisfied(&self, facts: &dyn Facts) -> usize {
        self.goal.conjuncts_satisfied(facts)
    }

    /// The compiled goal.
    pub fn goal(&self) -> &CompiledFormula {
        &self.goal
    }

    /// The ground literals of `:init` (in file order).
    pub fn init_literals(&self) -> &[GroundLiteral] {
        &self.init
    }

    /// Evaluates a formula compiled by [`Compiled::compile_formula`] on this problem.
    pub fn eval(&self, f: &CompiledFormula, facts: &dyn Facts) -> bool {
        f.eval(facts)
    }

    /// The object table (same order as [`Problem::objects`]).
    pub fn objects(&self) -> &[ObjectDecl] {
        &self.objects
    }

    /// Index of the object called `name` (without `?`).
    pub fn object_index(&self, name: &str) -> Option<usize> {
        self.by_name.get(name).copied()
    }

    /// Name of object `i`.
    pub fn object_name(&self, i: usize) -> &str {
        &self.objects[i].name
    }

    /// Objects of a category, in declaration order (empty if none is declared).
    pub fn category_members(&self, category: &str) -> &[usize] {
        self.categories.get(category).map_or(&[], Vec::as_slice)
    }

    fn compile_init(&self, init: &[Formula], file: &str) -> Result<Vec<GroundLiteral>, BddlError> {
        let mut out = Vec::with_capacity(init.len());
        for lit in init {
            let (atom, positive) = match lit {
                Formula::Atom(a) => (a, true),
                Formula::Not(inner) => match inner.as_ref() {
                    Formula::Atom(a) => (a, false),
                    _ => {
                        return Err(BddlError::at(
                            file,
                            Span::default(),
                            "init literal must be an atom or (not atom)",
                        ));
                    }
                },
                _ => {
                    return Err(BddlError::at(
                        file,
                        Span::default(),
                        "init literal must be an atom or (not atom)",
                    ));
                }
            };
            check_arity(atom, file)?;
            let mut args = Vec::with_capacity(atom.args.len());
            for (pos, t) in atom.args.iter().enumerate() {
                if t.question {
                    return Err(BddlError::at(
                        file,
                        t.span,
                        format!("'?{}': init literals must be ground", t.name),
                    ));
                }
                if let Some(&o) = self.by_name.get(&t.name) {
                    args.push(GroundArg::Obj(o));
                } else if word_allowed(&atom.predicate, pos) {
                    args.push(GroundArg::Word(t.name.clone()));
                } else {
                    return Err(BddlError::at(
                        file,
                        t.span,
                        format!("unknown object '{}' (not declared in :objects)", t.name),
                    ));
                }
            }
            out.push(GroundLiteral {
                predicate: atom.predicate.clone(),
                args,
                positive,
                span: atom.span,
            });
        }
        Ok(out)
    }
}
