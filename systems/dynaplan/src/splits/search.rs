//! The seeded search for a split whose held-out regimes reach their target sizes.

use super::*;

/// Interned view of the combinations for one axis.
pub(crate) struct Problem {
    pub(crate) unit: Vec<usize>,
    pub(crate) task: Vec<usize>,
    pub(crate) scene: Vec<usize>,
    pub(crate) n_units: usize,
    pub(crate) n_tasks: usize,
    pub(crate) n_scenes: usize,
    pub(crate) unit_names: Vec<String>,
    pub(crate) scene_names: Vec<String>,
}

pub(crate) fn intern(names: impl Iterator<Item = String>) -> (Vec<usize>, Vec<String>) {
    let mut ids: BTreeMap<String, usize> = BTreeMap::new();
    let all: Vec<String> = names.collect();
    for n in &all {
        let k = ids.len();
        ids.entry(n.clone()).or_insert(k);
    }
    let mut names = vec![String::new(); ids.len()];
    for (n, &i) in &ids {
        names[i] = n.clone();
    }
    (all.iter().map(|n| ids[n]).collect(), names)
}

impl Problem {
    pub(crate) fn new(keys: &[ComboKey], axis: TaskAxis) -> Self {
        let (unit, unit_names) = intern(keys.iter().map(|k| match axis {
            TaskAxis::Task => k.task.clone(),
            _ => k.family.clone(),
        }));
        let (task, task_names) = intern(keys.iter().map(|k| k.task.clone()));
        let (scene, scene_names) = intern(keys.iter().map(|k| k.scene.clone()));
        Self {
            n_units: unit_names.len(),
            n_tasks: task_names.len(),
            n_scenes: scene_names.len(),
            unit,
            task,
            scene,
            unit_names,
            scene_names,
        }
    }
    pub(crate) fn len(&self) -> usize {
        self.unit.len()
    }
}

/// Target count per held-out regime, in `Regime::HELD` order.
pub(crate) fn targets(n: usize, cfg: &SplitConfig) -> [f64; 4] {
    let held = (cfg.val + cfg.test).clamp(0.0, 1.0) * n as f64;
    let total = cfg.regimes.total();
    Regime::HELD.map(|r| {
        if total > 0.0 {
            held * cfg.regimes.get(r) / total
        } else {
            0.0
        }
    })
}

#[derive(Clone)]
pub(crate) struct Eval {
    pub(crate) cost: f64,
    pub(crate) regime: Vec<Regime>,
}

/// Derive the regimes of a choice of held-out units and scenes; IID combinations are taken in
/// `iid_order` while their task and scene keep another training combination.
pub(crate) fn evaluate(
    p: &Problem,
    held_unit: &[bool],
    held_scene: &[bool],
    iid_order: &[usize],
    t: &[f64; 4],
    cfg: &SplitConfig,
) -> Eval {
    let n = p.len();
    let mut regime = vec![Regime::Train; n];
    let mut task_left = vec![0usize; p.n_tasks];
    let mut scene_left = vec![0usize; p.n_scenes];
    for c in 0..n {
        if held_unit[p.unit[c]] || held_scene[p.scene[c]] {
            regime[c] = Regime::Ood; // provisional: re-derived below
        } else {
            task_left[p.task[c]] += 1;
            scene_left[p.scene[c]] += 1;
        }
    }
    let want_iid = t[0].round() as usize;
    let mut iid = 0;
    for &c in iid_order {
        if iid >= want_iid {
            break;
        }
        if regime[c] == Regime::Train && task_left[p.task[c]] >= 2 && scene_left[p.scene[c]] >= 2 {
            regime[c] = Regime::Iid;
            task_left[p.task[c]] -= 1;
            scene_left[p.scene[c]] -= 1;
            iid += 1;
        }
    }
    let mut unit_seen = vec![false; p.n_units];
    let mut scene_seen = vec![false; p.n_scenes];
    let mut train = 0;
    for c in 0..n {
        if regime[c] == Regime::Train {
            unit_seen[p.unit[c]] = true;
            scene_seen[p.scene[c]] = true;
            train += 1;
        }
    }
    let mut counts = [0usize; 4];
    for c in 0..n {
        if regime[c] == Regime::Train {
            continue;
        }
        if regime[c] != Regime::Iid {
            regime[c] = Regime::of(unit_seen[p.unit[c]], scene_seen[p.scene[c]]);
        }
        let k = Regime::HELD.iter().position(|r| *r == regime[c]).unwrap();
        counts[k] += 1;
    }
    // Squared error per regime, plus the error of the held-out total (the train / val+test
    // proportion matters first: a tiny library should still get a test set).
    let cost = if train == 0 && n > 0 {
        f64::INFINITY
    } else {
        let per: f64 = counts
            .iter()
            .zip(t)
            .map(|(&c, &t)| (c as f64 - t).powi(2))
            .sum();
        let held = counts.iter().sum::<usize>() as f64;
        let want_units = cfg.min_held_out_units.min(p.n_units / 3);
        let held_units = unit_seen.iter().filter(|s| !**s).count();
        let short = want_units.saturating_sub(held_units) as f64;
        per + (held - t.iter().sum::<f64>()).powi(2) + cfg.unit_weight * short
    };
    Eval { cost, regime }
}

