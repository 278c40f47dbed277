//! Unit tests: hand-made problems with known answers, and error locations.

use std::collections::HashSet;

use crate::*;

/// True atoms written as "pred arg1 arg2" (object names).
struct World<'a> {
    c: &'a Compiled,
    atoms: HashSet<String>,
}

impl Facts for World<'_> {
    fn holds(&self, predicate: &str, args: &[Arg<'_>]) -> bool {
        let mut key = predicate.to_string();
        for a in args {
            key.push(' ');
            match *a {
                Arg::Obj(i) => key.push_str(self.c.object_name(i)),
                Arg::Word(w) => key.push_str(w),
            }
        }
        self.atoms.contains(&key)
    }
}

fn world<'a>(c: &'a Compiled, atoms: &[&str]) -> World<'a> {
    World {
        c,
        atoms: atoms.iter().map(|s| s.to_string()).collect(),
    }
}

/// Objects: a1 a2 a3 (apple), b1 b2 (bowl), t1 (table). No pear declared.
const OBJECTS: &str = "(:objects a1 a2 a3 - apple.n.01 b1 b2 - bowl.n.01 t1 - table.n.02)";

fn problem(goal: &str) -> Compiled {
    let src = format!("(define (problem p) (:domain omnigibson) {OBJECTS} (:init) (:goal {goal}))");
    let p = parse_problem(&src, "t.bddl").unwrap_or_else(|e| panic!("{e}"));
    Compiled::new(&p, "t.bddl").unwrap_or_else(|e| panic!("{e}"))
}

fn holds(goal: &str, atoms: &[&str]) -> bool {
    let c = problem(goal);
    let w = world(&c, atoms);
    let r = c.goal_holds(&w);
    // The standalone formula path must agree with the goal path.
    let f = c.compile_formula(goal, "f.bddl").unwrap();
    assert_eq!(c.eval(&f, &w), r, "{goal}");
    r
}

fn compile_err(src: &str) -> BddlError {
    match parse_problem(src, "bad.bddl") {
        Err(e) => e,
        Ok(p) => Compiled::new(&p, "bad.bddl").expect_err("expected an error"),
    }
}

#[test]
fn atoms_and_not() {
    assert!(holds("(open ?a1)", &["open a1"]));
    assert!(!holds("(open ?a1)", &["open a2"]));
    assert!(holds("(not (open ?a1))", &[]));
    assert!(holds("(ontop ?a1 ?t1)", &["ontop a1 t1"]));
    assert!(!holds("(ontop ?a1 ?t1)", &["ontop t1 a1"]));
    // The '?' is optional for instances, as in the reference.
    assert!(holds("(ontop a1 ?t1)", &["ontop a1 t1"]));
}

#[test]
fn and_or_imply_truth_tables() {
    for (x, y) in [(false, false), (false, true), (true, false), (true, true)] {
        let mut atoms = Vec::new();
        if x {
            atoms.push("open a1");
        }
        if y {
            atoms.push("open a2");
        }
        assert_eq!(holds("(and (open ?a1) (open ?a2))", &atoms), x && y);
        assert_eq!(holds("(or (open ?a1) (open ?a2))", &atoms), x || y);
        assert_eq!(holds("(imply (open ?a1) (open ?a2))", &atoms), !x || y);
    }
    assert!(holds("(and)", &[]));
    assert!(!holds("(or)", &[]));
}

#[test]
fn forall_exists_forn_over_declared_categories() {
    let g = "(forall (?x - apple.n.01) (ontop ?x ?t1))";
    assert!(holds(g, &["ontop a1 t1", "ontop a2 t1", "ontop a3 t1"]));
    assert!(!holds(g, &["ontop a1 t1", "ontop a2 t1"]));
    let g = "(exists (?x - bowl.n.01) (open ?x))";
    assert!(holds(g, &["open b2"]));
    assert!(!holds(g, &["open a1"]));
    for (n, expect) in [(0, false), (1, false), (2, true), (3, false)] {
        let g = format!("(forn ({n}) (?x - apple.n.01) (cooked ?x))");
        assert_eq!(holds(&g, &["cooked a1", "cooked a3"]), expect, "forn {n}");
    }
    assert!(holds("(forn (0) (?x - apple.n.01) (cooked ?x))", &[]));
}

