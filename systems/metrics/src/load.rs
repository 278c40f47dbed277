//! Reading `trajectories.jsonl`.

use dynaplan_core::trajectory::Trajectory;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};

/// Why a trajectories file could not be read. Every variant names the file; line numbers
/// start at 1.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    #[error("{}: cannot open: {source}", path.display())]
    Open {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}:{line}: cannot read: {source}", path.display())]
    Read {
        path: PathBuf,
        line: usize,
        source: std::io::Error,
    },
    #[error("{}:{line}: not a trajectory: {source}", path.display())]
    Parse {
        path: PathBuf,
        line: usize,
        source: serde_json::Error,
    },
}

/// Read one trajectory per line; blank lines are skipped.
pub fn load_trajectories(path: &Path) -> Result<Vec<Trajectory>, LoadError> {
    let file = std::fs::File::open(path).map_err(|source| LoadError::Open {
        path: path.to_path_buf(),
        source,
    })?;
    let mut out = vec![];
    for (i, line) in BufReader::new(file).lines().enumerate() {
        let line = line.map_err(|source| LoadError::Read {
            path: path.to_path_buf(),
            line: i + 1,
            source,
        })?;
        if line.trim().is_empty() {
            continue;
        }
        let t = serde_json::from_str(&line).map_err(|source| LoadError::Parse {
            path: path.to_path_buf(),
            line: i + 1,
            source,
        })?;
        out.push(t);
    }
    Ok(out)
}
