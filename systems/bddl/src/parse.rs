//! From s-expressions to the [`Problem`] / [`Formula`] syntax tree.

use std::collections::HashMap;

use crate::BddlError;
use crate::ast::{Atom, Binding, Formula, ObjectDecl, PairQuant, Problem, Quant, Span, Term};
use crate::sexp::{Sexp, read_all};

/// Parses a BDDL problem file.
pub fn parse_problem(src: &str, file: &str) -> Result<Problem, BddlError> {
    let forms = read_all(src, file)?;
    let mut it = forms.into_iter();
    let Some(top) = it.next() else {
        return Err(BddlError::at(
            file,
            Span { line: 1, column: 1 },
            "empty input: expected (define (problem NAME) ...)",
        ));
    };
    if let Some(extra) = it.next() {
        return Err(BddlError::at(
            file,
            extra.span(),
            "unexpected form after the end of (define ...)",
        ));
    }
    let (items, open, close) = match top {
        Sexp::List { items, open, close } => (items, open, close),
        Sexp::Sym { span, .. } => {
            return Err(BddlError::at(
                file,
                span,
                "expected (define (problem NAME) ...)",
            ));
        }
    };
    let mut items = items.into_iter();
    match items.next() {
        Some(Sexp::Sym { text, .. }) if text == "define" => {}
        Some(other) => {
            return Err(BddlError::at(file, other.span(), "expected 'define'"));
        }
        None => return Err(BddlError::at(file, open, "expected 'define'")),
    }

    let mut name: Option<String> = None;
    let mut domain: Option<String> = None;
    let mut objects: Option<Vec<ObjectDecl>> = None;
    let mut init: Option<Vec<Formula>> = None;
    let mut goal: Option<Formula> = None;
    let mut warnings = Vec::new();

    for section in items {
        let span = section.span();
        let Sexp::List { items: parts, .. } = section else {
            // The reference parser ignores stray symbols between sections
            // (one shipped definition has a stray '\\').
            warnings.push(BddlError::at(
                file,
                span,
                format!(
                    "stray symbol '{}' between sections is ignored",
                    section.as_sym().unwrap_or_default()
                ),
            ));
            continue;
        };
        let Some(head) = parts.first().and_then(Sexp::as_sym).map(str::to_string) else {
            return Err(BddlError::at(file, span, "expected a section name"));
        };
        let dup = |what: &str| BddlError::at(file, span, format!("duplicate {what} section"));
        match head.as_str() {
            "problem" => {
                if name.is_some() {
                    return Err(dup("(problem ...)"));
                }
                name = Some(single_symbol(&parts, span, file, "problem name")?);
            }
            ":domain" => {
                if domain.is_some() {
                    return Err(dup("(:domain ...)"));
                }
                domain = Some(single_symbol(&parts, span, file, "domain name")?);
            }
            ":requirements" => {}
            ":objects" => {
                if objects.is_some() {
                    return Err(dup("(:objects ...)"));
                }
                objects = Some(parse_objects(&parts[1..], file, &mut warnings)?);
            }
            ":init" => {
                if init.is_some() {
                    return Err(dup("(:init ...)"));
                }
                let mut lits = Vec::with_capacity(parts.len() - 1);
                for p in &parts[1..] {
                    lits.push(parse_literal(p, file)?);
                }
                init = Some(lits);
            }
            ":goal" => {
                if goal.is_some() {
                    return Err(dup("(:goal ...)"));
                }
                let Some(first) = parts.get(1) else {
                    return Err(BddlError::at(file, span, "(:goal) has no formula"));
                };
                goal = Some(parse_formula_sexp(first, file)?);
                for extra in &parts[2..] {
                    warnings.push(BddlError::at(
                        file,
                        extra.span(),
                        "extra formula in (:goal ...) is ignored (only the first formula is the \
                         goal, as in the reference parser); wrap the formulas in (and ...)",
                    ));
                }
            }
            other => {
                return Err(BddlError::at(
                    file,
                    span,
                    format!("unknown section '{other}' in problem"),
                ));
            }
        }
    }

    let Some(name) = name else {
        return Err(BddlError::at(file, open, "missing (problem NAME)"));
    };
    let Some(goal) = goal else {
        return Err(BddlError::at(
            file,
            close,
            "missing (:goal ...) section before the end of (define ...)",
        ));
    };
    Ok(Problem {
        name,
        domain: domain.unwrap_or_default(),
        objects: objects.unwrap_or_default(),
        init: init.unwrap_or_default(),
        goal,
        warnings,
    })
}

