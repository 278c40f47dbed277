//! The MCAP log reader (strict, tolerant and resume) on arbitrary bytes. Seed the corpus with
//! real logs (`episodes.mcap` of a short run) so the fuzzer starts from valid structure.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = std::env::temp_dir().join(format!("dynaplan-fuzz-{}.mcap", std::process::id()));
    if std::fs::write(&path, data).is_err() {
        return;
    }
    let _ = dynaplan_record::read_log(&path);
    if let Ok(log) = dynaplan_record::read_log_partial(&path) {
        assert!(log.valid_bytes <= data.len() as u64);
    }
    let _ = dynaplan_record::finished_episodes(&path);
});
