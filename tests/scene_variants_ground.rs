//! Seeded scene variants turn one template into many scenes: furniture moves (groups
//! together, inside rooms), clutter appears on surfaces, every variant grounds the task with
//! its `:init` verified, and the oracle solves it; the same variant id gives the same scene.

mod support;
use dynaplan::runner::ground_variant;
use dynaplan_core::prelude::*;
use dynaplan_core::variant::{SceneVariation, check_layout, scene_nav, variant_id};
use std::collections::BTreeSet;
use support::*;

const VARIATION: SceneVariation = SceneVariation {
    jitter: 0.3,
    clutter: 4,
};

/// One combination per scene template.
fn one_combo_per_scene(lib: &Library) -> Vec<usize> {
    (0..lib.scenes.len())
        .map(|s| {
            lib.combos
                .iter()
                .position(|c| c.scene == s)
                .unwrap_or_else(|| panic!("scene {} has no combination", lib.scenes[s].name))
        })
        .collect()
}

#[test]
fn every_template_yields_distinct_valid_variants() {
    let lib = lib();
    let reg = {
        let mut r = PrimitiveRegistry::default();
        dynaplan_skills::primitives::register_builtins(&mut r);
        r
    };
    for ci in one_combo_per_scene(&lib) {
        let c = &lib.combos[ci];
        let template = &lib.scenes[c.scene];
        let mut layouts = BTreeSet::new();
        let mut clutter_seen = 0;
        for seed in 1..=4u64 {
            let (es, st) = ground_variant(&lib, ci, seed, 0, &VARIATION)
                .unwrap_or_else(|e| panic!("{} seed {seed}: {e}", template.name));
            assert_eq!(es.scene.variant, Some(variant_id(seed, 0)));
            assert_eq!(es.scene.name, template.name);
            // Furniture stays in its room and within the jitter bound.
            for (f, t) in es.scene.fixtures.iter().zip(&template.fixtures) {
                assert_eq!(f.room, t.room);
                assert!(
                    (f.at.0 - t.at.0).abs() <= 0.3 + 1e-4,
                    "{} moved too far",
                    f.synset
                );
                assert!(
                    (f.at.1 - t.at.1).abs() <= 0.3 + 1e-4,
                    "{} moved too far",
                    f.synset
                );
                let r = es.scene.rooms.iter().find(|r| r.name == f.room).unwrap();
                let inside =
                    |lo: f32, hi: f32, c: f32, h: f32| c - h >= lo - 0.06 && c + h <= hi + 0.06;
                assert!(
                    inside(r.min.0, r.max.0, f.at.0, f.size.0 / 2.0),
                    "{} leaves {}",
                    f.synset,
                    r.name
                );
                assert!(
                    inside(r.min.1, r.max.1, f.at.1, f.size.1 / 2.0),
                    "{} leaves {}",
                    f.synset,
                    r.name
                );
            }
            check_layout(&es.scene, &scene_nav(&es.scene, &es.robot), &es.robot)
                .unwrap_or_else(|e| panic!("{} seed {seed}: {e}", template.name));
            layouts.insert(format!("{:?}", es.scene.fixtures));
            // Clutter: movables no task names, resting on a fixture, reachable, nameable.
            for (i, o) in es.objs.iter().enumerate() {
                if o.kind != ObjKind::Movable || o.task_object {
                    continue;
                }
                clutter_seen += 1;
                let id = i as ObjId;
                assert_eq!(es.by_name.get(&o.name), Some(&id));
                assert!(
                    !es.task
                        .problem
                        .objects
                        .iter()
                        .any(|t| t.category == o.synset),
                    "clutter of a task category: {}",
                    o.name
                );
                let support = st.support_of(&es, id);
                assert!(
                    support.is_some_and(|s| es.objs[s as usize].kind == ObjKind::Fixture),
                    "{} does not rest on furniture",
                    o.name
                );
            }
            // The task is still solvable.
            let plan = dynaplan_agents::oracle::plan(&reg, &es, &st, Default::default());
            assert!(
                plan.is_some(),
                "{} seed {seed}: the oracle found no plan",
                template.name
            );
            // Same id, same scene and episode.
            let (es2, st2) = ground_variant(&lib, ci, seed, 0, &VARIATION).unwrap();
            assert_eq!(es2.scene, es.scene);
            assert_eq!(st2, st);
        }
        assert!(
            layouts.len() >= 2,
            "{}: the layout never changed",
            template.name
        );
        assert!(clutter_seen > 0, "{}: no clutter was placed", template.name);
    }
}
