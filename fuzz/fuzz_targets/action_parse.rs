//! The action-string parser (`NAME(a, b)`) on arbitrary text.
#![no_main]

use dynaplan_core::prelude::Action;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|text: &str| {
    if let Some(a) = Action::parse(text) {
        assert!(!a.primitive.is_empty());
        let _ = Action::parse(&a.to_string());
    }
});
