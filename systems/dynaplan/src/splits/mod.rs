//! Task-scene splits (SPEC §2, paper §5.1): every task-scene combination goes to train, val or
//! test, and every held-out one belongs to a regime defined by what training has seen:
//!
//! | regime   | task (or family) in train | scene in train |
//! |----------|---------------------------|----------------|
//! | IID      | seen                      | seen           |
//! | CG-Scene | seen                      | unseen         |
//! | CG-Task  | unseen                    | seen           |
//! | OOD      | unseen                    | unseen         |
//!
//! The algorithm holds out a set of scenes and a set of task units (task families, or single
//! tasks when families are too coarse), which makes every combination touching them unseen on
//! that axis, then holds out individual combinations whose task and scene both stay in train
//! (IID). The held-out sets are found by seeded hill climbing with restarts against target
//! regime counts (by default the paper's 8 / 7 / 13 / 3 of 104, i.e. 73 train, 10 val, 21 test);
//! regimes are then derived from the final train set, so the definitions above hold exactly
//! whatever the library looks like. Held-out combinations go to val or test stratified by
//! regime. Everything is a pure function of the seed and the combination list.

use dynaplan_core::assets::Library;
use dynaplan_core::rng::{Rng, mix};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

mod search;
use search::*;

/// Which split a combination is in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    Train,
    Val,
    Test,
}

impl Split {
    pub fn as_str(&self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Val => "val",
            Split::Test => "test",
        }
    }
}

/// The held-out regime of a combination (`train` for training combinations).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Regime {
    #[serde(rename = "train")]
    Train,
    #[serde(rename = "IID")]
    Iid,
    #[serde(rename = "CG-Scene")]
    CgScene,
    #[serde(rename = "CG-Task")]
    CgTask,
    #[serde(rename = "OOD")]
    Ood,
}

impl Regime {
    pub fn as_str(&self) -> &'static str {
        match self {
            Regime::Train => "train",
            Regime::Iid => "IID",
            Regime::CgScene => "CG-Scene",
            Regime::CgTask => "CG-Task",
            Regime::Ood => "OOD",
        }
    }

    /// The regime a held-out combination has given what training saw.
    pub fn of(task_seen: bool, scene_seen: bool) -> Self {
        match (task_seen, scene_seen) {
            (true, true) => Regime::Iid,
            (true, false) => Regime::CgScene,
            (false, true) => Regime::CgTask,
            (false, false) => Regime::Ood,
        }
    }

    const HELD: [Regime; 4] = [Regime::Iid, Regime::CgScene, Regime::CgTask, Regime::Ood];
}

/// What "task seen in training" means.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TaskAxis {
    /// Try both; keep `Family` when its counts come near the targets (every regime within 35 %
    /// or 2, the held-out total within 10 % or 2) or `Task` does no better.
    Auto,
    /// A task is seen if any task of its family is in train (the paper's definition).
    Family,
    /// A task is seen if the task itself is in train.
    Task,
}

/// Relative weights of the held-out regimes.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RegimeWeights {
    pub iid: f64,
    pub cg_scene: f64,
    pub cg_task: f64,
    pub ood: f64,
}

impl RegimeWeights {
    fn get(&self, r: Regime) -> f64 {
        match r {
            Regime::Iid => self.iid,
            Regime::CgScene => self.cg_scene,
            Regime::CgTask => self.cg_task,
            Regime::Ood => self.ood,
            Regime::Train => 0.0,
        }
    }
    fn total(&self) -> f64 {
        self.iid + self.cg_scene + self.cg_task + self.ood
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SplitConfig {
    /// Target share of all combinations in val.
    pub val: f64,
    /// Target share of all combinations in test (train gets the rest).
    pub test: f64,
    /// How the held-out combinations divide among regimes.
    pub regimes: RegimeWeights,
    pub task_axis: TaskAxis,
    /// Hill-climbing restarts per axis.
    pub restarts: usize,
    /// CG-Task should hold out several task units (families or tasks), not one: each unit
    /// short of this many held out adds [`SplitConfig::unit_weight`] to the cost (never more
    /// than a third of the library's units are asked for).
    #[serde(default = "default_min_held_out_units")]
    pub min_held_out_units: usize,
    /// Cost of one held-out unit short of `min_held_out_units`, in squared combinations (16:
    /// as bad as one regime count 4 off its target).
    #[serde(default = "default_unit_weight")]
    pub unit_weight: f64,
    /// Solutions whose squared count error (per regime, plus the held-out total) is within
    /// this of the best are equally good; the seed picks among them (so different seeds give
    /// different splits).
    pub tolerance: f64,
}

impl Default for SplitConfig {
    /// The paper's split: 104 combinations as 73 / 10 / 21, held-out regimes IID 8,
    /// CG-Scene 7, CG-Task 13, OOD 3 (the sizes behind its per-regime results).
    fn default() -> Self {
        Self {
            val: 10.0 / 104.0,
            test: 21.0 / 104.0,
            regimes: RegimeWeights {
                iid: 8.0,
                cg_scene: 7.0,
                cg_task: 13.0,
                ood: 3.0,
            },
            task_axis: TaskAxis::Auto,
            min_held_out_units: default_min_held_out_units(),
            unit_weight: default_unit_weight(),
            restarts: 48,
            tolerance: 0.5,
        }
    }
}

fn default_min_held_out_units() -> usize {
    3
}

fn default_unit_weight() -> f64 {
    16.0
}

/// A combination as the split sees it: names only, so splits can be computed and tested
/// without a loaded library.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ComboKey {
    pub task: String,
    pub family: String,
    pub scene: String,
}

impl ComboKey {
    pub fn new(task: &str, family: &str, scene: &str) -> Self {
        Self {
            task: task.into(),
            family: family.into(),
            scene: scene.into(),
        }
    }
}

/// One combination's assignment, as written to `splits.json`.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SplitCombo {
    /// Index in the library's combination list (or in the key list given).
    pub combo: usize,
    pub task: String,
    pub family: String,
    pub scene: String,
    pub split: Split,
    pub regime: Regime,
}

