//! Property test (proptest): the action-string parser (`Action::parse`, what planners' and
//! imported plans' `NAME(a, b)` go through) never panics on any text, and the actions it
//! accepts are well formed; a generated action round-trips through its display form.

use dynaplan_core::prelude::Action;
use proptest::prelude::*;

fn ident() -> impl Strategy<Value = String> {
    "[a-z][a-z0-9_.]{0,20}"
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn any_text_parses_or_is_refused(text in "\\PC{0,200}") {
        if let Some(a) = Action::parse(&text) {
            prop_assert!(!a.primitive.is_empty());
            prop_assert!(a.primitive.chars().all(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || c == '_'));
            prop_assert!(a.args.iter().all(|x| !x.contains(',')));
        }
    }

    #[test]
    fn call_shaped_text_never_panics(
        name in "[A-Za-z_]{0,12}",
        inner in "[ a-z0-9_.,'\"()]{0,60}",
        pad in "[ \t]{0,3}",
    ) {
        let text = format!("{pad}{name}({inner}){pad}");
        let _ = Action::parse(&text);
        let _ = Action::parse(&text[..text.len() / 2]);
    }

    #[test]
    fn generated_actions_round_trip(name in "[A-Z][A-Z_]{0,15}", args in prop::collection::vec(ident(), 0..4)) {
        let a = Action { primitive: name, args };
        prop_assert_eq!(Action::parse(&a.to_string()), Some(a));
    }
}
