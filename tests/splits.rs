//! Task-scene splits are a pure function of the seed and the combination list, every held-out
//! regime's definition holds against the train set, no training combination touches an unseen
//! scene or task, and the counts land near the paper's 73 / 10 / 21 proportions. The library is
//! described synthetically (task, family, scene triples) so the tests do not depend on the
//! bundled assets.

use dynaplan::splits::{
    ComboKey, Regime, Split, SplitConfig, Splits, TaskAxis, read_splits, split_combos, write_splits,
};
use std::collections::BTreeSet;

/// `tasks` tasks in families of `per_family`, each combined with 1..=max_scenes of `scenes`
/// scenes (a fixed pseudo-random pattern).
fn synthetic(tasks: usize, per_family: usize, scenes: usize, max_scenes: usize) -> Vec<ComboKey> {
    let mut v = vec![];
    for t in 0..tasks {
        let k = 1 + (t * 7 + 3) % max_scenes;
        let mut chosen = BTreeSet::new();
        let mut s = (t * 5 + 1) % scenes;
        while chosen.len() < k.min(scenes) {
            if chosen.insert(s) {
                s = (s + 3 + t % 4) % scenes;
            } else {
                s = (s + 1) % scenes;
            }
        }
        for s in chosen {
            v.push(ComboKey::new(
                &format!("task_{t:02}"),
                &format!("family_{}", t / per_family),
                &format!("scene_{s:02}"),
            ));
        }
    }
    v
}

/// The paper's size: 104 combinations.
fn paper_sized() -> Vec<ComboKey> {
    let v = synthetic(41, 3, 12, 4);
    assert_eq!(v.len(), 104, "fixture size");
    v
}

/// Independent check of the definitions (not `Splits::check`).
fn assert_definitions(keys: &[ComboKey], s: &Splits) {
    assert_eq!(s.combos.len(), keys.len());
    let unit = |c: &dynaplan::splits::SplitCombo| match s.task_axis {
        TaskAxis::Task => c.task.clone(),
        _ => c.family.clone(),
    };
    let train: Vec<_> = s
        .combos
        .iter()
        .filter(|c| c.split == Split::Train)
        .collect();
    let seen_units: BTreeSet<String> = train.iter().map(|c| unit(c)).collect();
    let seen_scenes: BTreeSet<String> = train.iter().map(|c| c.scene.clone()).collect();
    let seen_tasks: BTreeSet<String> = train.iter().map(|c| c.task.clone()).collect();
    for (i, c) in s.combos.iter().enumerate() {
        assert_eq!(c.combo, i);
        assert_eq!(
            (&c.task, &c.family, &c.scene),
            (&keys[i].task, &keys[i].family, &keys[i].scene)
        );
        assert_eq!(c.split == Split::Train, c.regime == Regime::Train, "{c:?}");
        let u = seen_units.contains(&unit(c));
        let sc = seen_scenes.contains(&c.scene);
        match c.regime {
            Regime::Train => {}
            Regime::Iid => {
                assert!(u && sc, "{c:?}");
                assert!(
                    seen_tasks.contains(&c.task),
                    "IID keeps the exact task seen"
                );
            }
            Regime::CgScene => assert!(u && !sc, "{c:?}"),
            Regime::CgTask => assert!(!u && sc, "{c:?}"),
            Regime::Ood => assert!(!u && !sc, "{c:?}"),
        }
    }
    // No training combination shares an unseen scene or task with a CG / OOD combination.
    for c in s
        .combos
        .iter()
        .filter(|c| matches!(c.regime, Regime::CgScene | Regime::CgTask | Regime::Ood))
    {
        for t in &train {
            if matches!(c.regime, Regime::CgScene | Regime::Ood) {
                assert_ne!(
                    t.scene, c.scene,
                    "train {t:?} shares the unseen scene of {c:?}"
                );
            }
            if matches!(c.regime, Regime::CgTask | Regime::Ood) {
                assert_ne!(
                    unit(t),
                    unit(c),
                    "train {t:?} shares the unseen task of {c:?}"
                );
                assert_ne!(t.task, c.task);
            }
        }
    }
    for sc in &s.held_out_scenes {
        assert!(!seen_scenes.contains(sc));
    }
    for u in &s.held_out_tasks {
        assert!(!seen_units.contains(u));
    }
    s.check().unwrap();
    let n = |f: &dyn Fn(&dynaplan::splits::SplitCombo) -> bool| {
        s.combos.iter().filter(|c| f(c)).count()
    };
    assert_eq!(s.counts.train, n(&|c| c.split == Split::Train));
    assert_eq!(s.counts.val, n(&|c| c.split == Split::Val));
    assert_eq!(s.counts.test, n(&|c| c.split == Split::Test));
    assert_eq!(s.counts.iid, n(&|c| c.regime == Regime::Iid));
    assert_eq!(s.counts.cg_scene, n(&|c| c.regime == Regime::CgScene));
    assert_eq!(s.counts.cg_task, n(&|c| c.regime == Regime::CgTask));
    assert_eq!(s.counts.ood, n(&|c| c.regime == Regime::Ood));
}