#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SplitCounts {
    pub train: usize,
    pub val: usize,
    pub test: usize,
    #[serde(rename = "IID")]
    pub iid: usize,
    #[serde(rename = "CG-Scene")]
    pub cg_scene: usize,
    #[serde(rename = "CG-Task")]
    pub cg_task: usize,
    #[serde(rename = "OOD")]
    pub ood: usize,
}

/// The split of a set of combinations.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Splits {
    pub seed: u64,
    /// The axis used for "task seen" (never `Auto`).
    pub task_axis: TaskAxis,
    /// Scenes none of whose combinations are in train.
    pub held_out_scenes: Vec<String>,
    /// Families (axis `family`) or tasks (axis `task`) none of whose combinations are in train.
    pub held_out_tasks: Vec<String>,
    pub counts: SplitCounts,
    pub combos: Vec<SplitCombo>,
}

impl Splits {
    /// Combination indices in `split`.
    pub fn indices(&self, split: Split) -> Vec<usize> {
        self.combos
            .iter()
            .filter(|c| c.split == split)
            .map(|c| c.combo)
            .collect()
    }

    /// The task unit of a combination under this split's axis.
    pub fn unit<'a>(&self, c: &'a SplitCombo) -> &'a str {
        match self.task_axis {
            TaskAxis::Task => &c.task,
            _ => &c.family,
        }
    }

    /// Check every regime's definition against the train set; Err names the first violation.
    pub fn check(&self) -> Result<(), String> {
        let train: Vec<&SplitCombo> = self
            .combos
            .iter()
            .filter(|c| c.split == Split::Train)
            .collect();
        for c in &self.combos {
            if (c.split == Split::Train) != (c.regime == Regime::Train) {
                return Err(format!(
                    "combo {} ({} in {}) is in {:?} with regime {}",
                    c.combo,
                    c.task,
                    c.scene,
                    c.split,
                    c.regime.as_str()
                ));
            }
            if c.split == Split::Train {
                continue;
            }
            let task_seen = train.iter().any(|t| self.unit(t) == self.unit(c));
            let scene_seen = train.iter().any(|t| t.scene == c.scene);
            let want = Regime::of(task_seen, scene_seen);
            if c.regime != want {
                return Err(format!(
                    "combo {} ({} in {}) is labelled {} but is {}",
                    c.combo,
                    c.task,
                    c.scene,
                    c.regime.as_str(),
                    want.as_str()
                ));
            }
        }
        Ok(())
    }

    /// One-line summary of the counts.
    pub fn summary(&self) -> String {
        let c = &self.counts;
        format!(
            "{} combos: train {}, val {}, test {}; held out IID {}, CG-Scene {}, CG-Task {}, OOD {} \
             (task axis: {}, held-out scenes: {}, held-out {}: {})",
            self.combos.len(),
            c.train,
            c.val,
            c.test,
            c.iid,
            c.cg_scene,
            c.cg_task,
            c.ood,
            axis_name(self.task_axis),
            self.held_out_scenes.len(),
            if self.task_axis == TaskAxis::Task {
                "tasks"
            } else {
                "families"
            },
            self.held_out_tasks.len()
        )
    }
}

fn axis_name(a: TaskAxis) -> &'static str {
    match a {
        TaskAxis::Auto => "auto",
        TaskAxis::Family => "family",
        TaskAxis::Task => "task",
    }
}

/// The library's combinations as (task, family, scene) keys, in combination order.
pub fn library_keys(lib: &Library) -> Vec<ComboKey> {
    lib.combos
        .iter()
        .map(|c| {
            let t = &lib.tasks[c.task];
            ComboKey {
                task: t.name.clone(),
                family: t.sidecar.family.clone(),
                scene: lib.scenes[c.scene].name.clone(),
            }
        })
        .collect()
}

/// Split a library's task-scene combinations.
pub fn make_splits(lib: &Library, seed: u64, cfg: &SplitConfig) -> Splits {
    split_combos(&library_keys(lib), seed, cfg)
}

