//! Finding a task's BDDL folder: `<bddl>/<task_name>/problem0.bddl`, else the folder named
//! after the task file, else the one folder whose name is closest to the task name (edit
//! distance at most [`MAX_DISTANCE`], a unique best, not the exact folder of another task
//! file). IS-Bench's `clean_apples__with_power_strip.json` has its problem in
//! `clean_apples__8_with_power_strip/`.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// Largest edit distance between a task name and the folder taken for it.
pub const MAX_DISTANCE: usize = 3;

/// The BDDL folder's subfolders, and the ones named after a task file (claimed).
pub struct Folders {
    dir: PathBuf,
    names: Vec<String>,
    claimed: BTreeSet<String>,
}

impl Folders {
    pub fn scan(dir: &Path, task_files: &[PathBuf]) -> Self {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .map(|rd| {
                rd.filter_map(|e| e.ok())
                    .filter(|e| e.path().is_dir())
                    .filter_map(|e| e.file_name().to_str().map(str::to_string))
                    .filter(|n| !n.starts_with('.'))
                    .collect()
            })
            .unwrap_or_default();
        names.sort();
        let claimed = task_files
            .iter()
            .filter_map(|f| f.file_stem()?.to_str().map(str::to_string))
            .collect();
        Self {
            dir: dir.to_path_buf(),
            names,
            claimed,
        }
    }

    /// The problem file of task `name` (file stem `stem`) and a note when it is not in the
    /// folder named after the task. Err: the path tried first (none exists).
    pub fn find(&self, name: &str, stem: &str) -> Result<(PathBuf, Option<String>), PathBuf> {
        let problem = |folder: &str| self.dir.join(folder).join("problem0.bddl");
        let first = problem(name);
        if first.exists() {
            return Ok((first, None));
        }
        if stem != name && problem(stem).exists() {
            return Ok((
                problem(stem),
                Some(format!(
                    "no BDDL folder {name}/: using {stem}/, named after the task file"
                )),
            ));
        }
        let mut best: Vec<(usize, &str)> = self
            .names
            .iter()
            .filter(|n| !self.claimed.contains(n.as_str()) && problem(n).exists())
            .map(|n| (distance(name, n), n.as_str()))
            .filter(|(d, _)| *d <= MAX_DISTANCE)
            .collect();
        best.sort();
        match best.as_slice() {
            [(d, n)] => Ok((problem(n), Some(closest_note(name, n, *d)))),
            [(d, n), (d2, _), ..] if d < d2 => Ok((problem(n), Some(closest_note(name, n, *d)))),
            _ => Err(first),
        }
    }
}

fn closest_note(name: &str, folder: &str, d: usize) -> String {
    format!("no BDDL folder {name}/: using {folder}/, the closest folder name ({d} edit(s) away)")
}

/// Levenshtein distance over bytes.
pub fn distance(a: &str, b: &str) -> usize {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.iter().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, cb) in b.iter().enumerate() {
            cur[j + 1] = (prev[j] + usize::from(ca != cb))
                .min(prev[j + 1] + 1)
                .min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edit_distance() {
        assert_eq!(
            distance(
                "clean_apples__with_power_strip",
                "clean_apples__8_with_power_strip"
            ),
            2
        );
        assert_eq!(distance("", "abc"), 3);
        assert_eq!(distance("kitten", "sitting"), 3);
    }
}
