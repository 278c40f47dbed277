//! `dynaplan export` of a synthesis log recorded with `--plugin shake` writes the SFT files with
//! the run's system prompt, SHAKE included: the exported messages are the ones synthesis wrote.
//! Real binary, real MCAP log.

use std::process::Command;

fn dynaplan(args: &[&str]) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_dynaplan"))
        .args(args)
        .output()
        .expect("the binary runs");
    assert!(
        o.status.success(),
        "dynaplan {args:?}: exit {:?}: {}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn system_prompts(messages: &str) -> Vec<String> {
    messages
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).expect("a JSON line");
            v["messages"][0]["content"][0]["text"]
                .as_str()
                .expect("a system text")
                .to_string()
        })
        .collect()
}

#[test]
fn export_keeps_the_plugin_primitives_in_the_system_prompt() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let out = dir.path().join("exported");
    let (run_s, out_s) = (run.to_str().unwrap(), out.to_str().unwrap());
    dynaplan(&[
        "synthesize",
        "--stage",
        "1",
        "--episodes",
        "2",
        "--split",
        "train",
        "--plugin",
        "shake",
        "--out",
        run_s,
    ]);
    let written = std::fs::read_to_string(run.join("sft/messages.jsonl")).unwrap();
    let prompts = system_prompts(&written);
    assert!(!prompts.is_empty());
    assert!(
        prompts.iter().all(|p| p.contains("SHAKE(object)")),
        "synthesis lists the plugin's primitive"
    );
    dynaplan(&[
        "export",
        "--from",
        run.join("episodes.mcap").to_str().unwrap(),
        "--out",
        out_s,
    ]);
    let exported = std::fs::read_to_string(out.join("sft/messages.jsonl")).unwrap();
    assert_eq!(
        system_prompts(&exported),
        prompts,
        "export writes the run's system prompt"
    );
}
