//! `serve` keeps its bounds and keeps serving (a real server on 127.0.0.1): a socket that sends
//! half a header is closed after the header timeout, connections beyond the limit are closed
//! on accept, a body over the limit gets 413, a context with more objects than the model
//! accepts gets 422 (not a multi-GB allocation), and a training sample that large is refused
//! with its file and line.

#[path = "support/learn.rs"]
mod learn;

use std::io::{Read, Write};
use std::net::TcpStream;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Whether the server closed `s` (end of file or a reset, after whatever it sent) within
/// `within`.
fn closed_within(s: &mut TcpStream, within: Duration) -> bool {
    s.set_read_timeout(Some(within)).unwrap();
    let mut b = [0u8; 256];
    loop {
        match s.read(&mut b) {
            Ok(0) => return true,
            Ok(_) => continue,
            Err(e) => return e.kind() == std::io::ErrorKind::ConnectionReset,
        }
    }
}

#[test]
fn serve_bounds_connections_headers_bodies_and_contexts() {
    let tmp = tempfile::tempdir().unwrap();
    let model = learn::tiny_model(tmp.path());
    let data = tmp.path().join("synth");
    let policy = Arc::new(dynaplan_learn::Policy::load(&model).unwrap());
    let limits = dynaplan_learn::serve::ServeLimits {
        header_timeout: Duration::from_millis(500),
        body_timeout: Duration::from_secs(5),
        max_body_bytes: 256 << 10,
        max_connections: 4,
        max_inflight: 2,
    };
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        dynaplan_learn::serve::serve_blocking(policy, "127.0.0.1", 0, limits, |a| {
            tx.send(a).unwrap()
        })
    });
    let addr = rx.recv_timeout(Duration::from_secs(30)).unwrap();

    // Half a header: closed after the header timeout, not held.
    let mut slow = TcpStream::connect(addr).unwrap();
    slow.write_all(b"POST /v1/chat/completions HTTP/1.1\r\nHost: x\r\n")
        .unwrap();
    let t0 = Instant::now();
    assert!(
        closed_within(&mut slow, Duration::from_secs(10)),
        "a half-sent header was held open"
    );
    assert!(t0.elapsed() < Duration::from_secs(5), "{:?}", t0.elapsed());

    // Four idle sockets fill the connection limit; a fifth is closed on accept.
    let mut idle: Vec<TcpStream> = (0..4).map(|_| TcpStream::connect(addr).unwrap()).collect();
    std::thread::sleep(Duration::from_millis(100));
    let mut fifth = TcpStream::connect(addr).unwrap();
    assert!(
        closed_within(&mut fifth, Duration::from_millis(400)),
        "a connection beyond the limit was kept"
    );
    // The idle ones time out on their headers and free their places.
    for s in &mut idle {
        assert!(closed_within(s, Duration::from_secs(10)));
    }

    let (status, text) = learn::post(addr, learn::chat_body(3_000).as_bytes());
    assert_eq!(status, 422, "{text}");
    assert!(text.contains("3000 objects"), "{text}");
    let big = format!("{{\"pad\": \"{}\"}}", "x".repeat(300 << 10));
    let (status, text) = learn::post(addr, big.as_bytes());
    assert_eq!(status, 413, "{text}");
    // And it still serves.
    let (status, text) = learn::post(addr, learn::chat_body(3).as_bytes());
    assert_eq!(status, 200, "{text}");

    // A training sample with that many objects: refused with its file and line.
    let file = data.join("sft/messages.jsonl");
    let first = std::fs::read_to_string(&file).unwrap();
    let mut sample: serde_json::Value =
        serde_json::from_str(first.lines().next().unwrap()).unwrap();
    let msgs = sample["messages"].as_array_mut().unwrap();
    let user = msgs.iter_mut().find(|m| m["role"] == "user").unwrap();
    let list: Vec<String> = (0..3_000).map(|i| format!("thing.n.01_{i}")).collect();
    let ctx = serde_json::json!({"task_instruction": "x", "object_list": list});
    user["content"] = serde_json::json!(format!("Current task context JSON:\n{ctx}"));
    let bad = tmp.path().join("big.jsonl");
    std::fs::write(&bad, format!("{first}{sample}\n")).unwrap();
    let lines = first.lines().count() + 1;
    let e = dynaplan_learn::train(
        &dynaplan_learn::TrainOptions {
            data: vec![bad.clone()],
            out: tmp.path().join("m2"),
            epochs: 1,
            batch: 8,
            ..Default::default()
        },
        |_, _| {},
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains(&format!("big.jsonl:{lines}")) && e.contains("3000 objects"),
        "{e}"
    );
}
