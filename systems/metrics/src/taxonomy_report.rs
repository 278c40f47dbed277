//! The error taxonomy in the reports: tables (Markdown, text, HTML), the stacked bar chart of
//! error kinds per planner, and the paired error changes of a comparison.

use crate::compare::Comparison;
use crate::table::{Table, esc};
use crate::taxonomy::{ErrorKind, Taxonomy, TaxonomyCounts};
use plotters::prelude::*;
use std::fmt::Write;

/// Error steps per kind, one row per planner (and the unmet preconditions).
pub(crate) fn kinds_table(tax: &Taxonomy) -> Table {
    let heads: Vec<&str> = std::iter::once("Planner")
        .chain(["Episodes", "Error steps"])
        .chain(ErrorKind::ALL.iter().map(|k| k.as_str()))
        .collect();
    let mut t = Table::new("Error steps by kind (see docs/errors.md)", &heads);
    for (p, c) in rows(tax) {
        let mut row = vec![p, c.episodes.to_string(), c.error_steps.to_string()];
        row.extend(ErrorKind::ALL.iter().map(|k| count(&c.steps, k.as_str())));
        t.row(row);
    }
    t
}

/// Decisive errors, perturbations and latent failures of the failed episodes, per planner.
pub(crate) fn failed_table(tax: &Taxonomy) -> Table {
    let mut t = Table::new(
        "Failed episodes: decisive error, perturbation, step budget, latent failure",
        &[
            "Planner",
            "Failed",
            "Decisive errors",
            "After perturbation (observed / unobserved)",
            "Step budget",
            "Latent: irreversible / after failure / perturbation / none / unknown",
            "Silent safety",
            "Unmet preconditions",
        ],
    )
    .left_align(&[2, 7]);
    for (p, c) in rows(tax) {
        let joined = |m: &std::collections::BTreeMap<String, u64>| {
            let v: Vec<String> = m
                .iter()
                .filter(|(_, n)| **n > 0)
                .map(|(k, n)| format!("{k} {n}"))
                .collect();
            if v.is_empty() {
                "-".into()
            } else {
                v.join(", ")
            }
        };
        let l = |k: &str| count(&c.latent, k);
        t.row(vec![
            p,
            c.failed_episodes.to_string(),
            joined(&c.decisive),
            format!(
                "{} / {}",
                count(&c.after_perturbation, "observed"),
                count(&c.after_perturbation, "unobserved")
            ),
            c.budget_exhausted.to_string(),
            format!(
                "{} / {} / {} / {} / {}",
                l("irreversible"),
                l("after_failure"),
                l("perturbation"),
                l("none"),
                l("unknown")
            ),
            c.silent_safety.to_string(),
            joined(&c.unmet),
        ]);
    }
    t
}

fn rows(tax: &Taxonomy) -> Vec<(String, &TaxonomyCounts)> {
    if tax.per_planner.len() == 1 {
        return tax
            .per_planner
            .iter()
            .map(|(k, v)| (k.clone(), v))
            .collect();
    }
    let mut v: Vec<(String, &TaxonomyCounts)> = tax
        .per_planner
        .iter()
        .map(|(k, v)| (k.clone(), v))
        .collect();
    v.push(("all".into(), &tax.overall));
    v
}

fn count(m: &std::collections::BTreeMap<String, u64>, k: &str) -> String {
    m.get(k).copied().unwrap_or(0).to_string()
}

