//! The plugin type in the engine: listed next to the built-ins, accepted by the budget config,
//! sampled by DynaPerturb in closed-loop episodes, and recovered from by the oracle.

use dynaplan::runner::{AppSetup, PlannerKind, RunConfig, build_app, build_app_with, run};
use dynaplan_core::prelude::*;
use dynaplan_perturb::{PerturbConfig, PerturbCx, Perturbation, PerturbationRegistry};
use dynaplan_plugin_knock::{KnockPlugin, KnockToFloor, NAME};

const BUILTINS: [&str; 6] = [
    "object_relocation",
    "pre_open_state_flip",
    "pre_toggle_state_flip",
    "navigation_failure",
    "action_forced_failure",
    "placement_regression",
];

fn registry_with_plugin() -> PerturbationRegistry {
    build_app_with(ExecMode::Symbolic, |app| {
        app.add_plugins(KnockPlugin);
    })
    .world()
    .resource::<PerturbationRegistry>()
    .clone()
}

#[test]
fn registry_lists_the_type_after_the_six_builtins() {
    let reg = registry_with_plugin();
    let mut want = BUILTINS.to_vec();
    want.push(NAME);
    assert_eq!(reg.names(), want);
    let t = reg.get(NAME).expect("registered");
    assert_eq!(t.level(), PerturbLevel::Environment);
    assert_eq!(t.stage(), PerturbStage::Before);
    // `dynaplan list perturbations` prints name, level and stage in their JSON spelling.
    let line = format!(
        "{}\t{}\t{}",
        t.name(),
        serde_json::to_value(t.level()).unwrap().as_str().unwrap(),
        serde_json::to_value(t.stage()).unwrap().as_str().unwrap()
    );
    assert_eq!(line, "knock_to_floor\tenvironment\tbefore");
    // The engine alone does not know it.
    let plain = build_app(ExecMode::Symbolic);
    let plain = plain.world().resource::<PerturbationRegistry>();
    assert_eq!(plain.names(), BUILTINS.to_vec());
}

#[test]
fn check_types_accepts_the_name_once_registered() {
    let cfg = PerturbConfig {
        enabled_types: vec![NAME.into(), "action_forced_failure".into()],
        preferred_planner_noise_types: vec![NAME.into()],
        ..Default::default()
    };
    let plain = build_app(ExecMode::Symbolic)
        .world()
        .resource::<PerturbationRegistry>()
        .clone();
    let err = cfg.check_types(&plain.names(), "knock.ron").unwrap_err();
    assert!(
        err.to_string()
            .contains("unknown perturbation type `knock_to_floor`"),
        "{err}"
    );
    cfg.check_types(&registry_with_plugin().names(), "knock.ron")
        .unwrap();
    // The RON form of the same budget parses and checks too.
    let ron = r#"(enabled_types: ["knock_to_floor", "action_forced_failure"],
                  preferred_planner_noise_types: ["knock_to_floor"])"#;
    let parsed = PerturbConfig::parse(ron, "knock.ron").unwrap();
    assert_eq!(parsed, cfg);
    parsed
        .check_types(&registry_with_plugin().names(), "knock.ron")
        .unwrap();
}

#[test]
fn oracle_recovers_from_knocks_in_closed_loop() {
    let lib = dynaplan::load_library(&dynaplan::default_assets()).unwrap();
    let seed = 7;
    // Combinations whose initial world offers a knock (the slot waits for a step that has one).
    let reg = build_app(ExecMode::Symbolic)
        .world()
        .resource::<PrimitiveRegistry>()
        .clone();
    let combos: Vec<usize> = (0..lib.combos.len())
        .filter(|&ci| {
            let ep = dynaplan::runner::prepare_episode(&lib, &[ci], seed, 0).unwrap();
            let cx = PerturbCx {
                es: &ep.data,
                st: &ep.init,
                registry: &reg,
                action: None,
                last: None,
            };
            !KnockToFloor.candidates(&cx).is_empty()
        })
        .take(8)
        .collect();
    assert_eq!(combos.len(), 8, "too few combinations offer a knock");
    let cfg = RunConfig {
        planner: PlannerKind::Oracle,
        episodes: combos.len(),
        seed,
        combos: Some(combos),
        perturb: Some(PerturbConfig {
            enabled_types: vec![NAME.into(), "action_forced_failure".into()],
            preferred_planner_noise_types: vec![NAME.into()],
            ..Default::default()
        }),
        setup: AppSetup::new(|app| {
            app.add_plugins(KnockPlugin);
        }),
        ..Default::default()
    };
    let results = run(&lib, &cfg, |_| {}).unwrap();
    assert_eq!(results.len(), 8);
    let mut knocks = 0;
    let mut picked_up_again = 0;
    for r in &results {
        assert!(
            r.success,
            "episode {} ({}) failed after {:?}",
            r.episode,
            r.task,
            r.steps
                .iter()
                .flat_map(|s| &s.perturbations)
                .map(|p| &p.summary)
                .collect::<Vec<_>>()
        );
        assert_eq!(r.steps.last().unwrap().primitive, "DONE");
        for (i, s) in r.steps.iter().enumerate() {
            for ev in &s.perturbations {
                assert!(
                    ev.noise_type == NAME || ev.noise_type == "action_forced_failure",
                    "disabled type {} applied",
                    ev.noise_type
                );
                if ev.noise_type != NAME {
                    continue;
                }
                knocks += 1;
                assert_eq!(ev.applied_stage, PerturbStage::Before);
                assert_eq!(ev.level, PerturbLevel::Environment);
                assert_eq!(ev.chosen_by, "sampler");
                assert!(s.step >= 2, "environment slots start before step 2");
                let object = &ev.params["object"];
                let from = &ev.params["from"];
                assert_eq!(
                    ev.summary,
                    format!("{object} was knocked off {from} onto the floor")
                );
                // After the knock the oracle plans from the changed world; if the object
                // matters to the rest of the plan it has to pick it up again.
                if r.steps[i..].iter().any(|t| {
                    t.args.first() == Some(object)
                        && matches!(
                            t.primitive.as_str(),
                            "GRASP" | "PLACE_ON_TOP" | "PLACE_INSIDE"
                        )
                }) {
                    picked_up_again += 1;
                }
            }
        }
        let per_ep = r
            .steps
            .iter()
            .flat_map(|s| &s.perturbations)
            .filter(|p| p.noise_type == NAME)
            .count();
        assert!(per_ep <= 1, "red_max_planner is 1");
    }
    eprintln!("{knocks} knocks, {picked_up_again} objects handled again");
    assert!(knocks >= 4, "only {knocks} of 8 episodes were knocked");
    assert!(picked_up_again >= 1, "no knocked object was handled again");
}
