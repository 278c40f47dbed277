//! `report.md`: the tables of the matched experiment, rendered from [`Report`] alone (no wall
//! times, thread counts or paths, so the same seed gives the same bytes).

use super::report::*;
use dynaplan_core::trajectory::TriggerCategory;
use dynaplan_metrics::{Ci, CoreMetrics, Metric, PairedMetric};
use std::fmt::Write as _;

fn f3(v: Option<f64>) -> String {
    v.map_or("-".into(), |x| format!("{x:.3}"))
}

fn ci(v: Option<Ci>) -> String {
    v.map_or(String::new(), |c| format!(" [{:.2}, {:.2}]", c.lo, c.hi))
}

fn cell(c: &Cell) -> String {
    format!("{}{}", f3(c.value), ci(c.ci95))
}

fn metric(m: &CoreMetrics, x: Metric) -> String {
    cell(&Cell::of(m, x))
}

fn diff(p: Option<&PairedMetric>) -> String {
    match p.and_then(|p| p.diff.map(|d| (d, p.ci95))) {
        Some((d, c)) => format!(
            "{d:+.3}{}",
            c.map_or(String::new(), |c| format!(" [{:+.2}, {:+.2}]", c.lo, c.hi))
        ),
        None => "-".into(),
    }
}

fn mark(b: Option<bool>) -> &'static str {
    match b {
        Some(true) => "✓",
        Some(false) => "×",
        None => "",
    }
}

/// The paper's columns, in order.
const COLUMNS: [Metric; 6] = [
    Metric::Sr,
    Metric::Steps,
    Metric::Recovery,
    Metric::Riar,
    Metric::Srs,
    Metric::Acs,
];

fn header(md: &mut String, r: &Report) {
    let s = &r.settings;
    let _ = writeln!(
        md,
        "# Matched staged SFT of DynaPlanner-small (DynaPerturb-enabled evaluation)\n\n\
         A compact transformer policy (`dynaplan_learn`) trained on this project's synthesized \
         data; not Qwen3-VL-4B, and the numbers are not comparable to the paper's.\n\n\
         Seed {}; {} synthesis episodes per run (train split); {} epochs per training; every \
         stage-2 variant trains on **{} SFT samples** from the same stage-1 checkpoint; \
         evaluation: {} val and {} test episodes ({} per combination{}), every model on the \
         same episodes and perturbation seeds; {} bootstrap resamples (95% intervals in \
         brackets); recovery window W = {}.\n",
        s.seed,
        s.episodes_per_synthesis,
        s.epochs,
        s.matched_samples,
        s.val_episodes,
        s.test_episodes,
        s.eval_repeats,
        s.eval_combos.map_or(String::new(), |k| format!(
            ", at most {k} combinations per split"
        )),
        s.bootstrap,
        s.recovery_window,
    );
}

fn data_table(md: &mut String, r: &Report) {
    let _ = writeln!(
        md,
        "## Synthesis data\n\n| data | planner | DynaPerturb | DynaGuard | episodes | kept | SFT samples | trained on | perturbations | kept recovery steps |\n|---|---|---|---|---:|---:|---:|---:|---:|---:|"
    );
    for d in &r.data {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            d.label,
            d.planner,
            mark(Some(d.perturb)),
            mark(Some(d.guard)),
            d.episodes,
            d.kept,
            d.samples,
            d.used,
            d.perturbations,
            d.kept_recovery_steps
        );
    }
}

fn ablation_tables(md: &mut String, r: &Report) {
    for split in ["test", "val"] {
        let _ = writeln!(
            md,
            "\n## Matched ablation on {split}\n\n| Model | DynaPerturb | DynaGuard | SR ↑ | Steps ↓ | Recovery ↑ | RIAR ↓ | SRS ↑ | ACS ↑ |\n|---|---|---|---|---|---|---|---|---|"
        );
        for m in &r.models {
            let b = if split == "test" { &m.test } else { &m.val };
            let cells: Vec<String> = COLUMNS.iter().map(|&x| metric(b, x)).collect();
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} |",
                m.label,
                mark(m.dynaperturb),
                mark(m.dynaguard),
                cells.join(" | ")
            );
        }
    }
}