/// Every regime count within 35 % (or 2) of its target and the held-out total within 10 %
/// (or 2) of its target.
pub(crate) fn acceptable(e: &Eval, t: &[f64; 4]) -> bool {
    let mut counts = [0usize; 4];
    for r in &e.regime {
        if let Some(k) = Regime::HELD.iter().position(|h| h == r) {
            counts[k] += 1;
        }
    }
    let near = |c: f64, t: f64, rel: f64| (c - t).abs() <= (rel * t).max(2.0);
    let held: usize = counts.iter().sum();
    e.cost.is_finite()
        && counts.iter().zip(t).all(|(&c, &t)| near(c as f64, t, 0.35))
        && near(held as f64, t.iter().sum(), 0.10)
}

pub(crate) fn shuffle<T>(v: &mut [T], rng: &mut Rng) {
    for i in (1..v.len()).rev() {
        let j = rng.below(i + 1);
        v.swap(i, j);
    }
}

/// Seeded first-improvement hill climbing over held-out units and scenes, with restarts.
pub(crate) fn search(p: &Problem, seed: u64, axis_tag: u64, cfg: &SplitConfig) -> Vec<Eval> {
    let t = targets(p.len(), cfg);
    let mut out = vec![];
    for r in 0..cfg.restarts.max(1) as u64 {
        let mut rng = Rng::new(seed, mix(axis_tag) ^ r, 0x5711);
        // Moves: toggle unit i (i < n_units) or scene i - n_units.
        let mut moves: Vec<usize> = (0..p.n_units + p.n_scenes).collect();
        shuffle(&mut moves, &mut rng);
        let mut iid_order: Vec<usize> = (0..p.len()).collect();
        shuffle(&mut iid_order, &mut rng);
        let mut hu = vec![false; p.n_units];
        let mut hs = vec![false; p.n_scenes];
        let mut cur = evaluate(p, &hu, &hs, &iid_order, &t, cfg);
        let mut improved = true;
        let mut passes = 0;
        while improved && passes < 64 {
            improved = false;
            passes += 1;
            for &m in &moves {
                let flip = |hu: &mut Vec<bool>, hs: &mut Vec<bool>| {
                    if m < p.n_units {
                        hu[m] = !hu[m];
                    } else {
                        hs[m - p.n_units] = !hs[m - p.n_units];
                    }
                };
                flip(&mut hu, &mut hs);
                let e = evaluate(p, &hu, &hs, &iid_order, &t, cfg);
                if e.cost + 1e-9 < cur.cost {
                    cur = e;
                    improved = true;
                } else {
                    flip(&mut hu, &mut hs);
                }
            }
        }
        out.push(cur);
    }
    out
}

/// Best solution for one axis: among those within the tolerance of the best cost, the seed
/// picks one.
pub(crate) fn solve(p: &Problem, seed: u64, axis_tag: u64, cfg: &SplitConfig) -> Eval {
    let sols = search(p, seed, axis_tag, cfg);
    let best = sols.iter().map(|s| s.cost).fold(f64::INFINITY, f64::min);
    let mut good: Vec<Eval> = sols
        .into_iter()
        .filter(|s| s.cost <= best + cfg.tolerance.max(0.0))
        .collect();
    let mut rng = Rng::new(seed, mix(axis_tag), 0x5712);
    let i = rng.below(good.len());
    good.swap_remove(i)
}
