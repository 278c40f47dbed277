//! Property test (proptest): agent-JSON extraction (`dynaplan_llm::extract_json_object`) and
//! the planner's reply parser (`openai::parse_reply`, on a real grounded episode) never panic
//! on any model output; a JSON object wrapped in prose, code fences or a think block is found.

use dynaplan_agents::openai::{TRUNCATED_PREFIX, parse_reply};
use dynaplan_llm::extract_json_object;
use proptest::prelude::*;
use serde_json::{Value, json};

type Static = std::sync::Arc<dynaplan_core::prelude::EpisodeStatic>;

fn episode() -> &'static dynaplan_core::prelude::EpisodeStatic {
    static ES: std::sync::OnceLock<Static> = std::sync::OnceLock::new();
    ES.get_or_init(|| {
        let lib = dynaplan::load_library(&dynaplan::default_assets()).unwrap();
        dynaplan::runner::prepare_episode(&lib, &[0], 0, 0)
            .unwrap()
            .data
    })
}

fn json_value() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::Bool),
        any::<i64>().prop_map(|n| json!(n)),
        // Braces, quotes and escapes inside strings (not ``` or <think>, which the extractor
        // reads as fences and reasoning wherever they are).
        "[a-zA-Z0-9 {}\\[\\]\":,\\\\é]{0,12}".prop_map(Value::String),
    ];
    leaf.prop_recursive(4, 32, 4, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..4).prop_map(Value::Array),
            prop::collection::btree_map("[a-z{}\"]{1,8}", inner, 0..4)
                .prop_map(|m| Value::Object(m.into_iter().collect())),
        ]
    })
}

fn object() -> impl Strategy<Value = Value> {
    prop::collection::btree_map("[a-z_]{1,10}", json_value(), 0..5)
        .prop_map(|m| Value::Object(m.into_iter().collect()))
}

const NOISE: &[&str] = &[
    "{",
    "}",
    "```",
    "```json",
    "<think>",
    "</think>",
    "<thinking>",
    "\"",
    "\\",
    ",",
    ":",
    "primitive",
    "NAVIGATE_TO(",
    ")",
    "\n",
    " ",
    "null",
];

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn any_reply_is_handled(text in "\\PC{0,300}", cut in any::<bool>()) {
        if let Ok(v) = extract_json_object(&text) {
            prop_assert!(v.is_object());
        }
        // A reply cut at the token limit is recorded with the truncation line before it.
        let recorded = if cut { format!("{TRUNCATED_PREFIX}\n{text}") } else { text.clone() };
        let _ = parse_reply(episode(), &recorded);
    }

    #[test]
    fn brace_and_fence_soup_is_handled(parts in prop::collection::vec(prop::sample::select(NOISE), 0..80)) {
        let text = parts.concat();
        let _ = extract_json_object(&text);
        let _ = parse_reply(episode(), &format!("{TRUNCATED_PREFIX}\n{text}"));
    }

    #[test]
    fn a_wrapped_object_is_found(v in object(), before in "[a-zA-Z .]{0,30}", after in "[a-zA-Z .]{0,30}", wrap in 0..4u8) {
        let body = v.to_string();
        let text = match wrap {
            0 => body.clone(),
            1 => format!("{before}\n```json\n{body}\n```\n{after}"),
            2 => format!("<think>{before} {{ not json</think>{body}"),
            _ => format!("{before} {body} {after}"),
        };
        prop_assert_eq!(extract_json_object(&text).ok(), Some(v));
    }

    #[test]
    fn actions_with_any_arguments_are_handled(
        prim in prop::sample::select(&["NAVIGATE_TO", "GRASP", "place_on", "OPEN(", "DONE", "", "WIPE(a, b)"][..]),
        args in prop::collection::vec(json_value(), 0..4),
    ) {
        let reply = json!({"primitive": prim, "args": args, "rationale": "r", "confidence": 0.5});
        let _ = parse_reply(episode(), &reply.to_string());
    }
}
