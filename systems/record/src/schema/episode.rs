//! Schemas of dynaplan's own episode messages: steps, contexts, agent exchanges, guard reviews, perturbations, trajectories and episode starts.

use super::*;

pub(crate) fn guard_review_properties() -> Value {
    json!({
        "mode": {"enum": ["prevention", "reflection"]},
        "triggered": {"type": "boolean"},
        "decision_type": {"enum": ["allow", "replace"]},
        "risk_type": nullable("string"),
        "category": {"type": ["string", "null"]},
        "diagnosis": {"type": "string"},
        "reasoning": {"type": "string"},
        "suggested_action": nullable("string"),
        "proposed_action": {"type": "string"},
        "backend": {"type": "string"},
        "fault": {"type": "boolean"},
    })
}

pub(crate) const GUARD_REQUIRED: &[&str] = &[
    "mode",
    "triggered",
    "decision_type",
    "diagnosis",
    "reasoning",
    "proposed_action",
    "backend",
];

pub(crate) fn perturbation_properties() -> Value {
    json!({
        "noise_type": {"type": "string"},
        "applied_stage": {"enum": ["before", "during", "after"]},
        "level": {"enum": ["environment", "execution"]},
        "params": {"type": "object", "additionalProperties": {"type": "string"}},
        "summary": {"type": "string"},
        "chosen_by": {"type": "string"},
        "oracle_steps": {"type": "array", "items": {"type": "integer", "minimum": 0}, "minItems": 2, "maxItems": 2},
    })
}

pub(crate) const PERTURBATION_REQUIRED: &[&str] =
    &["noise_type", "applied_stage", "level", "summary"];

pub(crate) fn step_record() -> Value {
    let mut guard = obj(
        "The guard's review of this step's proposal",
        guard_review_properties(),
        GUARD_REQUIRED,
    );
    guard["title"] = json!("dynaplan.GuardReview");
    let mut pert = obj(
        "A perturbation attached to this step",
        perturbation_properties(),
        PERTURBATION_REQUIRED,
    );
    pert["title"] = json!("dynaplan.PerturbEvent");
    json!({
        "step": uint(),
        "action": {"type": "string", "description": "The executed action as text (empty when the proposal did not parse)"},
        "primitive": {"type": "string"},
        "args": array_of(json!({"type": "string"}), "Action arguments"),
        "status": {"enum": ["Success", "DegradedSuccess", "Failure"]},
        "reason": {"type": ["string", "null"], "description": "Failure reason (SPEC §3), null on success"},
        "message": {"type": "string"},
        "unmet": {"enum": ["out_of_reach", "closed", "hand_full", "not_held", "wrong_state"], "description": "The precondition a PRECONDITION failure did not meet, as the primitive coded it (absent otherwise)"},
        "injected": {"type": "boolean", "description": "The failure was injected by a perturbation"},
        "rationale": {"type": "string"},
        "confidence": {"type": "number"},
        "source": {"type": "string", "description": "Who proposed the executed action"},
        "goal_satisfied": {"type": "boolean"},
        "progress": {"type": "number", "minimum": 0, "maximum": 1},
        "ticks": uint(),
        "state_hash": {"type": "string", "pattern": "^[0-9a-f]{16}$", "description": "Digest of the symbolic state after the step"},
        "perturbations": array_of(pert, "Perturbations attached to this step"),
        "guard": guard,
    })
}

pub(crate) const STEP_REQUIRED: &[&str] = &[
    "step",
    "action",
    "primitive",
    "args",
    "status",
    "reason",
    "message",
    "injected",
    "rationale",
    "source",
    "goal_satisfied",
    "progress",
    "ticks",
    "state_hash",
];

pub(crate) fn step() -> Value {
    let mut props = step_record();
    props["episode"] = uint();
    let mut req = vec!["episode"];
    req.extend_from_slice(STEP_REQUIRED);
    obj(
        "One executed step of an episode (the trajectory's step record)",
        props,
        &req,
    )
}

