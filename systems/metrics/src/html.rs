//! The self-contained HTML report: tables, inline SVG bar charts (plotters' SVG backend), a
//! per-task heat map and a collapsible step list per episode. No scripts, no external URLs.

use crate::accum::{Ci, CoreMetrics, Metric};
use crate::compute::{Metrics, category_key};
use crate::report::{
    HORIZON_ORDER, REGIME_ORDER, group_tables, guard_table, informative, latency_table, main_table,
    ordered, summary_line,
};
use crate::table::{esc, num};
use dynaplan_core::primitive::Status;
use dynaplan_core::trajectory::{
    GuardDecision, GuardMode, GuardReview, PerturbLevel, PerturbStage, Trajectory,
};
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::fmt::Write;

const STYLE: &str = r#"
body { font-family: system-ui, sans-serif; margin: 1.5rem auto; max-width: 72rem; color: #222; padding: 0 1rem; }
h1 { font-size: 1.6rem; } h2 { font-size: 1.25rem; margin-top: 2rem; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; margin: 0.75rem 0; font-size: 0.9rem; }
caption { text-align: left; font-weight: 600; padding: 0.25rem 0; }
th, td { border: 1px solid #ccc; padding: 0.2rem 0.5rem; vertical-align: top; }
td { text-align: right; } td.l { text-align: left; } thead th { background: #f2f2f2; } tbody th { text-align: left; font-weight: normal; }
tr.band th { background: #e8eef7; font-style: italic; text-align: left; }
.charts { display: flex; flex-wrap: wrap; gap: 1rem; }
.charts figure { margin: 0; }
.heat td { text-align: center; min-width: 4.5rem; }
.steps td { text-align: left; }
.st-ok { color: #176b2c; } .st-deg { color: #8a5a00; } .st-fail { color: #a11; font-weight: 600; }
details.episode { margin: 0.3rem 0; } details.episode summary { cursor: pointer; }
.note { color: #555; font-size: 0.9rem; }
"#;

struct Bar {
    label: String,
    value: Option<f64>,
    ci: Option<Ci>,
    n: usize,
}

fn bars(groups: &BTreeMap<String, CoreMetrics>, canonical: &[&str], m: Metric) -> Vec<Bar> {
    ordered(groups, canonical)
        .into_iter()
        .map(|k| {
            let b = &groups[k];
            Bar {
                label: k.to_string(),
                value: b.get(m),
                ci: b.ci95.get(m),
                n: b.episodes,
            }
        })
        .collect()
}

fn err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

fn draw_bars(svg: &mut String, title: &str, bars: &[Bar], color: RGBColor) -> Result<(), String> {
    let n = bars.len();
    let width = (110 + 110 * n as u32).max(380);
    let root = SVGBackend::with_string(svg, (width, 300)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    // Bar i spans [100 i, 100 (i + 1)) on an integer x axis (f64 axes cannot take custom key
    // points and a formatter together); its tick and label sit at the centre.
    const SLOT: u32 = 100;
    let centres: Vec<u32> = (0..n as u32).map(|i| i * SLOT + SLOT / 2).collect();
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 16))
        .margin(12)
        .x_label_area_size(34)
        .y_label_area_size(44)
        .build_cartesian_2d((0..n as u32 * SLOT).with_key_points(centres), 0f64..1.1f64)
        .map_err(err)?;
    let labels: Vec<String> = bars
        .iter()
        .map(|b| format!("{} (n={})", b.label, b.n))
        .collect();
    let xfmt = |x: &u32| labels.get((x / SLOT) as usize).cloned().unwrap_or_default();
    let yfmt = |y: &f64| format!("{y:.1}");
    chart
        .configure_mesh()
        .disable_x_mesh()
        .light_line_style(WHITE)
        .x_label_formatter(&xfmt)
        .y_labels(6)
        .y_label_formatter(&yfmt)
        .draw()
        .map_err(err)?;
    chart
        .draw_series(bars.iter().enumerate().filter_map(|(i, b)| {
            let v = b.value?;
            let x = i as u32 * SLOT;
            Some(Rectangle::new([(x + 18, 0.0), (x + 82, v)], color.filled()))
        }))
        .map_err(err)?;
    let whisker = BLACK.stroke_width(2);
    for (i, b) in bars.iter().enumerate() {
        let x = i as u32 * SLOT + SLOT / 2;
        if let Some(c) = b.ci {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(x, c.lo), (x, c.hi)],
                    whisker,
                )))
                .map_err(err)?;
            for y in [c.lo, c.hi] {
                chart
                    .draw_series(std::iter::once(
                        EmptyElement::at((x, y)) + PathElement::new(vec![(-7, 0), (7, 0)], whisker),
                    ))
                    .map_err(err)?;
            }
        }
        let (y, text) = match b.value {
            Some(v) => (v, format!("{v:.2}")),
            None => (0.0, "n/a".to_string()),
        };
        chart
            .draw_series(std::iter::once(
                EmptyElement::at((x, y)) + Text::new(text, (-30, -15), ("sans-serif", 12)),
            ))
            .map_err(err)?;
    }
    root.present().map_err(err)?;
    Ok(())
}

/// An inline SVG bar chart with 95% CI whiskers (or a note when there is nothing to draw).
fn bar_chart(title: &str, bars: &[Bar], color: RGBColor) -> String {
    if bars.is_empty() {
        return format!("<p class=\"note\">{}: no data</p>", esc(title));
    }
    let mut svg = String::new();
    match draw_bars(&mut svg, title, bars, color) {
        Ok(()) => svg,
        Err(e) => format!(
            "<p class=\"note\">{}: chart unavailable ({})</p>",
            esc(title),
            esc(&e)
        ),
    }
}

const SR_COLOR: RGBColor = RGBColor(66, 114, 196);
const REC_COLOR: RGBColor = RGBColor(237, 125, 49);

fn charts(m: &Metrics) -> String {
    let mut out = String::from("<div class=\"charts\">\n");
    let mut push = |title: &str, b: Vec<Bar>, color| {
        let _ = writeln!(
            out,
            "<figure class=\"chart\">{}</figure>",
            bar_chart(title, &b, color)
        );
    };
    if informative(&m.per_regime) {
        push(
            "SR per regime (95% CI)",
            bars(&m.per_regime, &REGIME_ORDER, Metric::Sr),
            SR_COLOR,
        );
        push(
            "Recovery per regime (95% CI)",
            bars(&m.per_regime, &REGIME_ORDER, Metric::Recovery),
            REC_COLOR,
        );
    }
    push(
        "SR per horizon group (95% CI)",
        bars(&m.per_horizon, &HORIZON_ORDER, Metric::Sr),
        SR_COLOR,
    );
    push(
        "Recovery per horizon group (95% CI)",
        bars(&m.per_horizon, &HORIZON_ORDER, Metric::Recovery),
        REC_COLOR,
    );
    out.push_str("</div>\n");
    out
}

const HEAT_METRICS: [Metric; 9] = [
    Metric::Sr,
    Metric::Steps,
    Metric::Recovery,
    Metric::Riar,
    Metric::Srs,
    Metric::Acs,
    Metric::GoalProgress,
    Metric::InvalidPerEpisode,
    Metric::RepeatedPerEpisode,
];

/// How good a value is, in 0..=1, for the cell colour.
fn goodness(m: Metric, v: f64) -> f64 {
    let g = match m {
        Metric::Steps | Metric::StepsRaw => {
            if v <= 1.0 {
                1.0
            } else {
                1.0 / v
            }
        }
        Metric::Riar | Metric::RiarGenuine | Metric::RiarInjected => 1.0 - v,
        Metric::InvalidPerEpisode | Metric::RepeatedPerEpisode => 1.0 / (1.0 + v),
        _ => v,
    };
    g.clamp(0.0, 1.0)
}

fn heat_map(m: &Metrics) -> String {
    let mut out = String::from(
        "<table id=\"heatmap\" class=\"heat\">\n<caption>Per-task heat map (green = better; Invalid and Repeat exclude injected failures, per episode)</caption>\n<thead><tr><th>Task</th><th>Episodes</th>",
    );
    for h in HEAT_METRICS {
        let _ = write!(out, "<th>{}</th>", esc(h.label()));
    }
    out.push_str("</tr></thead>\n<tbody>\n");
    for (task, b) in &m.per_task {
        let _ = write!(out, "<tr><th>{}</th><td>{}</td>", esc(task), b.episodes);
        for h in HEAT_METRICS {
            match b.get(h) {
                Some(v) => {
                    let hue = 120.0 * goodness(h, v);
                    let _ = write!(
                        out,
                        "<td style=\"background-color: hsl({hue:.0}, 65%, 78%)\">{}</td>",
                        num(Some(v))
                    );
                }
                None => out.push_str("<td style=\"background-color: #eee\">-</td>"),
            }
        }
        out.push_str("</tr>\n");
    }
    out.push_str("</tbody>\n</table>\n");
    out
}

fn stage_str(s: PerturbStage) -> &'static str {
    match s {
        PerturbStage::Before => "before",
        PerturbStage::During => "during",
        PerturbStage::After => "after",
    }
}