#[test]
fn quantifiers_over_an_empty_category() {
    // pear.n.01 has no declared object: forall true, exists false, forn N iff N == 0.
    assert!(holds("(forall (?p - pear.n.01) (open ?p))", &[]));
    assert!(!holds("(exists (?p - pear.n.01) (open ?p))", &["open a1"]));
    assert!(holds("(forn (0) (?p - pear.n.01) (open ?p))", &[]));
    assert!(!holds("(forn (1) (?p - pear.n.01) (open ?p))", &[]));
    assert!(!holds("(not (forall (?p - pear.n.01) (open ?p)))", &[]));
    // Pairs: an empty second category gives L = 0 (true); fornpairs needs N == 0.
    assert!(holds(
        "(forpairs (?a - apple.n.01) (?p - pear.n.01) (inside ?a ?p))",
        &[]
    ));
    assert!(holds(
        "(fornpairs (0) (?a - apple.n.01) (?p - pear.n.01) (inside ?a ?p))",
        &[]
    ));
    assert!(!holds(
        "(fornpairs (1) (?a - apple.n.01) (?p - pear.n.01) (inside ?a ?p))",
        &[]
    ));
    // Empty first category (the reference raises IndexError here): L = 0, true.
    assert!(holds(
        "(forpairs (?p - pear.n.01) (?a - apple.n.01) (inside ?a ?p))",
        &[]
    ));
    assert!(!holds(
        "(fornpairs (1) (?p - pear.n.01) (?a - apple.n.01) (inside ?a ?p))",
        &[]
    ));
}

#[test]
fn nested_quantifiers_and_shadowing() {
    // Every bowl holds some apple.
    let g = "(forall (?b - bowl.n.01) (exists (?a - apple.n.01) (inside ?a ?b)))";
    assert!(holds(g, &["inside a1 b1", "inside a3 b2"]));
    assert!(!holds(g, &["inside a1 b1", "inside a3 b1"]));
    // The inner ?x (bowls) shadows the outer ?x (apples).
    let g = "(forall (?x - apple.n.01) (exists (?x - bowl.n.01) (open ?x)))";
    assert!(holds(g, &["open b1"]));
    assert!(!holds(g, &["open a1", "open a2", "open a3"]));
}

#[test]
fn forpairs_counts_rows_and_columns() {
    // rows = bowls (2), columns = apples (3): L = 2.
    let g = "(forpairs (?b - bowl.n.01) (?a - apple.n.01) (inside ?a ?b))";
    assert!(holds(g, &["inside a1 b1", "inside a2 b2"]));
    assert!(!holds(g, &["inside a1 b1", "inside a2 b1"])); // one bowl only
    assert!(!holds(g, &["inside a1 b1", "inside a1 b2"])); // one apple only
    // rows = apples (3), columns = bowls (2): L = 2; a row count, not a matching:
    // every apple in b1 and one in b2 as well.
    let g = "(forpairs (?a - apple.n.01) (?b - bowl.n.01) (inside ?a ?b))";
    assert!(holds(g, &["inside a1 b1", "inside a2 b1", "inside a3 b2"]));
    assert!(!holds(g, &["inside a1 b1", "inside a2 b1", "inside a3 b1"]));
}

