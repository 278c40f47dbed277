//! Consecutive planner requests of one episode share most of their text as a common prefix,
//! which a model server's prefix cache reuses (issue 28): at least 80% with the default
//! request layout (observed scene graph, stepped history window, compact encoding), more
//! than with the paper's sliding window, and far more than with the alphabetical layout of
//! before. The figures come from the same function as `dynaplan bench`'s; printed.

mod support;

#[test]
fn consecutive_requests_share_at_least_80_percent_as_a_prefix() {
    let lib = support::lib();
    let p = dynaplan::bench::prefix_share(&lib, 8, 2);
    println!(
        "{} pairs: observed {:.3}, full {:.3}, sliding {:.3}, alphabetical {:.3}",
        p.pairs, p.observed, p.full, p.sliding, p.alphabetical
    );
    assert!(p.pairs > 50, "{} pairs", p.pairs);
    assert!(p.observed >= 0.80, "{p:?}");
    assert!(
        p.observed > p.sliding && p.sliding > p.alphabetical,
        "{p:?}"
    );
}
