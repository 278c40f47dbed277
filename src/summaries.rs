//! Typed views of the summaries the commands print a line from: the fields of a synthesis
//! `summary.json` ([`dynaplan::jobs::synth_summary`]) read by name, checked once, instead of
//! `Value` lookups that print `null` when a field moves.

use anyhow::{Context, Result};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

/// What `synthesize` and `demo` print of a synthesis summary.
#[derive(Deserialize)]
pub(crate) struct SynthesisSummary {
    pub(crate) episodes: u64,
    pub(crate) kept: u64,
    pub(crate) filtered: u64,
    pub(crate) sft_samples: u64,
    /// Perturbation events by type.
    pub(crate) perturbations: BTreeMap<String, u64>,
    pub(crate) kept_recovery_steps: u64,
    pub(crate) guard: GuardSummary,
    /// None when no episode was perturbed.
    pub(crate) perturbation_budget: Option<BudgetSummary>,
}

#[derive(Deserialize)]
pub(crate) struct GuardSummary {
    pub(crate) corrections: u64,
}

/// How the perturbation budget was met.
#[derive(Deserialize)]
pub(crate) struct BudgetSummary {
    pub(crate) episodes_with_exactly_one_of_each: u64,
    pub(crate) share: f64,
    pub(crate) episodes_offered_both: u64,
    pub(crate) share_where_offered: f64,
    pub(crate) environment_events: u64,
    pub(crate) adverse_environment_events: u64,
}

impl SynthesisSummary {
    /// The summary of the synthesis written to `dir`.
    pub(crate) fn of(summary: &serde_json::Value, dir: &Path) -> Result<Self> {
        Self::deserialize(summary)
            .with_context(|| format!("reading the synthesis summary of {}", dir.display()))
    }

    /// Perturbation events of every type.
    pub(crate) fn perturbation_count(&self) -> u64 {
        self.perturbations.values().sum()
    }

    /// The line `synthesize` prints about the budget, if any episode was perturbed.
    pub(crate) fn budget_line(&self) -> Option<String> {
        let b = self.perturbation_budget.as_ref()?;
        Some(format!(
            "perturbation budget: {} of {} episodes got exactly one environment- and one execution-level perturbation ({:.1}%; {:.1}% of the {} whose slots both had candidates); {} of {} environment changes adverse",
            b.episodes_with_exactly_one_of_each,
            self.episodes,
            b.share * 100.0,
            b.share_where_offered * 100.0,
            b.episodes_offered_both,
            b.adverse_environment_events,
            b.environment_events,
        ))
    }
}
