//! Perturbation budget RON (`--perturb FILE.ron`) on arbitrary text: an accepted config is one
//! the schedule can honour.
#![no_main]

use dynaplan_perturb::PerturbConfig;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|text: &str| {
    if let Ok(c) = PerturbConfig::parse(text, "fuzz.ron") {
        assert!(c.red_max_step <= 1 && c.red_max_planner <= 1);
        assert!(c.red_max_total <= c.red_max_step + c.red_max_planner);
    }
});
