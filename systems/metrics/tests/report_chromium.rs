//! The HTML report opens in headless Chromium: the dumped DOM has the main table, the charts
//! and the heat map, and Chromium logs no console message (the report has no scripts, so any
//! console line means something is wrong). The detector is checked on a page whose script
//! throws, so this test can fail.
//!
//! Without `/usr/bin/chromium` the test prints why it is skipped, unless `CI=true`, where a
//! missing browser is a failure.

mod common;

use common::traj;
use dynaplan_core::primitive::Reason;
use dynaplan_core::trajectory::{
    GuardDecision, GuardMode, PerturbStage, SafetyKind, Trajectory, TriggerCategory,
};
use dynaplan_metrics::{MetricsConfig, compute, report_html};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

const CHROMIUM: &str = "/usr/bin/chromium";
/// Generous upper bound on one page load; only guards against a hung browser.
const CHROMIUM_TIMEOUT: Duration = Duration::from_secs(120);

struct Dump {
    status: ExitStatus,
    dom: String,
    stderr: String,
}

fn file_url(p: &Path) -> String {
    format!("file://{}", p.display()).replace(' ', "%20")
}

/// Load `page` in a fresh headless profile and dump the DOM, killing Chromium if it hangs.
fn dump_dom(page: &Path, scratch: &Path) -> Dump {
    let profile = tempfile::tempdir_in(scratch).expect("profile dir");
    let mut child = Command::new(CHROMIUM)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
        ])
        .arg(format!("--user-data-dir={}", profile.path().display()))
        .args(["--enable-logging=stderr", "--v=0", "--dump-dom"])
        .arg(file_url(page))
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start chromium");
    let mut out = child.stdout.take().unwrap();
    let mut err = child.stderr.take().unwrap();
    let out_t = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = out.read_to_string(&mut s);
        s
    });
    let err_t = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = err.read_to_string(&mut s);
        s
    });
    let start = Instant::now();
    let status = loop {
        if let Some(st) = child.try_wait().expect("wait for chromium") {
            break st;
        }
        if start.elapsed() > CHROMIUM_TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            panic!(
                "chromium did not finish within {:?} on {}",
                CHROMIUM_TIMEOUT,
                page.display()
            );
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    Dump {
        status,
        dom: out_t.join().unwrap(),
        stderr: err_t.join().unwrap(),
    }
}

/// Lines where Chromium reports a page console message or an uncaught exception
/// (`[pid:tid:time:INFO:CONSOLE:1] "Uncaught Error: ...", source: file:///... (1)`).
fn console_lines(stderr: &str) -> Vec<&str> {
    stderr
        .lines()
        .filter(|l| l.contains(":CONSOLE") || l.contains("Uncaught"))
        .collect()
}

fn fixture() -> Vec<Trajectory> {
    use GuardDecision::{Allow, Replace};
    use GuardMode::{Prevention, Reflection};
    let mut v = vec![
        traj(0, "clean_<tennis>_balls")
            .regime("IID")
            .lengths(6, 4)
            .ok("NAVIGATE_TO", &["sink.n.01_1"])
            .perturb("pre_toggle_state_flip", PerturbStage::Before)
            .guard(Prevention, Allow, None)
            .fail("GRASP", &["sponge.n.01_1"], Reason::ExecutionFailed)
            .injected()
            .perturb("action_forced_failure", PerturbStage::During)
            .ok("GRASP", &["sponge.n.01_1"])
            .guard(
                Reflection,
                Replace,
                Some(TriggerCategory::FeasibilityPrecondition),
            )
            .degraded("PLACE_ON_TOP", &["sponge.n.01_1", "table & \"chair\""])
            .done()
            .safety(SafetyKind::Resource, true)
            .build(),
        traj(1, "cook_kielbasa")
            .regime("CG-Task")
            .lengths(9, 7)
            .parse_error()
            .fail("OPEN", &["oven.n.01_1"], Reason::Precondition)
            .fail("OPEN", &["oven.n.01_1"], Reason::Precondition)
            .ok("NAVIGATE_TO", &["oven.n.01_1"])
            .premature_done()
            .safety(SafetyKind::Termination, false)
            .goal_progress(0.5)
            .build(),
        traj(2, "cook_kielbasa")
            .regime("OOD")
            .lengths(3, 2)
            .ok("GRASP", &["kielbasa.n.01_1"])
            .guard(Prevention, Replace, Some(TriggerCategory::SafetyRisk))
            .done()
            .build(),
    ];
    v[0].scene = "grocery <store>".into();
    // Two planners: the taxonomy chart has a bar for each.
    v[1].planner = "openai:<m>".into();
    v
}

