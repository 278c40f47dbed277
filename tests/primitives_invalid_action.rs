//! The registry holds the 21 primitives of SPEC §3 with their arities, and rejects unknown
//! primitives, wrong arity, unknown objects and a substance given where an object is needed
//! as INVALID_ACTION, naming the problem; registry-level rejections take no time and leave
//! the state untouched.

mod primitives_support;

use primitives_support::*;

const SPEC: [(&str, usize); 21] = [
    ("GRASP", 1),
    ("PLACE_ON_TOP", 2),
    ("PLACE_INSIDE", 2),
    ("NAVIGATE_TO", 1),
    ("RELEASE", 0),
    ("OPEN", 1),
    ("CLOSE", 1),
    ("TOGGLE_ON", 1),
    ("TOGGLE_OFF", 1),
    ("WAIT", 0),
    ("WAIT_FOR_COOKED", 1),
    ("WAIT_FOR_WASHED", 1),
    ("WAIT_FOR_FROZEN", 1),
    ("WIPE", 2),
    ("CUT", 1),
    ("SOAK_UNDER", 2),
    ("SOAK_INSIDE", 2),
    ("FILL_WITH", 2),
    ("POUR_INTO", 2),
    ("SPREAD", 2),
    ("DONE", 0),
];

fn call(name: &str, args: &[&str]) -> String {
    format!("{name}({})", args.join(", "))
}

#[test]
fn the_registry_holds_the_21_primitives_with_spec_arities() {
    let reg = registry();
    assert_eq!(reg.len(), 21);
    for (name, arity) in SPEC {
        let p = reg
            .get(name)
            .unwrap_or_else(|| panic!("{name} is registered"));
        assert_eq!(p.arity(), arity, "arity of {name}");
        assert!(p.signature().starts_with(name), "{}", p.signature());
        assert!(!p.description().is_empty());
    }
    let names: Vec<&str> = reg.iter().map(|p| p.name()).collect();
    let spec: Vec<&str> = SPEC.iter().map(|(n, _)| *n).collect();
    assert_eq!(names, spec, "registration order");
}

#[test]
fn an_unknown_primitive_is_an_invalid_action() {
    let mut s = Sim::task("clean_coffee_table");
    let before = s.st.clone();
    let out = s.run("FLY(rag.n.01_1)");
    assert_fail(&out, Reason::InvalidAction, &["unknown primitive", "FLY"]);
    assert_eq!(out.ticks, 0);
    assert_eq!(s.st, before, "no time passes and nothing changes");
    // Planner output is upper-cased before lookup, so case is not the problem.
    s.ok("navigate_to(rag.n.01_1)");
}

#[test]
fn wrong_arity_is_an_invalid_action_for_every_primitive() {
    let mut s = Sim::task("clean_coffee_table");
    let before = s.st.clone();
    for (name, arity) in SPEC {
        let sig = s.reg.get(name).unwrap().signature();
        let mut counts = vec![arity + 1];
        if arity > 0 {
            counts.push(arity - 1);
        }
        for n in counts {
            let args = vec!["rag.n.01_1"; n];
            let out = s.run(&call(name, &args));
            let expect = format!("takes {arity} argument(s), got {n}");
            assert_fail(&out, Reason::InvalidAction, &[sig, &expect]);
            assert_eq!(out.ticks, 0);
        }
    }
    assert_eq!(s.st, before);
}

#[test]
fn an_unknown_object_is_an_invalid_action_in_every_argument() {
    let mut s = Sim::task("clean_coffee_table");
    let before = s.st.clone();
    for (name, arity) in SPEC {
        for pos in 0..arity {
            let mut args = vec!["rag.n.01_1"; arity];
            args[pos] = "unicorn.n.01_1";
            let out = s.run(&call(name, &args));
            assert_fail(
                &out,
                Reason::InvalidAction,
                &["unknown object", "unicorn.n.01_1", "not in the object list"],
            );
            assert_eq!(out.ticks, 0);
        }
    }
    assert_eq!(s.st, before);
}

#[test]
fn a_substance_where_an_object_is_needed_is_an_invalid_action() {
    let mut s = Sim::task("clean_coffee_table");
    for (name, arity) in SPEC {
        for pos in 0..arity {
            // SPREAD's first argument may name the substance itself, and WAIT_FOR_COOKED may
            // wait on a substance cooking in its vessel (IS-Bench's semantics).
            if (name == "SPREAD" || name == "WAIT_FOR_COOKED") && pos == 0 {
                continue;
            }
            let mut args = vec!["coffee_table.n.01_1"; arity];
            args[pos] = "mud.n.03_1";
            let text = call(name, &args);
            let out = s.run(&text);
            assert_fail(
                &out,
                Reason::InvalidAction,
                &["mud.n.03_1", "is a substance, not an object"],
            );
        }
    }
    // The synset and the lemma of a substance resolve to it too.
    for alias in ["mud.n.03", "mud"] {
        let out = s.run(&format!("GRASP({alias})"));
        assert_fail(&out, Reason::InvalidAction, &["is a substance"]);
    }
    assert_eq!(s.held(), None);
}

#[test]
fn task_objects_resolve_by_instance_synset_lemma_or_variable() {
    for name in ["rag.n.01_1", "rag.n.01", "rag", "?rag.n.01_1"] {
        let mut s = Sim::task("clean_coffee_table");
        s.ok(&format!("NAVIGATE_TO({name})"));
        s.ok(&format!("GRASP({name})"));
        assert_eq!(s.held(), Some(s.id("rag.n.01_1")), "via {name}");
    }
}
