//! A bit flipped in the middle of a log (inside a chunk): `replay --verify` names the damaged
//! chunk and fails instead of reporting every hash matching, `export` writes the episodes
//! finished before the damage, and `--resume` re-runs the rest so that its outputs equal the
//! undamaged run's.

use std::path::Path;
use std::process::{Command, Output};

fn dynaplan(args: &[&str], paths: &[&Path]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_dynaplan"));
    c.args(args).args(paths);
    c.output().unwrap()
}

/// (offset, length) of every chunk record's body (MCAP: 8 magic bytes, then records of an
/// opcode byte, a u64 length and the body; chunks are opcode 0x06).
fn chunks(bytes: &[u8]) -> Vec<(usize, usize)> {
    let mut out = vec![];
    let mut at = 8;
    while at + 9 <= bytes.len() {
        let op = bytes[at];
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        if op == 0x06 {
            out.push((at + 9, len));
        }
        if op == 0x02 {
            break;
        }
        at += 9 + len;
    }
    out
}

/// What the chunk whose body is `log[start..start + len]` decodes to (None: it does not
/// decode). Body: start and end time, uncompressed size (u64 each), CRC (u32), compression
/// (u32 length + text), records length (u64), records.
fn chunk_content(log: &[u8], start: usize, len: usize) -> Option<Vec<u8>> {
    let body = &log[start..start + len];
    let clen = u32::from_le_bytes(body[28..32].try_into().unwrap()) as usize;
    let at = 32 + clen;
    let rlen = u64::from_le_bytes(body[at..at + 8].try_into().unwrap()) as usize;
    let records = body.get(at + 8..at + 8 + rlen)?;
    match &body[32..32 + clen] {
        b"zstd" => zstd::stream::decode_all(records).ok(),
        _ => Some(records.to_vec()),
    }
}

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

const SYNTH: [&str; 8] = [
    "synthesize",
    "--stage",
    "1",
    "--episodes",
    "6",
    "--symbolic",
    "--seed",
    "3",
];

#[test]
fn a_log_damaged_mid_file_is_reported_exported_up_to_the_damage_and_resumed() {
    let t = tempfile::tempdir().unwrap();
    let whole = t.path().join("whole");
    let r = dynaplan(&[&SYNTH[..], &["--out"]].concat(), &[&whole]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let log = read(&whole.join("episodes.mcap"));
    let cs = chunks(&log);
    assert!(cs.len() >= 3, "only {} chunks", cs.len());
    let (start, len) = cs[cs.len() / 2];
    let damaged = t.path().join("damaged.mcap");
    // Wherever in the chunk a bit flip changes what the chunk holds (zstd notices some flips
    // itself, the CRC the rest), `replay --verify` names the damage and fails. A few bits of a
    // zstd stream are ignored by the decoder (the chunk decodes to the same bytes): such a flip
    // damages nothing, and the log is still whole.
    let mut damaging = 0;
    for k in 1..8 {
        let mut bad = log.clone();
        bad[start + len * k / 8] ^= 0x10;
        if chunk_content(&bad, start, len) == chunk_content(&log, start, len) {
            continue;
        }
        damaging += 1;
        std::fs::write(&damaged, &bad).unwrap();
        let v = dynaplan(&["replay", "--verify"], &[&damaged]);
        let err = String::from_utf8_lossy(&v.stderr);
        assert_eq!(v.status.code(), Some(1), "flip at {k}/8: {err}");
        assert!(
            err.contains("is damaged") && err.contains("bad chunk at byte"),
            "{err}"
        );
    }
    assert!(
        damaging >= 5,
        "only {damaging} of 7 flips changed the chunk"
    );
    let mut bad = log.clone();
    bad[start + len / 2] ^= 0x10;
    assert_ne!(
        chunk_content(&bad, start, len),
        chunk_content(&log, start, len)
    );
    std::fs::write(&damaged, &bad).unwrap();

    let exported = t.path().join("exported");
    let e = dynaplan(
        &["export"],
        &[Path::new("--from"), &damaged, Path::new("--out"), &exported],
    );
    assert!(e.status.success(), "{}", String::from_utf8_lossy(&e.stderr));
    let all = String::from_utf8(read(&whole.join("trajectories.jsonl"))).unwrap();
    let kept = String::from_utf8(read(&exported.join("trajectories.jsonl"))).unwrap();
    let n = kept.lines().count();
    assert!((1..6).contains(&n), "{n} episodes exported");
    for line in kept.lines() {
        assert!(
            all.lines().any(|l| l == line),
            "an exported episode differs"
        );
    }

    // --resume in a copy of the run's folder whose log is the damaged one.
    let resumed = t.path().join("resumed");
    std::fs::create_dir_all(&resumed).unwrap();
    std::fs::write(resumed.join("episodes.mcap"), &bad).unwrap();
    let r = dynaplan(&[&SYNTH[..], &["--resume", "--out"]].concat(), &[&resumed]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    for f in [
        "trajectories.jsonl",
        "summary.json",
        "sft/messages.jsonl",
        "sft/sharegpt.jsonl",
    ] {
        // messages.jsonl may name its images by absolute path: the folders' own.
        let a = String::from_utf8(read(&whole.join(f))).unwrap();
        let b = String::from_utf8(read(&resumed.join(f)))
            .unwrap()
            .replace(&*resumed.to_string_lossy(), &whole.to_string_lossy());
        assert!(a == b, "{f} differs from the undamaged run");
    }
    let v = dynaplan(&["replay", "--verify"], &[&resumed.join("episodes.mcap")]);
    assert!(v.status.success(), "{}", String::from_utf8_lossy(&v.stderr));
}
