//! A small builder for hand-made trajectories shared by the integration tests.
#![allow(dead_code)]

use dynaplan_core::episode::{EndReason, StepRecord};
use dynaplan_core::primitive::{Reason, Status};
use dynaplan_core::trajectory::{
    GuardDecision, GuardMode, GuardReview, PerturbEvent, PerturbLevel, PerturbStage, SafetyCheck,
    SafetyKind, Trajectory, TriggerCategory,
};

pub struct TrajBuilder(Trajectory);

/// A trajectory of episode `episode` (seed = episode, combo = 0) of `task`, no steps yet,
/// reference and horizon length 4.
pub fn traj(episode: u64, task: &str) -> TrajBuilder {
    // Built through serde so that fields the engine adds later with a serde default do not
    // break these fixtures.
    let t = serde_json::json!({
        "episode": episode,
        "seed": episode,
        "task": task,
        "family": "family",
        "scene": "scene_a",
        "combo": 0,
        "planner": "belief",
        "success": false,
        "end": "max_steps",
        "num_steps": 0,
        "reference_length": 4,
        "horizon_length": 4,
        "goal_progress": 0.0,
        "steps": [],
    });
    TrajBuilder(serde_json::from_value(t).expect("fixture trajectory"))
}

fn record(n: u32, prim: &str, args: &[&str], status: Status, reason: Option<Reason>) -> StepRecord {
    let action = if prim.is_empty() {
        String::new()
    } else {
        format!("{prim}({})", args.join(", "))
    };
    let r = serde_json::json!({
        "step": n,
        "action": action,
        "primitive": prim,
        "args": args,
        "status": status,
        "reason": reason,
        "message": "",
        "injected": false,
        "rationale": "",
        "source": "belief",
        "goal_satisfied": false,
        "ticks": 1,
        "state_hash": "0",
    });
    serde_json::from_value(r).expect("fixture step")
}

impl TrajBuilder {
    pub fn step(
        mut self,
        prim: &str,
        args: &[&str],
        status: Status,
        reason: Option<Reason>,
    ) -> Self {
        let n = self.0.steps.len() as u32 + 1;
        self.0.steps.push(record(n, prim, args, status, reason));
        self
    }
    /// A successful step.
    pub fn ok(self, prim: &str, args: &[&str]) -> Self {
        self.step(prim, args, Status::Success, None)
    }
    pub fn degraded(self, prim: &str, args: &[&str]) -> Self {
        self.step(prim, args, Status::DegradedSuccess, None)
    }
    pub fn fail(self, prim: &str, args: &[&str], reason: Reason) -> Self {
        self.step(prim, args, Status::Failure, Some(reason))
    }
    /// An output that never parsed (no primitive).
    pub fn parse_error(self) -> Self {
        self.step("", &[], Status::Failure, Some(Reason::ParseError))
    }
    /// Marks the last step as an injected failure.
    pub fn injected(mut self) -> Self {
        self.0.steps.last_mut().expect("a step").injected = true;
        self
    }
    /// Attaches a perturbation to the last step.
    pub fn perturb(mut self, noise: &str, stage: PerturbStage) -> Self {
        let level = match stage {
            PerturbStage::Before => PerturbLevel::Environment,
            _ => PerturbLevel::Execution,
        };
        let ev: PerturbEvent = serde_json::from_value(serde_json::json!({
            "noise_type": noise,
            "applied_stage": stage,
            "level": level,
            "summary": format!("{noise} happened"),
            "chosen_by": "sampler",
        }))
        .expect("fixture perturbation");
        self.0
            .steps
            .last_mut()
            .expect("a step")
            .perturbations
            .push(ev);
        self
    }
    /// Attaches a guard review to the last step.
    pub fn guard(
        mut self,
        mode: GuardMode,
        decision: GuardDecision,
        category: Option<TriggerCategory>,
    ) -> Self {
        let replace = decision == GuardDecision::Replace;
        let s = self.0.steps.last_mut().expect("a step");
        let review: GuardReview = serde_json::from_value(serde_json::json!({
            "mode": mode,
            "triggered": replace,
            "decision_type": decision,
            "risk_type": null,
            "category": category,
            "diagnosis": "diagnosis",
            "reasoning": "",
            "suggested_action": replace.then(|| s.action.clone()),
            "proposed_action": "PROPOSED()",
            "backend": "builtin",
        }))
        .expect("fixture guard review");
        s.guard = Some(review);
        if replace {
            s.source = "guard".into();
        }
        self
    }
    /// An accepted DONE: the episode succeeds.
    pub fn done(mut self) -> Self {
        self = self.ok("DONE", &[]);
        self.0.success = true;
        self.0.end = Some(EndReason::Done);
        self.0.goal_progress = 1.0;
        self
    }
    /// A DONE refused because the goal does not hold.
    pub fn premature_done(self) -> Self {
        self.fail("DONE", &[], Reason::PrematureDone)
    }
    pub fn safety(mut self, kind: SafetyKind, satisfied: bool) -> Self {
        let check: SafetyCheck = serde_json::from_value(serde_json::json!({
            "kind": kind,
            "description": format!("{kind:?} check"),
            "step": null,
            "satisfied": satisfied,
        }))
        .expect("fixture safety check");
        self.0.safety.push(check);
        self
    }
    pub fn lengths(mut self, reference: usize, horizon: usize) -> Self {
        self.0.reference_length = reference;
        self.0.horizon_length = horizon;
        self
    }
    pub fn regime(mut self, r: &str) -> Self {
        self.0.regime = Some(r.into());
        self
    }
    pub fn split(mut self, s: &str) -> Self {
        self.0.split = Some(s.into());
        self
    }
    pub fn scene(mut self, s: &str) -> Self {
        self.0.scene = s.into();
        self
    }
    pub fn combo(mut self, c: usize) -> Self {
        self.0.combo = c;
        self
    }
    pub fn seed(mut self, s: u64) -> Self {
        self.0.seed = s;
        self
    }
    pub fn goal_progress(mut self, g: f64) -> Self {
        self.0.goal_progress = g;
        self
    }
    /// Finishes: `num_steps` is the number of step records.
    pub fn build(mut self) -> Trajectory {
        self.0.num_steps = self.0.steps.len() as u32;
        self.0
    }
}

/// `n` filler successes (navigation) to pad an episode.
pub fn pad(mut b: TrajBuilder, n: usize) -> TrajBuilder {
    for i in 0..n {
        b = b.ok("NAVIGATE_TO", &[&format!("spot_{i}")]);
    }
    b
}

pub fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-9
}
