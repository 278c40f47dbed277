//! `dynaplan._native`: the engine inside Python, no subprocesses. [`World`] is the batched
//! world behind `dynaplan.VectorEnv` ([`dynaplan::gym::EnvWorld`]); the job functions
//! (`evaluate`, `synthesize`, `compare`, `merge`, `replay`) are in [`jobs`]. Options arrive as
//! one JSON object (the Python layer writes it), results leave as JSON text or raw bytes.

use dynaplan::gym::EnvWorld;
use dynaplan_agents::external::Answer;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyBytes;
use serde_json::Value;

mod bench;
mod jobs;
mod options;

/// A Python error for a failed engine call.
fn runtime(e: impl std::fmt::Display) -> PyErr {
    PyRuntimeError::new_err(e.to_string())
}

/// The batched world of an environment: slots, each with one live episode at a time.
#[pyclass(unsendable)]
struct World {
    inner: EnvWorld,
}

#[pymethods]
impl World {
    /// `options`: JSON of the environment's options (see `dynaplan/_options.py`).
    #[new]
    fn new(options: &str, num_envs: usize, agent: &str, raw_images: bool) -> PyResult<Self> {
        let o: Value =
            serde_json::from_str(options).map_err(|e| PyValueError::new_err(e.to_string()))?;
        let (lib, cfg) = options::env_config(&o).map_err(PyValueError::new_err)?;
        let inner = EnvWorld::new(lib, cfg, num_envs, agent, raw_images).map_err(runtime)?;
        Ok(Self { inner })
    }

    /// End the live episodes; with `seed`, count episodes again from 0 under that seed.
    #[pyo3(signature = (seed=None))]
    fn reset(&mut self, seed: Option<u64>) -> PyResult<()> {
        self.inner.reset(seed).map_err(PyValueError::new_err_from)
    }

    /// Start slot `j`'s next episode; the trajectory JSON if it ended at once (ungroundable).
    fn start(&mut self, j: usize) -> Option<String> {
        self.check(j).ok()?;
        self.inner.start(j).map(|r| ended_json(&r))
    }

    /// Hand in slot `j`'s action (text or JSON), or a fault of the agent (`fault=True`).
    #[pyo3(signature = (j, text, fault=false))]
    fn answer(&mut self, j: usize, text: String, fault: bool) -> PyResult<()> {
        self.check(j)?;
        self.inner.answer(
            j,
            if fault {
                Answer::Fault(text)
            } else {
                Answer::Text(text)
            },
        );
        Ok(())
    }

    /// Tick until every live slot waits for an action; per slot, the trajectory JSON of an
    /// episode that ended. Other Python threads run meanwhile (the GIL is released: the
    /// engine calls no Python here).
    fn advance(&mut self, py: Python<'_>) -> PyResult<Vec<Option<String>>> {
        let world = OnThisThread(&mut self.inner);
        let ended = py
            .detach(move || world.run(EnvWorld::advance))
            .map_err(runtime)?;
        Ok(ended.iter().map(|r| r.as_ref().map(ended_json)).collect())
    }

    /// Slot `j`'s live episode: (episode index, steps taken, context JSON).
    fn context(&self, j: usize) -> Option<(u64, u32, String)> {
        let (i, s, c) = self.inner.context(j)?;
        Some((i, s, c.json.to_string()))
    }

    /// Slot `j`'s images as `(name, height, width, RGB bytes)`: the semantic map, the
    /// first-person view, then the episodic frames oldest first (`egocentric_before_step_S`).
    fn images<'py>(
        &self,
        py: Python<'py>,
        j: usize,
    ) -> Vec<(String, u32, u32, Bound<'py, PyBytes>)> {
        let Some(raw) = self.inner.raw_images(j) else {
            return vec![];
        };
        let mut v = vec![];
        let mut push = |name: String, im: &dynaplan_memory::RgbImage| {
            v.push((name, im.height, im.width, PyBytes::new(py, &im.data)));
        };
        if let Some(m) = &raw.semantic_map {
            push("semantic_map".into(), m);
        }
        if let Some(e) = &raw.egocentric {
            push("egocentric".into(), e);
        }
        for (s, im) in &raw.history {
            push(format!("egocentric_before_step_{s}"), im);
        }
        v
    }

    /// Slot `j`'s last step record as JSON (None before the first step).
    fn last_step(&self, j: usize) -> Option<String> {
        self.inner.steps(j).last().map(json)
    }

    /// Goal progress of slot `j`'s episode's initial state.
    fn initial_progress(&self, j: usize) -> f32 {
        self.inner.initial_progress(j)
    }

    /// The run seed.
    fn seed(&self) -> u64 {
        self.inner.config().seed
    }

    /// Finish the recording, if any.
    fn close(&mut self) -> PyResult<()> {
        self.inner.close().map_err(runtime)
    }
}

/// A `&mut` of this thread's world handed to [`Python::detach`], whose closure must be `Send`.
/// The bevy `App` inside is not `Send`, but `detach` runs the closure on the calling thread
/// before it returns, and the world (an `unsendable` pyclass, mutably borrowed for the call) is
/// reachable from no other thread meanwhile.
struct OnThisThread<'a>(&'a mut EnvWorld);

// SAFETY: see the type's comment: the value never leaves the thread that made it.
unsafe impl Send for OnThisThread<'_> {}

impl OnThisThread<'_> {
    /// Call `f` on the world (a method, so the closure captures the whole `Send` wrapper).
    fn run<R>(self, f: impl FnOnce(&mut EnvWorld) -> R) -> R {
        f(self.0)
    }
}

impl World {
    fn check(&self, j: usize) -> PyResult<()> {
        if j >= self.inner.num_envs() {
            return Err(PyValueError::new_err(format!(
                "slot {j} out of range (num_envs {})",
                self.inner.num_envs()
            )));
        }
        Ok(())
    }
}

/// Helper: the error type's constructor from any displayable error.
trait NewErrFrom {
    fn new_err_from(e: impl std::fmt::Display) -> PyErr;
}

impl NewErrFrom for PyValueError {
    fn new_err_from(e: impl std::fmt::Display) -> PyErr {
        PyValueError::new_err(e.to_string())
    }
}

/// An ended episode's trajectory JSON with its `srs` (satisfied / evaluated safety checks, as
/// the metrics count them).
fn ended_json(r: &dynaplan::runner::EpisodeResult) -> String {
    let mut v = serde_json::to_value(&r.traj).expect("serialisable");
    v["srs"] = dynaplan_metrics::EpisodeStats::from_trajectory(&r.traj, 3)
        .srs()
        .into();
    v.to_string()
}

fn json(v: &impl serde::Serialize) -> String {
    serde_json::to_string(v).expect("serialisable")
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<World>()?;
    m.add_function(wrap_pyfunction!(bench::bench_world, m)?)?;
    jobs::register(m)
}
