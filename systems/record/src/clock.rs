//! The log's clock: when each step's decision, outcome and episode end are stamped, and the per-episode topic prefixes and frames.

/// One second of the per-episode step clock, in nanoseconds.
pub const STEP_NS: u64 = 1_000_000_000;
/// Offset of the decision messages (context, images, agent exchange) for step N: they sit at
/// (N − 1) s + this, i.e. between the outcome of step N − 1 and the outcome of step N.
pub const DECISION_OFFSET_NS: u64 = 500_000_000;
/// Offset of the end-of-episode messages after the last step's time.
pub const END_OFFSET_NS: u64 = 900_000_000;

/// Log time of the outcome of `step` (step 0: the initial state).
pub fn outcome_time(step: u32) -> u64 {
    step as u64 * STEP_NS
}

/// Log time of the decision that led to `step` (≥ 1).
pub fn decision_time(step: u32) -> u64 {
    step.saturating_sub(1) as u64 * STEP_NS + DECISION_OFFSET_NS
}

/// Log time of an episode's end messages.
pub fn end_time(num_steps: u32) -> u64 {
    num_steps as u64 * STEP_NS + END_OFFSET_NS
}

/// The step a decision-time log time belongs to (inverse of [`decision_time`]).
pub fn step_of_decision_time(t: u64) -> u32 {
    (t / STEP_NS) as u32 + 1
}

/// Topic prefix of an episode.
pub fn episode_prefix(index: u64) -> String {
    format!("/ep/{index:06}")
}

/// Root frame of an episode's 3D data.
pub fn episode_frame(index: u64) -> String {
    format!("ep{index:06}")
}
