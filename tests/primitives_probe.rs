use dynaplan_core::prelude::*;
#[test]
fn probe() {
    let lib = dynaplan::load_library(&dynaplan::default_assets()).unwrap();
    println!("reach {} arms {:?} hold {:?}", lib.robot.max_horizontal_reach(), lib.robot.arms, lib.robot.hand_hold);
    for (ci, c) in lib.combos.iter().enumerate() {
        let sp = dynaplan::runner::prepare_episode(&lib, &[ci], 0, 0).unwrap();
        let es = &sp.data;
        println!("== combo {ci} task {} subs {:?} {:?} robot {:?}", lib.tasks[c.task].name, es.substances, es.substance_names, sp.init.robot);
        for (n, &o) in &es.by_name {
            let a = sp.init.aabb(es, o);
            println!("  {n} {:?} {:?} min {:?} max {:?} st {:?}", o, es.objs[o as usize].kind, a.min.as_slice(), a.max.as_slice(), sp.init.st(o));
        }
        let mut comps = std::collections::BTreeMap::new();
        for c in &es.nav.comp { if *c != u32::MAX { *comps.entry(*c).or_insert(0) += 1; } }
        println!("  comps {:?}", comps);
    }
}
