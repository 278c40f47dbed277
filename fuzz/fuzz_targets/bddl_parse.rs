//! BDDL reader, parser, compiler and evaluator on arbitrary bytes.
#![no_main]

use dynaplan_bddl::{Arg, Compiled, parse_formula, parse_problem};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(src) = std::str::from_utf8(data) else {
        return;
    };
    match parse_problem(src, "fuzz.bddl") {
        Ok(p) => {
            if let Ok(c) = Compiled::new(&p, "fuzz.bddl") {
                let facts = |pred: &str, args: &[Arg<'_>]| pred.len() % 2 == args.len() % 2;
                let _ = c.goal_holds(&facts);
            }
        }
        Err(e) => assert!(e.line >= 1 && e.column >= 1, "unlocated error {e}"),
    }
    let _ = parse_formula(src, "fuzz.bddl");
});
