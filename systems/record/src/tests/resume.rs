//! Crash resume: the finished episodes of a cut log carried into a new log, the unfinished one
//! recorded anew; the result must be the log of an uninterrupted run.

use super::*;
use std::collections::{BTreeMap, BTreeSet};
use std::process::Command;

fn resume_app(path: &Path, from: &Path, episodes: &[u64]) -> App {
    let mut app = App::new();
    app.add_plugins(RecordPlugin::resuming(
        path,
        // The meta `app` writes: the resumed run is the same run.
        serde_json::json!({"command": "test", "episodes": 2}),
        CarryOver {
            from: from.to_path_buf(),
            episodes: episodes.iter().copied().collect(),
        },
    ));
    app
}

/// Episode 2 of `scenario`, recorded alone on the same schedule: what a resumed run re-runs.
fn scenario_episode_2(app: &mut App) -> Trajectory {
    let c = spawn(app.world_mut(), 2, false);
    for _ in 0..3 {
        step(app.world_mut(), c, true, true);
        app.update();
    }
    for _ in 0..5 {
        step(app.world_mut(), c, false, false);
        app.update();
    }
    end(app, c)
}

/// One message as stored: (log time, publish time, sequence, payload).
type RawMsg = (u64, u64, u32, Vec<u8>);

/// Every message of a complete file by topic, in file order, read with the mcap crate alone.
fn messages_by_topic(path: &Path) -> BTreeMap<String, Vec<RawMsg>> {
    let bytes = std::fs::read(path).unwrap();
    let mut out: BTreeMap<String, Vec<RawMsg>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        out.entry(m.channel.topic.clone()).or_default().push((
            m.log_time,
            m.publish_time,
            m.sequence,
            m.data.into_owned(),
        ));
    }
    out
}

/// A topic's channels: (ids, schema name, channel metadata).
type Channels = (BTreeSet<u16>, String, BTreeMap<String, String>);

/// Channels by topic. A topic must have one channel.
fn channels_by_topic(path: &Path) -> BTreeMap<String, Channels> {
    let bytes = std::fs::read(path).unwrap();
    let mut out: BTreeMap<String, Channels> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let ch = m.unwrap().channel;
        let e = out.entry(ch.topic.clone()).or_insert_with(|| {
            (
                BTreeSet::new(),
                ch.schema.as_ref().unwrap().name.clone(),
                ch.metadata.clone(),
            )
        });
        e.0.insert(ch.id);
    }
    out
}

/// The metadata records of a complete file by name.
fn metadata_records(path: &Path) -> BTreeMap<String, BTreeMap<String, String>> {
    let bytes = std::fs::read(path).unwrap();
    mcap::read::LinearReader::new(&bytes)
        .unwrap()
        .map(|r| r.unwrap())
        .filter_map(|r| match r {
            mcap::records::Record::Metadata(m) => Some((m.name, m.metadata)),
            _ => None,
        })
        .collect()
}

/// Channels without ids (those differ between files): topic, schema, encoding, episode, count.
fn channel_summary(log: &LogContents) -> Vec<(String, String, String, Option<u64>, u64)> {
    log.channels
        .iter()
        .map(|c| {
            (
                c.topic.clone(),
                c.schema.clone(),
                c.message_encoding.clone(),
                c.episode,
                c.messages,
            )
        })
        .collect()
}

