//! Training DynaPlanner-small is deterministic: the same SFT samples, options and seed give the
//! same checkpoint bytes; another seed gives other weights. The samples are a real (tiny)
//! stage-1 synthesis written by the real exporter.

#[path = "support/learn.rs"]
mod learn;

fn train(data: &std::path::Path, out: &std::path::Path, seed: u64, init: Option<&std::path::Path>) {
    let opts = dynaplan_learn::TrainOptions {
        data: vec![data.to_path_buf()],
        out: out.to_path_buf(),
        init: init.map(|p| p.to_path_buf()),
        seed,
        epochs: 3,
        batch: 8,
        name: Some("tiny".into()),
        ..Default::default()
    };
    let r = dynaplan_learn::train(&opts, |_, _| {}).unwrap();
    assert!(r.samples > 0);
}

fn bytes(dir: &std::path::Path) -> Vec<Vec<u8>> {
    ["model.safetensors", "config.json", "vocab.json"]
        .iter()
        .map(|f| std::fs::read(dir.join(f)).unwrap())
        .collect()
}

#[test]
fn same_seed_same_checkpoint_bytes_other_seed_other_weights() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("synth");
    learn::tiny_synthesis(&data, 3);
    let (a, b, c) = (
        tmp.path().join("a"),
        tmp.path().join("b"),
        tmp.path().join("c"),
    );
    train(&data, &a, 11, None);
    train(&data, &b, 11, None);
    train(&data, &c, 12, None);
    assert_eq!(bytes(&a), bytes(&b), "same seed, same bytes");
    assert_ne!(bytes(&a)[0], bytes(&c)[0], "another seed, other weights");
    // Staged: continuing from a checkpoint is deterministic too and changes the weights.
    let (s2a, s2b) = (tmp.path().join("s2a"), tmp.path().join("s2b"));
    train(&data, &s2a, 11, Some(&a));
    train(&data, &s2b, 11, Some(&a));
    assert_eq!(bytes(&s2a), bytes(&s2b));
    assert_ne!(bytes(&s2a)[0], bytes(&a)[0]);
    // The checkpoint loads and decides with arguments from the context's object_list.
    let p = dynaplan_learn::Policy::load(&a).unwrap();
    let line = std::fs::read_to_string(data.join("sft/messages.jsonl")).unwrap();
    let s = dynaplan_learn::data::read_samples(&data.join("sft/messages.jsonl")).unwrap();
    assert_eq!(s.len(), line.lines().count());
    let d = p.decide(&s[0].context).unwrap();
    let list: Vec<String> = serde_json::from_value(s[0].context["object_list"].clone()).unwrap();
    assert!(d.args.iter().all(|x| list.contains(x)), "{d:?}");
}
