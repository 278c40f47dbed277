//! The JSON messages of the episode channels.

use super::*;

#[derive(Serialize)]
pub(crate) struct EpisodeMsg<'a> {
    pub(crate) episode: u64,
    pub(crate) success: bool,
    pub(crate) num_steps: u32,
    pub(crate) trajectory: &'a Trajectory,
}

#[derive(Serialize)]
pub(crate) struct StepMsg<'a> {
    pub(crate) episode: u64,
    #[serde(flatten)]
    pub(crate) record: &'a StepRecord,
}

#[derive(Serialize)]
pub(crate) struct ContextMsg<'a> {
    pub(crate) episode: u64,
    pub(crate) step: u32,
    pub(crate) context: &'a serde_json::Value,
    pub(crate) images: Vec<&'static str>,
}

#[derive(Serialize)]
pub(crate) struct AgentMsg<'a> {
    pub(crate) episode: u64,
    pub(crate) step: u32,
    pub(crate) planner: &'a str,
    pub(crate) request: Option<&'a serde_json::Value>,
    pub(crate) reply: &'a str,
}

#[derive(Serialize)]
pub(crate) struct RedMsg<'a> {
    pub(crate) episode: u64,
    pub(crate) step: u32,
    pub(crate) level: dynaplan_core::trajectory::PerturbLevel,
    pub(crate) agent: &'a str,
    pub(crate) reply: &'a str,
    pub(crate) cached: bool,
}

#[derive(Serialize)]
pub(crate) struct GuardAgentMsg<'a> {
    pub(crate) episode: u64,
    pub(crate) step: u32,
    pub(crate) agent: &'a str,
    pub(crate) reply: &'a str,
    pub(crate) cached: bool,
}

#[derive(Serialize)]
pub(crate) struct GuardMsg<'a> {
    pub(crate) episode: u64,
    pub(crate) step: u32,
    #[serde(flatten)]
    pub(crate) review: &'a dynaplan_core::trajectory::GuardReview,
}

#[derive(Serialize)]
pub(crate) struct PerturbMsg<'a> {
    pub(crate) episode: u64,
    pub(crate) step: u32,
    #[serde(flatten)]
    pub(crate) event: &'a dynaplan_core::trajectory::PerturbEvent,
}

#[derive(Serialize)]
pub(crate) struct StartObject {
    pub(crate) name: String,
    pub(crate) synset: String,
    pub(crate) kind: &'static str,
    pub(crate) size: Vector3,
    pub(crate) frame_id: String,
}

#[derive(Serialize)]
pub(crate) struct StartLink {
    pub(crate) name: String,
    pub(crate) size: Vector3,
    pub(crate) frame_id: String,
}

#[derive(Serialize)]
pub(crate) struct StartMsg {
    pub(crate) episode: u64,
    pub(crate) seed: u64,
    pub(crate) combo: usize,
    pub(crate) task: String,
    pub(crate) scene: String,
    pub(crate) max_steps: u32,
    pub(crate) frame_id: String,
    pub(crate) state_hash: String,
    pub(crate) objects: Vec<StartObject>,
    pub(crate) links: Vec<StartLink>,
}

/// One object or link as drawn.
pub(crate) struct Body<'a> {
    pub(crate) name: &'a str,
    pub(crate) half: Vec3,
    pub(crate) pose: Pose,
    pub(crate) kind: BodyKind<'a>,
}

pub(crate) enum BodyKind<'a> {
    Object {
        info: &'a ObjectInfo,
        state: ObjectState,
        held: bool,
    },
    Link,
}
