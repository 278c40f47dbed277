//! Run configurations from the Python layer's options (one JSON object, the CLI's flags by
//! name): `assets`, `seed`, `episodes`, `split`, `splits`, `combos`, `shard`, `perturb`
//! (null, `"default"` or a RON path), `memory` (the `MemoryConfig` fields), `symbolic`,
//! `jitter`, `clutter`, `threads`, `batch`, `planner`, `noise`, `guard`, `record`.

use dynaplan::runner::{GuardKind, PlannerKind, RunConfig};
use dynaplan_agents::context::MemoryConfig;
use dynaplan_core::assets::Library;
use dynaplan_core::prelude::ExecMode;
use dynaplan_core::variant::SceneVariation;
use serde_json::Value;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// Libraries loaded so far, by assets folder (loading one takes a moment; they are immutable).
static LIBRARIES: Mutex<Option<HashMap<PathBuf, Arc<Library>>>> = Mutex::new(None);

/// The library of `assets` (the bundled one when None), loaded once per process.
pub fn library(assets: Option<&str>) -> Result<Arc<Library>, String> {
    let root = assets.map_or_else(dynaplan::default_assets, PathBuf::from);
    let mut cache = LIBRARIES.lock().expect("library cache");
    let map = cache.get_or_insert_with(HashMap::new);
    if let Some(l) = map.get(&root) {
        return Ok(l.clone());
    }
    let lib = Arc::new(
        dynaplan::load_library(&root).map_err(|e| format!("assets {}: {e}", root.display()))?,
    );
    map.insert(root, lib.clone());
    Ok(lib)
}

fn str_opt<'a>(o: &'a Value, k: &str) -> Option<&'a str> {
    o.get(k).and_then(Value::as_str)
}

fn u64_or(o: &Value, k: &str, d: u64) -> Result<u64, String> {
    match o.get(k) {
        None | Some(Value::Null) => Ok(d),
        Some(v) => v
            .as_u64()
            .ok_or_else(|| format!("`{k}` must be a non-negative integer, got {v}")),
    }
}

fn bool_or(o: &Value, k: &str, d: bool) -> bool {
    o.get(k).and_then(Value::as_bool).unwrap_or(d)
}

/// The memory switches: defaults, with the given fields replaced.
pub fn memory(o: &Value) -> Result<MemoryConfig, String> {
    let mut m = serde_json::to_value(MemoryConfig::default()).expect("JSON");
    if let Some(Value::Object(given)) = o.get("memory") {
        for (k, v) in given {
            if m.get(k).is_none() {
                return Err(format!("unknown memory option `{k}`"));
            }
            m[k] = v.clone();
        }
    }
    serde_json::from_value(m).map_err(|e| format!("memory options: {e}"))
}

/// The perturbation budget: null = none, `"default"` = the paper's, else a RON file.
fn perturb(o: &Value) -> Result<Option<dynaplan_perturb::PerturbConfig>, String> {
    match o.get("perturb") {
        None | Some(Value::Null) | Some(Value::Bool(false)) => Ok(None),
        Some(Value::String(s)) if s == "default" => Ok(Some(Default::default())),
        Some(Value::String(p)) => dynaplan_perturb::PerturbConfig::load(Path::new(p))
            .map(Some)
            .map_err(|e| e.to_string()),
        Some(v) => Err(format!(
            "`perturb` must be null, \"default\" or a path, got {v}"
        )),
    }
}

/// The planner by name (`oracle`, `belief`), `belief`'s noise from `noise` (else `noise0`).
fn planner(o: &Value, noise0: f32) -> Result<PlannerKind, String> {
    let noise = o
        .get("noise")
        .and_then(Value::as_f64)
        .map_or(noise0, |n| n as f32);
    match str_opt(o, "planner").unwrap_or("belief") {
        "oracle" => Ok(PlannerKind::Oracle),
        "belief" => Ok(PlannerKind::Belief { noise }),
        other => Err(format!(
            "unknown planner `{other}` (expected oracle, belief or a Python callable)"
        )),
    }
}

/// Chosen combinations and their split labels (None: every combination, unlabelled).
type Selection = (
    Option<Vec<usize>>,
    Option<Arc<dynaplan::runner::ComboLabels>>,
);

/// Combinations: `combos` as given, else `split` of the split file `splits` (or the default
/// split), else `default_split` (None: every combination, as `dynaplan run`).
fn selection(lib: &Library, o: &Value, default_split: Option<&str>) -> Result<Selection, String> {
    if let Some(c) = o.get("combos").filter(|c| !c.is_null()) {
        let v: Vec<usize> =
            serde_json::from_value(c.clone()).map_err(|e| format!("`combos`: {e}"))?;
        if let Some(bad) = v.iter().find(|&&i| i >= lib.combos.len()) {
            return Err(format!(
                "combination {bad} out of range ({} combinations)",
                lib.combos.len()
            ));
        }
        return Ok((Some(v), None));
    }
    let Some(split) = str_opt(o, "split").or(default_split) else {
        return Ok((None, None));
    };
    let sel = dynaplan::jobs::select(lib, str_opt(o, "splits").map(Path::new), split)
        .map_err(|e| e.to_string())?;
    Ok((Some(sel.combos), Some(sel.labels)))
}

/// The configuration shared by environments and jobs.
pub fn base_config(
    lib: &Library,
    o: &Value,
    default_split: Option<&str>,
    noise0: f32,
) -> Result<RunConfig, String> {
    let (combos, labels) = selection(lib, o, default_split)?;
    let variation = SceneVariation {
        jitter: o.get("jitter").and_then(Value::as_f64).unwrap_or(0.0) as f32,
        clutter: u64_or(o, "clutter", 0)? as u32,
    };
    Ok(RunConfig {
        planner: planner(o, noise0)?,
        seed: u64_or(o, "seed", 0)?,
        threads: u64_or(o, "threads", 1)?.max(1) as usize,
        batch: u64_or(o, "batch", 0)? as usize,
        mode: if bool_or(o, "symbolic", false) {
            ExecMode::Symbolic
        } else {
            ExecMode::Physical
        },
        combos,
        labels,
        memory: memory(o)?,
        perturb: perturb(o)?,
        guard: bool_or(o, "guard", false).then_some(GuardKind::Builtin),
        variation,
        ..Default::default()
    })
}

/// An environment's library and configuration (`record`: the MCAP file to write).
pub fn env_config(o: &Value) -> Result<(Arc<Library>, RunConfig), String> {
    let lib = library(str_opt(o, "assets"))?;
    let mut cfg = base_config(&lib, o, None, 0.0)?;
    if let Some(r) = str_opt(o, "record") {
        cfg.record = Some(PathBuf::from(r));
        cfg.planner = PlannerKind::External {
            name: str_opt(o, "agent").unwrap_or("python").to_string(),
            hook: None,
        };
        cfg = cfg.with_spec("env", str_opt(o, "assets").map(Path::new));
    }
    Ok((lib, cfg))
}
