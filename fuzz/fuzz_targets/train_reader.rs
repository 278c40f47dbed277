//! `train`'s sample reader on arbitrary file contents: samples, or an error naming file and line.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|bytes: &[u8]| {
    let dir = std::env::temp_dir().join(format!("dynaplan-fuzz-train-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("messages.jsonl");
    std::fs::write(&path, bytes).unwrap();
    if let Err(e) = dynaplan_learn::data::read_samples(&path) {
        assert!(e.to_string().contains(&path.display().to_string()));
    }
});
