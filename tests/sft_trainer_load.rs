//! The SFT files load with the `datasets` version LLaMA-Factory pins (<=4.0.0) in TRL's
//! conversational vision format (`messages` + `images`) and through LLaMA-Factory's
//! dataset_info.json (sharegpt), for `file://` and data URLs (tests/python/check_sft_datasets.py).
//!
//! Python: `DYNAPLAN_PYTHON`, else `.venv/bin/python` of the workspace, with `datasets`
//! and Pillow importable (`.ci/run` installs `datasets==4.0.0` and `pillow`). Without one the test is skipped with a
//! reason, unless `CI=true`, where that is a failure.

mod support;
use dynaplan::jobs;
use dynaplan::runner::{GuardKind, PlannerKind, RunConfig};
use dynaplan::sft::ImageUrls;
use dynaplan_core::prelude::ExecMode;
use std::path::{Path, PathBuf};
use std::process::Command;

const CHECKER: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/python/check_sft_datasets.py"
);

fn python() -> Result<PathBuf, String> {
    let py: PathBuf = match std::env::var_os("DYNAPLAN_PYTHON") {
        Some(p) => p.into(),
        None => Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python"),
    };
    match Command::new(&py)
        .args(["-c", "import datasets, PIL"])
        .output()
    {
        Ok(o) if o.status.success() => Ok(py),
        Ok(o) => Err(format!(
            "{}: {}",
            py.display(),
            String::from_utf8_lossy(&o.stderr)
                .lines()
                .last()
                .unwrap_or("")
        )),
        Err(e) => Err(format!("{}: {e}", py.display())),
    }
}

#[test]
fn sft_files_load_with_llama_factorys_datasets_in_trl_format() {
    let py = match python() {
        Ok(p) => p,
        Err(why) => {
            if std::env::var("CI").as_deref() == Ok("true") {
                panic!("CI=true and no Python with `datasets` and Pillow: {why}");
            }
            println!(
                "skipped: no Python with `datasets` and Pillow ({why}); pip install 'datasets==4.0.0' pillow"
            );
            return;
        }
    };
    let lib = support::lib();
    let tmp = tempfile::tempdir().unwrap();
    for urls in [ImageUrls::File, ImageUrls::Data] {
        let base = RunConfig {
            planner: PlannerKind::Belief { noise: 0.3 },
            episodes: 4,
            seed: 3,
            mode: ExecMode::Symbolic,
            combos: Some((0..lib.combos.len()).step_by(17).collect()),
            perturb: Some(dynaplan_perturb::PerturbConfig::default()),
            image_urls: urls,
            ..Default::default()
        };
        let cfg = jobs::synthesis_config(base, 2, GuardKind::Builtin);
        let dir = tmp.path().join(format!("{urls:?}"));
        let (_, summary) = jobs::synthesize(&lib, &cfg, &dir, |_| {}).unwrap();
        assert!(summary["sft_samples"].as_u64().unwrap() > 0, "{summary}");
        let out = Command::new(&py)
            .arg(CHECKER)
            .arg(dir.join("sft"))
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{urls:?}: {stdout}\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        println!("{urls:?}: {stdout}");
    }
}
