//! `dynaplan validate`: every combination grounds, its reference plan replays to success and
//! the oracle solves it; safety formulas evaluate.

use crate::runner::prepare_episode;
use dynaplan_core::assets::Library;
use dynaplan_core::prelude::*;
use serde::Serialize;

#[derive(Clone, Debug, Serialize)]
pub struct ComboReport {
    pub task: String,
    pub scene: String,
    pub parsed: bool,
    pub grounded: bool,
    pub reference_plan_ok: bool,
    pub oracle_ok: bool,
    pub oracle_length: Option<usize>,
    /// Wall time of the oracle's search, in milliseconds.
    pub oracle_ms: f64,
    pub error: Option<String>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub combos: Vec<ComboReport>,
}

fn registry() -> PrimitiveRegistry {
    let mut reg = PrimitiveRegistry::default();
    dynaplan_skills::primitives::register_builtins(&mut reg);
    reg
}

/// Replay `plan` symbolically; Err names the first failing step or the unmet end.
pub fn replay(
    reg: &PrimitiveRegistry,
    es: &EpisodeStatic,
    st: &SimState,
    plan: &[String],
) -> Result<(), String> {
    let mut s = st.clone();
    for (i, text) in plan.iter().enumerate() {
        let a =
            Action::parse(text).ok_or_else(|| format!("step {}: cannot parse `{text}`", i + 1))?;
        let mut ex = Exec {
            st: &mut s,
            es,
            mode: ExecMode::Symbolic,
        };
        let out = reg.run(&mut ex, &a);
        if !out.is_ok() {
            return Err(format!(
                "reference step {} {a} failed: {} ({})",
                i + 1,
                out.message,
                out.reason.map(|r| r.as_str()).unwrap_or("")
            ));
        }
        if out.done {
            return Ok(());
        }
    }
    Err("the reference plan does not end in an accepted DONE".into())
}

pub fn validate(lib: &Library) -> Report {
    let reg = registry();
    let mut combos = vec![];
    for (ci, c) in lib.combos.iter().enumerate() {
        let task = &lib.tasks[c.task];
        let mut r = ComboReport {
            task: task.name.clone(),
            scene: lib.scenes[c.scene].name.clone(),
            parsed: true,
            grounded: false,
            reference_plan_ok: false,
            oracle_ok: false,
            oracle_length: None,
            oracle_ms: 0.0,
            error: None,
        };
        match prepare_episode(lib, &[ci], 0, 0) {
            Err(e) => r.error = Some(e.to_string()),
            Ok(s) => {
                r.grounded = true;
                match replay(&reg, &s.data, &s.init, &task.sidecar.reference_plan) {
                    Ok(()) => r.reference_plan_ok = true,
                    Err(e) => r.error = Some(e),
                }
                let t = std::time::Instant::now();
                let plan =
                    dynaplan_agents::oracle::plan(&reg, &s.data, &s.init, Default::default());
                r.oracle_ms = t.elapsed().as_secs_f64() * 1000.0;
                match plan {
                    Some(p) => {
                        r.oracle_ok = true;
                        r.oracle_length = Some(p.len());
                    }
                    None => {
                        r.error
                            .get_or_insert_with(|| "the oracle found no plan".into());
                    }
                }
            }
        }
        combos.push(r);
    }
    Report { combos }
}