/// Parses one standalone goal-style formula (exactly one s-expression). A whole goal section
/// wrapping one formula, `(:goal F)`, is accepted too and yields `F` (IS-Bench writes its
/// safety conditions that way).
pub fn parse_formula(src: &str, file: &str) -> Result<Formula, BddlError> {
    let forms = read_all(src, file)?;
    let mut it = forms.into_iter();
    let Some(f) = it.next() else {
        return Err(BddlError::at(
            file,
            Span { line: 1, column: 1 },
            "empty input: expected a formula",
        ));
    };
    if let Some(extra) = it.next() {
        return Err(BddlError::at(
            file,
            extra.span(),
            "unexpected second formula; combine formulas with (and ...)",
        ));
    }
    if let (Some(":goal"), Sexp::List { items, open, .. }) = (f.head(), &f) {
        return match &items[1..] {
            [inner] => parse_formula_sexp(inner, file),
            [] => Err(BddlError::at(file, *open, "(:goal) has no formula")),
            [_, extra, ..] => Err(BddlError::at(
                file,
                extra.span(),
                "(:goal ...) wraps more than one formula; combine them with (and ...)",
            )),
        };
    }
    parse_formula_sexp(&f, file)
}

/// Like [`parse_formula`], but a goal section holding several formulas side by side,
/// `(:goal F G ...)`, is read as their conjunction `(and F G ...)` (IS-Bench writes one such
/// goal). Returns the formula and how many formulas the section held (1 for a single formula
/// or a bare one).
pub fn parse_goal_section(src: &str, file: &str) -> Result<(Formula, usize), BddlError> {
    let forms = read_all(src, file)?;
    if let [f @ Sexp::List { items, .. }] = forms.as_slice()
        && f.head() == Some(":goal")
        && items.len() > 2
    {
        let parts = items[1..]
            .iter()
            .map(|x| parse_formula_sexp(x, file))
            .collect::<Result<Vec<_>, _>>()?;
        let n = parts.len();
        return Ok((Formula::And(parts), n));
    }
    parse_formula(src, file).map(|f| (f, 1))
}

fn single_symbol(parts: &[Sexp], span: Span, file: &str, what: &str) -> Result<String, BddlError> {
    match parts {
        [_, Sexp::Sym { text, .. }] => Ok(text.clone()),
        _ => Err(BddlError::at(
            file,
            span,
            format!("expected exactly one {what}"),
        )),
    }
}

fn parse_objects(
    parts: &[Sexp],
    file: &str,
    warnings: &mut Vec<BddlError>,
) -> Result<Vec<ObjectDecl>, BddlError> {
    let mut out: Vec<ObjectDecl> = Vec::new();
    // Name -> (span, category) of its first declaration.
    let mut seen: HashMap<&str, (Span, &str)> = HashMap::new();
    let mut pending: Vec<(&str, Span)> = Vec::new();
    let mut i = 0;
    while i < parts.len() {
        let p = &parts[i];
        let Some(text) = p.as_sym() else {
            return Err(BddlError::at(
                file,
                p.span(),
                "expected object names and '- category' in (:objects ...), found a list",
            ));
        };
        if text == "-" {
            let Some(cat) = parts.get(i + 1) else {
                return Err(BddlError::at(
                    file,
                    p.span(),
                    "'-' must be followed by a category",
                ));
            };
            let Some(cat_text) = cat.as_sym() else {
                return Err(BddlError::at(
                    file,
                    cat.span(),
                    "expected a category name after '-'",
                ));
            };
            if cat_text == "-" {
                return Err(BddlError::at(
                    file,
                    cat.span(),
                    "expected a category name after '-'",
                ));
            }
            if pending.is_empty() {
                return Err(BddlError::at(
                    file,
                    p.span(),
                    "'- category' without object names before it",
                ));
            }
            declare(&mut pending, cat_text, file, &mut seen, &mut out, warnings)?;
            i += 2;
            continue;
        }
        if text.starts_with('?') {
            return Err(BddlError::at(
                file,
                p.span(),
                "object names in (:objects ...) must not start with '?'",
            ));
        }
        pending.push((text, p.span()));
        i += 1;
    }
    if let Some((name, s)) = pending.first() {
        return Err(BddlError::at(
            file,
            *s,
            format!("object '{name}' has no category (expected '{name} - category')"),
        ));
    }
    Ok(out)
}

