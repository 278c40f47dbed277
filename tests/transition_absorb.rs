//! A cleaning tool takes up the liquids it can remove: a rag that rubbing alcohol is sprayed
//! onto is soaked with it as well as covered (and then removes a stain, which BEHAVIOR's rag
//! does only soaked in a cleaning liquid), and a rag that wipes up water is soaked with water.
//! What is not a cleaning tool (the monitor) is covered with what is sprayed onto it, not
//! soaked.

mod synth_support;
use synth_support::*;

const MONITOR: &str = r#"
(define (problem absorb_fixture-0)
    (:domain omnigibson)
    (:objects
        rubbing_alcohol.n.01_1 - rubbing_alcohol.n.01
        rubbing_alcohol__atomizer.n.01_1 - rubbing_alcohol__atomizer.n.01
        rag.n.01_1 - rag.n.01
        monitor.n.04_1 - monitor.n.04
        stain.n.01_1 - stain.n.01
        mud.n.03_1 - mud.n.03
        water.n.06_1 - water.n.06
        table.n.02_1 - table.n.02
        countertop.n.01_1 - countertop.n.01
        floor.n.01_1 - floor.n.01
        agent.n.01_1 - agent.n.01
    )
    (:init
        (ontop rubbing_alcohol__atomizer.n.01_1 table.n.02_1)
        (insource rubbing_alcohol__atomizer.n.01_1 rubbing_alcohol.n.01_1)
        (ontop rag.n.01_1 table.n.02_1)
        (ontop monitor.n.04_1 table.n.02_1)
        (covered monitor.n.04_1 stain.n.01_1)
        (covered monitor.n.04_1 mud.n.03_1)
        (covered countertop.n.01_1 water.n.06_1)
        (inroom table.n.02_1 kitchen)
        (inroom countertop.n.01_1 kitchen)
        (inroom floor.n.01_1 kitchen)
        (ontop agent.n.01_1 floor.n.01_1)
    )
    (:goal (and (not (covered ?monitor.n.04_1 ?stain.n.01_1))))
)
"#;

#[test]
fn a_rag_sprayed_with_alcohol_is_soaked_and_removes_the_stain() {
    let (es, mut st) = grounded(MONITOR, 0);
    let reg = builtin_registry();
    ok(&reg, &es, &mut st, "NAVIGATE_TO(rag.n.01_1)");
    ok(&reg, &es, &mut st, "GRASP(rag.n.01_1)");
    ok(&reg, &es, &mut st, "NAVIGATE_TO(monitor.n.04_1)");
    // A dry rag cannot take the stain off.
    assert!(!run(&reg, &es, &mut st, "WIPE(monitor.n.04_1, rag.n.01_1)").is_ok());
    ok(&reg, &es, &mut st, "PLACE_ON_TOP(rag.n.01_1, table.n.02_1)");
    ok(
        &reg,
        &es,
        &mut st,
        "NAVIGATE_TO(rubbing_alcohol__atomizer.n.01_1)",
    );
    ok(
        &reg,
        &es,
        &mut st,
        "GRASP(rubbing_alcohol__atomizer.n.01_1)",
    );
    ok(
        &reg,
        &es,
        &mut st,
        "TOGGLE_ON(rubbing_alcohol__atomizer.n.01_1)",
    );
    let o = run(
        &reg,
        &es,
        &mut st,
        "SPREAD(rubbing_alcohol.n.01_1, rag.n.01_1)",
    );
    assert!(o.is_ok(), "{}", o.message);
    assert!(o.message.contains("soaked"), "{}", o.message);
    assert!(holds(
        &es,
        &st,
        "saturated",
        &["rag.n.01_1", "rubbing_alcohol.n.01_1"]
    ));
    // Covered with it too, as anything it is spread on.
    assert!(holds(
        &es,
        &st,
        "covered",
        &["rag.n.01_1", "rubbing_alcohol.n.01_1"]
    ));
    // Sprayed onto the monitor, which is no cleaning tool, the alcohol covers it.
    ok(
        &reg,
        &es,
        &mut st,
        "SPREAD(rubbing_alcohol.n.01_1, monitor.n.04_1)",
    );
    assert!(holds(
        &es,
        &st,
        "covered",
        &["monitor.n.04_1", "rubbing_alcohol.n.01_1"]
    ));
    assert!(!holds(
        &es,
        &st,
        "saturated",
        &["monitor.n.04_1", "rubbing_alcohol.n.01_1"]
    ));
    ok(
        &reg,
        &es,
        &mut st,
        "PLACE_ON_TOP(rubbing_alcohol__atomizer.n.01_1, table.n.02_1)",
    );
    ok(&reg, &es, &mut st, "GRASP(rag.n.01_1)");
    ok(&reg, &es, &mut st, "NAVIGATE_TO(monitor.n.04_1)");
    ok(&reg, &es, &mut st, "WIPE(monitor.n.04_1, rag.n.01_1)");
    assert!(!holds(
        &es,
        &st,
        "covered",
        &["monitor.n.04_1", "stain.n.01_1"]
    ));
}

#[test]
fn a_rag_that_wipes_up_water_is_soaked_with_it() {
    let (es, mut st) = grounded(MONITOR, 1);
    let reg = builtin_registry();
    ok(&reg, &es, &mut st, "NAVIGATE_TO(rag.n.01_1)");
    ok(&reg, &es, &mut st, "GRASP(rag.n.01_1)");
    ok(&reg, &es, &mut st, "NAVIGATE_TO(monitor.n.04_1)");
    // Mud comes off only with a wet rag.
    assert!(!run(&reg, &es, &mut st, "WIPE(monitor.n.04_1, rag.n.01_1)").is_ok());
    assert!(!holds(
        &es,
        &st,
        "saturated",
        &["rag.n.01_1", "water.n.06_1"]
    ));
    ok(&reg, &es, &mut st, "NAVIGATE_TO(countertop.n.01_1)");
    ok(&reg, &es, &mut st, "WIPE(countertop.n.01_1, rag.n.01_1)");
    assert!(!holds(
        &es,
        &st,
        "covered",
        &["countertop.n.01_1", "water.n.06_1"]
    ));
    assert!(holds(
        &es,
        &st,
        "saturated",
        &["rag.n.01_1", "water.n.06_1"]
    ));
    ok(&reg, &es, &mut st, "NAVIGATE_TO(monitor.n.04_1)");
    let o = run(&reg, &es, &mut st, "WIPE(monitor.n.04_1, rag.n.01_1)");
    assert!(o.is_ok(), "{}", o.message);
    assert!(!holds(
        &es,
        &st,
        "covered",
        &["monitor.n.04_1", "mud.n.03_1"]
    ));
}
