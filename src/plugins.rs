//! The plugin catalogue of this binary: one line per extension crate. `--plugin NAME` on every
//! command that builds an engine app resolves through it, and `dynaplan list plugins` shows it.

use dynaplan::PluginCatalogue;

/// The extension plugins this binary links.
pub(crate) fn catalogue() -> PluginCatalogue {
    PluginCatalogue::new()
        .with(dynaplan_plugin_stir::entry())
        .with(dynaplan_plugin_knock::entry())
        .with(dynaplan_plugin_shake::entry())
}