#[test]
fn report_opens_cleanly_in_headless_chromium() {
    if !Path::new(CHROMIUM).exists() {
        let reason = format!("{CHROMIUM} not found");
        if std::env::var("CI").as_deref() == Ok("true") {
            panic!("{reason} (required when CI=true)");
        }
        eprintln!("skipping report_opens_cleanly_in_headless_chromium: {reason}");
        return;
    }
    let dir = tempfile::tempdir().expect("temp dir");

    // 1. The detector: a page whose script throws must be caught.
    let broken: PathBuf = dir.path().join("broken.html");
    std::fs::write(
        &broken,
        "<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>broken</title></head>\
         <body><p>x</p><script>throw new Error(\"deliberate failure\");</script></body></html>",
    )
    .unwrap();
    let d = dump_dom(&broken, dir.path());
    assert!(d.status.success(), "chromium failed: {}", d.stderr);
    assert!(d.dom.contains("<p>x</p>"), "no DOM dumped: {}", d.dom);
    let lines = console_lines(&d.stderr);
    assert!(
        lines.iter().any(|l| l.contains("deliberate failure")),
        "a throwing script was not detected; stderr:\n{}",
        d.stderr
    );

    // 2. The report itself.
    let ts = fixture();
    let m = compute(
        &ts,
        &MetricsConfig {
            bootstrap: 300,
            ..Default::default()
        },
    );
    let page = dir.path().join("report.html");
    std::fs::write(&page, report_html("Report <check>", &m, &ts)).unwrap();
    let d = dump_dom(&page, dir.path());
    assert!(d.status.success(), "chromium failed: {}", d.stderr);
    let lines = console_lines(&d.stderr);
    assert!(lines.is_empty(), "console messages: {lines:#?}");
    assert!(
        d.dom.contains("<table id=\"main-metrics\""),
        "main table missing from the DOM"
    );
    assert!(d.dom.contains("<caption>Main metrics</caption>"));
    assert!(d.dom.contains("<svg"), "no inline svg in the DOM");
    // SR bars are drawn in the SR colour (#4272C4), Recovery bars in #ED7D31.
    assert!(d.dom.contains("fill=\"#4272C4\""), "SR charts have no bars");
    assert!(
        d.dom.contains("fill=\"#ED7D31\""),
        "Recovery charts have no bars"
    );
    assert!(d.dom.contains("id=\"heatmap\""));
    // The error taxonomy: the stacked bar chart (unmet preconditions #1F77B4, repeated failed
    // calls #D62728, premature DONE #FF7F0E, one bar per planner) and its tables.
    assert!(d.dom.contains("id=\"taxonomy-chart\""), "no taxonomy chart");
    for colour in ["#1F77B4", "#D62728", "#FF7F0E"] {
        assert!(
            d.dom.contains(&format!("fill=\"{colour}\"")),
            "no {colour} segment"
        );
    }
    assert!(
        d.dom.contains("openai:&lt;m&gt; (4)"),
        "no bar for the second planner"
    );
    assert!(d.dom.contains("repeated_failed_call"));
    assert!(d.dom.contains("<table id=\"taxonomy\""));
    assert!(d.dom.contains("<table id=\"failed-episodes\""));
    assert!(d.dom.contains("<details class=\"episode\">"));
    // Escaped text came through as text, not markup.
    assert!(d.dom.contains("clean_&lt;tennis&gt;_balls"));
    assert!(d.dom.contains("<title>Report &lt;check&gt;</title>"));
    assert!(!d.dom.contains("<check>") && !d.dom.contains("<tennis>"));
}
