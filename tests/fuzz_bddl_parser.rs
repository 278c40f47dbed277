//! Property test (proptest, stable Rust): the BDDL reader, parser, compiler and evaluator never
//! panic, abort or overflow the stack on any input, and every parse error is located (line and
//! column from 1). Inputs: token soup from BDDL's vocabulary, arbitrary text, byte-level edits
//! of the bundled task files, and nesting far past the limit. `fuzz/` has the cargo-fuzz target
//! for longer runs.

use dynaplan_bddl::{Arg, Compiled, parse_formula, parse_problem};
use proptest::prelude::*;

const WORDS: &[&str] = &[
    "(",
    "(",
    "(",
    ")",
    ")",
    ")",
    " ",
    "\n",
    "and",
    "or",
    "not",
    "imply",
    "forall",
    "exists",
    "forn",
    "forpairs",
    "fornpairs",
    "?x",
    "?y",
    "-",
    "apple.n.01",
    "apple.n.01_1",
    "table.n.02_1",
    "table.n.02",
    "ontop",
    "inside",
    "cooked",
    ":goal",
    ":init",
    ":objects",
    ":domain",
    "define",
    "problem",
    ";",
    "2",
    "(2)",
    "é",
    "\"",
    "?",
    "()",
];

fn token_soup() -> impl Strategy<Value = String> {
    prop::collection::vec(prop::sample::select(WORDS), 0..160).prop_map(|v| v.join(" "))
}

fn bundled() -> &'static [String] {
    static FILES: std::sync::OnceLock<Vec<String>> = std::sync::OnceLock::new();
    FILES.get_or_init(|| {
        let dir = dynaplan::default_assets().join("tasks");
        let mut v: Vec<_> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "bddl"))
            .collect();
        v.sort();
        v.iter()
            .map(|p| std::fs::read_to_string(p).unwrap())
            .collect()
    })
}

/// Parse, compile and evaluate; panics only if a property fails.
fn exercise(src: &str) {
    match parse_problem(src, "fuzz.bddl") {
        Ok(p) => {
            if let Ok(c) = Compiled::new(&p, "fuzz.bddl") {
                let facts = |pred: &str, args: &[Arg<'_>]| pred.len() % 2 == args.len() % 2;
                let _ = c.goal_holds(&facts);
                let _ = c.conjuncts_satisfied(&facts);
                for i in 0..c.goal_conjuncts() {
                    let _ = c.goal().conjunct_objects(i);
                }
            }
        }
        Err(e) => assert!(e.line >= 1 && e.column >= 1, "unlocated error {e}"),
    }
    if let Err(e) = parse_formula(src, "fuzz.bddl") {
        assert!(e.line >= 1 && e.column >= 1, "unlocated error {e}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn token_soup_never_panics(src in token_soup()) {
        exercise(&src);
    }

    #[test]
    fn arbitrary_text_never_panics(src in "\\PC{0,400}") {
        exercise(&src);
    }

    #[test]
    fn edited_bundled_tasks_never_panic(
        file in any::<prop::sample::Index>(),
        edits in prop::collection::vec((any::<prop::sample::Index>(), prop::sample::select(WORDS)), 1..6),
    ) {
        let mut src = file.get(bundled()).clone();
        for (at, w) in edits {
            let mut i = at.index(src.len() + 1);
            while !src.is_char_boundary(i) {
                i -= 1;
            }
            src.insert_str(i, w);
        }
        exercise(&src);
    }

    #[test]
    fn any_nesting_depth_is_handled(depth in 0usize..20_000, head in prop::sample::select(&["and", "or", "not", ""][..])) {
        let src = format!("(define (problem p) (:goal {}(ontop a b){}))", format!("({head} ").repeat(depth), ")".repeat(depth));
        exercise(&src);
    }
}
