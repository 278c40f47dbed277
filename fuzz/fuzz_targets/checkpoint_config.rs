//! The checkpoint loader on an arbitrary `config.json` (and `vocab.json`) beside an empty
//! weights file: it refuses, never panics, and allocates nothing the tensors do not justify.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|input: (&[u8], &[u8])| {
    let dir = std::env::temp_dir().join(format!("dynaplan-fuzz-ckpt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("config.json"), input.0).unwrap();
    std::fs::write(dir.join("vocab.json"), input.1).unwrap();
    std::fs::write(dir.join("model.safetensors"), b"").unwrap();
    assert!(dynaplan_learn::Policy::load(&dir).is_err());
});
