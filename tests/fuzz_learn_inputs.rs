//! Property tests (proptest) over the three inputs of the learning side that a user or a client
//! controls: `train`'s sample reader, the checkpoint loader, and `serve`'s chat request handling
//! (a real server on 127.0.0.1). Mutations of real inputs (a tiny real synthesis and a model
//! trained on it) and arbitrary ones never panic: the reader returns samples or an error naming
//! its file and line, the loader loads or refuses, and the server answers every request with
//! 200 or a 4xx and keeps serving.

#[path = "support/learn.rs"]
mod learn;

use proptest::prelude::*;
use serde_json::{Value, json};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::{Arc, OnceLock};
use std::time::Duration;

struct Fixture {
    _tmp: tempfile::TempDir,
    /// One real sample line of the synthesis's messages.jsonl.
    line: String,
    model: PathBuf,
    addr: SocketAddr,
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let tmp = tempfile::tempdir().unwrap();
        let model = learn::tiny_model(tmp.path());
        let file = dynaplan_learn::data::samples_file(&tmp.path().join("synth")).unwrap();
        let line = std::fs::read_to_string(&file)
            .unwrap()
            .lines()
            .next()
            .unwrap()
            .to_string();
        let policy = Arc::new(dynaplan_learn::Policy::load(&model).unwrap());
        let (tx, rx) = std::sync::mpsc::channel();
        let limits = dynaplan_learn::serve::ServeLimits::default();
        std::thread::spawn(move || {
            dynaplan_learn::serve::serve_blocking(policy, "127.0.0.1", 0, limits, |a| {
                tx.send(a).unwrap();
            })
        });
        let addr = rx.recv_timeout(Duration::from_secs(60)).unwrap();
        Fixture {
            _tmp: tmp,
            line,
            model,
            addr,
        }
    })
}

/// A byte-level mutation of `s`: cut at a point, or one byte replaced, or a span repeated.
fn mutate(s: &str, kind: u8, at: usize, byte: u8) -> Vec<u8> {
    let mut b = s.as_bytes().to_vec();
    let at = at % b.len().max(1);
    match kind % 3 {
        0 => b.truncate(at),
        1 => b[at] = byte,
        _ => {
            let span = b[at..].iter().take(64).copied().collect::<Vec<_>>();
            b.splice(at..at, span);
        }
    }
    b
}

/// The user turn's content of a messages.jsonl line.
fn user_content(line: &str) -> Value {
    let sample: Value = serde_json::from_str(line).unwrap();
    sample["messages"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["role"] == "user")
        .unwrap()["content"]
        .clone()
}

fn chat(content: Value) -> Vec<u8> {
    json!({"model": "m", "messages": [{"role": "user", "content": content}]})
        .to_string()
        .into_bytes()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn train_reader_returns_samples_or_a_located_error(
        kind in 0u8..3, at in any::<usize>(), byte in any::<u8>(), extra in ".{0,40}",
    ) {
        let f = fixture();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("messages.jsonl");
        let mut text = f.line.as_bytes().to_vec();
        text.push(b'\n');
        text.extend(mutate(&f.line, kind, at, byte));
        text.push(b'\n');
        text.extend(extra.as_bytes());
        std::fs::write(&path, &text).unwrap();
        match dynaplan_learn::data::read_samples(&path) {
            Ok(s) => prop_assert!(!s.is_empty()),
            Err(e) => {
                let m = e.to_string();
                let here = format!("{}:", path.display());
                prop_assert!(m.contains(&here), "{m}");
            }
        }
    }

    #[test]
    fn checkpoint_loader_loads_or_refuses(
        field in prop::sample::select(vec!["layers", "heads", "d_model", "d_ff"]),
        value in prop_oneof![
            Just(json!(0)), Just(json!(1)), Just(json!(3)), Just(json!(10_000_000u64)),
            Just(json!(-1)), Just(json!("four")), Just(Value::Null), Just(json!(1.5)),
        ],
        cut in prop::option::of(any::<usize>()),
    ) {
        let f = fixture();
        let dir = tempfile::tempdir().unwrap();
        for name in ["config.json", "vocab.json", "model.safetensors"] {
            std::fs::copy(f.model.join(name), dir.path().join(name)).unwrap();
        }
        let cfg_path = dir.path().join("config.json");
        let mut cfg: Value = serde_json::from_str(&std::fs::read_to_string(&cfg_path).unwrap()).unwrap();
        cfg["model"][field] = value;
        std::fs::write(&cfg_path, cfg.to_string()).unwrap();
        if let Some(cut) = cut {
            let w = dir.path().join("model.safetensors");
            let mut bytes = std::fs::read(&w).unwrap();
            bytes.truncate(cut % bytes.len());
            std::fs::write(&w, bytes).unwrap();
        }
        if let Ok(p) = dynaplan_learn::Policy::load(dir.path()) {
            // What loads must answer (or refuse) a real context without a panic.
            let text = dynaplan_learn::data::content_text(&user_content(&f.line));
            let ctx = dynaplan_learn::data::context_from_text(&text).unwrap();
            let _ = p.reply_to_context(&ctx);
        }
    }

    #[test]
    fn serve_answers_every_request_with_200_or_4xx(
        kind in 0u8..3, at in any::<usize>(), byte in any::<u8>(),
        junk in prop_oneof![
            Just(json!(null)), Just(json!([])), Just(json!({"objects": "x"})),
            ".{0,30}".prop_map(Value::String),
        ],
    ) {
        let f = fixture();
        let user = user_content(&f.line);
        let good = String::from_utf8(chat(user.clone())).unwrap();
        let wrapped = chat(json!([{"type": "text", "text": junk.to_string()}]));
        for body in [mutate(&good, kind, at, byte), wrapped, chat(junk)] {
            let (status, _) = learn::post(f.addr, &body);
            prop_assert!(status == 200 || (400..500).contains(&status), "status {status}");
        }
        prop_assert_eq!(learn::post(f.addr, good.as_bytes()).0, 200);
    }
}
