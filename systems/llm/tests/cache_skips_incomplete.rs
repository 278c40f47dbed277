//! Only complete successes are cached: cut (`length`) replies and faults reach the
//! server again on a rerun.

mod support;

use dynaplan_llm::testing::{ScriptedReply, ScriptedServer};
use dynaplan_llm::{ChatRequest, LlmPool};

#[test]
fn cut_replies_and_faults_are_not_cached() {
    let dir = tempfile::tempdir().unwrap();
    let server = ScriptedServer::with_handler(|req| match req.user_text().as_deref() {
        Some("cut") => ScriptedReply::cut(r#"{"primitive": "pi"#),
        Some("fail") => ScriptedReply::error(400, "nope", "invalid_request_error"),
        _ => ScriptedReply::chat(r#"{"primitive": "pick"}"#),
    });
    let mut cfg = support::config(&server);
    cfg.cache_path = Some(dir.path().join("cache.redb"));
    let reqs = ["ok", "cut", "fail"].map(|u| ChatRequest::new("s", u));

    for round in 0..2 {
        let pool = LlmPool::new(cfg.clone()).unwrap();
        let out: Vec<_> = reqs
            .iter()
            .map(|r| support::one(&pool, r.clone()))
            .collect();
        assert_eq!(out[0].reply().unwrap().cached, round == 1);
        assert!(!out[1].reply().unwrap().cached);
        assert!(out[1].reply().unwrap().is_cut());
        assert!(out[2].fault().is_some());
    }
    // Round 1: 3 calls; round 2: only "cut" and "fail" again.
    assert_eq!(server.request_count(), 5);
    let texts: Vec<_> = server
        .requests()
        .iter()
        .map(|r| r.user_text().unwrap())
        .collect();
    assert_eq!(texts, ["ok", "cut", "fail", "cut", "fail"]);
}
