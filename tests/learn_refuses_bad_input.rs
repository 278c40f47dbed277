//! `train` refuses what cannot give a sound model, and a damaged checkpoint is refused at load
//! with the file and the field or tensor, before anything large is allocated: a non-finite or
//! non-positive learning rate, `--epochs 0` on the command line, a loss that turns non-finite,
//! `heads: 0` / `heads: 3` (64 is not a multiple), an empty primitive list, a layer count the
//! file does not hold, NaN weights and F16 tensors.

#[path = "support/learn.rs"]
mod learn;

use serde_json::Value;
use std::path::{Path, PathBuf};

fn opts(data: &Path, out: &Path) -> dynaplan_learn::TrainOptions {
    dynaplan_learn::TrainOptions {
        data: vec![data.to_path_buf()],
        out: out.to_path_buf(),
        epochs: 1,
        batch: 8,
        ..Default::default()
    }
}

fn cli(args: &[&str]) -> (Option<i32>, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_dynaplan"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A damaged configuration: folder name, the edit, what the error must say.
type ConfigCase = (&'static str, fn(&mut Value), &'static str);

/// A copy of checkpoint `good` with `config.json` changed by `edit`.
fn with_config(good: &Path, at: PathBuf, edit: impl FnOnce(&mut Value)) -> PathBuf {
    std::fs::create_dir_all(&at).unwrap();
    for f in ["model.safetensors", "vocab.json", "config.json"] {
        std::fs::copy(good.join(f), at.join(f)).unwrap();
    }
    let mut cfg: Value =
        serde_json::from_str(&std::fs::read_to_string(at.join("config.json")).unwrap()).unwrap();
    edit(&mut cfg);
    std::fs::write(at.join("config.json"), cfg.to_string()).unwrap();
    at
}

fn load_error(dir: &Path) -> String {
    match dynaplan_learn::Policy::load(dir) {
        Ok(_) => panic!("{} loaded", dir.display()),
        Err(e) => e.to_string(),
    }
}

#[test]
fn bad_training_options_and_damaged_checkpoints_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("synth");
    learn::tiny_synthesis(&data, 2);
    let good = tmp.path().join("good");
    dynaplan_learn::train(&opts(&data, &good), |_, _| {}).unwrap();

    for lr in [f64::NAN, f64::INFINITY, 0.0, -1.0] {
        let out = tmp.path().join("lr");
        let e = dynaplan_learn::train(
            &dynaplan_learn::TrainOptions {
                lr,
                ..opts(&data, &out)
            },
            |_, _| {},
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("--lr must be a finite number above 0"),
            "{lr}: {e}"
        );
        assert!(
            !out.join("model.safetensors").exists(),
            "{lr}: a model was written"
        );
    }
    // A rate that makes the loss blow up stops with the epoch and batch.
    let out = tmp.path().join("huge");
    let e = dynaplan_learn::train(
        &dynaplan_learn::TrainOptions {
            lr: 1e30,
            epochs: 3,
            ..opts(&data, &out)
        },
        |_, _| {},
    );
    if let Err(e) = e {
        let e = e.to_string();
        assert!(e.contains("the loss became") && e.contains("epoch"), "{e}");
        assert!(!out.join("model.safetensors").exists());
    } else {
        // Clipped by the optimiser: the weights it wrote must then load (they are finite).
        dynaplan_learn::Policy::load(&out).unwrap();
    }
    let d = data.to_str().unwrap();
    let o = tmp.path().join("cli");
    let (code, err) = cli(&[
        "train",
        "--data",
        d,
        "--out",
        o.to_str().unwrap(),
        "--epochs",
        "0",
    ]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--epochs"), "{err}");
    let (code, err) = cli(&[
        "train",
        "--data",
        d,
        "--out",
        o.to_str().unwrap(),
        "--lr",
        "nan",
    ]);
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("--lr must be a finite number above 0"),
        "{err}"
    );

    let cases: [ConfigCase; 4] = [
        (
            "heads0",
            |c| c["model"]["heads"] = 0.into(),
            "multiple of `model.heads` 0",
        ),
        (
            "heads3",
            |c| c["model"]["heads"] = 3.into(),
            "multiple of `model.heads` 3",
        ),
        (
            "layers",
            |c| c["model"]["layers"] = 10_000_000.into(),
            "holds 2 layers",
        ),
        (
            "dff",
            |c| c["model"]["d_ff"] = 0.into(),
            "`model.d_ff` must be at least 1",
        ),
    ];
    for (name, edit, want) in cases {
        let dir = with_config(&good, tmp.path().join(name), edit);
        let e = load_error(&dir);
        assert!(e.contains(want) && e.contains("config.json"), "{name}: {e}");
    }
    // An empty primitive list.
    let dir = with_config(&good, tmp.path().join("noprims"), |_| {});
    let vocab = dir.join("vocab.json");
    let mut v: Value = serde_json::from_str(&std::fs::read_to_string(&vocab).unwrap()).unwrap();
    v["primitives"] = Value::Array(vec![]);
    std::fs::write(&vocab, v.to_string()).unwrap();
    assert!(load_error(&dir).contains("no primitives"));
    // Weights: one NaN, then F16.
    let tensors =
        candle_core::safetensors::load(good.join("model.safetensors"), &candle_core::Device::Cpu)
            .unwrap();
    let name = "final.g";
    for (case, want) in [("nan", "non-finite"), ("f16", "expected F32")] {
        let dir = with_config(&good, tmp.path().join(case), |_| {});
        let mut t = tensors.clone();
        let g = &t[name];
        let bad = if case == "nan" {
            let mut v = g.to_vec1::<f32>().unwrap();
            v[0] = f32::NAN;
            candle_core::Tensor::new(v, &candle_core::Device::Cpu).unwrap()
        } else {
            g.to_dtype(candle_core::DType::F16).unwrap()
        };
        t.insert(name.to_string(), bad);
        candle_core::safetensors::save(&t, dir.join("model.safetensors")).unwrap();
        let e = load_error(&dir);
        assert!(
            e.contains(want) && e.contains(name) && e.contains("model.safetensors"),
            "{case}: {e}"
        );
    }
}
