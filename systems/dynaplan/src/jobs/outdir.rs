//! Export and the output folders each command owns (`--force`, `--resume`).

use super::*;

/// Rebuild a run's output files from its log alone: trajectories.jsonl and summary.json, plus
/// sft/ for synthesis logs and metrics.json / report.md / report.html for eval logs.
///
/// `reasoning` overrides where the SFT targets carry their reasoning (default: as recorded).
/// A log recorded with `--plugin`s needs [`export_with`] and a catalogue that has them (the SFT
/// system prompt lists their primitives).
pub fn export(
    path: &Path,
    out: &Path,
    reasoning: Option<crate::sft::ReasoningMode>,
) -> Result<String, JobError> {
    export_with(path, out, reasoning, &crate::PluginCatalogue::new())
}

/// [`export`], resolving the log's plugin names through `plugins`.
pub fn export_with(
    path: &Path,
    out: &Path,
    reasoning: Option<crate::sft::ReasoningMode>,
    plugins: &crate::PluginCatalogue,
) -> Result<String, JobError> {
    let log = read_any_log(path)?;
    let spec = spec_of(&log, path)?;
    let mut cfg = spec
        .config()
        .map_err(|e| JobError::Input(format!("{}: dynaplan.run: {e}", path.display())))?;
    cfg.setup = plugins.setup(&spec.plugins)?;
    let results = logged_results(&log);
    match (spec.command.as_str(), spec.stage) {
        (_, Some(stage)) => {
            let format = sft_format(&cfg, reasoning.unwrap_or(spec.reasoning));
            write_synthesis(out, &results, stage, &format)?;
        }
        ("eval", None) | ("demo", None) => {
            write_eval(
                out,
                &results,
                &cfg,
                &dynaplan_metrics::MetricsConfig::default(),
            )?;
        }
        _ => {
            std::fs::create_dir_all(out).map_err(io(out))?;
            let p = out.join("trajectories.jsonl");
            std::fs::write(&p, runner::trajectories_jsonl(&results)).map_err(io(&p))?;
            let p = out.join("summary.json");
            let s = runner::summary_json(&results, &cfg);
            std::fs::write(&p, serde_json::to_string_pretty(&s).expect("json") + "\n")
                .map_err(io(&p))?;
        }
    }
    let note = match (&log.damage, log.truncated) {
        (Some(d), _) => format!(
            " (the log is damaged: {d}; the episodes finished before the damage were exported)"
        ),
        (None, true) => " (the log was cut; complete chunks only)".to_string(),
        (None, false) => String::new(),
    };
    Ok(format!("{} episodes{note}", results.len()))
}

/// What each command writes into its output folder (`--out`): file and folder names, a
/// trailing `*` matching a prefix. `--force` removes these (and nothing else) before writing.
pub mod outputs {
    pub const RUN: &[&str] = &[
        "trajectories.jsonl",
        "summary.json",
        "episodes.mcap",
        "steps",
    ];
    pub const SYNTHESIZE: &[&str] = &[
        "trajectories.jsonl",
        "summary.json",
        "sft",
        "episodes.mcap",
        "episodes.mcap.interrupted",
        "episodes.mcap.partial*",
    ];
    pub const EVAL: &[&str] = &[
        "trajectories.jsonl",
        "summary.json",
        "metrics.json",
        "report.md",
        "report.html",
        "episodes.mcap",
        "episodes.mcap.interrupted",
        "episodes.mcap.partial*",
    ];
    /// `export` and `merge`: the files of a synthesis or an eval folder, without the log.
    pub const EXPORT: &[&str] = &[
        "trajectories.jsonl",
        "summary.json",
        "sft",
        "metrics.json",
        "report.md",
        "report.html",
    ];
    pub const REPLAY: &[&str] = &["trajectories.jsonl"];
    pub const DEMO: &[&str] = &[
        "stage1",
        "stage2",
        "models",
        "eval_stage1",
        "eval_stage2",
        "comparison.md",
    ];
    pub const EXPERIMENT: &[&str] = &[
        "models",
        "synth_*",
        "eval_*",
        "stage2_data",
        "report.md",
        "report.json",
        "timing.json",
    ];
}

pub(crate) fn owned_by(name: &str, owned: &[&str]) -> bool {
    owned.iter().any(|o| match o.strip_suffix('*') {
        Some(prefix) => name.starts_with(prefix),
        None => name == *o,
    })
}

/// Make `dir` ready for a command's outputs. A missing or empty folder is created / used; with
/// `resume`, the folder is continued as it is. A non-empty folder is refused (an old results
/// folder would keep stale files, such as `sft/images` of a larger run) unless `force`: then
/// the entries the command writes (`owned`, see [`outputs`]) are removed first and every other
/// entry is left alone.
pub fn prepare_out(dir: &Path, owned: &[&str], force: bool, resume: bool) -> Result<(), JobError> {
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    if resume {
        return Ok(());
    }
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .map_err(io(dir))?
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    if names.is_empty() {
        return Ok(());
    }
    names.sort();
    if !force {
        let shown: Vec<&str> = names.iter().take(5).map(String::as_str).collect();
        return Err(JobError::Input(format!(
            "{} is not empty ({}{}): refusing to write over an old results folder (its stale \
             files would stay); choose another --out, or pass --force to delete this command's \
             outputs there ({}) first",
            dir.display(),
            shown.join(", "),
            if names.len() > shown.len() {
                ", ..."
            } else {
                ""
            },
            owned.join(", ")
        )));
    }
    for n in names.iter().filter(|n| owned_by(n, owned)) {
        let p = dir.join(n);
        let r = if p.is_dir() && !p.is_symlink() {
            std::fs::remove_dir_all(&p)
        } else {
            std::fs::remove_file(&p)
        };
        r.map_err(io(&p))?;
    }
    Ok(())
}

#[cfg(test)]
mod out_tests {
    use super::*;

    #[test]
    fn owned_names_match_exactly_or_by_prefix() {
        assert!(owned_by("sft", outputs::SYNTHESIZE));
        assert!(owned_by("episodes.mcap.partial.2", outputs::SYNTHESIZE));
        assert!(!owned_by("sft2", outputs::SYNTHESIZE));
        assert!(owned_by("eval_test_base", outputs::EXPERIMENT));
        assert!(!owned_by("notes.txt", outputs::EVAL));
    }

    #[test]
    fn resume_specs_compare_without_operational_keys() {
        let a = json!({"seed": 1, "planner": {"OpenAi": {"model": "m", "timeout": {"secs": 60}}}});
        let b = json!({"seed": 1, "planner": {"OpenAi": {"model": "m", "timeout": {"secs": 5}}}});
        check_resume_spec(&a, &b, Path::new("x.mcap")).unwrap();
        let c = json!({"seed": 2, "planner": {"OpenAi": {"model": "m", "timeout": {"secs": 5}}}});
        let e = check_resume_spec(&a, &c, Path::new("x.mcap"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("seed: 1 in the log, 2 now"), "{e}");
        assert!(!e.contains("planner"), "{e}");
        check_resume_spec(&Value::Null, &c, Path::new("x.mcap")).unwrap();
    }
}