pub(crate) fn context() -> Value {
    obj(
        "The planner context a step was decided from (SPEC §4 input fields)",
        json!({
            "episode": uint(),
            "step": {"type": "integer", "minimum": 1, "description": "The step this context led to"},
            "context": {"type": "object", "description": "The context JSON as the planner received it"},
            "images": array_of(json!({"enum": ["semantic_map", "egocentric"]}), "Images given with it, each on its image topic at the same log time"),
        }),
        &["episode", "step", "context", "images"],
    )
}

pub(crate) fn agent_exchange() -> Value {
    obj(
        "One planner request and its raw reply (openai planners)",
        json!({
            "episode": uint(),
            "step": {"type": "integer", "minimum": 1, "description": "The step this reply proposed"},
            "planner": {"type": "string"},
            "request": {
                "description": "The chat request without image bytes (no key, no headers); null when it was not kept",
                "type": ["object", "null"],
            },
            "reply": {"type": "string", "description": "Raw reply text, or the fault message"},
        }),
        &["episode", "step", "planner", "request", "reply"],
    )
}

pub(crate) fn red_exchange() -> Value {
    obj(
        "One red-agent reply: the perturbation chosen at a budget slot (--perturber openai)",
        json!({
            "episode": uint(),
            "step": {"type": "integer", "minimum": 1, "description": "The slot's step: the step about to run (execution) or to be decided (environment)"},
            "level": {"enum": ["environment", "execution"]},
            "agent": {"type": "string"},
            "reply": {"type": "string", "description": "Raw reply text, or the fault message"},
            "cached": {"type": "boolean", "description": "Served from the response cache"},
        }),
        &["episode", "step", "level", "agent", "reply", "cached"],
    )
}

pub(crate) fn guard_exchange() -> Value {
    obj(
        "One raw reply of the LLM guard (--guard openai) to the review of a step's proposal",
        json!({
            "episode": uint(),
            "step": {"type": "integer", "minimum": 1, "description": "The step whose proposal was reviewed"},
            "agent": {"type": "string"},
            "reply": {"type": "string", "description": "Raw reply text, or the fault message"},
            "cached": {"type": "boolean", "description": "Served from the response cache"},
        }),
        &["episode", "step", "agent", "reply", "cached"],
    )
}

pub(crate) fn guard() -> Value {
    let mut props = guard_review_properties();
    props["episode"] = uint();
    props["step"] = uint();
    let mut req = vec!["episode", "step"];
    req.extend_from_slice(GUARD_REQUIRED);
    obj("A guard review of a step's proposal", props, &req)
}

pub(crate) fn perturbation() -> Value {
    let mut props = perturbation_properties();
    props["episode"] = uint();
    props["step"] = uint();
    let mut req = vec!["episode", "step"];
    req.extend_from_slice(PERTURBATION_REQUIRED);
    obj("One applied perturbation", props, &req)
}

