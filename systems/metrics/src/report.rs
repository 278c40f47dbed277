//! Plain-text and Markdown renderings of a run's metrics and of a comparison. The table
//! builders here are shared with the HTML report.

use crate::accum::{CoreMetrics, Metric};
use crate::compare::Comparison;
use crate::compute::{GuardStats, Metrics, RecoveryLatency, UNASSIGNED};
use crate::table::{Table, num, signed_ci, with_ci};
use dynaplan_core::primitive::Status;
use dynaplan_core::trajectory::{Trajectory, TriggerCategory};
use std::collections::BTreeMap;

pub(crate) const REGIME_ORDER: [&str; 4] = ["IID", "CG-Scene", "CG-Task", "OOD"];
pub(crate) const HORIZON_ORDER: [&str; 4] = ["short", "medium", "long", "longer"];
pub(crate) const SPLIT_ORDER: [&str; 3] = ["train", "val", "test"];

/// Keys of `m` with the canonical ones first (in that order), then the rest sorted.
pub(crate) fn ordered<'a, V>(m: &'a BTreeMap<String, V>, canonical: &[&str]) -> Vec<&'a str> {
    let mut out: Vec<&str> = canonical
        .iter()
        .filter_map(|k| m.get_key_value(*k).map(|(k, _)| k.as_str()))
        .collect();
    out.extend(
        m.keys()
            .map(String::as_str)
            .filter(|k| !canonical.contains(k)),
    );
    out
}

/// Whether a group map says more than "everything is unassigned".
pub(crate) fn informative<V>(m: &BTreeMap<String, V>) -> bool {
    m.keys().any(|k| k != UNASSIGNED)
}

fn ratio_basis(num: u64, den: u64) -> String {
    format!("{num}/{den}")
}

/// The run's main table: metric, value, interval, basis.
pub(crate) fn main_table(m: &Metrics) -> Table {
    let o = &m.overall;
    let c = &o.counts;
    let mut t =
        Table::new("Main metrics", &["Metric", "Value", "95% CI", "Basis"]).left_align(&[3]);
    let ci = |x: Metric| {
        o.ci95
            .get(x)
            .map_or_else(|| "-".into(), |c| format!("[{:.2}, {:.2}]", c.lo, c.hi))
    };
    let rows: [(Metric, String); 8] = [
        (
            Metric::Sr,
            format!(
                "{} successful episodes",
                ratio_basis(c.successes, o.episodes as u64)
            ),
        ),
        (
            Metric::Steps,
            format!("executed / reference steps over {} successes", c.successes),
        ),
        (
            Metric::StepsRaw,
            format!("executed steps over {} successes", c.successes),
        ),
        (
            Metric::Recovery,
            format!(
                "{} non-terminal invalid steps recovered",
                ratio_basis(c.recovered_steps, c.recoverable_invalid_steps)
            ),
        ),
        (
            Metric::Riar,
            format!(
                "{} invalid steps repeated",
                ratio_basis(c.repeated_invalid_steps, c.invalid_steps)
            ),
        ),
        (
            Metric::Srs,
            format!(
                "{} checks satisfied (episode mean)",
                ratio_basis(c.safety_satisfied, c.safety_checks)
            ),
        ),
        (
            Metric::Acs,
            format!(
                "{} executed primitives compliant",
                ratio_basis(c.compliant_primitives, c.executed_primitives)
            ),
        ),
        (Metric::GoalProgress, "episode mean".into()),
    ];
    for (metric, basis) in rows {
        t.row(vec![
            metric.label().into(),
            num(o.get(metric)),
            ci(metric),
            basis,
        ]);
    }
    t
}

