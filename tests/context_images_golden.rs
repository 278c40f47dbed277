//! Planner contexts of every combination stay what they were: the context JSON byte for byte,
//! and the decoded pixels of the semantic map and the first-person view, against digests
//! recorded from the renderer before its speed-ups (tests/fixtures/context_golden.txt).
//!
//! Per combination (seed 0, episode 0) a set of states exercises the renderers: the initial
//! state in room (the observed mode of the time the digests were recorded) and in full mode (as `dynaplan bench` builds it), the robot in every room
//! at two headings, a memory that has looked in two rooms (stale entries, never-seen objects),
//! fixtures opened and switched on with a movable held, and non-default image sizes.
//!
//! The PNG bytes are checked too (`png_bytes_are_unchanged`): the encoder settings are part of
//! the SFT files' bytes.
//!
//! `DYNAPLAN_BLESS_GOLDEN=1` rewrites the file from the current code (only when the images are
//! meant to change, said so in docs/performance.md).

use dynaplan_agents::context::{MemoryConfig, Observability, build_context_from};
use dynaplan_core::state::{ObjId, SimState, flags};
use dynaplan_core::world::{EpisodeStatic, ObjKind};
use dynaplan_memory::ObservationMemory;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::PathBuf;
use xxhash_rust::xxh3::xxh3_64;

fn golden_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/context_golden.txt")
}