fn regime_table(md: &mut String, r: &Report) {
    let _ = writeln!(
        md,
        "\n## By generalization regime (val and test together)\n\n| Regime | Model | episodes | SR ↑ | Steps ↓ | Recovery ↑ | RIAR ↓ | SRS ↑ | ACS ↑ |\n|---|---|---:|---|---|---|---|---|---|"
    );
    for row in &r.regimes {
        let cells: Vec<String> = COLUMNS.iter().map(|&x| metric(&row.metrics, x)).collect();
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} |",
            row.regime,
            row.label,
            row.metrics.episodes,
            cells.join(" | ")
        );
    }
}

fn paired_table(md: &mut String, r: &Report) {
    let _ = writeln!(
        md,
        "\n## Paired differences (model − baseline, paired bootstrap)\n\n| comparison | split | episodes | SR | Steps | Recovery | RIAR | SRS | ACS | success wins/losses |\n|---|---|---:|---|---|---|---|---|---|---|"
    );
    for p in &r.paired {
        let cells: Vec<String> = COLUMNS
            .iter()
            .map(|&x| diff(p.metrics.iter().find(|m| m.metric == x)))
            .collect();
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {}/{} |",
            p.name,
            p.split,
            p.episodes,
            cells.join(" | "),
            p.success.wins,
            p.success.losses
        );
    }
}

fn failure_kind_table(md: &mut String, r: &Report) {
    let _ = writeln!(
        md,
        "\n## Recovery and RIAR by failure kind\n\n| Model | split | genuine failures | injected failures | Recovery (genuine) ↑ | Recovery (injected) ↑ | RIAR (genuine) ↓ | RIAR (injected) ↓ | retries (genuine / injected) | retry success (genuine) | retry success (injected) | perturbations resumed |\n|---|---|---:|---:|---|---|---|---|---:|---|---|---:|"
    );
    for f in &r.failure_kinds {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} / {} | {} | {} | {}/{} |",
            f.label,
            f.split,
            f.genuine_failures,
            f.injected_failures,
            cell(&f.recovery_genuine),
            cell(&f.recovery_injected),
            cell(&f.riar_genuine),
            cell(&f.riar_injected),
            f.retries_genuine,
            f.retries_injected,
            cell(&f.retry_success_genuine),
            cell(&f.retry_success_injected),
            f.perturbations_resumed,
            f.perturbations
        );
    }
}

fn curve_table(md: &mut String, r: &Report) {
    let _ = writeln!(
        md,
        "\n## Learning curve (full recovery supervision, same epochs)\n\n| stage-2 data | SFT samples | SR (val) ↑ | SR (test) ↑ | Recovery (test) ↑ | RIAR (test) ↓ |\n|---|---:|---|---|---|---|"
    );
    for c in &r.learning_curve {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} |",
            c.fraction,
            c.samples,
            metric(&c.val, Metric::Sr),
            metric(&c.test, Metric::Sr),
            metric(&c.test, Metric::Recovery),
            metric(&c.test, Metric::Riar)
        );
    }
}

fn memory_table(md: &mut String, r: &Report) {
    let _ = writeln!(
        md,
        "\n## Memory ablation (full model, test)\n\n| Variant | Map | Graph | Epis. | SR ↑ | SR − full (paired) | Recovery ↑ | RIAR ↓ |\n|---|---|---|---|---|---|---|---|"
    );
    for m in &r.memory {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} |",
            m.label,
            mark(Some(m.semantic_map)),
            mark(Some(m.scene_graph)),
            mark(Some(m.episodic)),
            metric(&m.test, Metric::Sr),
            m.sr_vs_full.as_ref().map_or("-".into(), |p| diff(Some(p))),
            metric(&m.test, Metric::Recovery),
            metric(&m.test, Metric::Riar)
        );
    }
}

