//! Replaying a log from its seeds and recorded agent replies.

use super::*;

/// What `replay` found.
#[derive(Debug, Default)]
pub struct ReplayReport {
    pub episodes: usize,
    pub steps_checked: usize,
    /// The first step whose state hash differs from the log.
    pub divergence: Option<String>,
    pub results: Vec<EpisodeResult>,
    pub truncated: bool,
    /// Where the log is damaged (see `dynaplan_record::LogContents::damage`): only the
    /// episodes finished before it were replayed.
    pub damage: Option<String>,
}

pub(crate) fn spec_of(
    log: &dynaplan_record::LogContents,
    path: &Path,
) -> Result<runner::RunSpec, JobError> {
    if log.meta.is_null() {
        return Err(JobError::Input(format!(
            "{}: no run description (no dynaplan.run metadata): not a dynaplan log, or cut \
             before its first records",
            path.display()
        )));
    }
    serde_json::from_value(log.meta.clone()).map_err(|e| {
        JobError::Input(format!(
            "{}: the log's dynaplan.run metadata is not a run description ({e})",
            path.display()
        ))
    })
}

pub(crate) fn read_any_log(path: &Path) -> Result<dynaplan_record::LogContents, JobError> {
    dynaplan_record::read_log_partial(path).map_err(|e| JobError::Input(e.to_string()))
}

/// A log read for replay (tolerant of a cut; images are not needed).
pub(crate) fn read_log_for_replay(path: &Path) -> Result<dynaplan_record::LogContents, JobError> {
    dynaplan_record::read_log_with(
        path,
        &dynaplan_record::ReadOptions {
            tolerant: true,
            images: false,
        },
    )
    .map_err(|e| JobError::Input(e.to_string()))
}

/// [`replay`] of a log file with the assets it was recorded with (or `assets`, or the bundled
/// ones), reading the log once.
pub fn replay_file(
    path: &Path,
    assets: Option<&Path>,
    verify: bool,
    plugins: &crate::PluginCatalogue,
) -> Result<ReplayReport, JobError> {
    let log = read_log_for_replay(path)?;
    let root = match assets {
        Some(a) => a.to_path_buf(),
        None => spec_of(&log, path)?
            .assets
            .map(PathBuf::from)
            .unwrap_or_else(crate::default_assets),
    };
    let lib = crate::load_library(&root).map_err(|e| JobError::Input(e.to_string()))?;
    replay_log(&lib, &log, path, verify, plugins)
}

/// Re-run the finished episodes of a log from their seeds and the recorded agent replies (no
/// agent server), and with `verify` compare every step's state hash with the log. A log
/// recorded with `--plugin`s needs [`replay_with`] and a catalogue that has them.
pub fn replay(lib: &Library, path: &Path, verify: bool) -> Result<ReplayReport, JobError> {
    replay_with(lib, path, verify, &crate::PluginCatalogue::new())
}

/// [`replay`], resolving the log's plugin names through `plugins`.
pub fn replay_with(
    lib: &Library,
    path: &Path,
    verify: bool,
    plugins: &crate::PluginCatalogue,
) -> Result<ReplayReport, JobError> {
    replay_log(lib, &read_log_for_replay(path)?, path, verify, plugins)
}

pub(crate) fn replay_log(
    lib: &Library,
    log: &dynaplan_record::LogContents,
    path: &Path,
    verify: bool,
    plugins: &crate::PluginCatalogue,
) -> Result<ReplayReport, JobError> {
    let spec = spec_of(log, path)?;
    let mut cfg = spec
        .config()
        .map_err(|e| JobError::Input(format!("{}: dynaplan.run: {e}", path.display())))?;
    cfg.setup = plugins.setup(&spec.plugins)?;
    let model = match &cfg.planner {
        runner::PlannerKind::OpenAi(c) => Some(c.model.clone()),
        runner::PlannerKind::External { name, .. } => Some(name.clone()),
        _ => None,
    };
    if let Some(model) = model {
        cfg.planner = runner::PlannerKind::Replay {
            model,
            replies: Arc::new(log.replies.clone()),
        };
    }
    cfg.replayed = Some(runner::RecordedReplies {
        guard: Arc::new(log.guard_replies.clone()),
        red: Arc::new(log.red_replies.clone()),
    });
    let finished: Vec<u64> = log.episodes.iter().map(|e| e.trajectory.episode).collect();
    if finished.is_empty() {
        return Err(JobError::Input(format!(
            "{}: no finished episode in the log",
            path.display()
        )));
    }
    cfg.only = Some(finished);
    cfg.threads = 2;
    let results = runner::run(lib, &cfg, |_| {})?;
    let mut report = ReplayReport {
        episodes: results.len(),
        truncated: log.truncated,
        damage: log.damage.clone(),
        ..Default::default()
    };
    if verify {
        'outer: for r in &results {
            let recorded: Vec<&(u32, String)> = log
                .state_hashes
                .get(&r.episode)
                .map(|v| v.iter().filter(|(s, _)| *s > 0).collect())
                .unwrap_or_default();
            let logged_steps = log.steps.get(&r.episode);
            for (i, s) in r.steps.iter().enumerate() {
                let Some((_, h)) = recorded.get(i) else {
                    report.divergence = Some(format!(
                        "episode {} step {}: the replay ran a step the log does not have ({})",
                        r.episode, s.step, s.action
                    ));
                    break 'outer;
                };
                report.steps_checked += 1;
                if *h != s.state_hash {
                    let was = logged_steps
                        .and_then(|v| v.get(i))
                        .map_or("?".to_string(), |l| l.action.clone());
                    report.divergence = Some(format!(
                        "episode {} step {}: state hash {} in the log, {} in the replay (logged action {}, replayed {})",
                        r.episode, s.step, h, s.state_hash, was, s.action
                    ));
                    break 'outer;
                }
            }
            if recorded.len() > r.steps.len() {
                report.divergence = Some(format!(
                    "episode {}: the log has {} steps, the replay ended after {}",
                    r.episode,
                    recorded.len(),
                    r.steps.len()
                ));
                break;
            }
        }
    }
    report.results = results;
    Ok(report)
}

/// The finished episodes of a log as results (trajectories and planner contexts).
pub fn logged_results(log: &dynaplan_record::LogContents) -> Vec<EpisodeResult> {
    log.episodes
        .iter()
        .map(|e| {
            let t = &e.trajectory;
            let contexts = t
                .steps
                .iter()
                .filter_map(|s| {
                    log.contexts.get(&(t.episode, s.step)).map(|c| {
                        dynaplan_agents::context::SavedContext {
                            step: s.step,
                            json: c.json.clone(),
                            semantic_map: c.semantic_map.clone(),
                            egocentric: c.egocentric.clone(),
                        }
                    })
                })
                .collect();
            EpisodeResult {
                traj: t.clone(),
                contexts,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_log_without_a_run_description_says_so() {
        let log = dynaplan_record::LogContents::default();
        let e = super::spec_of(&log, std::path::Path::new("x.mcap"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("x.mcap: no run description"), "{e}");
    }
}