fn level_str(l: PerturbLevel) -> &'static str {
    match l {
        PerturbLevel::Environment => "environment",
        PerturbLevel::Execution => "execution",
    }
}

/// A step's guard review in the step table: mode, decision, replacement and diagnosis.
fn guard_cell(g: &GuardReview) -> String {
    let mode = match g.mode {
        GuardMode::Prevention => "prevention",
        GuardMode::Reflection => "reflection",
    };
    let decision = match g.decision_type {
        GuardDecision::Allow => "allow".to_string(),
        GuardDecision::Replace => format!("replace [{}]", category_key(g.category)),
    };
    let mut s = format!("{mode}: {decision}");
    if g.decision_type == GuardDecision::Replace {
        if let Some(a) = &g.suggested_action {
            s.push_str(&format!(" → {a}"));
        }
        s.push_str(&format!(" (proposed {})", g.proposed_action));
    }
    if !g.diagnosis.is_empty() {
        s.push_str(&format!(" — {}", g.diagnosis));
    }
    esc(&s)
}

fn episode_details(t: &Trajectory) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "<details class=\"episode\"><summary>Episode {} · {} · {} · {} · {} steps (reference {}) · seed {} · combo {}{}</summary>",
        t.episode,
        esc(&t.task),
        esc(&t.scene),
        if t.success { "success" } else { "failure" },
        t.num_steps,
        t.reference_length,
        t.seed,
        t.combo,
        t.regime
            .as_ref()
            .map(|r| format!(" · {}", esc(r)))
            .unwrap_or_default(),
    );
    out.push_str("<table class=\"steps\"><thead><tr><th>Step</th><th>Action</th><th>Source</th><th>Status</th><th>Reason</th><th>Message</th><th>Perturbations</th><th>Guard</th></tr></thead>\n<tbody>\n");
    for s in &t.steps {
        let (class, status) = match s.status {
            Status::Success => ("st-ok", "Success"),
            Status::DegradedSuccess => ("st-deg", "DegradedSuccess"),
            Status::Failure => ("st-fail", "Failure"),
        };
        let action = if s.action.is_empty() {
            match &s.guard {
                Some(g) if !g.proposed_action.is_empty() => {
                    format!("(unparsed) {}", g.proposed_action)
                }
                _ => "(unparsed)".to_string(),
            }
        } else {
            s.action.clone()
        };
        let reason = match s.reason {
            Some(r) if s.injected => format!("{} (injected)", r.as_str()),
            Some(r) => r.as_str().to_string(),
            None => String::new(),
        };
        let perturb: Vec<String> = s
            .perturbations
            .iter()
            .map(|p| {
                format!(
                    "{} ({}, {}): {}",
                    esc(&p.noise_type),
                    stage_str(p.applied_stage),
                    level_str(p.level),
                    esc(&p.summary)
                )
            })
            .collect();
        let guard = s.guard.as_ref().map_or_else(String::new, guard_cell);
        let _ = writeln!(
            out,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td class=\"{class}\">{status}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            s.step,
            esc(&action),
            esc(&s.source),
            esc(&reason),
            esc(&s.message),
            perturb.join("<br>"),
            guard
        );
    }
    out.push_str("</tbody></table>\n");
    if !t.safety.is_empty() {
        out.push_str("<p class=\"note\">Safety checks: ");
        let checks: Vec<String> = t
            .safety
            .iter()
            .map(|c| {
                format!(
                    "{} — {}",
                    esc(&c.description),
                    if c.satisfied { "satisfied" } else { "violated" }
                )
            })
            .collect();
        out.push_str(&checks.join("; "));
        out.push_str("</p>\n");
    }
    out.push_str("</details>\n");
    out
}

