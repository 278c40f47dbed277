//! A small symbolic driver for the `belief` planner's decision function: a hidden world run
//! with the real primitives, the real context builder, an optional observation filter (objects
//! shut in closed containers are left out of the scene graph, as an observed-only graph would)
//! and hand-injected failures. Included with `#[path]`.
#![allow(dead_code)]

use dynaplan_agents::belief::{BeliefMemory, decide};
use dynaplan_agents::context::{MemoryConfig, build_context};
use dynaplan_core::prelude::*;
use serde_json::Value;
use std::sync::Arc;

pub struct Drive {
    pub reg: PrimitiveRegistry,
    pub es: Arc<EpisodeStatic>,
    /// The hidden world.
    pub st: SimState,
    pub log: Vec<StepRecord>,
    pub mem: BeliefMemory,
    pub cfg: MemoryConfig,
    /// Leave objects inside closed containers out of the scene graph and the nearby list.
    pub hide_enclosed: bool,
}

/// Remove `name` from a context's scene graph (objects and relations) and nearby list.
pub fn hide(ctx: &mut Value, name: &str) {
    if let Some(objs) = ctx["scene_graph"]["objects"].as_array_mut() {
        objs.retain(|o| o["name"] != name);
    }
    if let Some(rels) = ctx["scene_graph"]["relations"].as_array_mut() {
        rels.retain(|r| r[0] != name && r[2] != name);
    }
    if let Some(n) = ctx["nearby_task_objects"].as_array_mut() {
        n.retain(|o| o != name);
    }
}

impl Drive {
    pub fn new(reg: PrimitiveRegistry, es: Arc<EpisodeStatic>, st: SimState) -> Self {
        Self {
            reg,
            es,
            st,
            log: vec![],
            mem: BeliefMemory::seeded(1, 0),
            // The driver keeps no observation memory between steps (each context is of a robot
            // that looks only now) and emulates hiding with `hide_enclosed`: the room rule is
            // the observation model it was written for. Under the camera a memoryless robot
            // would forget everything it turned away from, which no run does.
            cfg: MemoryConfig {
                observability: dynaplan_agents::context::Observability::Room,
                ..MemoryConfig::default()
            },
            hide_enclosed: false,
        }
    }

    /// The context for the next decision.
    pub fn context(&self) -> Value {
        let mut ctx = build_context(&self.es, &self.st, &self.log, &self.cfg);
        if self.hide_enclosed {
            for o in 0..self.es.objs.len() as ObjId {
                if self.st.enclosed_by_closed(&self.es, o).is_some() {
                    hide(&mut ctx, &self.es.objs[o as usize].name);
                }
            }
        }
        ctx
    }

    /// Decide on `ctx` without executing.
    pub fn propose(&mut self, ctx: &Value) -> Proposal {
        let (p, m) = decide(
            &self.reg,
            &self.es,
            ctx,
            self.log.len() as u32,
            0.0,
            &self.mem,
        );
        self.mem = m;
        p
    }

    /// Execute `p` in the hidden world (or fail it with `inject`) and log the step.
    pub fn execute(&mut self, p: &Proposal, inject: Option<(Reason, &str)>) -> Outcome {
        let a = p.action.clone().expect("an action");
        let out = match inject {
            Some((r, m)) => Outcome::fail(r, m),
            None => {
                let mut ex = Exec {
                    st: &mut self.st,
                    es: &self.es,
                    mode: ExecMode::Symbolic,
                };
                self.reg.run(&mut ex, &a)
            }
        };
        self.log.push(StepRecord {
            step: self.log.len() as u32 + 1,
            action: a.to_string(),
            primitive: a.primitive.clone(),
            args: a.args.clone(),
            status: out.status,
            reason: out.reason,
            message: out.message.clone(),
            unmet: out.unmet,
            injected: inject.is_some(),
            rationale: p.rationale.clone(),
            confidence: p.confidence,
            source: p.source.clone(),
            goal_satisfied: false,
            progress: 0.0,
            ticks: out.ticks,
            state_hash: String::new(),
            perturbations: vec![],
            guard: None,
        });
        out
    }

    /// Decide on the current context and execute.
    pub fn step(&mut self) -> (Proposal, Outcome) {
        let ctx = self.context();
        let p = self.propose(&ctx);
        let out = self.execute(&p, None);
        (p, out)
    }

    /// Step until a proposal `stop` accepts (returned, not executed) or `n` steps pass.
    pub fn until(&mut self, n: usize, stop: impl Fn(&Action) -> bool) -> Option<Proposal> {
        for _ in 0..n {
            let ctx = self.context();
            let p = self.propose(&ctx);
            if stop(p.action.as_ref().unwrap()) {
                return Some(p);
            }
            self.execute(&p, None);
        }
        None
    }

    pub fn id(&self, name: &str) -> ObjId {
        self.es.by_name[name]
    }
}
