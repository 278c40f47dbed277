//! The plain async face: `LlmClient::chat` inside a caller's tokio runtime.

mod support;

use dynaplan_llm::testing::{ScriptedReply, ScriptedServer};
use dynaplan_llm::{ChatRequest, FaultKind, LlmClient};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn chat_from_async_code() {
    let server = ScriptedServer::with_replies([
        ScriptedReply::chat(r#"{"triggered": false}"#),
        ScriptedReply::empty_choices(),
    ]);
    let client = LlmClient::new(support::config(&server)).unwrap();
    let req = ChatRequest::new("guard", "check");
    let (a, b) = tokio::join!(client.chat(&req), async {
        tokio::time::sleep(std::time::Duration::from_millis(100)).await;
        client.chat(&req).await
    });
    let reply = a.reply().expect("first is Ok");
    assert_eq!(reply.content, r#"{"triggered": false}"#);
    assert_eq!(reply.finish_reason.as_deref(), Some("stop"));
    assert_eq!(support::fault(&b), (FaultKind::EmptyChoices, 1));
    assert_eq!(server.request_count(), 2);
}

#[tokio::test]
async fn pool_can_be_built_and_dropped_inside_async_code() {
    let server = ScriptedServer::always(ScriptedReply::chat("x"));
    let pool = dynaplan_llm::LlmPool::new(support::config(&server)).unwrap();
    let t = pool.submit(ChatRequest::new("s", "u"));
    // Poll without blocking the caller's runtime.
    let outcome = loop {
        if let Some(o) = pool.try_take(t) {
            break o;
        }
        tokio::time::sleep(std::time::Duration::from_millis(5)).await;
    };
    assert!(outcome.is_ok());
    drop(pool); // must not panic inside an async context
}