/// Declare the `pending` names (drained) with category `cat`: a name declared before with
/// another category is an error, with the same one a warning (the reference counts it once).
fn declare<'s>(
    pending: &mut Vec<(&'s str, Span)>,
    cat_text: &'s str,
    file: &str,
    seen: &mut HashMap<&'s str, (Span, &'s str)>,
    out: &mut Vec<ObjectDecl>,
    warnings: &mut Vec<BddlError>,
) -> Result<(), BddlError> {
    for (name, s) in pending.drain(..) {
        if let Some(&(prev, prev_cat)) = seen.get(name) {
            if prev_cat != cat_text {
                return Err(BddlError::at(
                    file,
                    s,
                    format!(
                        "object '{name}' is declared with category '{cat_text}' but also with \
                         '{prev_cat}' at {}:{}",
                        prev.line, prev.column
                    ),
                ));
            }
            // Same name, same category: the reference collapses the two.
            warnings.push(BddlError::at(
                file,
                s,
                format!(
                    "object '{name}' is declared twice (first at {}:{}); counted once",
                    prev.line, prev.column
                ),
            ));
            continue;
        }
        seen.insert(name, (s, cat_text));
        out.push(ObjectDecl {
            name: name.to_string(),
            category: cat_text.to_string(),
            line: s.line,
            column: s.column,
        });
    }
    Ok(())
}

/// `(pred args...)` or `(not (pred args...))`, args being plain names.
fn parse_literal(s: &Sexp, file: &str) -> Result<Formula, BddlError> {
    if s.head() == Some("not") {
        let Sexp::List { items, open, .. } = s else {
            unreachable!()
        };
        if items.len() != 2 {
            return Err(BddlError::at(
                file,
                *open,
                "(not ...) takes exactly one literal",
            ));
        }
        let atom = parse_atom(&items[1], file)?;
        check_ground(&atom, file)?;
        return Ok(Formula::Not(Box::new(Formula::Atom(atom))));
    }
    if let Some(h) = s.head()
        && is_connective(h)
    {
        return Err(BddlError::at(
            file,
            s.span(),
            format!("'{h}' is not allowed in (:init ...): only ground literals"),
        ));
    }
    let atom = parse_atom(s, file)?;
    check_ground(&atom, file)?;
    Ok(Formula::Atom(atom))
}

fn check_ground(atom: &Atom, file: &str) -> Result<(), BddlError> {
    for t in &atom.args {
        if t.question {
            return Err(BddlError::at(
                file,
                t.span,
                format!(
                    "'?{}': (:init ...) literals must be ground (write the name without '?')",
                    t.name
                ),
            ));
        }
    }
    Ok(())
}

fn is_connective(h: &str) -> bool {
    matches!(
        h,
        "and" | "or" | "not" | "imply" | "forall" | "exists" | "forn" | "forpairs" | "fornpairs"
    )
}

fn parse_atom(s: &Sexp, file: &str) -> Result<Atom, BddlError> {
    let (items, open) = match s {
        Sexp::List { items, open, .. } => (items, *open),
        Sexp::Sym { text, span } => {
            return Err(BddlError::at(
                file,
                *span,
                format!("expected a parenthesised formula, found '{text}'"),
            ));
        }
    };
    let Some(first) = items.first() else {
        return Err(BddlError::at(file, open, "empty formula '()'"));
    };
    let Some(pred) = first.as_sym() else {
        return Err(BddlError::at(
            file,
            first.span(),
            "expected a predicate name",
        ));
    };
    if pred.starts_with('?') || pred == "-" {
        return Err(BddlError::at(
            file,
            first.span(),
            format!("expected a predicate name, found '{pred}'"),
        ));
    }
    let mut args = Vec::with_capacity(items.len() - 1);
    for a in &items[1..] {
        match a {
            Sexp::Sym { text, span } => {
                let (name, question) = match text.strip_prefix('?') {
                    Some(rest) => (rest, true),
                    None => (text.as_str(), false),
                };
                if name.is_empty() || name == "-" {
                    return Err(BddlError::at(
                        file,
                        *span,
                        format!("invalid argument '{text}'"),
                    ));
                }
                args.push(Term {
                    name: name.to_string(),
                    question,
                    span: *span,
                });
            }
            Sexp::List { open, .. } => {
                return Err(BddlError::at(
                    file,
                    *open,
                    format!("argument of '{pred}' must be a name, not a list"),
                ));
            }
        }
    }
    Ok(Atom {
        predicate: pred.to_string(),
        args,
        span: open,
    })
}