#[test]
fn deterministic_from_the_seed() {
    let keys = paper_sized();
    let cfg = SplitConfig::default();
    let a = split_combos(&keys, 7, &cfg);
    let b = split_combos(&keys, 7, &cfg);
    assert_eq!(a, b);
    assert_eq!(
        serde_json::to_string(&a).unwrap(),
        serde_json::to_string(&b).unwrap()
    );
}

#[test]
fn different_seeds_differ() {
    let keys = paper_sized();
    let cfg = SplitConfig::default();
    let a = split_combos(&keys, 1, &cfg);
    let b = split_combos(&keys, 2, &cfg);
    let assign = |s: &Splits| -> Vec<Split> { s.combos.iter().map(|c| c.split).collect() };
    assert_ne!(assign(&a), assign(&b));
    // Many seeds give many splits.
    let distinct: BTreeSet<Vec<Split>> = (0..8)
        .map(|seed| assign(&split_combos(&keys, seed, &cfg)))
        .collect();
    assert!(distinct.len() >= 6, "{} distinct of 8", distinct.len());
}

#[test]
fn regime_definitions_hold_for_many_shapes_and_seeds() {
    let shapes = [
        paper_sized(),
        synthetic(40, 4, 10, 3),
        synthetic(40, 1, 10, 5),
        synthetic(12, 3, 4, 2),
        synthetic(5, 1, 1, 1),
        synthetic(3, 3, 2, 2),
        synthetic(1, 1, 1, 1),
        synthetic(60, 20, 15, 6),
    ];
    for keys in &shapes {
        for axis in [TaskAxis::Auto, TaskAxis::Family, TaskAxis::Task] {
            for seed in 0..3 {
                let cfg = SplitConfig {
                    task_axis: axis,
                    ..Default::default()
                };
                let s = split_combos(keys, seed, &cfg);
                assert_definitions(keys, &s);
                assert!(s.counts.train >= 1, "train is never empty");
                if axis != TaskAxis::Auto {
                    assert_eq!(s.task_axis, axis);
                } else {
                    assert_ne!(s.task_axis, TaskAxis::Auto);
                }
            }
        }
    }
    assert_definitions(&[], &split_combos(&[], 0, &SplitConfig::default()));
}

#[test]
fn paper_sized_library_lands_near_73_10_21() {
    let keys = paper_sized();
    for seed in 0..4 {
        let s = split_combos(&keys, seed, &SplitConfig::default());
        assert_definitions(&keys, &s);
        let c = &s.counts;
        assert!((66..=80).contains(&c.train), "{}", s.summary());
        assert!((6..=14).contains(&c.val), "{}", s.summary());
        assert!((15..=27).contains(&c.test), "{}", s.summary());
        // Every regime is represented, near the paper's 8 / 7 / 13 / 3.
        for (got, want) in [(c.iid, 8), (c.cg_scene, 7), (c.cg_task, 13), (c.ood, 3)] {
            assert!(got >= 1 && got.abs_diff(want) <= 4, "{}", s.summary());
        }
    }
}

