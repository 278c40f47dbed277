//! How an [`SftCheck`] prints: JSON with sorted keys, a text table, a short summary, and the
//! `--strict` verdict.

use super::*;
use std::fmt::Write;

impl SftCheck {
    /// The report as pretty JSON with its keys sorted (stable for a given folder).
    pub fn to_json(&self) -> String {
        // serde_json's maps are sorted (no `preserve_order`): going through a Value sorts the
        // struct fields too.
        let v = serde_json::to_value(self).expect("json");
        serde_json::to_string_pretty(&v).expect("json") + "\n"
    }

    /// Why `--strict` fails the folder: one line per measure over its limit (empty: passes).
    pub fn strict_failures(&self) -> Vec<String> {
        let mut v = vec![];
        if self.unseen_objects.count > 0 {
            v.push(format!(
                "{} rationales name objects absent from their context",
                self.unseen_objects.count
            ));
        }
        if self.noise_targets.count > 0 {
            v.push(format!("{} noise targets", self.noise_targets.count));
        }
        if self.printout_rationales.count > 0 {
            v.push(format!(
                "{} printout rationales",
                self.printout_rationales.count
            ));
        }
        if self.contradictions.rate > STRICT_CONTRADICTION_RATE {
            v.push(format!(
                "contradiction rate {} > {}",
                pct(self.contradictions.rate),
                pct(STRICT_CONTRADICTION_RATE)
            ));
        }
        v
    }

    /// A few lines for the end of a synthesis.
    pub fn summary_lines(&self) -> Vec<String> {
        let f = &self.failures;
        vec![
            format!(
                "sft check: {} samples; failed steps {} genuine (retry success {}, repeat targets {}), {} injected (retry success {}, repeat targets {})",
                self.totals.samples,
                f.genuine.total.failed,
                opt_pct(f.genuine.total.retry_success_rate),
                opt_pct(f.genuine.total.repeat_target_share),
                f.injected.total.failed,
                opt_pct(f.injected.total.retry_success_rate),
                opt_pct(f.injected.total.repeat_target_share),
            ),
            format!(
                "sft check: contradictions {} ({} samples in {} of {} contexts), unseen-object rationales {}, noise targets {}, printout rationales {}, failed targets {}",
                pct(self.contradictions.rate),
                self.contradictions.samples,
                self.contradictions.contradicting_groups,
                self.contradictions.groups,
                self.unseen_objects.count,
                self.noise_targets.count,
                self.printout_rationales.count,
                self.failed_targets.count,
            ),
        ]
    }

    /// The report as text tables.
    pub fn text(&self) -> String {
        let mut o = String::new();
        let t = &self.totals;
        let _ = writeln!(
            o,
            "{} samples from {} episodes ({} kept, {} with samples), {} steps; failed steps: {} genuine, {} injected",
            t.samples,
            t.episodes,
            t.kept_episodes,
            t.episodes_with_samples,
            t.steps,
            t.failed_steps_genuine,
            t.failed_steps_injected
        );
        for (name, table) in [
            ("genuine", &self.failures.genuine),
            ("injected", &self.failures.injected),
        ] {
            let _ = writeln!(o, "\n{name} failures");
            failure_table(&mut o, table);
        }
        let c = &self.contradictions;
        let _ = writeln!(o, "\nmeasure                          count  of");
        let n = t.samples;
        let rows = [
            ("contradicted samples", c.samples, n),
            ("unseen-object rationales", self.unseen_objects.count, n),
            ("noise targets", self.noise_targets.count, n),
            ("printout rationales", self.printout_rationales.count, n),
            ("failed targets", self.failed_targets.count, n),
        ];
        for (label, k, of) in rows {
            let _ = writeln!(o, "{label:<30} {k:>7}  {of} ({})", ratio(k, of));
        }
        let _ = writeln!(
            o,
            "contexts: {} groups, {} contradicting (rate {})",
            c.groups,
            c.contradicting_groups,
            pct(c.rate)
        );
        if self.failed_targets.count > 0 {
            let _ = writeln!(
                o,
                "failed targets injected: {}",
                self.failed_targets.injected
            );
        }
        let lists: [(&str, Vec<String>); 4] = [
            (
                "contradictions",
                c.examples
                    .iter()
                    .map(|e| format!("{}: {}", e.ids.join(" "), e.actions.join(" | ")))
                    .collect(),
            ),
            (
                "unseen objects",
                self.unseen_objects
                    .examples
                    .iter()
                    .map(|e| format!("{}: {}", e.id, e.objects.join(", ")))
                    .collect(),
            ),
            ("noise targets", self.noise_targets.examples.clone()),
            (
                "printout rationales",
                self.printout_rationales.examples.clone(),
            ),
        ];
        for (label, items) in lists {
            if !items.is_empty() {
                let _ = writeln!(o, "\nexamples, {label}:");
                for i in items {
                    let _ = writeln!(o, "  {i}");
                }
            }
        }
        o
    }
}

fn failure_table(o: &mut String, t: &FailureTable) {
    if t.total.failed == 0 {
        let _ = writeln!(o, "  none");
        return;
    }
    let _ = writeln!(
        o,
        "  {:<36} {:>6} {:>16} {:>16}",
        "kind", "failed", "retry success", "repeat targets"
    );
    let row = |o: &mut String, k: &str, s: &KindStats| {
        let _ = writeln!(
            o,
            "  {k:<36} {:>6} {:>16} {:>16}",
            s.failed,
            frac(s.retry_succeeded, s.retried),
            frac(s.repeat_targets, s.answered)
        );
    };
    for (k, s) in &t.by_kind {
        row(o, k, s);
    }
    for (k, s) in &t.by_reason {
        row(o, &format!("{k} (all)"), s);
    }
    row(o, "total", &t.total);
}

fn pct(x: f64) -> String {
    format!("{:.1}%", 100.0 * x)
}

fn opt_pct(x: Option<f64>) -> String {
    x.map_or("-".into(), pct)
}

fn ratio(k: usize, n: usize) -> String {
    if n == 0 {
        "-".into()
    } else {
        pct(k as f64 / n as f64)
    }
}

/// `k/n (p%)`, or `-` when n is 0.
fn frac(k: usize, n: usize) -> String {
    if n == 0 {
        "-".into()
    } else {
        format!("{k}/{n} {}", ratio(k, n))
    }
}
