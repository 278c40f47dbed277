//! The formula builder: name resolution (objects, quantified variables, categories), arity
//! checks, and the flattening of a formula into a [`CompiledFormula`]'s arena.

use std::collections::HashMap;

use super::*;
use crate::ast::{Atom, Span};

/// Positions where a bare non-object word is accepted: the room of `inroom`.
pub(super) fn word_allowed(predicate: &str, pos: usize) -> bool {
    predicate == "inroom" && pos == 1
}

pub(super) fn check_arity(atom: &Atom, file: &str) -> Result<(), BddlError> {
    if let Some(n) = known_predicate_arity(&atom.predicate)
        && n != atom.args.len()
    {
        return Err(BddlError::at(
            file,
            atom.span,
            format!(
                "predicate '{}' takes {n} argument(s), got {}",
                atom.predicate,
                atom.args.len()
            ),
        ));
    }
    if atom.args.len() > MAX_ARITY {
        return Err(BddlError::at(
            file,
            atom.span,
            format!("atoms may have at most {MAX_ARITY} arguments"),
        ));
    }
    Ok(())
}

impl CompiledFormula {
    pub(super) fn empty() -> Self {
        CompiledFormula {
            nodes: Vec::new(),
            kids: Vec::new(),
            args: Vec::new(),
            members: Vec::new(),
            preds: Vec::new(),
            words: Vec::new(),
            root: 0,
            conjuncts: Vec::new(),
        }
    }
}

pub(super) struct Builder<'a> {
    pub(super) c: &'a Compiled,
    pub(super) file: &'a str,
    pub(super) out: CompiledFormula,
    /// Bound variables, innermost last, with their slot.
    pub(super) scope: Vec<(&'a str, u16)>,
    pub(super) pred_ids: HashMap<&'a str, u32>,
    pub(super) word_ids: HashMap<&'a str, u32>,
    pub(super) member_ranges: HashMap<&'a str, Range>,
}

impl<'a> Builder<'a> {
    fn push(&mut self, n: Node) -> u32 {
        self.out.nodes.push(n);
        (self.out.nodes.len() - 1) as u32
    }

    fn err(&self, span: Span, msg: impl Into<String>) -> BddlError {
        BddlError::at(self.file, span, msg)
    }

    pub(super) fn formula(&mut self, f: &'a Formula) -> Result<u32, BddlError> {
        Ok(match f {
            Formula::Atom(a) => self.atom(a)?,
            Formula::Not(x) => {
                let k = self.formula(x)?;
                self.push(Node::Not(k))
            }
            Formula::And(xs) | Formula::Or(xs) => {
                let mut ids = Vec::with_capacity(xs.len());
                for x in xs {
                    ids.push(self.formula(x)?);
                }
                let r = Range {
                    start: self.out.kids.len() as u32,
                    len: ids.len() as u32,
                };
                self.out.kids.extend(ids);
                if matches!(f, Formula::And(_)) {
                    self.push(Node::And(r))
                } else {
                    self.push(Node::Or(r))
                }
            }
            Formula::Imply(a, b) => {
                let a = self.formula(a)?;
                let b = self.formula(b)?;
                self.push(Node::Imply(a, b))
            }
            Formula::ForAll(q) => {
                let q = self.quant(q)?;
                self.push(Node::ForAll(q))
            }
            Formula::Exists(q) => {
                let q = self.quant(q)?;
                self.push(Node::Exists(q))
            }
            Formula::ForN(n, q) => {
                let q = self.quant(q)?;
                self.push(Node::ForN(*n, q))
            }
            Formula::ForPairs(p) => {
                let p = self.pair(p)?;
                self.push(Node::ForPairs(p))
            }
            Formula::ForNPairs(n, p) => {
                let p = self.pair(p)?;
                self.push(Node::ForNPairs(*n, p))
            }
        })
    }

    fn members(&mut self, b: &'a Binding) -> Result<Range, BddlError> {
        if let Some(r) = self.member_ranges.get(b.category.as_str()) {
            return Ok(*r);
        }
        let list: &[usize] = match self.c.categories.get(&b.category) {
            Some(l) => l,
            None if self.c.by_name.contains_key(&b.category) => {
                return Err(self.err(
                    b.category_span,
                    format!("'{}' is an object, not a category", b.category),
                ));
            }
            None if is_synset_shaped(&b.category) => &[],
            None => {
                return Err(self.err(
                    b.category_span,
                    format!(
                        "unknown category '{}' (not declared in :objects and not a synset such as apple.n.01)",
                        b.category
                    ),
                ));
            }
        };
        let r = Range {
            start: self.out.members.len() as u32,
            len: list.len() as u32,
        };
        self.out.members.extend(list.iter().map(|&o| o as u32));
        self.member_ranges.insert(&b.category, r);
        Ok(r)
    }

    fn bind(&mut self, b: &'a Binding) -> Result<u16, BddlError> {
        if self.scope.len() >= MAX_DEPTH {
            return Err(self.err(
                b.span,
                format!("more than {MAX_DEPTH} nested quantified variables"),
            ));
        }
        let slot = self.scope.len() as u16;
        self.scope.push((&b.var, slot));
        Ok(slot)
    }

    fn quant(&mut self, q: &'a Quant) -> Result<QNode, BddlError> {
        let members = self.members(&q.binding)?;
        let slot = self.bind(&q.binding)?;
        let body = self.formula(&q.body);
        self.scope.pop();
        Ok(QNode {
            slot,
            members,
            body: body?,
        })
    }

    fn pair(&mut self, p: &'a PairQuant) -> Result<PNode, BddlError> {
        let first = self.members(&p.first)?;
        let second = self.members(&p.second)?;
        let slot1 = self.bind(&p.first)?;
        let slot2 = match self.bind(&p.second) {
            Ok(s) => s,
            Err(e) => {
                self.scope.pop();
                return Err(e);
            }
        };
        let body = self.formula(&p.body);
        self.scope.pop();
        self.scope.pop();
        Ok(PNode {
            slot1,
            slot2,
            first,
            second,
            same: p.first.category == p.second.category,
            body: body?,
        })
    }

    fn atom(&mut self, a: &'a Atom) -> Result<u32, BddlError> {
        check_arity(a, self.file)?;
        let start = self.out.args.len() as u32;
        for (pos, t) in a.args.iter().enumerate() {
            // Like the reference, '?' is optional: variables shadow objects.
            let arg = if let Some(&(_, slot)) = self.scope.iter().rev().find(|(v, _)| *v == t.name)
            {
                CArg::Var(slot)
            } else if let Some(&o) = self.c.by_name.get(&t.name) {
                CArg::Obj(o as u32)
            } else if !t.question && word_allowed(&a.predicate, pos) {
                let next = self.out.words.len() as u32;
                let id = *self.word_ids.entry(&t.name).or_insert(next);
                if id == next {
                    self.out.words.push(t.name.as_str().into());
                }
                CArg::Word(id)
            } else if t.question && !is_instance_shaped(&t.name) {
                return Err(self.err(t.span, format!("unbound variable '?{}'", t.name)));
            } else {
                return Err(self.err(
                    t.span,
                    format!("unknown object '{}' (not declared in :objects)", t.name),
                ));
            };
            self.out.args.push(arg);
        }
        let next = self.out.preds.len() as u32;
        let pred = *self.pred_ids.entry(&a.predicate).or_insert(next);
        if pred == next {
            self.out.preds.push(a.predicate.as_str().into());
        }
        let args = Range {
            start,
            len: a.args.len() as u32,
        };
        Ok(self.push(Node::Atom { pred, args }))
    }
}
