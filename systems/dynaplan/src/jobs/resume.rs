//! Resuming an interrupted run from its log.

use super::*;

/// Keys of a recorded run spec that do not change what a run produces (how an agent client
/// waits, retries and caches): a resume may change them.
pub(crate) const OPERATIONAL_KEYS: [&str; 8] = [
    "timeout",
    "max_reply_bytes",
    "max_retries",
    "backoff_base",
    "max_backoff",
    "max_in_flight",
    "cache_path",
    "api_key_env",
];

pub(crate) fn without_operational(v: &Value) -> Value {
    match v {
        Value::Object(m) => Value::Object(
            m.iter()
                .filter(|(k, _)| !OPERATIONAL_KEYS.contains(&k.as_str()))
                .map(|(k, v)| (k.clone(), without_operational(v)))
                .collect(),
        ),
        Value::Array(a) => Value::Array(a.iter().map(without_operational).collect()),
        other => other.clone(),
    }
}

/// The run description with its kinds (planner, guard, perturber) in today's form, so a log
/// written before kinds were registered (`open_ai`, a bare perturber client) compares equal.
fn kinds_normalised(v: &Value) -> Value {
    match serde_json::from_value::<runner::RunSpec>(v.clone()) {
        Ok(spec) => {
            let mut out = v.clone();
            let now = serde_json::to_value(spec).expect("a run spec is JSON");
            for k in ["planner", "guard", "perturber"] {
                match now.get(k) {
                    Some(x) => out[k] = x.clone(),
                    None => {
                        if let Some(m) = out.as_object_mut() {
                            m.remove(k);
                        }
                    }
                }
            }
            out
        }
        Err(_) => v.clone(),
    }
}

/// Refuse to resume a log recorded with another run spec (seed, stage, planner, split...):
/// its episodes would be mixed with episodes of this configuration. Lists what differs.
pub fn check_resume_spec(log_meta: &Value, now: &Value, log: &Path) -> Result<(), JobError> {
    if log_meta.is_null() || now.is_null() {
        return Ok(());
    }
    let (a, b) = (
        without_operational(&kinds_normalised(log_meta)),
        without_operational(&kinds_normalised(now)),
    );
    if a == b {
        return Ok(());
    }
    let empty = serde_json::Map::new();
    let (ma, mb) = (
        a.as_object().unwrap_or(&empty),
        b.as_object().unwrap_or(&empty),
    );
    let mut keys: Vec<&String> = ma.keys().chain(mb.keys()).collect();
    keys.sort();
    keys.dedup();
    let diff: Vec<String> = keys
        .into_iter()
        .filter(|k| ma.get(*k) != mb.get(*k))
        .map(|k| {
            let show = |v: Option<&Value>| {
                let t = v.map_or("(absent)".to_string(), Value::to_string);
                if t.len() > 80 {
                    format!("{}...", &t[..t.floor_char_boundary(77)])
                } else {
                    t
                }
            };
            format!(
                "{k}: {} in the log, {} now",
                show(ma.get(k)),
                show(mb.get(k))
            )
        })
        .collect();
    Err(JobError::Input(format!(
        "{}: --resume refused: the log was recorded with another run configuration ({}); resume \
         with the same flags, or write to another --out",
        log.display(),
        if diff.is_empty() {
            "its run spec differs".to_string()
        } else {
            diff.join("; ")
        }
    )))
}

/// Where `--resume` keeps the log it continues from.
pub fn interrupted_path(log: &Path) -> PathBuf {
    log.with_extension("mcap.interrupted")
}

/// A name next to `log` that no file has yet (`episodes.mcap.partial`, `.partial.2`, ...).
pub(crate) fn unused_partial_path(log: &Path) -> PathBuf {
    let first = log.with_extension("mcap.partial");
    if !first.exists() {
        return first;
    }
    (2..)
        .map(|i| log.with_extension(format!("mcap.partial.{i}")))
        .find(|p| !p.exists())
        .expect("some name is free")
}

/// The finished episodes of the interrupted log `old` (carried into the new log) and their
/// results, with images (the SFT export needs them).
fn carried_over(
    old: &Path,
) -> Result<(Option<dynaplan_record::CarryOver>, Vec<EpisodeResult>), JobError> {
    Ok(match dynaplan_record::CarryOver::finished_in(old) {
        Ok((c, _)) => {
            // Read again with the images (the SFT export needs them).
            let log = dynaplan_record::read_log_with(
                old,
                &dynaplan_record::ReadOptions {
                    tolerant: true,
                    images: true,
                },
            )
            .map_err(|e| JobError::Input(e.to_string()))?;
            let r: Vec<EpisodeResult> = logged_results(&log)
                .into_iter()
                .filter(|r| c.episodes.contains(&r.episode))
                .collect();
            (Some(c), r)
        }
        // Cut inside its header: nothing finished.
        Err(_) => (None, vec![]),
    })
}

