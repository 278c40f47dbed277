//! The perturbation budget (SPEC §4), read from RON.

use bevy_ecs::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ForceMode {
    /// Apply exactly `red_force_total_target` perturbations when possible (a slot whose step
    /// has no candidate waits for a later step).
    ExactlyTotal,
    /// Draw up to `red_max_total`; a slot with no candidate at its step is dropped.
    AtMost,
}

/// The paper's default perturbation types (its ✓ rows).
pub const DEFAULT_TYPES: [&str; 3] = [
    "pre_open_state_flip",
    "pre_toggle_state_flip",
    "action_forced_failure",
];

/// Every built-in type (what `assets/perturb/broad.ron` enables).
pub const BUILTIN_TYPES: [&str; 6] = [
    "object_relocation",
    "pre_open_state_flip",
    "pre_toggle_state_flip",
    "navigation_failure",
    "action_forced_failure",
    "placement_regression",
];

/// Budget and type selection. Field names follow the paper's red-agent configuration.
#[derive(Resource, Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PerturbConfig {
    pub red_force_mode: ForceMode,
    pub red_force_total_target: u32,
    pub red_max_total: u32,
    /// Most execution-level perturbations per episode.
    pub red_max_step: u32,
    /// Most environment-level perturbations per episode.
    pub red_max_planner: u32,
    /// Perturbations at the termination step (DONE). Only 0 is supported.
    pub red_max_termination: u32,
    pub preferred_step_noise_types: Vec<String>,
    pub preferred_planner_noise_types: Vec<String>,
    /// Enabled types (empty = every registered type). Default: the paper's default set, the
    /// open/closed flip, the toggle flip and the forced action failure; object relocation,
    /// navigation failure and placement regression are opt-in (`assets/perturb/broad.ron`).
    pub enabled_types: Vec<String>,
    /// Node budget of the oracle search that checks a world change is recoverable.
    pub recover_search_nodes: usize,
}

impl Default for PerturbConfig {
    fn default() -> Self {
        Self {
            red_force_mode: ForceMode::ExactlyTotal,
            red_force_total_target: 2,
            red_max_total: 2,
            red_max_step: 1,
            red_max_planner: 1,
            red_max_termination: 0,
            preferred_step_noise_types: vec!["action_forced_failure".into()],
            preferred_planner_noise_types: vec![
                "pre_open_state_flip".into(),
                "pre_toggle_state_flip".into(),
            ],
            enabled_types: DEFAULT_TYPES.iter().map(|t| t.to_string()).collect(),
            recover_search_nodes: 60_000,
        }
    }
}

/// Largest node budget of the recoverability search (`recover_search_nodes`).
pub const MAX_RECOVER_SEARCH_NODES: usize = 5_000_000;

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{path}: {message}")]
    Read { path: String, message: String },
    #[error("{path}:{line}:{col}: {message}")]
    Parse {
        path: String,
        line: usize,
        col: usize,
        message: String,
    },
    #[error("{path}: {message}")]
    Invalid { path: String, message: String },
}

impl PerturbConfig {
    pub fn enabled(&self, name: &str) -> bool {
        self.enabled_types.is_empty() || self.enabled_types.iter().any(|t| t == name)
    }

