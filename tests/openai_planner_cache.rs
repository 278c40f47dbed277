//! A rerun with the persistent response cache makes no HTTP request and reproduces the run
//! exactly.

mod support;
use dynaplan::runner::trajectories_jsonl;
use support::*;

#[test]
fn rerun_is_served_from_the_cache() {
    let lib = lib();
    let ci = combo(&lib, "store_milk");
    let server = plan_server(reference_plan(&lib, ci));
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = client(&server.base_url());
    cfg.cache_path = Some(dir.path().join("cache.redb"));
    let first = run_openai(&lib, cfg.clone(), vec![ci], 2);
    let calls = server.request_count();
    assert!(calls > 0);
    let second = run_openai(&lib, cfg, vec![ci], 2);
    assert_eq!(server.request_count(), calls, "no request on the rerun");
    // Identical trajectories; only the cache-hit counters differ between the runs.
    let strip = |rs: &[dynaplan::runner::EpisodeResult]| {
        let mut rs = rs.to_vec();
        for r in &mut rs {
            r.agent = None;
        }
        trajectories_jsonl(&rs)
    };
    assert_eq!(strip(&first), strip(&second));
    let steps: usize = second.iter().map(|r| r.steps.len()).sum();
    let cached: u32 = second
        .iter()
        .map(|r| r.agent.as_ref().unwrap().cached)
        .sum();
    assert_eq!(
        cached as usize, steps,
        "every request of the rerun is a cache hit"
    );
}
