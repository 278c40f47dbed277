//! A real (tiny) stage-1 synthesis for the training tests, written by the real exporter.

use dynaplan::jobs;
use dynaplan::runner::{GuardKind, PlannerKind, RunConfig};
use dynaplan_core::prelude::ExecMode;

/// Synthesize `episodes` stage-1 episodes of the train split (noisy `belief`, seed 5) into `dir`.
pub fn tiny_synthesis(dir: &std::path::Path, episodes: usize) {
    let lib = dynaplan::load_library(&dynaplan::default_assets()).unwrap();
    let train = jobs::select(&lib, None, "train").unwrap();
    let cfg = jobs::synthesis_config(
        RunConfig {
            planner: PlannerKind::Belief { noise: 0.3 },
            episodes,
            seed: 5,
            mode: ExecMode::Symbolic,
            combos: Some(train.combos.clone()),
            labels: Some(train.labels.clone()),
            ..Default::default()
        },
        1,
        GuardKind::Builtin,
    );
    jobs::synthesize(&lib, &cfg, dir, |_| {}).unwrap();
}

/// A model trained for one epoch on a 2-episode [`tiny_synthesis`] under `tmp`: the folder of
/// its checkpoint (`tmp/model`; the synthesis is `tmp/synth`).
#[allow(dead_code)]
pub fn tiny_model(tmp: &std::path::Path) -> std::path::PathBuf {
    let data = tmp.join("synth");
    tiny_synthesis(&data, 2);
    let model = tmp.join("model");
    let opts = dynaplan_learn::TrainOptions {
        data: vec![data],
        out: model.clone(),
        epochs: 1,
        batch: 8,
        ..Default::default()
    };
    dynaplan_learn::train(&opts, |_, _| {}).unwrap();
    model
}

/// POST `body` to `addr`'s chat endpoint on a fresh connection; the response's status (0 when
/// none came) and its whole text.
#[allow(dead_code)]
pub fn post(addr: std::net::SocketAddr, body: &[u8]) -> (u16, String) {
    use std::io::{Read, Write};
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(std::time::Duration::from_secs(60)))
        .unwrap();
    write!(
        s,
        "POST /v1/chat/completions HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n\
         Content-Length: {}\r\nConnection: close\r\n\r\n",
        body.len()
    )
    .unwrap();
    s.write_all(body).unwrap();
    let mut out = String::new();
    let _ = s.read_to_string(&mut out);
    let status = out
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    (status, out)
}

/// A chat request whose context lists `objects` objects.
#[allow(dead_code)]
pub fn chat_body(objects: usize) -> String {
    let list: Vec<String> = (0..objects).map(|i| format!("thing.n.01_{i}")).collect();
    let ctx = serde_json::json!({"task_instruction": "put it away", "object_list": list});
    let user = format!("Current task context JSON:\n{ctx}");
    serde_json::json!({"model": "m", "messages": [{"role": "user", "content": user}]}).to_string()
}