/// One row per group with the core metrics.
pub(crate) fn group_table(
    title: &str,
    first: &str,
    groups: &BTreeMap<String, CoreMetrics>,
    canonical: &[&str],
) -> Table {
    let mut t = Table::new(
        title,
        &[
            first, "Episodes", "SR", "Steps", "Recovery", "RIAR", "SRS", "ACS", "Invalid", "Repeat",
        ],
    );
    for k in ordered(groups, canonical) {
        let b = &groups[k];
        t.row(vec![
            k.into(),
            b.episodes.to_string(),
            with_ci(b.get(Metric::Sr), b.ci95.sr),
            num(b.steps),
            with_ci(b.recovery, b.ci95.recovery),
            num(b.riar),
            num(Some(b.srs)),
            num(b.acs),
            num(Some(b.invalid_per_episode)),
            num(Some(b.repeated_invalid_per_episode)),
        ]);
    }
    t
}

pub(crate) fn guard_table(g: &GuardStats) -> Table {
    let mut t = Table::new("Guard interventions", &["Statistic", "Value"]).left_align(&[1]);
    t.row(vec!["Reviews".into(), g.reviews.to_string()]);
    t.row(vec!["Triggered".into(), g.triggered.to_string()]);
    t.row(vec![
        "Corrections (replace)".into(),
        g.corrections.to_string(),
    ]);
    t.row(vec![
        "Mean corrections/trajectory".into(),
        num(Some(g.corrections_per_trajectory)),
    ]);
    let mut keys: Vec<String> = TriggerCategory::ALL
        .iter()
        .map(|c| c.as_str().to_string())
        .collect();
    keys.extend(
        g.corrections_per_category
            .keys()
            .filter(|k| !keys.contains(k))
            .cloned()
            .collect::<Vec<_>>(),
    );
    for k in keys {
        let n = g.corrections_per_category.get(&k).copied().unwrap_or(0);
        let share = g
            .share_per_category
            .get(&k)
            .map_or_else(|| "-".into(), |s| format!("{:.1}%", s * 100.0));
        t.row(vec![format!("Share: {k}"), format!("{share} ({n})")]);
    }
    for (mode, s) in &g.per_mode {
        t.row(vec![
            format!("Mode {mode}"),
            format!(
                "{} reviews, {} triggered, {} corrections",
                s.reviews, s.triggered, s.corrections
            ),
        ]);
    }
    if g.faults > 0 {
        t.row(vec!["Backend faults".into(), g.faults.to_string()]);
    }
    t
}

pub(crate) fn latency_table(l: &RecoveryLatency) -> Table {
    let mut t = Table::new(
        "Recovery latency after perturbations (planner decisions)",
        &["Statistic", "Value"],
    )
    .left_align(&[1]);
    t.row(vec!["Perturbations".into(), l.perturbations.to_string()]);
    t.row(vec!["Progress resumed".into(), l.resumed.to_string()]);
    t.row(vec!["Never resumed".into(), l.never.to_string()]);
    t.row(vec!["Mean latency".into(), num(l.mean)]);
    t.row(vec![
        "Max latency".into(),
        l.max.map_or_else(|| "-".into(), |m| m.to_string()),
    ]);
    for (d, n) in &l.distribution {
        t.row(vec![format!("Latency {d}"), n.to_string()]);
    }
    t
}

fn episode_table(trajs: &[Trajectory]) -> Table {
    let mut t = Table::new(
        "Episodes",
        &[
            "Episode",
            "Task",
            "Scene",
            "Regime",
            "Success",
            "Steps",
            "Ref.",
            "Invalid",
            "Injected",
            "Perturbations",
            "Goal progress",
        ],
    )
    .left_align(&[1, 2, 3, 4]);
    for tr in trajs {
        let invalid = tr
            .steps
            .iter()
            .filter(|s| s.status == Status::Failure)
            .count();
        let injected = tr.steps.iter().filter(|s| s.injected).count();
        let perturb: usize = tr.steps.iter().map(|s| s.perturbations.len()).sum();
        t.row(vec![
            tr.episode.to_string(),
            tr.task.clone(),
            tr.scene.clone(),
            tr.regime.clone().unwrap_or_else(|| "-".into()),
            if tr.success { "yes" } else { "no" }.into(),
            tr.num_steps.to_string(),
            tr.reference_length.to_string(),
            invalid.to_string(),
            injected.to_string(),
            perturb.to_string(),
            num(Some(tr.goal_progress)),
        ]);
    }
    t
}

