//! DONE is accepted (Success, `done`) exactly when the task's BDDL goal holds; before that it
//! is PREMATURE_DONE, counting the goal conditions that hold, and changes nothing. The
//! reference plan of each task of the primitives suite ends in an accepted DONE.

mod primitives_support;

use primitives_support::*;

#[test]
fn done_before_the_goal_holds_is_premature() {
    let mut s = Sim::task("clean_coffee_table");
    let before = s.st.clone();
    let out = s.run("DONE()");
    assert_fail(
        &out,
        Reason::PrematureDone,
        &["not complete", "0 of 1 goal conditions hold"],
    );
    assert!(!out.done);
    assert_eq!(out.ticks, 0);
    assert_eq!(s.st, before, "DONE takes no time and changes nothing");
}

#[test]
fn done_counts_the_goal_conditions_that_hold() {
    let mut s = Sim::task("store_milk");
    s.script(&[
        "NAVIGATE_TO(bottle__of__milk.n.01_1)",
        "GRASP(bottle__of__milk.n.01_1)",
        "NAVIGATE_TO(electric_refrigerator.n.01_1)",
        "OPEN(electric_refrigerator.n.01_1)",
        "PLACE_INSIDE(bottle__of__milk.n.01_1, electric_refrigerator.n.01_1)",
    ]);
    // The milk is inside, but the fridge is still open.
    let out = s.run("DONE()");
    assert_fail(
        &out,
        Reason::PrematureDone,
        &["1 of 2 goal conditions hold"],
    );
    s.ok("CLOSE(electric_refrigerator.n.01_1)");
    let out = s.ok("DONE()");
    assert!(out.done, "an accepted DONE ends the episode");
    assert_eq!(out.reason, None);
    assert_says(&out, &["task complete"]);
    assert_eq!(out.ticks, 0);
}

#[test]
fn done_is_accepted_however_the_goal_came_about() {
    let mut s = Sim::task("clean_coffee_table");
    s.state_mut("coffee_table.n.01_1").covered = 0;
    let out = s.ok("DONE()");
    assert!(out.done);
}

#[test]
fn each_reference_plan_ends_in_an_accepted_done() {
    let lib = library();
    for name in TASKS {
        let task = lib.tasks.iter().find(|t| t.name == name).expect("bundled");
        let mut s = Sim::task(name);
        let plan = &task.sidecar.reference_plan;
        for (i, step) in plan.iter().enumerate() {
            let out = s.run(step);
            assert!(
                out.is_ok(),
                "{} step {} {step}: {:?} {}",
                task.name,
                i + 1,
                out.reason,
                out.message
            );
            assert_eq!(
                out.done,
                i + 1 == plan.len(),
                "{}: only the final DONE ends the episode",
                task.name
            );
        }
    }
}
