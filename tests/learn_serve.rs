//! A trained checkpoint served by `dynaplan serve` answers the real `openai` planner client over
//! HTTP on 127.0.0.1, and `eval --planner openai` against it gives the same trajectories as
//! `eval --planner model:DIR` in-process.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};

fn dynaplan() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dynaplan"))
}

fn ok(cmd: &mut Command) {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{cmd:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

struct Server(Child);
impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// The comparable part of every step: everything but who produced it.
fn steps(dir: &Path) -> Vec<serde_json::Value> {
    let text = std::fs::read_to_string(dir.join("trajectories.jsonl")).unwrap();
    text.lines()
        .map(|l| {
            let mut t: serde_json::Value = serde_json::from_str(l).unwrap();
            // Who proposed, and the HTTP client's own counters, differ by construction.
            t.as_object_mut().unwrap().remove("planner");
            t.as_object_mut().unwrap().remove("agent");
            for s in t["steps"].as_array_mut().unwrap() {
                s.as_object_mut().unwrap().remove("source");
            }
            t
        })
        .collect()
}

#[test]
fn served_model_gives_the_in_process_trajectories() {
    let tmp = tempfile::tempdir().unwrap();
    let p = |s: &str| tmp.path().join(s);
    ok(dynaplan()
        .args([
            "synthesize",
            "--stage",
            "1",
            "--episodes",
            "4",
            "--symbolic",
            "--seed",
            "3",
            "--out",
        ])
        .arg(p("synth")));
    ok(dynaplan()
        .args(["train", "--epochs", "4", "--seed", "1", "--data"])
        .arg(p("synth"))
        .arg("--out")
        .arg(p("model")));
    let eval = [
        "eval",
        "--episodes",
        "4",
        "--symbolic",
        "--seed",
        "9",
        "--bootstrap",
        "10",
    ];
    let mut model = std::ffi::OsString::from("model:");
    model.push(p("model"));
    ok(dynaplan()
        .args(eval)
        .arg("--planner")
        .arg(&model)
        .arg("--out")
        .arg(p("inproc")));

    let mut child = dynaplan()
        .args(["serve", "--port", "0", "--model"])
        .arg(p("model"))
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let _server = Server(child);
    let url = line
        .split_whitespace()
        .find(|w| w.starts_with("http://127.0.0.1:"))
        .unwrap_or_else(|| panic!("no address in {line:?}"))
        .to_string();
    ok(dynaplan()
        .args(eval)
        .args([
            "--planner",
            "openai",
            "--model",
            "model",
            "--base-url",
            &url,
            "--out",
        ])
        .arg(p("served")));
    let (a, b) = (steps(&p("inproc")), steps(&p("served")));
    assert_eq!(a.len(), 4);
    assert!(
        a.iter()
            .map(|t| t["steps"].as_array().unwrap().len())
            .sum::<usize>()
            > 4
    );
    assert_eq!(a, b);
}
