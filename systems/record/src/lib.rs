//! MCAP recording and reading of episodes (Foxglove conventions).
//!
//! Integration contract used by the runner (the implementation fills these in):
//! - [`RecordPlugin`] adds the recording systems to the `Record` set and opens the file.
//! - [`episode_finished`] is called by the runner with each finished episode's trajectory.
//! - [`finish`] closes the file (writes the summary and footer).

use bevy_app::{App, Plugin};
use bevy_ecs::prelude::*;
use dynaplan_core::trajectory::Trajectory;
use std::path::PathBuf;

/// Records every episode of the run into one MCAP file.
pub struct RecordPlugin {
    pub path: PathBuf,
    /// Run metadata (the run configuration as JSON), written as an MCAP metadata record.
    pub meta: serde_json::Value,
}

impl Plugin for RecordPlugin {
    fn build(&self, _app: &mut App) {}
}

/// Statistics of a finished log.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct RecordStats {
    pub messages: u64,
    pub channels: u64,
    pub episodes: u64,
}

#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("{path}: {message}")]
    Io { path: PathBuf, message: String },
}

/// Called by the runner when an episode has ended and its trajectory is assembled.
pub fn episode_finished(_world: &mut World, _traj: &Trajectory) {}

/// Close the log.
pub fn finish(_world: &mut World) -> Result<RecordStats, RecordError> {
    Ok(RecordStats::default())
}
