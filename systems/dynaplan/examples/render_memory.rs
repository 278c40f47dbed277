//! Render the memory of episode 0 (combination 0, seed 1) to /tmp and time it.
//!
//! `cargo run --release -p dynaplan --example render_memory [iterations]`

use dynaplan_memory::{MemoryOptions, build, egocentric_png, scene_graph, semantic_map_png};
use std::time::Instant;

fn main() {
    let lib = dynaplan::load_library(&dynaplan::default_assets()).expect("assets");
    let spawn = dynaplan::runner::prepare_episode(&lib, &[0], 1, 0).expect("episode");
    let (es, st) = (&*spawn.data, &spawn.init);
    let iters: u32 = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(200);

    std::fs::write("/tmp/dynaplan_map.png", semantic_map_png(es, st, 224)).expect("write map");
    std::fs::write("/tmp/dynaplan_view.png", egocentric_png(es, st, 224, 224)).expect("write view");
    if std::env::var_os("DYNAPLAN_MEMORY_ZOOM").is_some() {
        // Nearest-neighbour enlargements for looking at the pictures.
        let zoom = |img: &dynaplan_memory::RgbImage, k: u32| {
            let mut out = dynaplan_memory::RgbImage::new(img.width * k, img.height * k, [0; 3]);
            for y in 0..out.height {
                for x in 0..out.width {
                    out.put(x as i32, y as i32, img.get(x / k, y / k));
                }
            }
            out.to_png()
        };
        let map = dynaplan_memory::semantic_map_image(es, st, 224);
        let view = dynaplan_memory::egocentric_image(es, st, 224, 224);
        std::fs::write("/tmp/dynaplan_map_x3.png", zoom(&map, 3)).expect("write");
        std::fs::write("/tmp/dynaplan_view_x3.png", zoom(&view, 3)).expect("write");
        println!("robot {:?}", st.robot);
        // A busier state: facing the open fridge with the rag in hand, the stove on.
        let mut busy = st.clone();
        let find = |syn: &str| es.objs.iter().position(|o| o.synset == syn).unwrap();
        let fridge = find("electric_refrigerator.n.01");
        let stove = find("stove.n.01");
        busy.robot.x = 1.9;
        busy.robot.y = 2.6;
        busy.robot.yaw = 2.7;
        busy.objs[fridge].state.flags |= dynaplan_core::state::flags::OPEN;
        busy.objs[stove].state.flags |= dynaplan_core::state::flags::TOGGLED_ON;
        if let Some(m) = es
            .objs
            .iter()
            .position(|o| o.kind == dynaplan_core::world::ObjKind::Movable)
        {
            busy.robot.held = Some(m as u16);
            let p = dynaplan_core::state::hand_point(&busy.robot, &es.robot);
            busy.objs[m].pose = dynaplan_core::geom::Pose::at(p.x, p.y, p.z);
        }
        let map = dynaplan_memory::semantic_map_image(es, &busy, 224);
        let view = dynaplan_memory::egocentric_image(es, &busy, 224, 224);
        std::fs::write("/tmp/dynaplan_map_busy_x3.png", zoom(&map, 3)).expect("write");
        std::fs::write("/tmp/dynaplan_view_busy_x3.png", zoom(&view, 3)).expect("write");
        let small = dynaplan_memory::egocentric_image(es, &busy, 56, 56);
        std::fs::write("/tmp/dynaplan_view_busy56_x6.png", zoom(&small, 6)).expect("write");
    } else {
        println!(
            "{}",
            serde_json::to_string_pretty(&scene_graph(es, st)).expect("json")
        );
    }

    let time = |label: &str, f: &dyn Fn() -> usize| {
        let t = Instant::now();
        let mut bytes = 0;
        for _ in 0..iters {
            bytes += f();
        }
        let per = t.elapsed().as_secs_f64() * 1e3 / iters as f64;
        println!(
            "{label}: {per:.3} ms/step ({} bytes)",
            bytes / iters as usize
        );
    };
    time("semantic map 224", &|| semantic_map_png(es, st, 224).len());
    time("egocentric 224x224", &|| {
        egocentric_png(es, st, 224, 224).len()
    });
    time("  of which map raster", &|| {
        dynaplan_memory::semantic_map_image(es, st, 224).data.len()
    });
    time("  of which view raster", &|| {
        dynaplan_memory::egocentric_image(es, st, 224, 224)
            .data
            .len()
    });
    time("scene graph", &|| scene_graph(es, st).to_string().len());
    let opts = MemoryOptions::default();
    time("build (all on)", &|| {
        let m = build(es, st, &opts);
        m.semantic_map.map_or(0, |b| b.len()) + m.egocentric.map_or(0, |b| b.len())
    });
}