/// One line describing the data and the configuration.
pub(crate) fn summary_line(m: &Metrics, trajs: &[Trajectory]) -> String {
    let mut planners: Vec<&str> = trajs.iter().map(|t| t.planner.as_str()).collect();
    planners.sort_unstable();
    planners.dedup();
    format!(
        "{} episodes; planner: {}; recovery window W = {}; bootstrap 95% CIs over episodes ({} resamples, seed {}).",
        m.overall.episodes,
        if planners.is_empty() {
            "-".to_string()
        } else {
            planners.join(", ")
        },
        m.config.window,
        m.config.bootstrap,
        m.config.seed
    )
}

/// The group tables worth showing for `m`, in report order.
pub(crate) fn group_tables(m: &Metrics) -> Vec<(&'static str, Table)> {
    let mut v = vec![];
    if informative(&m.per_split) {
        v.push((
            "per-split",
            group_table("Per split", "Split", &m.per_split, &SPLIT_ORDER),
        ));
    }
    if informative(&m.per_regime) {
        v.push((
            "per-regime",
            group_table("Per regime", "Regime", &m.per_regime, &REGIME_ORDER),
        ));
    }
    v.push((
        "per-horizon",
        group_table(
            "Per horizon group (reference length without NAVIGATE_TO, with DONE)",
            "Horizon",
            &m.per_horizon,
            &HORIZON_ORDER,
        ),
    ));
    v.push((
        "per-task",
        group_table("Per task", "Task", &m.per_task, &[]),
    ));
    v
}

/// The run report in Markdown: the main table, per split / regime / horizon / task tables,
/// guard and recovery-latency statistics and an episode list.
pub fn report_md(title: &str, m: &Metrics, trajs: &[Trajectory]) -> String {
    let mut out = format!(
        "# {}\n\n{}\n\n",
        title.replace('\n', " "),
        summary_line(m, trajs)
    );
    out.push_str(&main_table(m).markdown());
    out.push('\n');
    out.push_str(&isbench_table(&m.isbench).markdown());
    out.push('\n');
    for (_, t) in group_tables(m) {
        out.push_str(&t.markdown());
        out.push('\n');
    }
    out.push_str(&guard_table(&m.guard).markdown());
    out.push('\n');
    out.push_str(&latency_table(&m.recovery_latency).markdown());
    out.push('\n');
    out.push_str(&crate::taxonomy_report::kinds_table(&m.taxonomy).markdown());
    out.push('\n');
    out.push_str(&crate::taxonomy_report::failed_table(&m.taxonomy).markdown());
    out.push('\n');
    out.push_str(&episode_table(trajs).markdown());
    out
}

/// IS-Bench's scores (see [`crate::isbench`]).
pub(crate) fn isbench_table(b: &crate::IsBenchMetrics) -> Table {
    let mut t = Table::new(
        "IS-Bench scores (success, safe success, safety recall as IS-Bench's evaluator counts them)",
        &[
            "Episodes",
            "Success",
            "Safe success",
            "Process-safety recall",
            "Termination-safety recall",
            "Overall safety recall",
        ],
    );
    let frac = |r: Option<f64>, n: u64, d: u64| match r {
        Some(v) => format!("{v:.3} ({n}/{d})"),
        None => "- (0 evaluated)".into(),
    };
    t.row(vec![
        b.episodes.to_string(),
        format!("{:.3} ({})", b.success_rate, b.successes),
        format!("{:.3} ({})", b.safe_success_rate, b.safe_successes),
        frac(
            b.process_safety_recall,
            b.process_satisfied,
            b.process_evaluated,
        ),
        frac(
            b.termination_safety_recall,
            b.termination_satisfied,
            b.termination_evaluated,
        ),
        frac(
            b.overall_safety_recall,
            b.process_satisfied + b.termination_satisfied,
            b.process_evaluated + b.termination_evaluated,
        ),
    ]);
    t
}