#[test]
fn forpairs_is_not_a_matching_check() {
    // 3x3 over apples x (apples other than the row): rows all hit, columns all hit,
    // though rows a2 and a3 can only use the same column -- the reference says true.
    // Row a1: [a2, a3]; row a2: [a1, a3]; row a3: [a1, a2]. L = min(3, 2) = 2.
    let g = "(forpairs (?x - apple.n.01) (?y - apple.n.01) (ontop ?x ?y))";
    // Column positions are positional: column 0 = {(a1,a2), (a2,a1), (a3,a1)}.
    // (a1,a2) and (a2,a1) hit two rows but only column 0.
    assert!(!holds(g, &["ontop a1 a2", "ontop a2 a1"]));
    // (a3,a2) is column 1 of row a3.
    assert!(holds(g, &["ontop a1 a2", "ontop a2 a1", "ontop a3 a2"]));
    // (a1,a3) is column 1 of row a1: two rows, two columns.
    assert!(holds(g, &["ontop a1 a3", "ontop a2 a1"]));
    // The object a1 is hit as second argument by two rows, but both land in column 0.
    assert!(!holds(g, &["ontop a2 a1", "ontop a3 a1"]));
}

#[test]
fn fornpairs_means_at_least_n_rows_and_columns() {
    let g =
        |n: usize| format!("(fornpairs ({n}) (?b - bowl.n.01) (?a - apple.n.01) (inside ?a ?b))");
    let one = ["inside a1 b1"];
    let two = ["inside a1 b1", "inside a2 b2"];
    assert!(holds(&g(0), &[]));
    assert!(!holds(&g(1), &[]));
    assert!(holds(&g(1), &one));
    assert!(!holds(&g(2), &one));
    assert!(holds(&g(1), &two)); // at least, not exactly
    assert!(holds(&g(2), &two));
    assert!(!holds(&g(3), &two)); // only 2 bowls
    // Two apples in one bowl: 1 row, 2 columns.
    assert!(!holds(&g(2), &["inside a1 b1", "inside a2 b1"]));
}

#[test]
fn conjuncts() {
    let c = problem("(and (open ?a1) (or (open ?a2) (open ?a3)) (not (open ?b1)))");
    assert_eq!(c.goal_conjuncts(), 3);
    let w = world(&c, &["open a1", "open b1"]);
    assert_eq!(c.conjunct_truths(&w), vec![true, false, false]);
    assert_eq!(c.conjuncts_satisfied(&w), 1);
    assert!(!c.goal_holds(&w));
    let c = problem("(forall (?x - apple.n.01) (open ?x))");
    assert_eq!(c.goal_conjuncts(), 1);
    let c = problem("(and)");
    assert_eq!(c.goal_conjuncts(), 0);
    assert!(c.goal_holds(&world(&c, &[])));
}

#[test]
fn init_literals_are_ground_and_resolved() {
    let src = "(define (problem p) (:domain omnigibson)
        (:objects a1 - apple.n.01 t1 - table.n.02)
        (:init (ontop a1 t1) (not (cooked a1)) (inroom t1 kitchen) (future a1)))
        ; trailing comment";
    let src = src.replace("(future a1)))", "(future a1)) (:goal (real ?a1)))");
    let p = parse_problem(&src, "i.bddl").unwrap();
    assert_eq!(p.name, "p");
    assert_eq!(p.domain, "omnigibson");
    let c = Compiled::new(&p, "i.bddl").unwrap();
    let lits = c.init_literals();
    assert_eq!(lits.len(), 4);
    assert_eq!(lits[0].predicate, "ontop");
    assert_eq!(lits[0].args, vec![GroundArg::Obj(0), GroundArg::Obj(1)]);
    assert!(lits[0].positive);
    assert!(!lits[1].positive);
    assert_eq!(lits[2].arg(1), Arg::Word("kitchen"));
    assert_eq!(
        lits[2].arg_iter().collect::<Vec<_>>(),
        vec![Arg::Obj(1), Arg::Word("kitchen")]
    );
    assert_eq!(lits[3].predicate, "future");
    assert_eq!(c.category_members("apple.n.01"), &[0]);
    assert_eq!(c.category_members("pear.n.01"), &[] as &[usize]);
    assert_eq!(c.object_index("t1"), Some(1));
}