/// One self-contained HTML file: main table, SR / Recovery bar charts per regime and per
/// horizon group with CI whiskers, group tables, a per-task heat map, guard and latency tables
/// and a collapsible step list per episode.
pub fn report_html(title: &str, m: &Metrics, trajs: &[Trajectory]) -> String {
    let mut out = String::new();
    let _ = write!(
        out,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n<link rel=\"icon\" href=\"data:,\">\n<title>{}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n<h1>{}</h1>\n<p class=\"note\">{}</p>\n",
        esc(title),
        esc(title),
        esc(&summary_line(m, trajs))
    );
    out.push_str("<h2>Main metrics</h2>\n");
    out.push_str(&main_table(m).html("main-metrics"));
    out.push_str("<h2>Charts</h2>\n");
    out.push_str(&charts(m));
    out.push_str("<h2>Groups</h2>\n");
    for (id, t) in group_tables(m) {
        out.push_str(&t.html(id));
    }
    out.push_str("<h2>Per-task heat map</h2>\n");
    out.push_str(&heat_map(m));
    out.push_str("<h2>Guard and recovery latency</h2>\n");
    out.push_str(&guard_table(&m.guard).html("guard"));
    out.push_str(&latency_table(&m.recovery_latency).html("latency"));
    out.push_str("<h2>Error taxonomy</h2>\n");
    out.push_str(&crate::taxonomy_report::taxonomy_html(&m.taxonomy));
    let _ = writeln!(out, "<h2>Episodes ({})</h2>", trajs.len());
    for t in trajs {
        out.push_str(&episode_details(t));
    }
    out.push_str("</body>\n</html>\n");
    out
}
