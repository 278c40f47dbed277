//! Under a 2 GB address-space limit (`prlimit --as`), the inputs that used to size memory
//! without bound end in an answer, not an abort: `serve` (the real binary) answers a
//! 20,000-object context and 64 concurrent 3,000-object ones with 422 and keeps serving; the
//! `openai` planner against a server whose reply never ends cuts it at `--max-reply-bytes`,
//! counts the fault and finishes its episode. Needs `prlimit` (util-linux): skips with a printed
//! reason without it, fails without it when `CI=true`.

#[path = "support/learn.rs"]
mod learn;

use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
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

#[test]
fn serve_under_2gb_refuses_huge_contexts_and_keeps_serving() {
    if !prlimit_or_skip("serve_under_2gb_refuses_huge_contexts_and_keeps_serving") {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let model = learn::tiny_model(tmp.path());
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
    assert_eq!(
        learn::post(addr, learn::chat_body(20_000).as_bytes()).0,
        422
    );
    let big = learn::chat_body(3_000);
    let statuses: Vec<u16> = std::thread::scope(|s| {
        let hs: Vec<_> = (0..64)
            .map(|_| s.spawn(|| learn::post(addr, big.as_bytes()).0))
            .collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert!(statuses.iter().all(|&c| c == 422), "{statuses:?}");
    assert_eq!(learn::post(addr, learn::chat_body(3).as_bytes()).0, 200);
    assert!(child.try_wait().unwrap().is_none(), "serve exited");
    child.kill().unwrap();
    let _ = child.wait();
}

#[test]
fn an_endless_reply_under_2gb_is_cut_and_counted() {
    if !prlimit_or_skip("an_endless_reply_under_2gb_is_cut_and_counted") {
        return;
    }
    let url = dynaplan_llm::testing::endless_reply_server(65536, Duration::ZERO);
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
        .args(["--base-url", &url, "--out"])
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
