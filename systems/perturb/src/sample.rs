//! Which perturbation types apply now, the seeded draw among them, and the logged event.

use super::*;

pub(crate) type ObjQuery<'w, 's> =
    Query<'w, 's, (&'static mut WorldPose, &'static mut ObjectState), Without<RobotLink>>;

/// Enabled types of `level` with their candidates now (those without any are left out).
/// Execution-level types act during or after a step, never before it.
pub(crate) fn applicable(
    types: &PerturbationRegistry,
    cfg: &PerturbConfig,
    level: PerturbLevel,
    cx: &PerturbCx,
) -> Vec<(Arc<dyn Perturbation>, Vec<Params>)> {
    types
        .iter()
        .filter(|t| t.level() == level && cfg.enabled(t.name()))
        .filter(|t| level == PerturbLevel::Environment || t.stage() != PerturbStage::Before)
        .map(|t| (t.clone(), t.candidates(cx)))
        .filter(|(_, c)| !c.is_empty())
        .collect()
}

/// Weighted draw of a type among those with candidates: preferred types weigh 3, others 1.
pub(crate) fn draw_type<'a>(
    options: &'a [(Arc<dyn Perturbation>, Vec<Params>)],
    preferred: &[String],
    rng: &mut Rng,
) -> Option<&'a (Arc<dyn Perturbation>, Vec<Params>)> {
    let w = |p: &Arc<dyn Perturbation>| {
        if preferred.iter().any(|n| n == p.name()) {
            3
        } else {
            1
        }
    };
    let total: usize = options.iter().map(|(p, _)| w(p)).sum();
    if total == 0 {
        return None;
    }
    let mut r = rng.below(total);
    for o in options {
        let k = w(&o.0);
        if r < k {
            return Some(o);
        }
        r -= k;
    }
    None
}

pub(crate) fn event(
    p: &dyn Perturbation,
    stage: PerturbStage,
    params: &Params,
    summary: String,
    chosen_by: &str,
) -> PerturbEvent {
    PerturbEvent {
        noise_type: p.name().to_string(),
        applied_stage: stage,
        level: p.level(),
        params: params.clone(),
        summary,
        chosen_by: chosen_by.to_string(),
        oracle_steps: None,
    }
}
