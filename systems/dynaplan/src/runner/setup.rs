//! The engine app of a run: the default plugins, the run's plugins, and its kinds assembled
//! ([`crate::assembly`]).

use super::*;

/// The app of a run: default plugins, the run's plugins, recorder and kinds; with the
/// `external` planner's hook.
pub(crate) fn run_app(
    lib: &Library,
    cfg: &RunConfig,
) -> Result<(App, Option<ExternalHook>), RunError> {
    let policy = crate::assembly::policy(cfg)?;
    let mut app = build_app_with(cfg.mode, |app| {
        cfg.setup.apply(app);
        crate::assembly::plugins(app, cfg, policy.is_some());
    });
    let hook = crate::assembly::assemble(&mut app, lib, cfg, policy)?;
    Ok((app, hook))
}