fn decode(bytes: &[u8]) -> (u32, u32, Vec<u8>) {
    let mut r = png::Decoder::new(std::io::Cursor::new(bytes))
        .read_info()
        .expect("PNG header");
    let mut buf = vec![0; r.output_buffer_size().expect("size")];
    let info = r.next_frame(&mut buf).expect("PNG frame");
    assert_eq!(info.color_type, png::ColorType::Rgb);
    assert_eq!(info.bit_depth, png::BitDepth::Eight);
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

/// Digests of one state's context: (pixels+JSON line, PNG bytes line, PNG sizes).
struct Digest {
    pixels: String,
    bytes: String,
    png_len: usize,
}

fn pixel_digest(png: &[u8]) -> String {
    let (w, h, px) = decode(png);
    format!("{w}x{h}:{:016x}", xxh3_64(&px))
}

fn digest(json: Option<&serde_json::Value>, map: &[u8], view: &[u8]) -> Digest {
    let j = json.map_or("-".to_string(), |j| {
        format!(
            "{:016x}",
            xxh3_64(serde_json::to_string(j).unwrap().as_bytes())
        )
    });
    Digest {
        pixels: format!(
            "json={j} map={} view={}",
            pixel_digest(map),
            pixel_digest(view)
        ),
        bytes: format!("map={:016x} view={:016x}", xxh3_64(map), xxh3_64(view)),
        png_len: map.len() + view.len(),
    }
}

fn room_centre(es: &EpisodeStatic, r: usize) -> (f32, f32) {
    let r = &es.scene.rooms[r];
    ((r.min.0 + r.max.0) / 2.0, (r.min.1 + r.max.1) / 2.0)
}

/// Every state of one combination, by variant name.
fn variants(es: &EpisodeStatic, init: &SimState) -> Vec<(String, Digest)> {
    let mut out = vec![];
    // The digests were recorded when `observed` saw by the room rule (now `room`), whose
    // contexts and images are unchanged; the camera's are pinned by tests/observability_room.rs
    // and the sight unit tests.
    let observed = MemoryConfig {
        observability: Observability::Room,
        ..MemoryConfig::default()
    };
    let full = MemoryConfig {
        observability: Observability::Full,
        ..MemoryConfig::default()
    };
    // As the bench builds it.
    for (name, cfg) in [("init_observed", &observed), ("init_full", &full)] {
        let c = dynaplan_agents::context::context_with_images(es, init, &[], cfg);
        out.push((
            name.to_string(),
            digest(
                Some(&c.json),
                c.semantic_map.as_deref().unwrap(),
                c.egocentric.as_deref().unwrap(),
            ),
        ));
    }
    // The robot in every room, at two headings, looking afresh; and a memory that looked first
    // at the start and then here (stale and never-seen entries).
    for r in 0..es.scene.rooms.len() {
        for (k, yaw) in [0.4f32 + r as f32 * 1.3, 3.5 + r as f32 * 0.7]
            .into_iter()
            .enumerate()
        {
            let mut st = init.clone();
            (st.robot.x, st.robot.y) = room_centre(es, r);
            st.robot.yaw = yaw;
            let c = dynaplan_agents::context::context_with_images(es, &st, &[], &observed);
            out.push((
                format!("room{r}_yaw{k}"),
                digest(
                    Some(&c.json),
                    c.semantic_map.as_deref().unwrap(),
                    c.egocentric.as_deref().unwrap(),
                ),
            ));
            if k == 0 {
                let mut mem = ObservationMemory::observed(es, init, 0);
                mem.observe(es, &st, 1);
                let json = build_context_from(es, &st, Some(&mem), &[], &observed);
                let map = dynaplan_memory::observed_semantic_map_png(es, &st, &mem, 224);
                let view = dynaplan_memory::egocentric_png(es, &st, 224, 224);
                out.push((format!("room{r}_memory"), digest(Some(&json), &map, &view)));
            }
        }
    }
    // Fixtures opened and switched on, the first movable held, the robot near a room corner
    // looking diagonally across it.
    let mut st = init.clone();
    for (o, s) in es.objs.iter().enumerate() {
        if s.abilities.openable {
            st.st_mut(o as ObjId).set(flags::OPEN, true);
        }
        if s.abilities.toggleable {
            st.st_mut(o as ObjId).set(flags::TOGGLED_ON, true);
        }
    }
    st.robot.held = es
        .objs
        .iter()
        .position(|s| s.kind == ObjKind::Movable)
        .map(|o| o as ObjId);
    let r0 = &es.scene.rooms[0];
    st.robot.x = r0.min.0 + 0.35;
    st.robot.y = r0.min.1 + 0.35;
    st.robot.yaw = std::f32::consts::FRAC_PI_4;
    let c = dynaplan_agents::context::context_with_images(es, &st, &[], &full);
    out.push((
        "states_full".to_string(),
        digest(
            Some(&c.json),
            c.semantic_map.as_deref().unwrap(),
            c.egocentric.as_deref().unwrap(),
        ),
    ));
    // Other sizes.
    let map = dynaplan_memory::semantic_map_png(es, &st, 100);
    let view = dynaplan_memory::egocentric_png(es, &st, 97, 61);
    out.push(("sizes".to_string(), digest(None, &map, &view)));
    let map = dynaplan_memory::semantic_map_png(es, init, 57);
    let view = dynaplan_memory::egocentric_png(es, init, 56, 56);
    out.push(("sizes_small".to_string(), digest(None, &map, &view)));
    out
}

/// (key, pixels line, bytes line) per state.
type Rows = Vec<(String, String, String)>;
/// key -> (pixels line, bytes line).
type Golden = BTreeMap<String, (String, String)>;

/// (key, pixels line, bytes line) of every combination's variants, and the total PNG bytes.
fn current() -> (Rows, usize) {
    let lib = dynaplan::load_library(&dynaplan::default_assets()).expect("assets");
    let mut rows = vec![];
    let mut total = 0;
    for ci in 0..lib.combos.len() {
        let Ok(s) = dynaplan::runner::prepare_episode(&lib, &[ci], 0, 0) else {
            continue;
        };
        let c = &lib.combos[ci];
        let label = format!(
            "{ci}/{}/{}",
            lib.tasks[c.task].name, lib.scenes[c.scene].name
        );
        for (v, d) in variants(&s.data, &s.init) {
            total += d.png_len;
            rows.push((format!("{label}/{v}"), d.pixels, d.bytes));
        }
    }
    (rows, total)
}

fn golden() -> Golden {
    let text = std::fs::read_to_string(golden_path()).unwrap_or_else(|e| {
        panic!(
            "{}: {e} (record it with DYNAPLAN_BLESS_GOLDEN=1)",
            golden_path().display()
        )
    });
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .enumerate()
        .map(|(n, l)| {
            let f: Vec<&str> = l.split('\t').collect();
            assert_eq!(
                f.len(),
                3,
                "{}:{}: expected `key<TAB>pixels<TAB>bytes`",
                golden_path().display(),
                n + 1
            );
            (f[0].to_string(), (f[1].to_string(), f[2].to_string()))
        })
        .collect()
}

fn bless_or_load() -> (Rows, Golden) {
    let (rows, total) = current();
    if std::env::var("DYNAPLAN_BLESS_GOLDEN").as_deref() == Ok("1") {
        let mut s = String::from(
            "# Context digests per combination/variant: xxh3 of the compact context JSON and of the\n\
             # decoded RGB8 pixels (WxH:digest), then of the PNG bytes. See tests/context_images_golden.rs.\n",
        );
        for (k, p, b) in &rows {
            writeln!(s, "{k}\t{p}\t{b}").unwrap();
        }
        writeln!(s, "# total PNG bytes: {total}").unwrap();
        std::fs::write(golden_path(), s).unwrap();
    }
    println!("{} states, {total} PNG bytes in all", rows.len());
    (rows, golden())
}

#[test]
fn pixels_and_json_are_unchanged_for_every_combination() {
    let (rows, gold) = bless_or_load();
    assert!(rows.len() > 1000, "{} states", rows.len());
    assert_eq!(
        rows.len(),
        gold.len(),
        "the golden file lists another set of states (combinations changed?)"
    );
    let mut bad = vec![];
    for (k, p, _) in &rows {
        match gold.get(k) {
            None => bad.push(format!("{k}: not in the golden file")),
            Some((gp, _)) if gp != p => bad.push(format!("{k}: {p}\n   expected {gp}")),
            _ => {}
        }
    }
    assert!(
        bad.is_empty(),
        "{} states differ:\n{}",
        bad.len(),
        bad.join("\n")
    );
}

#[test]
fn png_bytes_are_unchanged() {
    let (rows, gold) = bless_or_load();
    let bad: Vec<&String> = rows
        .iter()
        .filter(|(k, _, b)| gold.get(k).is_none_or(|(_, gb)| gb != b))
        .map(|(k, _, _)| k)
        .collect();
    assert!(
        bad.is_empty(),
        "{} states differ, first {:?}",
        bad.len(),
        bad.first()
    );
}
