//! What `merge` checks before it writes anything: the inputs are shards of one run (the same
//! run description apart from the episodes each ran), together they hold every episode of
//! that run, each holds all of its own, and the output folder is none of them.

use super::*;
use std::collections::BTreeSet;

/// One input folder as the check sees it.
struct Shard {
    dir: PathBuf,
    /// The run description of its log, without `only`.
    spec: serde_json::Map<String, Value>,
    /// The episodes it was asked to run.
    planned: BTreeSet<u64>,
}

/// Refuse a merge whose inputs are not the complete set of shards of one run, or whose output
/// folder is (or holds, or lies in) one of the inputs. Reads only each log's run description
/// and each `trajectories.jsonl`; writes nothing.
///
/// With a log (`episodes.mcap`, as every CLI run writes) in each folder, the whole run
/// description is compared and completeness is checked against the episodes each shard was to
/// run. Folders without a log (library runs that record nothing) are compared by what their
/// trajectories say (seed, stage, planner) and by the kind of output (SFT, eval, run).
pub fn check_merge_inputs(dirs: &[PathBuf], out: &Path) -> Result<(), JobError> {
    check_out_apart(dirs, out)?;
    let logged = dirs.iter().all(|d| d.join("episodes.mcap").is_file());
    let shards = dirs
        .iter()
        .map(|d| read_shard(d, logged))
        .collect::<Result<Vec<_>, _>>()?;
    let Some(first) = shards.first() else {
        return Err(JobError::Input("merge needs at least one folder".into()));
    };
    for s in &shards[1..] {
        let diff = differing_fields(&first.spec, &s.spec, logged);
        if !diff.is_empty() {
            return Err(JobError::Input(format!(
                "{} and {} are not shards of one run: they differ in {}",
                first.dir.display(),
                s.dir.display(),
                diff.join("; ")
            )));
        }
    }
    for s in &shards {
        check_complete_shard(s)?;
    }
    if !logged {
        return Ok(());
    }
    let total = first
        .spec
        .get("episodes")
        .and_then(Value::as_u64)
        .unwrap_or(0);
    let covered: BTreeSet<u64> = shards
        .iter()
        .flat_map(|s| s.planned.iter().copied())
        .collect();
    let missing: Vec<u64> = (0..total).filter(|e| !covered.contains(e)).collect();
    if !missing.is_empty() {
        return Err(JobError::Input(format!(
            "the {} folders are not the whole run: its episodes {} are in none of them{}",
            shards.len(),
            list(&missing),
            shard_count_hint(&shards)
        )));
    }
    Ok(())
}

/// The output folder must not be an input, inside one, or hold one: `--force` would delete
/// the input's files before they are read.
fn check_out_apart(dirs: &[PathBuf], out: &Path) -> Result<(), JobError> {
    let o = std::path::absolute(out).map_err(io(out))?;
    let o = o.canonicalize().unwrap_or(o);
    for d in dirs {
        let a = std::path::absolute(d).map_err(io(d))?;
        let a = a.canonicalize().unwrap_or(a);
        if o.starts_with(&a) || a.starts_with(&o) {
            return Err(JobError::Input(format!(
                "--out {} is an input folder or overlaps {}: merge writes to a new folder and \
                 never touches its inputs",
                out.display(),
                d.display()
            )));
        }
    }
    Ok(())
}

fn read_shard(dir: &Path, logged: bool) -> Result<Shard, JobError> {
    if !logged {
        return described_by_trajectories(dir);
    }
    let log = dir.join("episodes.mcap");
    // How agent clients wait, retry and cache may differ between shards (as on --resume).
    let mut spec = dynaplan_record::read_run_meta(&log)
        .map_err(|e| JobError::Input(e.to_string()))?
        .map(|v| super::resume::without_operational(&v))
        .and_then(|v| match v {
            Value::Object(m) => Some(m),
            _ => None,
        })
        .ok_or_else(|| {
            JobError::Input(format!(
                "{}: the log has no run description (dynaplan.run metadata)",
                log.display()
            ))
        })?;
    let episodes = spec.get("episodes").and_then(Value::as_u64).unwrap_or(0);
    let planned = match spec.remove("only") {
        Some(Value::Array(a)) => a.iter().filter_map(Value::as_u64).collect(),
        _ => (0..episodes).collect(),
    };
    Ok(Shard {
        dir: dir.to_path_buf(),
        spec,
        planned,
    })
}

