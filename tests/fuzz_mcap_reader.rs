//! Property test (proptest): the MCAP log reader never panics, aborts or allocates beyond the
//! file on a damaged log. A real log of a short run is damaged by byte flips (also in chunk
//! headers), cuts and spliced bytes, then read strictly, tolerantly and for resume.

use dynaplan::runner::{PlannerKind, RunConfig, run};
use dynaplan_core::prelude::*;
use proptest::prelude::*;

fn log_bytes() -> &'static [u8] {
    static LOG: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
    LOG.get_or_init(|| {
        let d = tempfile::tempdir().unwrap();
        let lib = dynaplan::load_library(&dynaplan::default_assets()).unwrap();
        let path = d.path().join("episodes.mcap");
        let cfg = RunConfig {
            planner: PlannerKind::Oracle,
            episodes: 2,
            mode: ExecMode::Symbolic,
            record: Some(path.clone()),
            ..Default::default()
        }
        .with_spec("run", None);
        run(&lib, &cfg, |_| {}).unwrap();
        std::fs::read(path).unwrap()
    })
}

/// Offsets of every record's opcode and of the first 40 bytes of each chunk body (its header).
fn header_offsets(b: &[u8]) -> Vec<usize> {
    let mut v = vec![];
    let mut at = 8;
    while at + 9 <= b.len() {
        v.push(at);
        let len = u64::from_le_bytes(b[at + 1..at + 9].try_into().unwrap()) as usize;
        if b[at] == 0x06 {
            v.extend((at + 1..at + 49).filter(|&i| i < b.len()));
        }
        at = at.saturating_add(9).saturating_add(len);
    }
    v
}

fn read_all_ways(bytes: &[u8]) {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("damaged.mcap");
    std::fs::write(&p, bytes).unwrap();
    let _ = dynaplan_record::read_log(&p);
    if let Ok(log) = dynaplan_record::read_log_partial(&p) {
        assert!(log.valid_bytes <= bytes.len() as u64);
    }
    let _ = dynaplan_record::finished_episodes(&p);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn flipped_bytes_anywhere(flips in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..6)) {
        let mut b = log_bytes().to_vec();
        for (i, x) in flips {
            let i = i.index(b.len());
            b[i] ^= x | 1;
        }
        read_all_ways(&b);
    }

    #[test]
    fn flipped_bytes_in_record_and_chunk_headers(flips in prop::collection::vec((any::<prop::sample::Index>(), 0u32..8), 1..4)) {
        let mut b = log_bytes().to_vec();
        let offsets = header_offsets(&b);
        for (i, bit) in flips {
            let at = *i.get(&offsets);
            b[at] ^= 1 << bit;
        }
        read_all_ways(&b);
    }

    #[test]
    fn cut_and_spliced(cut in any::<prop::sample::Index>(), junk in prop::collection::vec(any::<u8>(), 0..64), at in any::<prop::sample::Index>()) {
        let src = log_bytes();
        let mut b = src[..cut.index(src.len() + 1)].to_vec();
        let i = at.index(b.len() + 1);
        b.splice(i..i, junk);
        read_all_ways(&b);
    }
}