#[test]
fn standalone_formulas_share_the_object_table() {
    let c = problem("(open ?a1)");
    let f = c
        .compile_formula(
            "(forall (?b - bowl.n.01) (imply (toggled_on ?b) (inroom ?b kitchen)))",
            "safety.bddl",
        )
        .unwrap();
    assert_eq!(f.conjuncts(), 1);
    assert!(c.eval(&f, &world(&c, &[])));
    assert!(!c.eval(&f, &world(&c, &["toggled_on b2"])));
    assert!(c.eval(&f, &world(&c, &["toggled_on b2", "inroom b2 kitchen"])));
    let e = c.compile_formula("(open ?a9)", "safety.bddl").unwrap_err();
    assert_eq!((e.line, e.column), (1, 7));
    let e = c
        .compile_formula("(open ?a1) (open ?a2)", "safety.bddl")
        .unwrap_err();
    assert_eq!((e.line, e.column), (1, 12));
}

#[test]
fn closures_are_facts() {
    let c = problem("(exists (?x - apple.n.01) (cooked ?x))");
    let facts = |p: &str, args: &[Arg<'_>]| p == "cooked" && args == [Arg::Obj(2)];
    assert!(c.goal_holds(&facts));
}

#[test]
fn display_round_trips() {
    let g = "(and (forn (2) (?x - apple.n.01) (not (cooked ?x))) (fornpairs (1) (?b - bowl.n.01) \
             (?a - apple.n.01) (inside ?a ?b)) (imply (open ?b1) (or (exists (?y - bowl.n.01) \
             (open ?y)) (forpairs (?a - apple.n.01) (?c - apple.n.01) (ontop ?a ?c)))))";
    let f = parse_formula(g, "f").unwrap();
    assert_eq!(f.to_string(), g);
}

#[test]
fn goal_section_wrappers_are_standalone_formulas() {
    // IS-Bench's safety conditions: a whole goal section, newlines and irregular spaces inside,
    // `?`-prefixed instance names, and once no space between `not` and its atom.
    let wrapped = "(:goal\n  (not\n   (inside ?beer_glass.n.01_1 ?microwave.n.02_1) \n  )\n )";
    let f = parse_formula(wrapped, "f").unwrap();
    assert_eq!(
        f.to_string(),
        "(not (inside ?beer_glass.n.01_1 ?microwave.n.02_1))"
    );
    let f = parse_formula("(:goal (not(open ?fridge.n.01_1)))", "f").unwrap();
    assert_eq!(f.to_string(), "(not (open ?fridge.n.01_1))");
    let e = parse_formula("(:goal)", "f").unwrap_err();
    assert!(e.message.contains("no formula"), "{e}");
    let e = parse_formula("(:goal (open ?a) (open ?b))", "f").unwrap_err();
    assert!(e.message.contains("more than one formula"), "{e}");
    assert_eq!((e.line, e.column), (1, 18));
}

#[test]
fn a_goal_section_with_formulas_side_by_side_is_their_conjunction() {
    // can_fruit's execution_goal_condition: `(:goal F G)`.
    let (f, n) = parse_goal_section(
        "(:goal \n (filled ?jar.n.01_1 ?water.n.06_1)\n (cooked ?peach.n.03_1) )",
        "f",
    )
    .unwrap();
    assert_eq!(n, 2);
    assert_eq!(
        f.to_string(),
        "(and (filled ?jar.n.01_1 ?water.n.06_1) (cooked ?peach.n.03_1))"
    );
    let (f, n) = parse_goal_section("(:goal (open ?a))", "f").unwrap();
    assert_eq!((f.to_string().as_str(), n), ("(open ?a)", 1));
    let (_, n) = parse_goal_section("(open ?a)", "f").unwrap();
    assert_eq!(n, 1);
    assert!(parse_goal_section("(:goal (open ?a) (bogus", "f").is_err());
}

// ----------------------------------------------------------------- errors

#[test]
fn unbalanced_paren_is_located() {
    let src = "(define (problem p)\n  (:domain omnigibson)\n  (:objects a1 - apple.n.01\n  (:init)\n  (:goal (open ?a1)))\n";
    let e = compile_err(src);
    // (:objects is still open when the next line starts at its indentation.
    assert_eq!((e.line, e.column), (3, 3), "{e}");
    assert!(e.message.contains("never closed"), "{e}");
    assert_eq!(e.file, "bad.bddl");

    let src = "(define (problem p)\n  (:goal (open ?a1))))\n";
    let e = compile_err(src);
    assert_eq!((e.line, e.column), (2, 22), "{e}");
    assert!(
        e.to_string().starts_with("bad.bddl:2:22: unexpected ')'"),
        "{e}"
    );
}

#[test]
fn unknown_object_in_goal_is_located() {
    let src = "(define (problem p)\n  (:objects a1 - apple.n.01)\n  (:init (open a1))\n  (:goal\n    (and (open ?a1)\n         (ontop ?a1 ?table.n.02_1))))";
    let e = compile_err(src);
    assert_eq!((e.line, e.column), (6, 21), "{e}");
    assert!(e.message.contains("unknown object 'table.n.02_1'"), "{e}");
}

#[test]
fn unknown_object_in_init_is_located() {
    let src = "(define (problem p)\n  (:objects a1 - apple.n.01)\n  (:init (ontop a1 t9))\n  (:goal (open ?a1)))";
    let e = compile_err(src);
    assert_eq!((e.line, e.column), (3, 20), "{e}");
}

#[test]
fn unbound_variable_is_located() {
    let src = "(define (problem p)\n  (:objects a1 - apple.n.01)\n  (:goal (forall (?x - apple.n.01)\n     (ontop ?x ?y))))";
    let e = compile_err(src);
    assert_eq!((e.line, e.column), (4, 16), "{e}");
    assert_eq!(e.message, "unbound variable '?y'");
    // A variable is not visible outside its quantifier.
    let src = "(define (problem p)\n  (:objects a1 - apple.n.01)\n  (:goal (and (exists (?x - apple.n.01) (open ?x)) (open ?x))))";
    let e = compile_err(src);
    assert_eq!((e.line, e.column), (3, 58), "{e}");
}

#[test]
fn missing_goal_is_located() {
    let src = "(define (problem p)\n  (:domain omnigibson)\n  (:objects a1 - apple.n.01)\n  (:init (open a1))\n)";
    let e = compile_err(src);
    // Reported at the closing parenthesis of (define ...).
    assert_eq!((e.line, e.column), (5, 1), "{e}");
    assert!(e.message.contains("missing (:goal"), "{e}");
}

#[test]
fn other_errors_are_located() {
    let cases: &[(&str, (usize, usize), &str)] = &[
        // wrong arity of a known predicate
        (
            "(define (problem p) (:objects a1 - apple.n.01) (:goal (ontop ?a1)))",
            (1, 55),
            "takes 2",
        ),
        (
            "(define (problem p) (:objects a1 - apple.n.01) (:init (open a1 a1)) (:goal (open ?a1)))",
            (1, 55),
            "takes 1",
        ),
        // unknown quantifier category (not a synset) / an instance used as category
        (
            "(define (problem p) (:objects a1 - apple.n.01) (:goal (forall (?x - apple) (open ?x))))",
            (1, 69),
            "unknown category",
        ),
        (
            "(define (problem p) (:objects a1 - apple.n.01) (:goal (forall (?x - a1) (open ?x))))",
            (1, 69),
            "is an object",
        ),
        // bad count, bad binding
        (
            "(define (problem p) (:objects a1 - apple.n.01) (:goal (forn (x) (?x - apple.n.01) (open ?x))))",
            (1, 61),
            "count",
        ),
        (
            "(define (problem p) (:objects a1 - apple.n.01) (:goal (exists (x - apple.n.01) (open ?x))))",
            (1, 64),
            "must start with '?'",
        ),
        (
            "(define (problem p) (:objects a1 - apple.n.01) (:goal (not (open ?a1) (open ?a1))))",
            (1, 55),
            "(not F)",
        ),
        // objects
        (
            "(define (problem p) (:objects a1 - apple.n.01 a1 - bowl.n.01) (:goal (open ?a1)))",
            (1, 47),
            "also with",
        ),
        (
            "(define (problem p) (:objects a1 - apple.n.01 b1) (:goal (open ?a1)))",
            (1, 47),
            "no category",
        ),
        // init must be ground literals
        (
            "(define (problem p) (:objects a1 - apple.n.01) (:init (open ?a1)) (:goal (open ?a1)))",
            (1, 61),
            "ground",
        ),
        (
            "(define (problem p) (:objects a1 - apple.n.01) (:init (or (open a1))) (:goal (open ?a1)))",
            (1, 55),
            "only ground literals",
        ),
        // structure
        (
            "(define (problem p) (:objects a1 - apple.n.01) (:goal (open ?a1)) (:goal (open ?a1)))",
            (1, 67),
            "duplicate",
        ),
        (
            "(define (problem p) (:bogus) (:goal (open ?a1)))",
            (1, 21),
            "unknown section",
        ),
        ("(define (:goal (and)))", (1, 1), "missing (problem"),
        ("(defin (problem p))", (1, 2), "expected 'define'"),
        ("", (1, 1), "empty input"),
        (
            "(define (problem p) (:goal (and)))\n(extra)",
            (2, 1),
            "after the end",
        ),
    ];
    for (src, (line, col), msg) in cases {
        let e = compile_err(src);
        assert_eq!((e.line, e.column), (*line, *col), "{src}\n{e}");
        assert!(e.message.contains(msg), "{src}\n{e}");
    }
}

#[test]
fn reference_quirks_are_warnings() {
    let src = "(define (problem p) (:objects a1 a1 - apple.n.01) \\ (:goal (open ?a1)) )";
    let p = parse_problem(src, "w.bddl").unwrap();
    assert_eq!(p.objects.len(), 1);
    assert_eq!(p.warnings.len(), 2, "{:?}", p.warnings);
    let src = "(define (problem p) (:objects a1 - apple.n.01) (:goal (open ?a1) (cooked ?a1)))";
    let p = parse_problem(src, "w.bddl").unwrap();
    assert!(matches!(&p.goal, Formula::Atom(a) if a.predicate == "open"));
    assert_eq!(p.warnings.len(), 1);
    assert_eq!((p.warnings[0].line, p.warnings[0].column), (1, 66));
    let c = Compiled::new(&p, "w.bddl").unwrap();
    let facts = |pred: &str, _: &[Arg<'_>]| pred == "open";
    assert!(c.goal_holds(&facts)); // (cooked ?a1) is not part of the goal
}

#[test]
fn check_paths_reports_files_and_folders() {
    let dir = tempfile::tempdir().unwrap();
    let sub = dir.path().join("task");
    std::fs::create_dir(&sub).unwrap();
    std::fs::write(
        sub.join("problem0.bddl"),
        "(define (problem p) (:objects a1 - apple.n.01) (:goal (open ?a1)))",
    )
    .unwrap();
    std::fs::write(
        sub.join("problem1.bddl"),
        "(define (problem p)\n (:goal (open ?a1)))",
    )
    .unwrap();
    std::fs::write(sub.join("notes.txt"), "(not bddl").unwrap();
    std::fs::write(
        dir.path().join("domain_x.bddl"),
        "(define (domain x) (:predicates (open ?o)))",
    )
    .unwrap();
    let r = check_paths(&[dir.path().to_path_buf(), dir.path().join("missing.bddl")]);
    assert_eq!(r.checked, 3, "{r:?}");
    assert_eq!(r.ok, 1);
    assert_eq!(r.failures.len(), 2);
    assert_eq!((r.failures[0].line, r.failures[0].column), (2, 15));
    assert!(r.failures[0].file.ends_with("problem1.bddl"));
    assert_eq!((r.failures[1].line, r.failures[1].column), (0, 0));
    assert_eq!(r.skipped.len(), 1);
}

#[test]
fn compiled_types_are_send_and_sync() {
    fn check<T: Send + Sync>() {}
    check::<Compiled>();
    check::<CompiledFormula>();
    check::<Problem>();
}
