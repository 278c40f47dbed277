//! The SFT data of the experiment: sample counts of a synthesis folder and the deterministic
//! subsamples that give every stage-2 variant the same data volume.
//!
//! Every sample line of a set gets a rank from a SplitMix64 stream keyed by the experiment seed
//! and the line's position; a subsample of size n keeps the n lines of lowest rank, written in
//! their original order. The ranking depends only on (seed, position), so the quarter subsample
//! of a set is contained in its half, and the half in the whole.

use crate::jobs::JobError;
use dynaplan_metrics::SplitMix64;
use std::path::{Path, PathBuf};

fn io(path: &Path) -> impl Fn(std::io::Error) -> JobError + '_ {
    move |e| JobError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// The sample lines of a synthesis folder (`sft/messages.jsonl`, as `dynaplan_learn` reads it).
pub fn sample_lines(synth: &Path) -> Result<Vec<String>, JobError> {
    let p =
        dynaplan_learn::data::samples_file(synth).map_err(|e| JobError::Input(e.to_string()))?;
    let text = std::fs::read_to_string(&p).map_err(io(&p))?;
    Ok(text
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(str::to_string)
        .collect())
}

/// Positions `0..len` in the order a subsample takes them (lowest rank first).
pub fn ranking(len: usize, seed: u64) -> Vec<usize> {
    let mut ranked: Vec<(u64, usize)> = (0..len)
        .map(|i| {
            let mut r = SplitMix64::new(seed ^ (i as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15));
            (r.next_u64(), i)
        })
        .collect();
    ranked.sort_unstable();
    ranked.into_iter().map(|(_, i)| i).collect()
}

/// The `n` lines of lowest rank, in their original order.
pub fn subsample(lines: &[String], n: usize, seed: u64) -> Vec<String> {
    let mut keep: Vec<usize> = ranking(lines.len(), seed).into_iter().take(n).collect();
    keep.sort_unstable();
    keep.into_iter().map(|i| lines[i].clone()).collect()
}

/// Write a subsample of `n` lines to `out` (a `.jsonl` file `dynaplan train` reads as it is).
pub fn write_subsample(
    lines: &[String],
    n: usize,
    seed: u64,
    out: &Path,
) -> Result<PathBuf, JobError> {
    if let Some(dir) = out.parent() {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
    }
    let mut text = subsample(lines, n, seed).join("\n");
    text.push('\n');
    std::fs::write(out, text).map_err(io(out))?;
    Ok(out.to_path_buf())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn subsamples_are_nested_ordered_and_deterministic() {
        let lines: Vec<String> = (0..40).map(|i| format!("line {i}")).collect();
        let q = subsample(&lines, 10, 3);
        let h = subsample(&lines, 20, 3);
        assert_eq!(q.len(), 10);
        assert!(q.iter().all(|l| h.contains(l)));
        let pos = |l: &String| lines.iter().position(|x| x == l).unwrap();
        assert!(h.windows(2).all(|w| pos(&w[0]) < pos(&w[1])));
        assert_eq!(subsample(&lines, 10, 3), q);
        assert_ne!(subsample(&lines, 10, 4), q);
        assert_eq!(subsample(&lines, 99, 3), lines);
    }
}
