//! Reading and writing the trajectory, summary and SFT files of a job folder.

use super::*;

/// `summary.json` of a synthesis folder, computed from its trajectories alone (so a merge of
/// shards reproduces it exactly).
pub fn synth_summary(trajs: &[Trajectory], samples: usize) -> Value {
    let kept: Vec<&Trajectory> = trajs.iter().filter(|t| t.success).collect();
    let steps = |ts: &[&Trajectory]| ts.iter().map(|t| t.steps.len()).sum::<usize>();
    let all: Vec<&Trajectory> = trajs.iter().collect();
    let events = count_by(
        trajs
            .iter()
            .flat_map(|t| &t.steps)
            .flat_map(|s| &s.perturbations)
            .map(|e| e.noise_type.clone()),
    );
    let kept_events = count_by(
        kept.iter()
            .flat_map(|t| &t.steps)
            .flat_map(|s| &s.perturbations)
            .map(|e| e.noise_type.clone()),
    );
    let reviews: Vec<&GuardReview> = trajs
        .iter()
        .flat_map(|t| &t.steps)
        .filter_map(|s| s.guard.as_ref())
        .collect();
    let corrections: Vec<&&GuardReview> = reviews
        .iter()
        .filter(|r| r.decision_type == GuardDecision::Replace)
        .collect();
    let per_cat = count_by(
        corrections
            .iter()
            .filter_map(|r| r.category)
            .map(|c| c.as_str().to_string()),
    );
    let per_mode = count_by(corrections.iter().map(|r| match r.mode {
        GuardMode::Prevention => "prevention",
        GuardMode::Reflection => "reflection",
    }));
    let n = trajs.len().max(1) as f64;
    json!({
        "episodes": trajs.len(),
        "success_rate": kept.len() as f64 / n,
        "kept": kept.len(),
        "filtered": trajs.len() - kept.len(),
        "filter_reason": "trajectories that did not end in an accepted DONE with the goal satisfied",
        "steps": steps(&all),
        "kept_steps": steps(&kept),
        "sft_samples": samples,
        "planner": trajs.first().map(|t| t.planner.clone()),
        "stage": trajs.first().and_then(|t| t.stage),
        "seed": trajs.first().map(|t| t.seed),
        "perturbations": events,
        "kept_perturbations": kept_events,
        "perturbed_episodes": trajs.iter().filter(|t| t.steps.iter().any(|s| !s.perturbations.is_empty())).count(),
        "perturbation_budget": budget_summary(trajs),
        "recovery_steps": all.iter().map(|t| recovery_steps(t)).sum::<usize>(),
        "kept_recovery_steps": kept.iter().map(|t| recovery_steps(t)).sum::<usize>(),
        "guard": {
            "reviews": reviews.len(),
            "corrections": corrections.len(),
            "corrections_per_trajectory": corrections.len() as f64 / n,
            "per_category": per_cat,
            "per_mode": per_mode,
            "llm_fallbacks": reviews.iter().filter(|r| r.fault).count(),
            "detours": reviews.iter().filter(|r| r.detour).count(),
            "kept_detours": kept
                .iter()
                .flat_map(|t| &t.steps)
                .filter(|s| s.guard.as_ref().is_some_and(|g| g.detour))
                .count(),
        },
    })
}

/// `trajectories.jsonl` lines of a result set.
pub fn trajectories_text(trajs: &[Trajectory]) -> String {
    let mut s = String::new();
    for t in trajs {
        s.push_str(&serde_json::to_string(t).expect("serialisable"));
        s.push('\n');
    }
    s
}

/// Write the synthesis outputs of SPEC §7 (the MCAP log is written by the run itself).
pub fn write_synthesis(
    out: &Path,
    results: &[EpisodeResult],
    stage: u8,
    format: &crate::sft::SftFormat,
) -> Result<Value, JobError> {
    std::fs::create_dir_all(out).map_err(io(out))?;
    let mut sft = crate::sft::SftWriter::new(out, stage, format).map_err(io(out))?;
    for (i, r) in results.iter().filter(|r| r.success).enumerate() {
        sft.add(i, r).map_err(io(out))?;
    }
    finish_synthesis(out, results, sft)
}

/// Write trajectories.jsonl, the SFT lines and summary.json of a synthesis whose kept
/// episodes were added to `sft`.
pub(crate) fn finish_synthesis(
    out: &Path,
    results: &[EpisodeResult],
    sft: crate::sft::SftWriter,
) -> Result<Value, JobError> {
    let trajs: Vec<Trajectory> = results.iter().map(|r| r.traj.clone()).collect();
    let p = out.join("trajectories.jsonl");
    std::fs::write(&p, trajectories_text(&trajs)).map_err(io(&p))?;
    let samples = sft.finish().map_err(io(out))?;
    let summary = synth_summary(&trajs, samples);
    let p = out.join("summary.json");
    std::fs::write(
        &p,
        serde_json::to_string_pretty(&summary).expect("json") + "\n",
    )
    .map_err(io(&p))?;
    Ok(summary)
}

