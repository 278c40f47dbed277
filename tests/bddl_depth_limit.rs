//! Deeply nested BDDL is a located error, never a stack overflow: `dynaplan bddl check` on a
//! problem with 10k nested `(and` and on 200k nested parentheses exits 1 with file:line:column and
//! what was expected, and the library parsers return the same error.

use std::process::Command;

fn check(path: &std::path::Path) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_dynaplan"))
        .args(["bddl", "check"])
        .arg(path)
        .output()
        .unwrap();
    let text =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    // A stack overflow kills the process with a signal: no exit code.
    assert!(out.status.code().is_some(), "killed by a signal: {text}");
    (out.status.success(), text)
}

#[test]
fn ten_thousand_nested_ands_are_a_located_error() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("deep.bddl");
    let src = format!(
        "(define (problem deep)\n  (:domain omnigibson)\n  (:objects a.n.01_1 - a.n.01)\n  (:init (on_floor a.n.01_1))\n  (:goal {}(open a.n.01_1){}))\n",
        "(and ".repeat(10_000),
        ")".repeat(10_000)
    );
    std::fs::write(&p, &src).unwrap();
    let (ok, text) = check(&p);
    assert!(!ok, "{text}");
    assert!(text.contains("deep.bddl:5:"), "{text}");
    assert!(text.contains("nested more than"), "{text}");
    let e = dynaplan_bddl::parse_problem(&src, "deep.bddl").unwrap_err();
    assert_eq!(e.line, 5, "{e}");
    let e = dynaplan_bddl::parse_formula(&src[src.find("(and").unwrap()..src.len() - 3], "f")
        .unwrap_err();
    assert!(e.message.contains("nested more than"), "{e}");
}

#[test]
fn two_hundred_thousand_parens_are_a_located_error() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("parens.bddl");
    // 200k balanced pairs, bare and inside a goal (both overflowed the stack before).
    std::fs::write(&p, "(".repeat(200_000) + &")".repeat(200_000)).unwrap();
    let (ok, text) = check(&p);
    assert!(!ok, "{text}");
    let col = dynaplan_bddl::MAX_NESTING + 1;
    assert!(text.contains(&format!("parens.bddl:1:{col}:")), "{text}");
    let goal = format!(
        "(define (problem p) (:goal {}{}))",
        "(".repeat(200_000),
        ")".repeat(200_000)
    );
    std::fs::write(&p, &goal).unwrap();
    let (ok, text) = check(&p);
    assert!(!ok && text.contains("nested more than"), "{text}");
}