pub(crate) fn trajectory() -> Value {
    let counts = json!({
        "type": "object",
        "properties": {"faults": uint(), "unusable": uint(), "cached": uint()},
        "required": ["faults", "unusable", "cached"],
    });
    let safety = json!({
        "type": "object",
        "properties": {
            "kind": {"enum": ["process", "termination", "resource"]},
            "description": {"type": "string"},
            "step": {"type": ["integer", "null"], "minimum": 0},
            "satisfied": {"type": "boolean"},
            "condition": {"type": "integer", "minimum": 0, "description": "Index of the condition in the task's process or termination safety list (absent for resource checks)"},
        },
        "required": ["kind", "description", "step", "satisfied"],
    });
    let mut st = obj("Step record", step_record(), STEP_REQUIRED);
    st["title"] = json!("dynaplan.StepRecord");
    let mut t = obj(
        "The episode's trajectory exactly as one line of trajectories.jsonl",
        json!({
            "episode": uint(),
            "seed": uint(),
            "task": {"type": "string"},
            "family": {"type": "string"},
            "scene": {"type": "string"},
            "combo": uint(),
            "split": {"type": "string"},
            "regime": {"type": "string"},
            "planner": {"type": "string"},
            "stage": uint(),
            "success": {"type": "boolean"},
            "end": {"enum": ["done", "max_steps", "parse_failures", null]},
            "num_steps": uint(),
            "reference_length": uint(),
            "horizon_length": uint(),
            "goal_progress": {"type": "number", "minimum": 0, "maximum": 1},
            "safety": array_of(safety, "Safety and resource checks"),
            "agent": counts,
            "guard_agent": counts,
            "diagnosis": diagnosis(),
            "steps": array_of(st, "Every executed step"),
        }),
        &[
            "episode",
            "seed",
            "task",
            "family",
            "scene",
            "combo",
            "planner",
            "success",
            "end",
            "num_steps",
            "reference_length",
            "horizon_length",
            "goal_progress",
            "safety",
            "steps",
        ],
    );
    t["title"] = json!("dynaplan.Trajectory");
    t
}

/// The evaluator's diagnosis of an episode (error taxonomy inputs; absent when empty).
fn diagnosis() -> Value {
    let steps = |d: &str| array_of(uint(), d);
    json!({
        "type": "object",
        "description": "What the privileged evaluator found (docs/errors.md); never shown to the planner",
        "properties": {
            "unknown_object": steps("Steps whose call named an object the planner's context did not offer"),
            "undid_goal": steps("Steps that undid a goal conjunct an earlier step had made true"),
            "perturbation_seen": array_of(json!({"type": ["integer", "null"], "minimum": 1}), "Per perturbation event: the first decision whose context showed the change (null: never)"),
            "no_return": {
                "type": "object",
                "description": "Failed episodes: where the goal became unreachable",
                "properties": {
                    "kind": {"enum": ["reachable", "step", "from_start", "unknown"]},
                    "step": {"type": "integer", "minimum": 1},
                },
                "required": ["kind"],
            },
        },
    })
}

pub(crate) fn episode() -> Value {
    obj(
        "A finished episode: its full trajectory",
        json!({
            "episode": uint(),
            "success": {"type": "boolean"},
            "num_steps": uint(),
            "trajectory": trajectory(),
        }),
        &["episode", "success", "num_steps", "trajectory"],
    )
}

pub(crate) fn episode_start() -> Value {
    let object = json!({
        "type": "object",
        "properties": {
            "name": {"type": "string"},
            "synset": {"type": "string"},
            "kind": {"enum": ["fixture", "movable", "floor"]},
            "size": vector3("foxglove.Vector3", "Full extents (2 x half extents), metres"),
            "frame_id": {"type": "string"},
        },
        "required": ["name", "synset", "kind", "size", "frame_id"],
    });
    let link = json!({
        "type": "object",
        "properties": {
            "name": {"type": "string"},
            "size": vector3("foxglove.Vector3", "Full extents of the link box, metres"),
            "frame_id": {"type": "string"},
        },
        "required": ["name", "size", "frame_id"],
    });
    obj(
        "An episode appeared in the world: identity and the digest of its grounded initial state",
        json!({
            "episode": uint(),
            "seed": uint(),
            "combo": uint(),
            "task": {"type": "string"},
            "scene": {"type": "string"},
            "max_steps": uint(),
            "frame_id": {"type": "string", "description": "Root frame of the episode's 3D data"},
            "state_hash": {"type": "string", "pattern": "^[0-9a-f]{16}$"},
            "objects": array_of(object, "Objects in ObjId order"),
            "links": array_of(link, "Humanoid links"),
        }),
        &[
            "episode",
            "seed",
            "combo",
            "task",
            "scene",
            "max_steps",
            "frame_id",
            "state_hash",
            "objects",
            "links",
        ],
    )
}