/// The SFT layout of a run: its image URLs and context encoding, with reasoning `mode`.
pub(crate) fn sft_format(
    cfg: &RunConfig,
    mode: crate::sft::ReasoningMode,
) -> crate::sft::SftFormat {
    crate::sft::SftFormat {
        reasoning: mode,
        image_urls: cfg.image_urls,
        encoding: cfg.memory.context_encoding,
        images_dir: None,
        system_prompt: Some(dynaplan_agents::openai::planner_system_prompt(
            &cfg.setup.registry(),
        )),
    }
}

/// Read `trajectories.jsonl`; errors name the file and line.
pub fn read_trajectories(path: &Path) -> Result<Vec<Trajectory>, JobError> {
    let text = std::fs::read_to_string(path).map_err(io(path))?;
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            serde_json::from_str(l).map_err(|e| {
                JobError::Input(format!(
                    "{}:{}: not a trajectory: {e}",
                    path.display(),
                    i + 1
                ))
            })
        })
        .collect()
}

pub(crate) fn read_lines(path: &Path) -> Result<Vec<String>, JobError> {
    if !path.exists() {
        return Ok(vec![]);
    }
    let text = std::fs::read_to_string(path).map_err(io(path))?;
    Ok(text
        .lines()
        .filter(|l| !l.is_empty())
        .map(str::to_string)
        .collect())
}

pub(crate) fn line_id(path: &Path, n: usize, l: &str) -> Result<String, JobError> {
    let v: Value = serde_json::from_str(l)
        .map_err(|e| JobError::Input(format!("{}:{}: {e}", path.display(), n + 1)))?;
    v["id"].as_str().map(str::to_string).ok_or_else(|| {
        JobError::Input(format!(
            "{}:{}: sample without \"id\"",
            path.display(),
            n + 1
        ))
    })
}

/// How many episodes got exactly the paper's budget (one environment- and one execution-level
/// perturbation), and whether every world change was adverse (its recorded oracle plan got
/// longer). Null for a run without any perturbation.
pub fn budget_summary(trajs: &[Trajectory]) -> Value {
    let levels = |t: &Trajectory, l: PerturbLevel| {
        t.steps
            .iter()
            .flat_map(|s| &s.perturbations)
            .filter(|e| e.level == l)
            .count()
    };
    let any = trajs
        .iter()
        .any(|t| t.steps.iter().any(|s| !s.perturbations.is_empty()));
    if !any {
        return Value::Null;
    }
    let exact = |t: &Trajectory| {
        levels(t, PerturbLevel::Environment) == 1 && levels(t, PerturbLevel::Execution) == 1
    };
    // Episodes in which both slots were offered a candidate at some point (the budget was
    // possible there); a slot without any is a task the enabled types have nothing for.
    let offered = |t: &Trajectory| {
        t.perturb_slots.is_some_and(|s| {
            [s.environment, s.execution]
                .iter()
                .all(|o| !matches!(o, SlotOutcome::NoCandidate | SlotOutcome::Unplanned))
        })
    };
    let possible: Vec<&Trajectory> = trajs.iter().filter(|t| offered(t)).collect();
    let world: Vec<&PerturbEvent> = trajs
        .iter()
        .flat_map(|t| &t.steps)
        .flat_map(|s| &s.perturbations)
        .filter(|e| e.level == PerturbLevel::Environment)
        .collect();
    let met = trajs.iter().filter(|t| exact(t)).count();
    json!({
        "episodes_with_exactly_one_of_each": met,
        "share": met as f64 / trajs.len().max(1) as f64,
        "episodes_offered_both": possible.len(),
        "share_where_offered": possible.iter().filter(|t| exact(t)).count() as f64
            / possible.len().max(1) as f64,
        "environment_slots": slot_counts(trajs, |s| s.environment),
        "execution_slots": slot_counts(trajs, |s| s.execution),
        "environment_events": world.len(),
        "adverse_environment_events": world
            .iter()
            .filter(|e| e.oracle_steps.is_some_and(|[b, a]| a > b))
            .count(),
    })
}

/// How many episodes' slots ended each way (`applied`, `no_candidate`, ...).
fn slot_counts(trajs: &[Trajectory], level: impl Fn(&PerturbSlots) -> SlotOutcome) -> Value {
    let mut n: BTreeMap<String, usize> = BTreeMap::new();
    for s in trajs.iter().filter_map(|t| t.perturb_slots.as_ref()) {
        let key = serde_json::to_value(level(s)).expect("serialisable");
        *n.entry(key.as_str().unwrap_or_default().to_string())
            .or_default() += 1;
    }
    json!(n)
}
