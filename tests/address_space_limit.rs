//! Under a 2 GB address-space limit (`prlimit --as`), the inputs that used to size memory
//! without bound end in an answer, not an abort: `serve` (the real binary) answers a
//! 20,000-object context and 64 concurrent 3,000-object ones with 422 and keeps serving; the
//! `openai` planner against a server whose reply never ends cuts it at `--max-reply-bytes`,
//! counts the fault and finishes its episode. Needs `prlimit` (util-linux): skips with a printed
//! reason without it, fails without it when `CI=true`.

#[path = "support/learn.rs"]
mod learn;

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::process::{Command, Stdio};
use std::time::Duration;

const LIMIT: &str = "--as=2147483648";

fn prlimit_or_skip(test: &str) -> bool {
    let ok = Command::new("prlimit")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        if std::env::var("CI").is_ok_and(|v| v == "true") {
            panic!("{test}: prlimit (util-linux) is not installed");
        }
        println!("{test}: SKIPPED: prlimit (util-linux) is not installed");
    }
    ok
}

fn limited() -> Command {
    let mut c = Command::new("prlimit");
    c.arg(LIMIT).arg("--").arg(env!("CARGO_BIN_EXE_dynaplan"));
    c
}

fn post(addr: SocketAddr, body: &str) -> u16 {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(60))).unwrap();
    write!(
        s,
        "POST /v1/chat/completions HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n\
         Content-Length: {}\r\nConnection: close\r\n\r\n{body}",
        body.len()
    )
    .unwrap();
    let mut out = String::new();
    let _ = s.read_to_string(&mut out);
    out.split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0)
}

fn chat_body(objects: usize) -> String {
    let list: Vec<String> = (0..objects).map(|i| format!("thing.n.01_{i}")).collect();
    let ctx = serde_json::json!({"task_instruction": "put it away", "object_list": list});
    let user = format!("Current task context JSON:\n{ctx}");
    serde_json::json!({"model": "m", "messages": [{"role": "user", "content": user}]}).to_string()
}

#[test]
fn serve_under_2gb_refuses_huge_contexts_and_keeps_serving() {
    if !prlimit_or_skip("serve_under_2gb_refuses_huge_contexts_and_keeps_serving") {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("synth");
    learn::tiny_synthesis(&data, 2);
    let model = tmp.path().join("model");
    let opts = dynaplan_learn::TrainOptions {
        data: vec![data],
        out: model.clone(),
        epochs: 1,
        batch: 8,
        ..Default::default()
    };
    dynaplan_learn::train(&opts, |_, _| {}).unwrap();
    let mut child = limited()
        .args(["serve", "--port", "0", "--model"])
        .arg(&model)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let addr: SocketAddr = line
        .split("http://")
        .nth(1)
        .and_then(|r| r.trim().trim_end_matches("/v1").parse().ok())
        .unwrap_or_else(|| panic!("no address in {line:?}"));
    assert_eq!(post(addr, &chat_body(20_000)), 422);
    let big = chat_body(3_000);
    let statuses: Vec<u16> = std::thread::scope(|s| {
        let hs: Vec<_> = (0..64).map(|_| s.spawn(|| post(addr, &big))).collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert!(statuses.iter().all(|&c| c == 422), "{statuses:?}");
    assert_eq!(post(addr, &chat_body(3)), 200);
    assert!(child.try_wait().unwrap().is_none(), "serve exited");
    child.kill().unwrap();
    let _ = child.wait();
}

/// A chat server whose every reply is a chunked body that never ends.
fn endless_server() -> SocketAddr {
    let l = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = l.local_addr().unwrap();
    std::thread::spawn(move || {
        for s in l.incoming() {
            let Ok(mut s) = s else { continue };
            std::thread::spawn(move || {
                let mut buf = [0u8; 65536];
                let _ = s.read(&mut buf);
                let head = "HTTP/1.1 200 OK\r\nContent-Type: application/json\r\n\
                            Transfer-Encoding: chunked\r\n\r\n";
                if s.write_all(head.as_bytes()).is_err() {
                    return;
                }
                let chunk = format!("{:x}\r\n{}\r\n", 65536, " ".repeat(65536));
                while s.write_all(chunk.as_bytes()).is_ok() {}
            });
        }
    });
    addr
}

#[test]
fn an_endless_reply_under_2gb_is_cut_and_counted() {
    if !prlimit_or_skip("an_endless_reply_under_2gb_is_cut_and_counted") {
        return;
    }
    let addr = endless_server();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let st = limited()
        .args(["run", "--planner", "openai", "--model", "m"])
        .args([
            "--retries",
            "0",
            "--timeout",
            "60",
            "--max-reply-bytes",
            "1048576",
        ])
        .args(["--base-url", &format!("http://{addr}/v1"), "--out"])
        .arg(&out)
        .env_remove("OPENAI_API_KEY")
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let t = std::fs::read_to_string(out.join("trajectories.jsonl")).unwrap();
    let first: serde_json::Value = serde_json::from_str(t.lines().next().unwrap()).unwrap();
    assert!(first["agent"]["faults"].as_u64().unwrap() >= 1, "{first}");
}