#[test]
fn a_resumed_log_is_the_complete_log_of_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full.mcap");
    let (sizes, _) = scenario(&full, false);
    let whole = read_log(&full).unwrap();
    let killed = dir.path().join("killed.mcap");
    scenario(&killed, true);
    let bytes = std::fs::read(&full).unwrap();
    // The interrupted logs: a killed run, and the complete log cut right after the second
    // finished episode, one byte later and halfway to the third.
    let mut sources = vec![("killed".to_string(), std::fs::read(&killed).unwrap())];
    for cut in [sizes[1], sizes[1] + 1, (sizes[1] + sizes[2]) / 2] {
        sources.push((format!("cut at {cut}"), bytes[..cut as usize].to_vec()));
    }
    let interrupted = dir.path().join("episodes.mcap.interrupted");
    let mut first: Option<Vec<u8>> = None;
    for (i, (what, old_bytes)) in sources.into_iter().enumerate() {
        std::fs::write(&interrupted, &old_bytes).unwrap();
        let (old, finished) = finished_episodes(&interrupted).unwrap();
        assert!(old.truncated, "{what}");
        assert_eq!(finished, BTreeSet::from([0, 1]), "{what}");
        assert_eq!(old.unfinished(), vec![2], "{what}");
        assert_eq!(old.trajectories(), whole.trajectories()[..2], "{what}");
        let (carry, _) = CarryOver::finished_in(&interrupted).unwrap();
        assert_eq!(carry.episodes, finished);

        let path = dir.path().join(format!("resumed-{i}.mcap"));
        let mut app = resume_app(&path, &interrupted, &[0, 1]);
        assert_eq!(record_error(app.world_mut()), None, "{what}");
        // The carried episodes are complete chunks on disk before anything new is recorded.
        let carried_len = file_len(&path);
        let t2 = scenario_episode_2(&mut app);
        let stats = finish(app.world_mut()).unwrap();
        assert_eq!(stats.episodes, 3, "{what}");
        assert_eq!(stats.bytes, file_len(&path));

        let log = read_log(&path).unwrap();
        assert!(!log.truncated);
        assert_eq!(log.messages, stats.messages);
        assert_eq!(log.messages, whole.messages, "{what}");
        assert_eq!(log.meta, whole.meta);
        assert_eq!(
            log.trajectories()
                .iter()
                .map(|t| t.episode)
                .collect::<Vec<_>>(),
            vec![0, 1, 2]
        );
        assert_eq!(log.trajectories(), whole.trajectories(), "{what}");
        assert_eq!(log.episodes[2].trajectory, t2);
        assert_eq!(log.trajectories_jsonl(), whole.trajectories_jsonl());
        // Per topic: the same channels, schemas, episode metadata and counts.
        assert_eq!(channel_summary(&log), channel_summary(&whole), "{what}");
        assert_eq!(log.count(EPISODES_TOPIC), 3);
        assert_eq!(log.steps, whole.steps);
        assert_eq!(log.state_hashes, whole.state_hashes);
        assert_eq!(log.starts, whole.starts);
        assert_eq!(log.contexts, whole.contexts);
        assert_eq!(log.replies, whole.replies);
        assert_eq!(log.requests, whole.requests);
        // Message by message: payloads, log and publish times, per-channel sequence numbers.
        let got = messages_by_topic(&path);
        assert_eq!(got, messages_by_topic(&full), "{what}");
        let summaries: Vec<u64> = got[EPISODES_TOPIC]
            .iter()
            .map(|m| {
                serde_json::from_slice::<serde_json::Value>(&m.3).unwrap()["episode"]
                    .as_u64()
                    .unwrap()
            })
            .collect();
        assert_eq!(
            summaries,
            vec![1, 0, 2],
            "one summary each, in finishing order"
        );
        // One channel per topic, with the metadata an uninterrupted log has.
        let channels = channels_by_topic(&path);
        for (topic, (ids, _, _)) in &channels {
            assert_eq!(ids.len(), 1, "{topic}: {ids:?}");
        }
        let strip = |m: BTreeMap<String, Channels>| {
            m.into_iter()
                .map(|(t, (_, s, md))| (t, (s, md)))
                .collect::<BTreeMap<_, _>>()
        };
        assert_eq!(strip(channels), strip(channels_by_topic(&full)));
        // The resume is recorded as metadata.
        let md = metadata_records(&path);
        assert_eq!(md[RESUME_METADATA]["episodes"], "0,1");
        assert_eq!(
            md[RESUME_METADATA]["from"],
            interrupted.display().to_string()
        );
        assert!(!metadata_records(&full).contains_key(RESUME_METADATA));

        // Cut right after the carry-over: exactly the carried episodes, complete.
        let head = dir.path().join("head.mcap");
        std::fs::write(
            &head,
            &std::fs::read(&path).unwrap()[..carried_len as usize],
        )
        .unwrap();
        let (h, hf) = finished_episodes(&head).unwrap();
        assert!(h.truncated);
        assert_eq!(hf, BTreeSet::from([0, 1]), "{what}");
        let carried_messages: u64 = whole
            .channels
            .iter()
            .filter(|c| matches!(c.episode, Some(0 | 1)))
            .map(|c| c.messages)
            .sum::<u64>()
            + 2;
        assert_eq!(
            h.messages, carried_messages,
            "{what}: the carried messages, no more"
        );
        assert!(h.starts.keys().all(|e| *e < 2));

        // Every source resumes to the same bytes.
        let resumed = std::fs::read(&path).unwrap();
        match &first {
            None => {
                python_check(&path, &log);
                first = Some(resumed);
            }
            Some(f) => assert!(f == &resumed, "{what}: another resumed file"),
        }
    }
}

