//! The data engine's jobs from Python, each writing the folder its CLI command writes:
//! `evaluate` (`dynaplan eval`), `synthesize` (`dynaplan synthesize`), `compare`, `merge` and
//! `replay` (with `verify`, `dynaplan replay --verify`). A Python callable can be the planner
//! (the `external` planner): it is called with every episode waiting for a decision at once.

use crate::options::{base_config, library};
use dynaplan::runner::{ExternalHook, ExternalRequest, GuardKind, PlannerKind, RunConfig, RunSpec};
use dynaplan_agents::external::Answer;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyBytes;
use serde_json::Value;
use std::path::{Path, PathBuf};

fn value_err(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn runtime_err(e: impl std::fmt::Display) -> PyErr {
    PyRuntimeError::new_err(e.to_string())
}

fn parse(options: &str) -> PyResult<Value> {
    serde_json::from_str(options).map_err(value_err)
}

fn out_dir(o: &Value) -> PyResult<PathBuf> {
    o.get("out")
        .and_then(Value::as_str)
        .map(PathBuf::from)
        .ok_or_else(|| PyValueError::new_err("`out` (the output folder) is required"))
}

/// One request as the Python layer receives it: (episode, steps taken, context JSON, images
/// as `(name, PNG bytes)` in attachment order).
type PyRequest<'py> = (u64, u32, String, Vec<(String, Bound<'py, PyBytes>)>);

/// The `external` planner calling `agent` (the Python layer's wrapper, which answers a list of
/// `(text, is_fault)` pairs). An exception or a malformed answer list is a fault of every
/// episode of that call, never an error of the run.
fn python_planner(name: String, agent: Py<PyAny>) -> PlannerKind {
    let hook = ExternalHook::new(move |reqs: &[ExternalRequest]| {
        Python::attach(|py| {
            let items: Vec<PyRequest> = reqs
                .iter()
                .map(|r| {
                    let images = r
                        .context
                        .images()
                        .into_iter()
                        .map(|(n, png)| (n, PyBytes::new(py, png)))
                        .collect();
                    (r.episode, r.step, r.context.json.to_string(), images)
                })
                .collect();
            let fault = |m: String| vec![Answer::Fault(m); reqs.len()];
            match agent.call1(py, (items,)) {
                Ok(v) => match v.extract::<Vec<(String, bool)>>(py) {
                    Ok(list) => list
                        .into_iter()
                        .map(|(t, f)| if f { Answer::Fault(t) } else { Answer::Text(t) })
                        .collect(),
                    Err(e) => fault(format!("the agent's answer is not a list of actions: {e}")),
                },
                Err(e) => fault(format!("the agent raised {e}")),
            }
        })
    });
    PlannerKind::External {
        name,
        hook: Some(hook),
    }
}

/// The configuration of a data job: the CLI's `job_config` (split, episodes, shard,
/// perturbations) from the options.
fn job_config(
    o: &Value,
    default_split: &str,
    perturb_default: bool,
    noise0: f32,
    agent: Option<Py<PyAny>>,
) -> PyResult<(std::sync::Arc<dynaplan_core::assets::Library>, RunConfig)> {
    let lib = library(o.get("assets").and_then(Value::as_str)).map_err(value_err)?;
    let mut o = o.clone();
    if !perturb_default {
        o["perturb"] = Value::Null;
    }
    let mut cfg = base_config(&lib, &o, Some(default_split), noise0).map_err(value_err)?;
    let n = cfg.combos.as_ref().map_or(lib.combos.len(), Vec::len);
    cfg.episodes = o
        .get("episodes")
        .and_then(Value::as_u64)
        .map_or(n, |e| e as usize);
    if cfg.episodes == 0 {
        return Err(PyValueError::new_err("episodes must be at least 1"));
    }
    let shard = o
        .get("shard")
        .and_then(Value::as_str)
        .map(dynaplan::jobs::parse_shard)
        .transpose()
        .map_err(value_err)?;
    cfg.only = dynaplan::jobs::shard_indices(cfg.episodes, shard);
    if let Some(a) = agent {
        let name = o.get("agent").and_then(Value::as_str).unwrap_or("python");
        cfg.planner = python_planner(name.to_string(), a);
    }
    Ok((lib, cfg))
}

fn assets(o: &Value) -> Option<&Path> {
    o.get("assets").and_then(Value::as_str).map(Path::new)
}

/// `dynaplan eval`: runs, writes the eval folder, returns the metrics as JSON.
#[pyfunction]
#[pyo3(signature = (options, agent=None))]
fn evaluate(py: Python<'_>, options: &str, agent: Option<Py<PyAny>>) -> PyResult<String> {
    let o = parse(options)?;
    let out = out_dir(&o)?;
    let perturb = !o.get("perturb").is_some_and(Value::is_null);
    let (lib, mut cfg) = job_config(&o, "test", perturb, 0.0, agent)?;
    cfg.record = Some(out.join("episodes.mcap"));
    cfg.record_meta =
        serde_json::to_value(RunSpec::of(&cfg, "eval", assets(&o))).map_err(value_err)?;
    let force = o.get("force").and_then(Value::as_bool).unwrap_or(false);
    let resume = o.get("resume").and_then(Value::as_bool).unwrap_or(false);
    dynaplan::jobs::prepare_out(&out, dynaplan::jobs::outputs::EVAL, force, resume)
        .map_err(value_err)?;
    let mcfg = dynaplan_metrics::MetricsConfig {
        window: o.get("window").and_then(Value::as_u64).unwrap_or(3) as u32,
        bootstrap: o.get("bootstrap").and_then(Value::as_u64).unwrap_or(2000) as usize,
        seed: cfg.seed,
    };
    let m = py.detach(|| {
        let results = dynaplan::jobs::run_resumable(&lib, &cfg, resume, |_| {})?;
        dynaplan::jobs::write_eval(&out, &results, &cfg, &mcfg)
    });
    serde_json::to_string(&m.map_err(runtime_err)?).map_err(runtime_err)
}

