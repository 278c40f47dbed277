//! The evaluations of the experiment: every planner on the same val / test episodes (same
//! seed, same combinations, DynaPerturb on), each written as a normal eval folder.

use super::StagedSftOptions;
use crate::jobs::{self, JobError, Selection};
use crate::runner::{self, PlannerKind, RunConfig};
use dynaplan_agents::context::MemoryConfig;
use dynaplan_core::assets::Library;
use dynaplan_metrics::{MetricsConfig, Run};
use std::path::Path;

/// The evaluation splits, in report order.
pub const SPLITS: [&str; 2] = ["val", "test"];

/// At most `k` of `combos`, evenly spread over the sorted list (all of them without `k`).
pub fn spread(combos: &[usize], k: Option<usize>) -> Vec<usize> {
    match k {
        Some(k) if k > 0 && k < combos.len() => {
            (0..k).map(|i| combos[i * combos.len() / k]).collect()
        }
        _ => combos.to_vec(),
    }
}

/// What every evaluation shares: the library, the output folder, the episodes.
pub struct Evaluator<'a> {
    pub lib: &'a Library,
    pub out: &'a Path,
    pub opts: &'a StagedSftOptions,
    pub mcfg: &'a MetricsConfig,
    /// (split, its combinations) in [`SPLITS`] order.
    pub splits: Vec<(&'static str, Selection)>,
}

impl<'a> Evaluator<'a> {
    pub fn new(
        lib: &'a Library,
        out: &'a Path,
        opts: &'a StagedSftOptions,
        mcfg: &'a MetricsConfig,
    ) -> Result<Self, JobError> {
        let mut splits = vec![];
        for s in SPLITS {
            let mut sel = jobs::select(lib, None, s)?;
            sel.combos = spread(&sel.combos, opts.eval_combos);
            splits.push((s, sel));
        }
        Ok(Self {
            lib,
            out,
            opts,
            mcfg,
            splits,
        })
    }

    /// Episodes of `split` (its combinations times the repeats).
    pub fn episodes(&self, split: &str) -> usize {
        self.selection(split).combos.len() * self.opts.eval_repeats.max(1)
    }

    fn selection(&self, split: &str) -> &Selection {
        &self
            .splits
            .iter()
            .find(|(s, _)| *s == split)
            .expect("a known split")
            .1
    }

    /// Evaluate `planner` with `memory` on `split` into `DIR/eval_{split}_{name}`.
    pub fn run(
        &self,
        name: &str,
        label: &str,
        planner: PlannerKind,
        memory: MemoryConfig,
        split: &str,
    ) -> Result<Run, JobError> {
        let sel = self.selection(split);
        let dir = self.out.join(format!("eval_{split}_{name}"));
        std::fs::create_dir_all(&dir).map_err(|e| JobError::Io {
            path: dir.display().to_string(),
            message: e.to_string(),
        })?;
        let cfg = RunConfig {
            planner,
            memory,
            threads: self.opts.threads,
            seed: self.opts.seed + 7,
            labels: Some(sel.labels.clone()),
            combos: Some(sel.combos.clone()),
            episodes: self.episodes(split),
            perturb: Some(dynaplan_perturb::PerturbConfig::default()),
            record: Some(dir.join("episodes.mcap")),
            ..Default::default()
        }
        .with_spec("eval", None);
        let results = runner::run(self.lib, &cfg, |_| {})?;
        jobs::write_eval(&dir, &results, &cfg, self.mcfg)?;
        Ok(Run {
            label: label.to_string(),
            trajs: results.into_iter().map(|r| r.traj).collect(),
        })
    }
}

/// The memory variants of the ablation: (key, label, semantic map, scene graph, episodic).
pub const MEMORY_VARIANTS: [(&str, &str, bool, bool, bool); 4] = [
    ("no_episodic", "w/o episodic memory", true, true, false),
    ("no_semantic_map", "w/o semantic map", false, true, true),
    ("no_scene_graph", "w/o scene graph", true, false, true),
    (
        "no_semantic",
        "w/o semantic memory (map and graph)",
        false,
        false,
        true,
    ),
];

/// The memory configuration of a variant (everything else default).
pub fn memory(map: bool, graph: bool, episodic: bool) -> MemoryConfig {
    MemoryConfig {
        semantic_map: map,
        scene_graph: graph,
        episodic,
        ..Default::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_keeps_order_and_size() {
        let c: Vec<usize> = (10..20).collect();
        assert_eq!(spread(&c, Some(3)), vec![10, 13, 16]);
        assert_eq!(spread(&c, None), c);
        assert_eq!(spread(&c, Some(50)), c);
    }
}