fn horizon_table(md: &mut String, r: &Report) {
    let _ = writeln!(
        md,
        "\n## Horizon (test)\n\n| Model | horizon | episodes | SR ↑ | Invalid / episode ↓ | Repeat / episode ↓ | Latency (decisions) ↓ | perturbations resumed |\n|---|---|---:|---|---:|---:|---:|---:|"
    );
    for h in &r.horizon {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {:.2} | {:.2} | {} | {}/{} |",
            h.label,
            h.group,
            h.episodes,
            cell(&h.sr),
            h.invalid_per_episode,
            h.repeated_invalid_per_episode,
            h.latency.mean.map_or("-".into(), |x| format!("{x:.2}")),
            h.latency.resumed,
            h.latency.perturbations
        );
    }
}

fn guard_table(md: &mut String, r: &Report) {
    let mut heads = String::new();
    let mut rule = String::new();
    for g in &r.guard {
        let _ = write!(heads, " {} |", g.label);
        rule.push_str("---:|");
    }
    let _ = writeln!(
        md,
        "\n## DynaGuard interventions during synthesis\n\n| Correction statistic |{heads}\n|---|{rule}"
    );
    let row = |md: &mut String, name: &str, f: &dyn Fn(&GuardRow) -> String| {
        let cells: Vec<String> = r.guard.iter().map(f).collect();
        let _ = writeln!(md, "| {name} | {} |", cells.join(" | "));
    };
    row(md, "episodes", &|g| g.episodes.to_string());
    row(md, "reviews", &|g| g.stats.reviews.to_string());
    row(md, "corrections", &|g| g.stats.corrections.to_string());
    row(md, "mean corrections / trajectory", &|g| {
        format!("{:.2}", g.stats.corrections_per_trajectory)
    });
    row(md, "corrected trajectories", &|g| {
        g.stats.corrected_trajectories.to_string()
    });
    let mut cats: Vec<&str> = TriggerCategory::ALL.iter().map(|c| c.as_str()).collect();
    if r.guard.iter().any(|g| {
        g.stats
            .corrections_per_category
            .contains_key("uncategorized")
    }) {
        cats.push("uncategorized");
    }
    for c in cats {
        row(md, &format!("{c} (share)"), &|g| {
            g.stats
                .share_per_category
                .get(c)
                .map_or("-".into(), |s| format!("{:.1}%", 100.0 * s))
        });
    }
    for mode in ["prevention", "reflection"] {
        row(md, &format!("{mode} corrections"), &|g| {
            g.stats
                .per_mode
                .get(mode)
                .map_or(0, |m| m.corrections)
                .to_string()
        });
    }
}

/// Definitions of what the tables count.
const DEFINITIONS: &str = "\n## Definitions\n\n\
- Recovery: non-terminal failed steps after which one of the next W decisions succeeds in an \
episode that succeeds / non-terminal failed steps (pooled). RIAR: failed steps that repeat the \
directly preceding failed step's primitive and arguments / failed steps. By failure kind: \
restricted by the `injected` flag of the failure responded to (for RIAR, the repeated one); \
the kinds' counts add up to the pooled metric's.\n\
- Perturbations resumed: perturbation events after which some later decision succeeds / \
perturbation events. Latency: mean decisions from the first decision after the event up to \
and including the first success, over resumed events.\n\
- Invalid / Repeat per episode exclude injected failures (and repeats of them).\n\
- Guard shares are shares of corrections (reviews that replaced the proposal); a dash means \
no correction.\n\
- Matched data: each stage-2 variant's SFT samples are subsampled to the smallest variant's \
count (a seeded ranking of the sample lines, nested: the learning curve's 1/4 ⊂ 1/2 ⊂ all); \
same epochs and batch size, hence the same optimizer steps.\n";

/// Render the report.
pub fn render(r: &Report) -> String {
    let mut md = String::new();
    header(&mut md, r);
    data_table(&mut md, r);
    ablation_tables(&mut md, r);
    regime_table(&mut md, r);
    paired_table(&mut md, r);
    failure_kind_table(&mut md, r);
    curve_table(&mut md, r);
    memory_table(&mut md, r);
    horizon_table(&mut md, r);
    guard_table(&mut md, r);
    if !r.notes.is_empty() {
        let _ = writeln!(md, "\n## Notes\n");
        for n in &r.notes {
            let _ = writeln!(md, "- {n}");
        }
    }
    md.push_str(DEFINITIONS);
    md
}