#[test]
fn family_axis_holds_out_whole_families() {
    let keys = synthetic(40, 4, 10, 3);
    let cfg = SplitConfig {
        task_axis: TaskAxis::Family,
        ..Default::default()
    };
    let s = split_combos(&keys, 3, &cfg);
    assert!(!s.held_out_tasks.is_empty(), "{}", s.summary());
    for f in &s.held_out_tasks {
        assert!(f.starts_with("family_"));
        assert!(
            s.combos
                .iter()
                .filter(|c| &c.family == f)
                .all(|c| c.split != Split::Train)
        );
    }
}

#[test]
fn cg_task_holds_out_several_families_when_the_library_allows() {
    // One big family whose combinations alone match the CG-Task target, and many small ones:
    // holding out the big one would meet the counts with a single unseen family.
    let mut keys = synthetic(36, 3, 10, 3);
    for t in 0..9 {
        for s in 0..3 {
            keys.push(ComboKey::new(
                &format!("big_{t}"),
                "family_big",
                &format!("scene_{:02}", (t + s * 3) % 10),
            ));
        }
    }
    for seed in 0..3 {
        let cfg = SplitConfig {
            task_axis: TaskAxis::Family,
            ..Default::default()
        };
        let s = split_combos(&keys, seed, &cfg);
        assert_definitions(&keys, &s);
        assert!(s.held_out_tasks.len() >= 3, "{}", s.summary());
        assert!(s.counts.cg_task >= 3, "{}", s.summary());
    }
    // Asking for one unit only is allowed (and then one may be all it holds out).
    let cfg = SplitConfig {
        task_axis: TaskAxis::Family,
        min_held_out_units: 1,
        ..Default::default()
    };
    assert!(!split_combos(&keys, 0, &cfg).held_out_tasks.is_empty());
}

#[test]
fn one_family_library_falls_back_to_the_task_axis() {
    // Every task in one family: holding the family out would empty train.
    let keys: Vec<ComboKey> = synthetic(30, 30, 8, 4);
    let s = split_combos(&keys, 0, &SplitConfig::default());
    assert_eq!(s.task_axis, TaskAxis::Task, "{}", s.summary());
    assert!(s.counts.cg_task >= 1, "{}", s.summary());
    assert_definitions(&keys, &s);
}

#[test]
fn written_as_json_with_every_combo() {
    let keys = synthetic(12, 3, 4, 2);
    let s = split_combos(&keys, 5, &SplitConfig::default());
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sub/splits.json");
    write_splits(&s, &path).unwrap();
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let combos = v["combos"].as_array().unwrap();
    assert_eq!(combos.len(), keys.len());
    for c in combos {
        for k in ["task", "scene", "split", "regime"] {
            assert!(c[k].is_string(), "{k} in {c}");
        }
        assert!(["train", "val", "test"].contains(&c["split"].as_str().unwrap()));
        assert!(
            ["train", "IID", "CG-Scene", "CG-Task", "OOD"].contains(&c["regime"].as_str().unwrap())
        );
    }
    assert_eq!(v["seed"], 5);
    assert_eq!(read_splits(&path).unwrap(), s);
}

/// `cargo test --test splits -- --ignored --nocapture`: the split of the bundled library.
#[test]
#[ignore = "depends on the bundled assets, which change; prints the counts"]
fn report_bundled_library() {
    let lib = dynaplan::load_library(&dynaplan::default_assets()).unwrap();
    for seed in 0..3 {
        let s = dynaplan::splits::make_splits(&lib, seed, &SplitConfig::default());
        s.check().unwrap();
        println!("seed {seed}: {}", s.summary());
    }
    for axis in [TaskAxis::Family, TaskAxis::Task] {
        let cfg = SplitConfig {
            task_axis: axis,
            ..Default::default()
        };
        let s = dynaplan::splits::make_splits(&lib, 0, &cfg);
        s.check().unwrap();
        println!("seed 0, {axis:?} axis: {}", s.summary());
    }
}
