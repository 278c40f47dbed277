//! Parses and compiles every activity definition shipped by the `bddl` package.

mod common;

use dynaplan_bddl::{Compiled, check_paths, parse_problem};

#[test]
fn behavior_corpus_parses_and_compiles() {
    let python = common::python();
    let pkg = match common::bddl_package_dir(&python) {
        Ok(d) => d,
        Err(reason) => return common::skip("behavior_corpus", &reason),
    };
    let defs = pkg.join("activity_definitions");
    let files = common::problem_files(&defs);
    assert!(
        !files.is_empty(),
        "no problem*.bddl under {}",
        defs.display()
    );

    let mut failures = Vec::new();
    let mut conjuncts = 0usize;
    let mut objects = 0usize;
    for f in &files {
        let name = f.display().to_string();
        let src = std::fs::read_to_string(f).unwrap();
        match parse_problem(&src, &name).and_then(|p| Compiled::new(&p, &name).map(|c| (p, c))) {
            Ok((p, c)) => {
                assert!(!p.objects.is_empty(), "{name}: no objects");
                assert_eq!(c.init_literals().len(), p.init.len(), "{name}");
                conjuncts += c.goal_conjuncts();
                objects += p.objects.len();
            }
            Err(e) => failures.push(e.to_string()),
        }
    }
    // The folder check must agree (it also skips the two domain files).
    let report = check_paths(std::slice::from_ref(&defs));
    println!(
        "behavior_corpus: {}/{} definitions parsed and compiled ({} objects, {} top-level goal conjuncts); \
         check_paths: checked {}, ok {}, {} domain file(s) skipped, {} warning(s)",
        files.len() - failures.len(),
        files.len(),
        objects,
        conjuncts,
        report.checked,
        report.ok,
        report.skipped.len(),
        report.warnings.len()
    );
    for w in &report.warnings {
        println!("  warning: {w}");
    }
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
    assert_eq!(report.checked, files.len());
    assert_eq!(report.ok, files.len(), "{:?}", report.failures);
}