#[test]
fn finished_episodes_of_a_complete_log_are_all_of_them() {
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full.mcap");
    scenario(&full, false);
    let (log, finished) = finished_episodes(&full).unwrap();
    assert!(!log.truncated);
    assert_eq!(finished, BTreeSet::from([0, 1, 2]));
    assert_eq!(log.episodes.len(), 3);
    assert!(log.unfinished().is_empty());
    // Read without images.
    assert!(log.contexts.values().all(|c| c.semantic_map.is_none()));
}

#[test]
fn a_summary_without_its_closing_line_is_not_finished() {
    // The writer may close a full chunk between the summary and the closing log line; a cut
    // there leaves the summary without the episode's last message.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let mut app = app(&path);
    let a = spawn(app.world_mut(), 0, false);
    step(app.world_mut(), a, false, false);
    app.update();
    let t = trajectory(app.world(), a);
    let mid = {
        let mut rec = app.world_mut().resource_mut::<Recorder>();
        let st = rec.state();
        st.with_writer(|w| {
            write_summary(w, &t)?;
            w.flush()
        });
        let mid = file_len(&path);
        st.with_writer(|w| {
            write_closing_line(w, &t)?;
            w.flush()
        });
        assert!(st.error.is_none());
        mid
    };
    std::mem::forget(app.world_mut().remove_resource::<Recorder>().unwrap());
    let (_, finished) = finished_episodes(&path).unwrap();
    assert_eq!(finished, BTreeSet::from([0]), "both messages written");

    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &std::fs::read(&path).unwrap()[..mid as usize]).unwrap();
    assert_eq!(
        read_log_partial(&cut).unwrap().episodes.len(),
        1,
        "the summary is there"
    );
    let (log, finished) = finished_episodes(&cut).unwrap();
    assert!(finished.is_empty());
    assert!(log.episodes.is_empty());
    assert_eq!(log.unfinished(), vec![0]);
    // And it cannot be carried.
    let mut app = resume_app(&dir.path().join("new.mcap"), &cut, &[0]);
    let err = record_error(app.world_mut()).expect("episode 0 is not finished");
    assert!(err.contains("not finished"), "{err}");
}

#[test]
fn two_summaries_of_one_episode_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let mut app = app(&path);
    let a = spawn(app.world_mut(), 0, false);
    step(app.world_mut(), a, false, false);
    app.update();
    let t = trajectory(app.world(), a);
    episode_finished(app.world_mut(), &t);
    episode_finished(app.world_mut(), &t);
    finish(app.world_mut()).unwrap();
    let err = finished_episodes(&path).unwrap_err().to_string();
    assert!(
        err.contains("two /episodes summaries of episode 0"),
        "{err}"
    );
}

/// A cut log with episodes 0 and 1 finished and 2 unfinished.
fn interrupted(dir: &Path) -> PathBuf {
    let path = dir.join("episodes.mcap.interrupted");
    scenario(&path, true);
    path
}

#[test]
fn carrying_an_unfinished_or_missing_episode_fails() {
    let dir = tempfile::tempdir().unwrap();
    let old = interrupted(dir.path());
    for (episodes, what) in [(&[1, 2][..], "2"), (&[0, 7][..], "7")] {
        let mut app = resume_app(&dir.path().join("new.mcap"), &old, episodes);
        let err = record_error(app.world_mut()).expect("not finished");
        assert!(
            err.contains(&format!("episode(s) {what} not finished")),
            "{err}"
        );
        // Recording stopped: nothing more is written, finish reports the error.
        let c = spawn(app.world_mut(), 3, false);
        step(app.world_mut(), c, false, false);
        app.update();
        assert!(finish(app.world_mut()).is_err());
    }
    let mut app = resume_app(
        &dir.path().join("new.mcap"),
        &dir.path().join("missing.mcap"),
        &[0],
    );
    let err = record_error(app.world_mut()).expect("no such file");
    assert!(err.contains("missing.mcap"), "{err}");
    assert!(matches!(
        finish(app.world_mut()),
        Err(RecordError::Io { .. })
    ));
}