/// Run a job, resuming from its interrupted log when `resume` is set: the log is moved to
/// `episodes.mcap.interrupted`, its finished episodes are carried into the new log and into
/// the results, and only the others run. The results equal those of an uninterrupted run.
///
/// The interrupted log is never overwritten by a log with fewer finished episodes: when a
/// previous `--resume` was itself killed (both `episodes.mcap` and `episodes.mcap.interrupted`
/// exist), the new `episodes.mcap` replaces the interrupted one only if it holds every episode
/// the interrupted one finished; otherwise it is kept as `episodes.mcap.partial[.N]` and the run
/// resumes from the interrupted log again. A log recorded with another run spec (seed, stage,
/// planner, ...; see [`check_resume_spec`]) is refused before any file is moved.
pub fn run_resumable(
    lib: &Library,
    cfg: &RunConfig,
    resume: bool,
    mut on_done: impl FnMut(&EpisodeResult),
) -> Result<Vec<EpisodeResult>, JobError> {
    let Some(path) = cfg.record.clone().filter(|_| resume) else {
        return Ok(runner::run(lib, cfg, on_done)?);
    };
    let old = interrupted_path(&path);
    // What each log finished (None: no such file; a log cut inside its header has nothing
    // finished and no spec), and the spec checks, before anything moves.
    let finished = |p: &Path| -> Result<Option<std::collections::BTreeSet<u64>>, JobError> {
        if !p.exists() {
            return Ok(None);
        }
        Ok(Some(match dynaplan_record::finished_episodes(p) {
            Ok((log, done)) => {
                check_resume_spec(&log.meta, &cfg.record_meta, p)?;
                done
            }
            Err(_) => Default::default(),
        }))
    };
    let (now, before) = (finished(&path)?, finished(&old)?);
    match (now, before) {
        (None, None) => return Ok(runner::run(lib, cfg, on_done)?),
        (Some(_), None) => std::fs::rename(&path, &old).map_err(io(&path))?,
        (Some(new), Some(prev)) => {
            if new.is_superset(&prev) {
                // The newer log holds every episode the interrupted one has: it may replace it.
                std::fs::rename(&path, &old).map_err(io(&path))?;
            } else {
                // A resume killed during its copy-over: keep both, continue from the old one.
                let keep = unused_partial_path(&path);
                std::fs::rename(&path, &keep).map_err(io(&path))?;
                eprintln!(
                    "resume: {} holds fewer finished episodes than {} (a resume was interrupted); \
                     kept it as {} and resuming from {}",
                    path.display(),
                    old.display(),
                    keep.display(),
                    old.display()
                );
            }
        }
        (None, Some(_)) => {}
    }
    let (carry, carried) = carried_over(&old)?;
    let done: std::collections::BTreeSet<u64> = carried.iter().map(|r| r.episode).collect();
    let order: Vec<u64> = cfg
        .only
        .clone()
        .unwrap_or_else(|| (0..cfg.episodes as u64).collect());
    let rest: Vec<u64> = order
        .iter()
        .copied()
        .filter(|e| !done.contains(e))
        .collect();
    let mut carried_cfg_errors = vec![];
    for r in &carried {
        if !order.contains(&r.episode) {
            carried_cfg_errors.push(r.episode);
        }
    }
    if !carried_cfg_errors.is_empty() {
        return Err(JobError::Input(format!(
            "{}: episodes {:?} of the interrupted log are not part of this run (different flags?)",
            old.display(),
            carried_cfg_errors
        )));
    }
    let cfg = RunConfig {
        only: Some(rest),
        carry: carry.filter(|c| !c.episodes.is_empty()),
        ..cfg.clone()
    };
    let fresh = runner::run(lib, &cfg, &mut on_done)?;
    let mut all: Vec<EpisodeResult> = carried.into_iter().chain(fresh).collect();
    let pos: std::collections::HashMap<u64, usize> =
        order.iter().enumerate().map(|(i, &e)| (e, i)).collect();
    all.sort_by_key(|r| pos[&r.episode]);
    Ok(all)
}