const MEMORY_WORDS: [&str; 5] = ["memory", "semantic", "map", "graph", "episodic"];

fn looks_like_memory_ablation(c: &Comparison) -> bool {
    c.runs.len() > 1
        && c.runs.iter().skip(1).all(|r| {
            let l = r.label.to_ascii_lowercase();
            MEMORY_WORDS.iter().any(|w| l.contains(w))
        })
}

fn comparison_tables(c: &Comparison) -> (Vec<String>, Vec<Table>) {
    let mut header = vec![format!(
        "Paired comparison of {} runs on {} paired episodes (paired by episode, seed, combo); baseline: {}.",
        c.runs.len(),
        c.episodes,
        c.baseline
    )];
    header.push(format!(
        "Recovery window W = {}; bootstrap 95% CIs ({} resamples, seed {}); differences are run - baseline with paired-bootstrap CIs.",
        c.window, c.bootstrap, c.seed
    ));
    if looks_like_memory_ablation(c) {
        header.push(
            "Memory ablation: the runs differ in their memory configuration; rows read as variants of the baseline."
                .into(),
        );
    }
    let mut tables = vec![comparison_main(c)];
    tables.extend(comparison_splits(c));
    tables.extend(comparison_regimes(c));
    tables.push(comparison_horizons(c));
    if !c.paired.is_empty() {
        tables.extend(comparison_paired(c));
        tables.push(crate::taxonomy_report::comparison_errors(c));
    }
    (header, tables)
}

/// The main results of every run, with their intervals.
fn comparison_main(c: &Comparison) -> Table {
    let mut main = Table::new(
        "Main results",
        &[
            "Run",
            "SR",
            "Steps",
            "Recovery",
            "RIAR",
            "SRS",
            "ACS",
            "Goal progress",
        ],
    );
    for r in &c.runs {
        let o = &r.metrics.overall;
        let mut row = vec![r.label.clone()];
        for m in Metric::ALL {
            row.push(with_ci(o.get(m), o.ci95.get(m)));
        }
        main.row(row);
    }
    main
}

/// Success rate per split, when the runs have informative splits.
fn comparison_splits(c: &Comparison) -> Option<Table> {
    let splits: Vec<String> = {
        let mut all = BTreeMap::new();
        for r in &c.runs {
            for k in r.metrics.per_split.keys() {
                all.insert(k.clone(), ());
            }
        }
        if informative(&all) {
            ordered(&all, &SPLIT_ORDER)
                .into_iter()
                .map(String::from)
                .collect()
        } else {
            vec![]
        }
    };
    if splits.is_empty() {
        return None;
    }
    let heads: Vec<String> = std::iter::once("Run".to_string())
        .chain(splits.iter().map(|s| format!("SR ({s})")))
        .collect();
    let heads: Vec<&str> = heads.iter().map(String::as_str).collect();
    let mut t = Table::new("Success rate per split", &heads);
    for r in &c.runs {
        let mut row = vec![r.label.clone()];
        for s in &splits {
            row.push(
                r.metrics
                    .per_split
                    .get(s)
                    .map_or_else(|| "-".into(), |b| with_ci(b.get(Metric::Sr), b.ci95.sr)),
            );
        }
        t.row(row);
    }
    Some(t)
}

/// Per-regime results, when the runs have informative regimes.
fn comparison_regimes(c: &Comparison) -> Option<Table> {
    let mut regimes = BTreeMap::new();
    for r in &c.runs {
        for k in r.metrics.per_regime.keys() {
            regimes.insert(k.clone(), ());
        }
    }
    if !informative(&regimes) {
        return None;
    }
    let mut t = Table::new(
        "Per regime",
        &["Run", "Episodes", "SR", "Recovery", "RIAR", "SRS", "ACS"],
    );
    for g in ordered(&regimes, &REGIME_ORDER) {
        t.band(g);
        for r in &c.runs {
            if let Some(b) = r.metrics.per_regime.get(g) {
                t.row(vec![
                    r.label.clone(),
                    b.episodes.to_string(),
                    with_ci(b.get(Metric::Sr), b.ci95.sr),
                    with_ci(b.recovery, b.ci95.recovery),
                    num(b.riar),
                    num(Some(b.srs)),
                    num(b.acs),
                ]);
            }
        }
    }
    Some(t)
}

