//! The Rust side of `python/bench/env_steps.py`: the world of a `VectorEnv` stepped with the
//! same policy, without Python in the loop (no observation or action crosses into Python).

use dynaplan::gym::EnvWorld;
use dynaplan_agents::external::Answer;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use serde_json::Value;

/// The benchmark policy: `NAVIGATE_TO` the object of the context's object list at position
/// `step mod len` (what `env_steps.py` sends through Python too).
pub fn policy_action(context: &Value, step: u32) -> String {
    let objs = context["object_list"]
        .as_array()
        .map_or(&[][..], Vec::as_slice);
    match objs
        .get(step as usize % objs.len().max(1))
        .and_then(Value::as_str)
    {
        Some(o) => format!("NAVIGATE_TO({o})"),
        None => "WAIT()".into(),
    }
}

/// Step a world of `num_envs` slots `steps` times with [`policy_action`] (ended slots start
/// their next episode, as the env's autoreset does); returns (seconds, env steps taken) of
/// all steps but the first (a warm-up).
#[pyfunction]
pub fn bench_world(
    py: Python<'_>,
    options: &str,
    num_envs: usize,
    steps: usize,
    raw_images: bool,
) -> PyResult<(f64, u64)> {
    let o: Value =
        serde_json::from_str(options).map_err(|e| PyValueError::new_err(e.to_string()))?;
    let (lib, cfg) = crate::options::env_config(&o).map_err(PyValueError::new_err)?;
    let mut w = EnvWorld::new(lib, cfg, num_envs, "bench", raw_images)
        .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    // The world is not `Send` (bevy's App), so the loop keeps the interpreter's lock.
    let _ = py;
    run(&mut w, steps).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

fn run(w: &mut EnvWorld, steps: usize) -> Result<(f64, u64), dynaplan::runner::RunError> {
    let n = w.num_envs();
    for j in 0..n {
        w.start(j);
    }
    w.advance()?;
    let mut t0 = std::time::Instant::now();
    let mut taken = 0u64;
    let mut ended = vec![false; n];
    for i in 0..steps {
        // The first step is a warm-up, as on the Python side.
        if i == 1 {
            t0 = std::time::Instant::now();
            taken = 0;
        }
        for (j, e) in ended.iter_mut().enumerate() {
            if std::mem::take(e) {
                w.start(j);
                continue;
            }
            if let Some((_, s, ctx)) = w.context(j) {
                let a = policy_action(&ctx.json, s);
                w.answer(j, Answer::Text(a));
                taken += 1;
            }
        }
        for (j, r) in w.advance()?.into_iter().enumerate() {
            ended[j] = r.is_some();
        }
    }
    Ok((t0.elapsed().as_secs_f64(), taken))
}