/// Write `splits.json` (pretty JSON: seed, axis, held-out sets, counts and every combination
/// with its task, scene, split and regime).
pub fn write_splits(splits: &Splits, path: &Path) -> std::io::Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    let mut text = serde_json::to_string_pretty(splits).map_err(std::io::Error::other)?;
    text.push('\n');
    std::fs::write(path, text)
}

/// Read a `splits.json` written by [`write_splits`].
pub fn read_splits(path: &Path) -> std::io::Result<Splits> {
    let text = std::fs::read_to_string(path)?;
    serde_json::from_str(&text).map_err(std::io::Error::other)
}

/// Split `keys` (task, family, scene triples; duplicates are distinct combinations).
pub fn split_combos(keys: &[ComboKey], seed: u64, cfg: &SplitConfig) -> Splits {
    let (axis, p, sol) = match cfg.task_axis {
        TaskAxis::Family | TaskAxis::Task => {
            let p = Problem::new(keys, cfg.task_axis);
            let s = solve(&p, seed, cfg.task_axis as u64, cfg);
            (cfg.task_axis, p, s)
        }
        TaskAxis::Auto => {
            let pf = Problem::new(keys, TaskAxis::Family);
            let sf = solve(&pf, seed, TaskAxis::Family as u64, cfg);
            let pt = Problem::new(keys, TaskAxis::Task);
            let st = solve(&pt, seed, TaskAxis::Task as u64, cfg);
            // Families are the paper's unit; tasks only when families cannot get near the
            // targets (e.g. one family covers most of the library) and tasks do better.
            let t = targets(keys.len(), cfg);
            if acceptable(&sf, &t) || sf.cost <= st.cost + 2.0 {
                (TaskAxis::Family, pf, sf)
            } else {
                (TaskAxis::Task, pt, st)
            }
        }
    };

    // Val or test, stratified by regime (largest remainder on the val share).
    let share = if cfg.val + cfg.test > 0.0 {
        cfg.val / (cfg.val + cfg.test)
    } else {
        0.0
    };
    let mut rng = Rng::new(seed, 0, 0x5713);
    let mut split = vec![Split::Train; keys.len()];
    let mut lists: Vec<Vec<usize>> = Regime::HELD
        .iter()
        .map(|r| (0..keys.len()).filter(|&c| sol.regime[c] == *r).collect())
        .collect();
    let held: usize = lists.iter().map(|l| l.len()).sum();
    let want_val = (held as f64 * share).round() as usize;
    let quota: Vec<f64> = lists.iter().map(|l| l.len() as f64 * share).collect();
    let mut val_n: Vec<usize> = quota.iter().map(|q| q.floor() as usize).collect();
    let mut order: Vec<usize> = (0..4).collect();
    order.sort_by(|&a, &b| {
        (quota[b] - quota[b].floor())
            .total_cmp(&(quota[a] - quota[a].floor()))
            .then(a.cmp(&b))
    });
    let mut left = want_val.saturating_sub(val_n.iter().sum());
    for &k in &order {
        if left == 0 {
            break;
        }
        if val_n[k] < lists[k].len() {
            val_n[k] += 1;
            left -= 1;
        }
    }
    for (k, l) in lists.iter_mut().enumerate() {
        shuffle(l, &mut rng);
        for (i, &c) in l.iter().enumerate() {
            split[c] = if i < val_n[k] {
                Split::Val
            } else {
                Split::Test
            };
        }
    }

    let combos: Vec<SplitCombo> = keys
        .iter()
        .enumerate()
        .map(|(i, k)| SplitCombo {
            combo: i,
            task: k.task.clone(),
            family: k.family.clone(),
            scene: k.scene.clone(),
            split: split[i],
            regime: sol.regime[i],
        })
        .collect();
    let mut counts = SplitCounts::default();
    for c in &combos {
        match c.split {
            Split::Train => counts.train += 1,
            Split::Val => counts.val += 1,
            Split::Test => counts.test += 1,
        }
        match c.regime {
            Regime::Train => {}
            Regime::Iid => counts.iid += 1,
            Regime::CgScene => counts.cg_scene += 1,
            Regime::CgTask => counts.cg_task += 1,
            Regime::Ood => counts.ood += 1,
        }
    }
    // Unseen axes as the train set leaves them (the chosen sets plus anything they orphan).
    let mut unit_seen = vec![false; p.n_units];
    let mut scene_seen = vec![false; p.n_scenes];
    for c in 0..keys.len() {
        if split[c] == Split::Train {
            unit_seen[p.unit[c]] = true;
            scene_seen[p.scene[c]] = true;
        }
    }
    let held_out_tasks = (0..p.n_units)
        .filter(|&u| !unit_seen[u])
        .map(|u| p.unit_names[u].clone())
        .collect();
    let held_out_scenes = (0..p.n_scenes)
        .filter(|&s| !scene_seen[s])
        .map(|s| p.scene_names[s].clone())
        .collect();
    Splits {
        seed,
        task_axis: axis,
        held_out_scenes,
        held_out_tasks,
        counts,
        combos,
    }
}
