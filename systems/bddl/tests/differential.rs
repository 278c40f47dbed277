//! Differential test against the reference evaluator of the `bddl` package.
//!
//! Runs `scripts/bddl/gen_fixtures.py` (which evaluates every shipped
//! definition's top-level goal conjuncts on random states with the package's
//! own condition evaluation) into a temporary folder, then evaluates the same
//! states with this crate and requires identical answers.

mod common;

use std::collections::HashSet;
use std::process::Command;

use dynaplan_bddl::{Arg, Compiled, Facts, parse_problem};
use serde_json::Value;

/// The set of true ground atoms of one state, keyed "pred arg1 arg2".
struct AtomSet<'a> {
    compiled: &'a Compiled,
    true_atoms: HashSet<String>,
}

impl Facts for AtomSet<'_> {
    fn holds(&self, predicate: &str, args: &[Arg<'_>]) -> bool {
        let mut key = predicate.to_string();
        for a in args {
            key.push(' ');
            match *a {
                Arg::Obj(i) => key.push_str(self.compiled.object_name(i)),
                Arg::Word(w) => key.push_str(w),
            }
        }
        self.true_atoms.contains(&key)
    }
}

#[test]
fn differential_against_bddl_reference() {
    let python = common::python();
    let pkg = match common::bddl_package_dir(&python) {
        Ok(d) => d,
        Err(reason) => return common::skip("differential", &reason),
    };
    let corpus = common::problem_files(&pkg.join("activity_definitions"));
    let script = common::repo_root().join("scripts/bddl/gen_fixtures.py");
    let tmp = tempfile::tempdir().unwrap();
    let seed = std::env::var("DYNAPLAN_FIXTURE_SEED").unwrap_or_else(|_| "7".into());
    let out = Command::new(&python)
        .arg(&script)
        .arg("--out")
        .arg(tmp.path())
        .args(["--states", "40", "--seed", &seed])
        .output()
        .expect("run gen_fixtures.py");
    assert!(
        out.status.success(),
        "gen_fixtures.py failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(tmp.path().join("summary.json")).unwrap())
            .unwrap();
    let fixtures = std::fs::read_to_string(tmp.path().join("fixtures.jsonl")).unwrap();

    let mut definitions = 0usize;
    let mut synthetic = 0usize;
    let mut reference_errors = Vec::new();
    let mut states = 0usize;
    let mut conjunct_evals = 0usize;
    let mut goal_true = 0usize;
    let mut disagreements = Vec::new();
    for line in fixtures.lines() {
        let rec: Value = serde_json::from_str(line).unwrap();
        if rec["synthetic"].as_bool().unwrap() {
            synthetic += 1;
        } else {
            definitions += 1;
        }
        let path = rec["path"].as_str().unwrap();
        if let Some(e) = rec.get("error") {
            reference_errors.push(format!("{path}: {e}"));
            continue;
        }
        let src = std::fs::read_to_string(path).unwrap();
        let problem = parse_problem(&src, path).unwrap_or_else(|e| panic!("{e}"));
        let compiled = Compiled::new(&problem, path).unwrap_or_else(|e| panic!("{e}"));
        let k = rec["conjuncts"].as_u64().unwrap() as usize;
        if compiled.goal_conjuncts() != k {
            disagreements.push(format!(
                "{path}: {} top-level conjuncts, reference has {k}",
                compiled.goal_conjuncts()
            ));
            continue;
        }
        for (si, st) in rec["states"].as_array().unwrap().iter().enumerate() {
            let true_atoms: HashSet<String> = st["true"]
                .as_array()
                .unwrap()
                .iter()
                .map(|a| {
                    let parts: Vec<&str> = a
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(|x| x.as_str().unwrap())
                        .collect();
                    parts.join(" ")
                })
                .collect();
            let facts = AtomSet {
                compiled: &compiled,
                true_atoms,
            };
            let expected: Vec<bool> = st["truths"]
                .as_array()
                .unwrap()
                .iter()
                .map(|b| b.as_bool().unwrap())
                .collect();
            let got = compiled.conjunct_truths(&facts);
            states += 1;
            conjunct_evals += expected.len();
            for (c, (g, e)) in got.iter().zip(&expected).enumerate() {
                if g != e {
                    disagreements.push(format!(
                        "{path}: state {si}, conjunct {c}: ours {g}, reference {e}"
                    ));
                }
            }
            let all = expected.iter().all(|&b| b);
            goal_true += usize::from(all);
            if compiled.goal_holds(&facts) != all {
                disagreements.push(format!("{path}: state {si}: goal_holds differs"));
            }
            if compiled.conjuncts_satisfied(&facts) != expected.iter().filter(|&&b| b).count() {
                disagreements.push(format!("{path}: state {si}: conjuncts_satisfied differs"));
            }
        }
    }
    let (corpus_sum, syn_sum) = (&summary["corpus"], &summary["synthetic"]);
    println!(
        "differential: {definitions} shipped definitions + {synthetic} synthetic problems, {states} states, \
         {conjunct_evals} conjunct evaluations ({goal_true} states with the whole goal true), \
         {} disagreements, {} reference errors",
        disagreements.len(),
        reference_errors.len(),
    );
    println!(
        "  shipped: {} states, {} conjuncts, never true {}, never false {}; synthetic: {} states, \
         {} conjuncts, never true {}, never false {} (constant conjuncts are expected there)",
        corpus_sum["states"],
        corpus_sum["conjuncts"],
        corpus_sum["conjuncts_never_true"],
        corpus_sum["conjuncts_never_false"],
        syn_sum["states"],
        syn_sum["conjuncts"],
        syn_sum["conjuncts_never_true"],
        syn_sum["conjuncts_never_false"],
    );
    println!(
        "  trivial-backend predicates corrected: {}; bddl {}",
        summary["patched_predicates"], summary["bddl_version"]
    );
    for d in disagreements.iter().take(30) {
        println!("  {d}");
    }
    assert_eq!(
        definitions,
        corpus.len(),
        "fixture does not cover the corpus"
    );
    assert!(synthetic > 0, "no synthetic problems");
    assert!(
        reference_errors.is_empty(),
        "reference failed on: {reference_errors:#?}"
    );
    assert!(
        states >= (definitions + synthetic) * 20,
        "too few states: {states}"
    );
    assert!(goal_true > 0, "no state satisfies a whole goal");
    assert_eq!(
        corpus_sum["conjuncts_never_true"], 0,
        "a shipped conjunct is never true in the fixtures"
    );
    assert_eq!(
        corpus_sum["conjuncts_never_false"], 0,
        "a shipped conjunct is never false in the fixtures"
    );
    assert!(
        disagreements.is_empty(),
        "{} disagreements",
        disagreements.len()
    );
}
