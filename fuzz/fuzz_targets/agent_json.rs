//! Agent-JSON extraction on arbitrary model output.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|text: &str| {
    if let Ok(v) = dynaplan_llm::extract_json_object(text) {
        assert!(v.is_object());
    }
    let _ = dynaplan_llm::reasoning_block(text);
});
