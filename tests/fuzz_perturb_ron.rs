//! Property test (proptest): loading a perturbation budget (`PerturbConfig::parse`, the RON of
//! `--perturb`) never panics on any text, and every config it accepts is one the schedule can
//! honour (at most one slot per level, a total within the slots, a bounded search budget);
//! building an episode's schedule from an accepted config terminates.

use dynaplan_perturb::{PerturbConfig, PerturbPlan, PerturbationRegistry};
use proptest::prelude::*;

const FIELDS: &[&str] = &[
    "red_force_mode",
    "red_force_total_target",
    "red_max_total",
    "red_max_step",
    "red_max_planner",
    "red_max_termination",
    "recover_search_nodes",
    "enabled_types",
    "preferred_step_noise_types",
    "preferred_planner_noise_types",
    "red_max_totl",
];

fn value() -> impl Strategy<Value = String> {
    prop_oneof![
        prop::sample::select(&[0u64, 1, 2, 3, 4, u32::MAX as u64, u64::MAX][..])
            .prop_map(|n| n.to_string()),
        any::<i64>().prop_map(|n| n.to_string()),
        prop::sample::select(
            &[
                "exactly_total",
                "at_most",
                "sometimes",
                "[]",
                "[\"navigation_failure\"]",
                "\"x\"",
                "1.5",
                "-1",
                "(",
                "]",
                "NaN"
            ][..]
        )
        .prop_map(str::to_string),
    ]
}

fn registry() -> &'static PerturbationRegistry {
    static R: std::sync::OnceLock<PerturbationRegistry> = std::sync::OnceLock::new();
    R.get_or_init(|| {
        let mut app = dynaplan::runner::build_app(dynaplan_core::prelude::ExecMode::Symbolic);
        app.world_mut().resource::<PerturbationRegistry>().clone()
    })
}

fn accepted_is_schedulable(cfg: &PerturbConfig) {
    assert!(cfg.red_max_step <= 1 && cfg.red_max_planner <= 1, "{cfg:?}");
    assert!(
        cfg.red_max_total <= cfg.red_max_step + cfg.red_max_planner,
        "{cfg:?}"
    );
    assert!(cfg.red_force_total_target <= cfg.red_max_total, "{cfg:?}");
    assert_eq!(cfg.red_max_termination, 0);
    assert!(cfg.recover_search_nodes >= 1);
    for ep in 0..4 {
        let p = PerturbPlan::new(cfg, registry(), 7, ep, 9);
        let slots = p.env_at.is_some() as u32 + p.exec_at.is_some() as u32;
        assert!(slots <= cfg.red_max_total, "{cfg:?}: {slots} slots");
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn any_text_loads_or_is_refused(text in "\\PC{0,200}") {
        if let Ok(cfg) = PerturbConfig::parse(&text, "fuzz.ron") {
            accepted_is_schedulable(&cfg);
        }
    }

    #[test]
    fn field_soup_loads_or_is_refused(fields in prop::collection::vec((prop::sample::select(FIELDS), value()), 0..8)) {
        let body: Vec<String> = fields.iter().map(|(f, v)| format!("{f}: {v}")).collect();
        let text = format!("({})", body.join(", "));
        match PerturbConfig::parse(&text, "fuzz.ron") {
            Ok(cfg) => accepted_is_schedulable(&cfg),
            Err(e) => prop_assert!(e.to_string().starts_with("fuzz.ron"), "{e}"),
        }
    }
}