/// A folder without a log: what its trajectories and its files say about the run.
fn described_by_trajectories(dir: &Path) -> Result<Shard, JobError> {
    let trajs = read_trajectories(&dir.join("trajectories.jsonl"))?;
    let mut spec = serde_json::Map::new();
    let set = |f: &dyn Fn(&dynaplan_core::trajectory::Trajectory) -> Value| -> Value {
        let v: BTreeSet<String> = trajs.iter().map(|t| f(t).to_string()).collect();
        json!(v)
    };
    if !trajs.is_empty() {
        spec.insert("seed".into(), set(&|t| json!(t.seed)));
        spec.insert("stage".into(), set(&|t| json!(t.stage)));
        spec.insert("planner".into(), set(&|t| json!(t.planner)));
    }
    let kind = if dir.join("sft").is_dir() {
        "synthesis (sft/)"
    } else if dir.join("metrics.json").is_file() {
        "eval (metrics.json)"
    } else {
        "run"
    };
    spec.insert("output".into(), json!(kind));
    Ok(Shard {
        dir: dir.to_path_buf(),
        spec,
        planned: trajs.iter().map(|t| t.episode).collect(),
    })
}

/// Each input holds every episode it was asked to run (a shard cut short is refused).
fn check_complete_shard(s: &Shard) -> Result<(), JobError> {
    let p = s.dir.join("trajectories.jsonl");
    let done: BTreeSet<u64> = read_trajectories(&p)?
        .into_iter()
        .map(|t| t.episode)
        .collect();
    let missing: Vec<u64> = s.planned.difference(&done).copied().collect();
    if !missing.is_empty() {
        return Err(JobError::Input(format!(
            "{} is incomplete: its run was to hold episodes {} but {} lacks {}",
            s.dir.display(),
            list(&s.planned.iter().copied().collect::<Vec<_>>()),
            p.display(),
            list(&missing)
        )));
    }
    let extra: Vec<u64> = done.difference(&s.planned).copied().collect();
    if !extra.is_empty() {
        return Err(JobError::Input(format!(
            "{} holds episodes {} that its run did not plan",
            p.display(),
            list(&extra)
        )));
    }
    Ok(())
}

/// `field: a vs b` for every top-level field of the run descriptions that differs.
/// Without logs a field absent on one side (an empty folder says nothing) is not a difference.
fn differing_fields(
    a: &serde_json::Map<String, Value>,
    b: &serde_json::Map<String, Value>,
    logged: bool,
) -> Vec<String> {
    let keys: BTreeSet<&String> = a.keys().chain(b.keys()).collect();
    keys.into_iter()
        .filter(|k| logged || (a.contains_key(*k) && b.contains_key(*k)))
        .filter(|k| a.get(*k) != b.get(*k))
        .map(|k| format!("{k}: {} vs {}", short(a.get(k)), short(b.get(k))))
        .collect()
}

fn short(v: Option<&Value>) -> String {
    let s = v.map_or_else(|| "absent".to_string(), Value::to_string);
    if s.chars().count() > 60 {
        format!("{}...", s.chars().take(57).collect::<String>())
    } else {
        s
    }
}

/// A note on the shard count when every input is a modular shard (`--shard I/N`).
fn shard_count_hint(shards: &[Shard]) -> String {
    let steps: BTreeSet<u64> = shards
        .iter()
        .filter_map(|s| {
            let v: Vec<u64> = s.planned.iter().take(2).copied().collect();
            (v.len() == 2).then(|| v[1] - v[0])
        })
        .collect();
    match steps.iter().collect::<Vec<_>>()[..] {
        [n] => format!(" ({} of {n} shards given?)", shards.len()),
        _ => String::new(),
    }
}

fn list(v: &[u64]) -> String {
    const SHOWN: usize = 12;
    let head: Vec<String> = v.iter().take(SHOWN).map(u64::to_string).collect();
    if v.len() > SHOWN {
        format!("[{}, ... ({} in all)]", head.join(", "), v.len())
    } else {
        format!("[{}]", head.join(", "))
    }
}
