//! Merging shard folders into one.

use super::*;

/// Combine shard folders into the output of one unsharded run: trajectories sorted by episode
/// (a duplicate episode is an error), SFT lines sorted by sample id, images copied, summary
/// recomputed; eval shards also get metrics.json, report.md and report.html of the merge.
/// The inputs must be the complete set of shards of one run ([`check_merge_inputs`]).
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<Value, JobError> {
    if dirs.is_empty() {
        return Err(JobError::Input("merge needs at least one folder".into()));
    }
    check_merge_inputs(dirs, out)?;
    let mut trajs = vec![];
    let mut seen = BTreeMap::new();
    for d in dirs {
        for t in read_trajectories(&d.join("trajectories.jsonl"))? {
            if let Some(prev) = seen.insert(t.episode, d.clone()) {
                return Err(JobError::Input(format!(
                    "episode {} appears in both {} and {}",
                    t.episode,
                    prev.display(),
                    d.display()
                )));
            }
            trajs.push(t);
        }
    }
    trajs.sort_by_key(|t| t.episode);
    std::fs::create_dir_all(out).map_err(io(out))?;
    let p = out.join("trajectories.jsonl");
    std::fs::write(&p, trajectories_text(&trajs)).map_err(io(&p))?;
    let synth = dirs.iter().any(|d| d.join("sft").is_dir());
    let mut samples = 0;
    if synth {
        let sft = out.join("sft");
        let images = sft.join("images");
        std::fs::create_dir_all(&images).map_err(io(&images))?;
        let to_images = std::path::absolute(&images).map_err(io(&images))?;
        for file in ["messages.jsonl", "sharegpt.jsonl"] {
            let mut lines = vec![];
            for d in dirs {
                let p = d.join("sft").join(file);
                // messages.jsonl names images by absolute path: the merge's own folder.
                let from = d.join("sft").join("images");
                let from = std::path::absolute(&from).map_err(io(&from))?;
                for (n, l) in read_lines(&p)?.into_iter().enumerate() {
                    let l = crate::sft::rebase_images(&l, &from, &to_images);
                    lines.push((line_id(&p, n, &l)?, l));
                }
            }
            lines.sort();
            samples = lines.len();
            let text: String = lines.into_iter().map(|(_, l)| l + "\n").collect();
            let p = sft.join(file);
            std::fs::write(&p, text).map_err(io(&p))?;
        }
        for d in dirs {
            let src = d.join("sft").join("images");
            if let Ok(rd) = std::fs::read_dir(&src) {
                for e in rd.flatten() {
                    let to = images.join(e.file_name());
                    std::fs::copy(e.path(), &to).map_err(io(&to))?;
                }
            }
            let info = d.join("sft").join("dataset_info.json");
            if info.exists() {
                let to = sft.join("dataset_info.json");
                std::fs::copy(&info, &to).map_err(io(&to))?;
            }
        }
    }
    let eval = !synth && dirs[0].join("metrics.json").exists();
    let summary = if synth {
        synth_summary(&trajs, samples)
    } else if eval {
        merged_eval(dirs, out, &trajs)?
    } else {
        run_summary(&trajs)
    };
    let p = out.join("summary.json");
    std::fs::write(
        &p,
        serde_json::to_string_pretty(&summary).expect("json") + "\n",
    )
    .map_err(io(&p))?;
    Ok(summary)
}

/// Eval shards: metrics and reports of the merged episodes, labelled like the shards; the
/// merged summary.
fn merged_eval(dirs: &[PathBuf], out: &Path, trajs: &[Trajectory]) -> Result<Value, JobError> {
    let first: Value = std::fs::read_to_string(dirs[0].join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or_default();
    let label = first["label"].as_str().unwrap_or("merged").to_string();
    let mcfg = dynaplan_metrics::MetricsConfig {
        seed: trajs.first().map_or(0, |t| t.seed),
        ..Default::default()
    };
    let m = dynaplan_metrics::compute(trajs, &mcfg);
    let title = format!("dynaplan eval: {label}");
    for (name, text) in [
        (
            "metrics.json",
            serde_json::to_string_pretty(&m).expect("json") + "\n",
        ),
        ("report.md", dynaplan_metrics::report_md(&title, &m, trajs)),
        (
            "report.html",
            dynaplan_metrics::report_html(&title, &m, trajs),
        ),
    ] {
        let p = out.join(name);
        std::fs::write(&p, text).map_err(io(&p))?;
    }
    let mut s = run_summary(trajs);
    s["label"] = json!(label);
    s["perturbed"] = first["perturbed"].clone();
    Ok(s)
}