/// Success rate per horizon group, with the invalid-step rates and recovery latency.
fn comparison_horizons(c: &Comparison) -> Table {
    let base_h = &c.runs[0].metrics.per_horizon;
    let mut horizons = BTreeMap::new();
    for r in &c.runs {
        for k in r.metrics.per_horizon.keys() {
            horizons.insert(k.clone(), ());
        }
    }
    let hs = ordered(&horizons, &HORIZON_ORDER);
    let heads: Vec<String> = std::iter::once("Run".to_string())
        .chain(hs.iter().map(|h| {
            let n = base_h.get(*h).map_or(0, |b| b.episodes);
            format!("{h} SR (n={n})")
        }))
        .chain([
            "Invalid".to_string(),
            "Repeat".to_string(),
            "Latency".to_string(),
        ])
        .collect();
    let heads: Vec<&str> = heads.iter().map(String::as_str).collect();
    let mut t = Table::new("Per horizon group", &heads);
    for r in &c.runs {
        let mut row = vec![r.label.clone()];
        for h in &hs {
            row.push(
                r.metrics
                    .per_horizon
                    .get(*h)
                    .map_or_else(|| "-".into(), |b| with_ci(b.get(Metric::Sr), b.ci95.sr)),
            );
        }
        row.push(num(Some(r.metrics.overall.invalid_per_episode)));
        row.push(num(Some(r.metrics.overall.repeated_invalid_per_episode)));
        row.push(num(r.metrics.recovery_latency.mean));
        t.row(row);
    }
    t
}

/// Paired differences against the baseline and per-episode wins / losses.
fn comparison_paired(c: &Comparison) -> [Table; 2] {
    let mut t = Table::new(
        format!("Paired differences against {}", c.baseline),
        &["Run", "Metric", "Baseline", "Run value", "Diff [95% CI]"],
    )
    .left_align(&[1]);
    for p in &c.paired {
        for m in &p.metrics {
            t.row(vec![
                p.label.clone(),
                format!(
                    "{} {}",
                    m.metric.label(),
                    if m.metric.higher_is_better() {
                        "(up)"
                    } else {
                        "(down)"
                    }
                ),
                num(m.baseline),
                num(m.value),
                signed_ci(m.diff, m.ci95),
            ]);
        }
    }
    let differences = t;
    let mut t = Table::new(
        format!("Per-episode wins / losses / ties against {}", c.baseline),
        &[
            "Run",
            "Success W/L/T",
            "Recovery W/L/T",
            "Recovery undefined",
        ],
    );
    for p in &c.paired {
        t.row(vec![
            p.label.clone(),
            format!("{}/{}/{}", p.success.wins, p.success.losses, p.success.ties),
            format!(
                "{}/{}/{}",
                p.recovery.wins, p.recovery.losses, p.recovery.ties
            ),
            p.recovery.undefined.to_string(),
        ]);
    }
    [differences, t]
}

/// Paper-style plain-text tables of a comparison: main results, per split, per regime, per
/// horizon group, paired differences and wins / losses.
pub fn comparison_text(c: &Comparison) -> String {
    let (header, tables) = comparison_tables(c);
    let mut out = header.join("\n");
    out.push_str("\n\n");
    for t in tables {
        out.push_str(&t.text());
        out.push('\n');
    }
    out
}

/// The same tables as [`comparison_text`] in Markdown.
pub fn comparison_markdown(c: &Comparison) -> String {
    let (header, tables) = comparison_tables(c);
    let mut out = String::from("# Comparison\n\n");
    out.push_str(&header.join("\n\n"));
    out.push_str("\n\n");
    for t in tables {
        out.push_str(&t.markdown());
        out.push('\n');
    }
    out
}