/// The colour of each error kind in the chart (and its legend).
const KIND_COLORS: [RGBColor; 10] = [
    RGBColor(153, 153, 153),
    RGBColor(90, 90, 90),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(31, 119, 180),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

fn draw_stacked(svg: &mut String, bars: &[(String, &TaxonomyCounts)]) -> Result<(), String> {
    let err = |e: DrawingAreaErrorKind<_>| e.to_string();
    let n = bars.len() as u32;
    let root = SVGBackend::with_string(svg, (720, 90 + 46 * n)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (plot, legend) = root.split_horizontally(480);
    let labels: Vec<String> = bars
        .iter()
        .map(|(p, c)| format!("{p} ({})", c.error_steps))
        .collect();
    let mut chart = ChartBuilder::on(&plot)
        .caption("Error steps by kind (share)", ("sans-serif", 16))
        .margin(10)
        .x_label_area_size(28)
        .y_label_area_size(150)
        .build_cartesian_2d(0f64..1f64, (0..n).into_segmented())
        .map_err(|e| e.to_string())?;
    let yfmt = |y: &SegmentValue<u32>| match y {
        SegmentValue::CenterOf(i) | SegmentValue::Exact(i) => {
            labels.get(*i as usize).cloned().unwrap_or_default()
        }
        SegmentValue::Last => String::new(),
    };
    chart
        .configure_mesh()
        .disable_y_mesh()
        .y_label_formatter(&yfmt)
        .x_labels(6)
        .draw()
        .map_err(|e| e.to_string())?;
    for (i, (_, c)) in bars.iter().enumerate() {
        let total = c.error_steps.max(1) as f64;
        let mut x = 0.0;
        for (k, kind) in ErrorKind::ALL.iter().enumerate() {
            let v = c.steps.get(kind.as_str()).copied().unwrap_or(0) as f64 / total;
            if v <= 0.0 {
                continue;
            }
            let (y0, y1) = (
                SegmentValue::Exact(i as u32),
                SegmentValue::Exact(i as u32 + 1),
            );
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(x, y0), (x + v, y1)],
                    KIND_COLORS[k].filled(),
                )))
                .map_err(|e| e.to_string())?;
            x += v;
        }
    }
    for (k, kind) in ErrorKind::ALL.iter().enumerate() {
        let y = 30 + 20 * k as i32;
        legend
            .draw(&Rectangle::new(
                [(10, y), (24, y + 12)],
                KIND_COLORS[k].filled(),
            ))
            .map_err(err)?;
        legend
            .draw(&Text::new(kind.as_str(), (30, y), ("sans-serif", 12)))
            .map_err(err)?;
    }
    root.present().map_err(err)?;
    Ok(())
}

/// The taxonomy section of the HTML report: the stacked bar chart and both tables.
pub(crate) fn taxonomy_html(tax: &Taxonomy) -> String {
    let bars = rows(tax);
    let mut out = String::new();
    if tax.overall.error_steps == 0 {
        out.push_str("<p class=\"note\">Error taxonomy: no error steps</p>\n");
    } else {
        let mut svg = String::new();
        match draw_stacked(&mut svg, &bars) {
            Ok(()) => {
                let _ = writeln!(
                    out,
                    "<figure class=\"chart\" id=\"taxonomy-chart\">{svg}</figure>"
                );
            }
            Err(e) => {
                let _ = writeln!(
                    out,
                    "<p class=\"note\">Error taxonomy: chart unavailable ({})</p>",
                    esc(&e)
                );
            }
        }
    }
    out.push_str(&kinds_table(tax).html("taxonomy"));
    out.push_str(&failed_table(tax).html("failed-episodes"));
    out
}

/// Which error kinds each run removes and adds against the baseline.
pub(crate) fn comparison_errors(c: &Comparison) -> Table {
    let mut t = Table::new(
        format!("Error kinds against {} (paired: steps removed / added, episodes rid of it / newly with it)", c.baseline),
        &["Run", "Kind", "Baseline", "Run value", "Removed", "Added", "Episodes removed", "Episodes added"],
    )
    .left_align(&[1]);
    for p in &c.paired {
        for k in p.errors.steps.iter().filter(|k| k.baseline + k.run > 0) {
            t.row(vec![
                p.label.clone(),
                k.kind.clone(),
                k.baseline.to_string(),
                k.run.to_string(),
                k.removed.to_string(),
                k.added.to_string(),
                k.episodes_removed.to_string(),
                k.episodes_added.to_string(),
            ]);
        }
        let fmt = |m: &std::collections::BTreeMap<String, u64>| {
            m.iter()
                .map(|(k, n)| format!("{k} {n}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        if !p.errors.fixed.is_empty() || !p.errors.broken.is_empty() {
            t.band(format!(
                "{}: episodes fixed (by the baseline's decisive error): {}; newly failed (by the run's): {}",
                p.label,
                if p.errors.fixed.is_empty() { "none".into() } else { fmt(&p.errors.fixed) },
                if p.errors.broken.is_empty() { "none".into() } else { fmt(&p.errors.broken) },
            ));
        }
    }
    t
}