/// `dynaplan synthesize`: runs stage 1 or 2 with the built-in guard, writes the folder (SFT
/// files included), returns its summary as JSON.
#[pyfunction]
#[pyo3(signature = (options, agent=None))]
fn synthesize(py: Python<'_>, options: &str, agent: Option<Py<PyAny>>) -> PyResult<String> {
    let o = parse(options)?;
    let out = out_dir(&o)?;
    let stage = o.get("stage").and_then(Value::as_u64).unwrap_or(1) as u8;
    if stage != 1 && stage != 2 {
        return Err(PyValueError::new_err(format!(
            "stage must be 1 or 2, got {stage}"
        )));
    }
    let mut o = o.clone();
    if o.get("jitter").is_none() && o.get("clutter").is_none() {
        o["jitter"] = dynaplan::jobs::SYNTHESIS_VARIATION.jitter.into();
        o["clutter"] = dynaplan::jobs::SYNTHESIS_VARIATION.clutter.into();
    }
    let perturb = stage == 2 && !o.get("perturb").is_some_and(Value::is_null);
    let (lib, mut base) = job_config(&o, "train", perturb, 0.3, agent)?;
    base.record = Some(out.join("episodes.mcap"));
    let guard = match o.get("guard").and_then(Value::as_str).unwrap_or("builtin") {
        "builtin" => Some(GuardKind::Builtin),
        "none" => None,
        g => {
            return Err(PyValueError::new_err(format!(
                "guard `{g}`: expected builtin or none"
            )));
        }
    };
    if let Some(u) = o.get("image_urls").and_then(Value::as_str) {
        base.image_urls = u.parse().map_err(value_err)?;
    }
    if let Some(r) = o.get("reasoning").and_then(Value::as_str) {
        base.reasoning = r.parse().map_err(value_err)?;
    }
    let mut cfg =
        dynaplan::jobs::synthesis_config(base, stage, guard.clone().unwrap_or(GuardKind::Builtin));
    cfg.guard = guard;
    cfg.record_meta =
        serde_json::to_value(RunSpec::of(&cfg, "synthesize", assets(&o))).map_err(value_err)?;
    let force = o.get("force").and_then(Value::as_bool).unwrap_or(false);
    let resume = o.get("resume").and_then(Value::as_bool).unwrap_or(false);
    dynaplan::jobs::prepare_out(&out, dynaplan::jobs::outputs::SYNTHESIZE, force, resume)
        .map_err(value_err)?;
    let summary = py.detach(|| {
        dynaplan::jobs::synthesize_resumable(&lib, &cfg, &out, resume, |_| {}).map(|(_, s)| s)
    });
    Ok(summary.map_err(runtime_err)?.to_string())
}

/// `dynaplan compare`: the paired comparison of eval folders (the first is the baseline).
#[pyfunction]
#[pyo3(signature = (dirs, window=3, bootstrap=2000))]
fn compare(dirs: Vec<PathBuf>, window: u32, bootstrap: usize) -> PyResult<(String, String)> {
    if dirs.len() < 2 {
        return Err(PyValueError::new_err(
            "compare needs at least two eval folders",
        ));
    }
    let runs = dirs
        .iter()
        .map(|d| dynaplan::jobs::load_run(d))
        .collect::<Result<Vec<_>, _>>()
        .map_err(value_err)?;
    let mcfg = dynaplan_metrics::MetricsConfig {
        window,
        bootstrap,
        seed: 0,
    };
    let c = dynaplan_metrics::compare(&runs, &mcfg).map_err(value_err)?;
    let text = dynaplan_metrics::comparison_text(&c);
    Ok((serde_json::to_string(&c).map_err(runtime_err)?, text))
}

/// `dynaplan merge`: shard folders into one; the merged summary as JSON.
#[pyfunction]
#[pyo3(signature = (dirs, out, force=false))]
fn merge(dirs: Vec<PathBuf>, out: PathBuf, force: bool) -> PyResult<String> {
    dynaplan::jobs::prepare_out(&out, dynaplan::jobs::outputs::EXPORT, force, false)
        .map_err(value_err)?;
    let s = dynaplan::jobs::merge(&dirs, &out).map_err(value_err)?;
    Ok(s.to_string())
}

/// `dynaplan replay [--verify]`: (episodes, steps checked, divergence or None).
#[pyfunction]
#[pyo3(signature = (path, verify=true, assets=None))]
fn replay(
    py: Python<'_>,
    path: PathBuf,
    verify: bool,
    assets: Option<PathBuf>,
) -> PyResult<(usize, usize, Option<String>)> {
    let r = py.detach(|| {
        dynaplan::jobs::replay_file(
            &path,
            assets.as_deref(),
            verify,
            &dynaplan::PluginCatalogue::new(),
        )
    });
    let r = r.map_err(runtime_err)?;
    Ok((r.episodes, r.steps_checked, r.divergence))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(synthesize, m)?)?;
    m.add_function(wrap_pyfunction!(compare, m)?)?;
    m.add_function(wrap_pyfunction!(merge, m)?)?;
    m.add_function(wrap_pyfunction!(replay, m)?)?;
    Ok(())
}