#[test]
fn the_new_log_must_not_be_the_old_one() {
    let dir = tempfile::tempdir().unwrap();
    let old = interrupted(dir.path());
    let before = std::fs::read(&old).unwrap();
    // The same path, and another name of the same file.
    let link = dir.path().join("link.mcap");
    std::fs::hard_link(&old, &link).unwrap();
    for new in [&old, &link] {
        let mut app = resume_app(new, &old, &[0, 1]);
        let err = record_error(app.world_mut()).expect("same file");
        assert!(err.contains("move the interrupted log aside"), "{err}");
        assert!(finish(app.world_mut()).is_err());
        assert_eq!(
            std::fs::read(&old).unwrap(),
            before,
            "the old log is untouched"
        );
    }
}

#[test]
fn a_carried_episode_never_gets_new_messages() {
    let dir = tempfile::tempdir().unwrap();
    let old = interrupted(dir.path());
    // Live again.
    let path = dir.path().join("live.mcap");
    let mut app = resume_app(&path, &old, &[0, 1]);
    assert_eq!(record_error(app.world_mut()), None);
    let carried_len = file_len(&path);
    let a = spawn(app.world_mut(), 1, false);
    step(app.world_mut(), a, false, false);
    app.update();
    let err = record_error(app.world_mut()).expect("episode 1 ran again");
    assert!(err.contains("episode 1 was carried over"), "{err}");
    assert!(finish(app.world_mut()).is_err());
    // The file holds the carried episodes and nothing of the second run of episode 1.
    assert_eq!(file_len(&path), carried_len);
    let (log, finished) = finished_episodes(&path).unwrap();
    assert_eq!(finished, BTreeSet::from([0, 1]));
    assert_eq!(log.steps[&1].len(), 3);

    // Finished again without running.
    let path = dir.path().join("finished.mcap");
    let mut app = resume_app(&path, &old, &[0, 1]);
    let whole = read_log_partial(&old).unwrap();
    episode_finished(app.world_mut(), &whole.episodes[0].trajectory);
    let err = record_error(app.world_mut()).expect("episode 0 finished again");
    assert!(err.contains("episode 0 was carried over"), "{err}");
    assert_eq!(finished_episodes(&path).unwrap().0.count(EPISODES_TOPIC), 2);
}

#[test]
fn an_empty_carry_over_records_a_plain_log() {
    let dir = tempfile::tempdir().unwrap();
    let old = interrupted(dir.path());
    let path = dir.path().join("new.mcap");
    let mut app = resume_app(&path, &old, &[]);
    let t2 = scenario_episode_2(&mut app);
    finish(app.world_mut()).unwrap();
    let log = read_log(&path).unwrap();
    assert_eq!(log.trajectories(), vec![&t2]);
    assert!(!metadata_records(&path).contains_key(RESUME_METADATA));
}

/// The Python `mcap` reader's view of a resumed log must match ours (the same check the
/// workspace's `tests/mcap_python_reader.rs` runs on recorded runs). Skipped without a Python
/// with `mcap`, `jsonschema` and `zstandard`, unless `CI=true`.
fn python_check(path: &Path, log: &LogContents) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let py: PathBuf = std::env::var_os("DYNAPLAN_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("../../.venv/bin/python"));
    let usable = Command::new(&py)
        .args(["-c", "import mcap, jsonschema, zstandard"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !usable {
        assert!(
            std::env::var("CI").as_deref() != Ok("true"),
            "CI=true and {} cannot import mcap, jsonschema, zstandard",
            py.display()
        );
        eprintln!("skipping the Python mcap check: no usable {}", py.display());
        return;
    }
    let channels: serde_json::Map<String, serde_json::Value> = log
        .channels
        .iter()
        .map(|c| {
            (
                c.topic.clone(),
                serde_json::json!({"schema": c.schema, "messages": c.messages}),
            )
        })
        .collect();
    let expect = serde_json::json!({
        "messages": log.messages,
        "chunks": log.chunks,
        "episodes": log.episodes.iter().map(|e| e.trajectory.episode).collect::<Vec<_>>(),
        "channels": channels,
    });
    let expect_path = path.with_extension("expect.json");
    std::fs::write(&expect_path, expect.to_string()).unwrap();
    let out = Command::new(&py)
        .arg(root.join("tests/check_mcap.py"))
        .arg("full")
        .arg(path)
        .arg(&expect_path)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    eprintln!("{stdout}{}", String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "Python check failed");
    assert!(stdout.contains(" 0 failed"), "{stdout}");
}