    /// Read a RON file; errors name the file, line and column.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError::Read {
            path: p.clone(),
            message: e.to_string(),
        })?;
        Self::parse(&text, &p)
    }

    pub fn parse(text: &str, path: &str) -> Result<Self, ConfigError> {
        let cfg: Self = ron::from_str(text).map_err(|e| ConfigError::Parse {
            path: path.to_string(),
            line: e.span.start.line,
            col: e.span.start.col,
            message: e.code.to_string(),
        })?;
        cfg.check(path)?;
        Ok(cfg)
    }

    /// Check the budget against the supported types (`known`: registered type names).
    pub fn check(&self, path: &str) -> Result<(), ConfigError> {
        let bad = |m: String| {
            Err(ConfigError::Invalid {
                path: path.to_string(),
                message: m,
            })
        };
        if self.red_max_termination != 0 {
            return bad(
                "red_max_termination: only 0 is supported (no perturbation of DONE)".into(),
            );
        }
        // One schedule slot per level (`PerturbPlan`): a larger budget would be cut silently.
        for (field, n, level) in [
            ("red_max_step", self.red_max_step, "execution-level"),
            ("red_max_planner", self.red_max_planner, "environment-level"),
        ] {
            if n > 1 {
                return bad(format!(
                    "{field}: {n} is not supported: an episode has at most 1 {level} \
                     perturbation (the schedule has one slot per level); use 0 or 1"
                ));
            }
        }
        let slots = self.red_max_step + self.red_max_planner;
        if self.red_max_total > slots {
            return bad(format!(
                "red_max_total ({}) exceeds red_max_step + red_max_planner ({slots}): \
                 the extra perturbations could never be scheduled",
                self.red_max_total
            ));
        }
        if !(1..=MAX_RECOVER_SEARCH_NODES).contains(&self.recover_search_nodes) {
            return bad(format!(
                "recover_search_nodes must be within 1..={MAX_RECOVER_SEARCH_NODES}, got {}",
                self.recover_search_nodes
            ));
        }
        if self.red_force_total_target > self.red_max_total {
            return bad(format!(
                "red_force_total_target ({}) exceeds red_max_total ({})",
                self.red_force_total_target, self.red_max_total
            ));
        }
        Ok(())
    }

    /// Check that every named type is registered.
    pub fn check_types(&self, known: &[&str], path: &str) -> Result<(), ConfigError> {
        for n in self
            .enabled_types
            .iter()
            .chain(&self.preferred_step_noise_types)
            .chain(&self.preferred_planner_noise_types)
        {
            if !known.contains(&n.as_str()) {
                return Err(ConfigError::Invalid {
                    path: path.to_string(),
                    message: format!(
                        "unknown perturbation type `{n}`; known: {}",
                        known.join(", ")
                    ),
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_partial_config_with_defaults() {
        let c = PerturbConfig::parse(
            "(red_force_mode: at_most, red_max_total: 1, red_force_total_target: 1)",
            "x.ron",
        )
        .unwrap();
        assert_eq!(c.red_force_mode, ForceMode::AtMost);
        assert_eq!(c.red_max_total, 1);
        assert_eq!(c.red_max_step, 1);
    }

    #[test]
    fn parse_error_names_line() {
        let e = PerturbConfig::parse("(\n  red_max_total: \"two\",\n)", "b.ron").unwrap_err();
        let s = e.to_string();
        assert!(s.starts_with("b.ron:2:"), "{s}");
    }

    #[test]
    fn unknown_field_is_an_error() {
        assert!(PerturbConfig::parse("(red_max_totl: 2)", "c.ron").is_err());
    }

    #[test]
    fn budgets_beyond_one_slot_per_level_are_rejected_not_cut() {
        // 2 + 2 used to be cut to 1 + 1 without a word.
        let e = PerturbConfig::parse(
            "(red_force_total_target: 4, red_max_total: 4, red_max_step: 2, red_max_planner: 2)",
            "four.ron",
        )
        .unwrap_err()
        .to_string();
        assert!(e.starts_with("four.ron: red_max_step: 2"), "{e}");
        let e = PerturbConfig::parse("(red_max_planner: 2)", "p.ron").unwrap_err();
        assert!(e.to_string().contains("red_max_planner: 2"), "{e}");
        let e = PerturbConfig::parse("(red_max_total: 3, red_force_mode: at_most)", "t.ron")
            .unwrap_err();
        assert!(e.to_string().contains("red_max_total (3) exceeds"), "{e}");
        let e = PerturbConfig::parse("(red_max_step: 0, red_max_total: 2)", "s.ron").unwrap_err();
        assert!(
            e.to_string()
                .contains("exceeds red_max_step + red_max_planner (1)"),
            "{e}"
        );
        // The paper's budget and smaller ones stay valid.
        for ok in [
            "()",
            "(red_max_step: 0, red_max_total: 1, red_force_total_target: 1)",
            "(red_max_total: 0, red_force_total_target: 0)",
        ] {
            PerturbConfig::parse(ok, "ok.ron").unwrap();
        }
    }

    #[test]
    fn budget_fields_at_their_maximum_are_rejected() {
        let max = u32::MAX;
        for field in [
            "red_max_step",
            "red_max_planner",
            "red_max_total",
            "red_force_total_target",
            "red_max_termination",
        ] {
            let e = PerturbConfig::parse(&format!("({field}: {max})"), "max.ron").unwrap_err();
            assert!(matches!(e, ConfigError::Invalid { .. }), "{field}: {e}");
        }
        let e = PerturbConfig::parse(&format!("(recover_search_nodes: {})", usize::MAX), "n.ron")
            .unwrap_err();
        assert!(e.to_string().contains("recover_search_nodes"), "{e}");
        let e = PerturbConfig::parse("(recover_search_nodes: 0)", "n.ron").unwrap_err();
        assert!(e.to_string().contains("recover_search_nodes"), "{e}");
    }

    #[test]
    fn termination_perturbations_rejected() {
        let e = PerturbConfig::parse("(red_max_termination: 1)", "d.ron").unwrap_err();
        assert!(e.to_string().contains("red_max_termination"));
    }
}