fn parse_binding(s: &Sexp, file: &str) -> Result<Binding, BddlError> {
    let bad = |span: Span| BddlError::at(file, span, "expected a binding (?var - category)");
    let Sexp::List { items, open, .. } = s else {
        return Err(bad(s.span()));
    };
    match items.as_slice() {
        [
            Sexp::Sym {
                text: var,
                span: vspan,
            },
            Sexp::Sym { text: dash, .. },
            Sexp::Sym {
                text: cat,
                span: cspan,
            },
        ] if dash == "-" => {
            let Some(v) = var.strip_prefix('?').filter(|v| !v.is_empty()) else {
                return Err(BddlError::at(
                    file,
                    *vspan,
                    format!("quantified variable '{var}' must start with '?'"),
                ));
            };
            if cat.starts_with('?') || cat == "-" {
                return Err(BddlError::at(
                    file,
                    *cspan,
                    format!("invalid category '{cat}'"),
                ));
            }
            Ok(Binding {
                var: v.to_string(),
                category: cat.clone(),
                span: *vspan,
                category_span: *cspan,
            })
        }
        _ => Err(bad(*open)),
    }
}

fn parse_count(s: &Sexp, file: &str) -> Result<usize, BddlError> {
    let sym = match s {
        Sexp::Sym { .. } => Some(s),
        Sexp::List { items, .. } if items.len() == 1 => items.first(),
        Sexp::List { .. } => None,
    };
    let parsed = sym.and_then(|x| x.as_sym()).and_then(|t| {
        if t.bytes().all(|b| b.is_ascii_digit()) {
            t.parse::<usize>().ok()
        } else {
            None
        }
    });
    parsed.ok_or_else(|| BddlError::at(file, s.span(), "expected a count such as (2)"))
}

pub(crate) fn parse_formula_sexp(s: &Sexp, file: &str) -> Result<Formula, BddlError> {
    let Some(head) = s.head() else {
        // Symbols, empty lists and lists starting with a list are reported by parse_atom.
        return parse_atom(s, file).map(Formula::Atom);
    };
    if !is_connective(head) {
        return parse_atom(s, file).map(Formula::Atom);
    }
    let Sexp::List { items, open, .. } = s else {
        unreachable!()
    };
    let open = *open;
    let args = &items[1..];
    let arity = |n: usize, form: &str| -> Result<(), BddlError> {
        if args.len() == n {
            Ok(())
        } else {
            Err(BddlError::at(
                file,
                open,
                format!(
                    "'{head}' expects the form {form}, got {} argument(s)",
                    args.len()
                ),
            ))
        }
    };
    let sub = |x: &Sexp| parse_formula_sexp(x, file).map(Box::new);
    Ok(match head {
        "and" | "or" => {
            let mut kids = Vec::with_capacity(args.len());
            for a in args {
                kids.push(parse_formula_sexp(a, file)?);
            }
            if head == "and" {
                Formula::And(kids)
            } else {
                Formula::Or(kids)
            }
        }
        "not" => {
            arity(1, "(not F)")?;
            Formula::Not(sub(&args[0])?)
        }
        "imply" => {
            arity(2, "(imply A B)")?;
            Formula::Imply(sub(&args[0])?, sub(&args[1])?)
        }
        "forall" | "exists" => {
            arity(2, &format!("({head} (?x - category) F)"))?;
            let q = Quant {
                binding: parse_binding(&args[0], file)?,
                body: sub(&args[1])?,
                span: open,
            };
            if head == "forall" {
                Formula::ForAll(q)
            } else {
                Formula::Exists(q)
            }
        }
        "forn" => {
            arity(3, "(forn (N) (?x - category) F)")?;
            let n = parse_count(&args[0], file)?;
            Formula::ForN(
                n,
                Quant {
                    binding: parse_binding(&args[1], file)?,
                    body: sub(&args[2])?,
                    span: open,
                },
            )
        }
        "forpairs" => {
            arity(3, "(forpairs (?x - c1) (?y - c2) F)")?;
            Formula::ForPairs(PairQuant {
                first: parse_binding(&args[0], file)?,
                second: parse_binding(&args[1], file)?,
                body: sub(&args[2])?,
                span: open,
            })
        }
        "fornpairs" => {
            arity(4, "(fornpairs (N) (?x - c1) (?y - c2) F)")?;
            let n = parse_count(&args[0], file)?;
            Formula::ForNPairs(
                n,
                PairQuant {
                    first: parse_binding(&args[1], file)?,
                    second: parse_binding(&args[2], file)?,
                    body: sub(&args[3])?,
                    span: open,
                },
            )
        }
        _ => unreachable!("is_connective covers every head"),
    })
}
