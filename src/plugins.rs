//! The plugin catalogue of this binary: one line per extension crate. `--plugin NAME` on every
//! command that builds an engine app resolves through it, and `dynaplan list plugins` shows it.

use dynaplan::PluginCatalogue;
use dynaplan::kinds::{KindSpec, Role};

/// The extension plugins this binary links.
pub(crate) fn catalogue() -> PluginCatalogue {
    PluginCatalogue::new()
        .with(dynaplan_plugin_stir::entry())
        .with(dynaplan_plugin_knock::entry())
        .with(dynaplan_plugin_shake::entry())
        .with(dynaplan_plugin_echo::entry())
}

/// The value parser of `--planner`, `--guard` and `--perturber`: the kinds of one role
/// registered in this binary (built in, then the catalogue's plugins'), `NAME` or `NAME:ARG`.
/// An unknown name is clap's usage error (exit code 2) listing the registered kinds.
#[derive(Clone, Copy)]
pub(crate) struct KindParser(pub(crate) Role);

impl clap::builder::TypedValueParser for KindParser {
    type Value = KindSpec;

    fn parse_ref(
        &self,
        cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &std::ffi::OsStr,
    ) -> Result<KindSpec, clap::Error> {
        use clap::error::{ContextKind, ContextValue, ErrorKind};
        let kinds = catalogue().kinds(self.0);
        let Some(v) = value.to_str() else {
            return Err(clap::Error::new(ErrorKind::InvalidUtf8).with_cmd(cmd));
        };
        let name = v.split(':').next().unwrap_or(v);
        if !kinds.iter().any(|k| k.name == name) {
            let mut err = clap::Error::new(ErrorKind::InvalidValue).with_cmd(cmd);
            let flag = arg.map_or(self.0.flag().to_string(), |a| a.to_string());
            err.insert(ContextKind::InvalidArg, ContextValue::String(flag));
            err.insert(ContextKind::InvalidValue, ContextValue::String(v.into()));
            let valid = kinds.iter().map(|k| k.usage().to_string()).collect();
            err.insert(ContextKind::ValidValue, ContextValue::Strings(valid));
            return Err(err);
        }
        KindSpec::parse_arg(&kinds, self.0, v)
            .map_err(|e| clap::Error::raw(ErrorKind::ValueValidation, e + "\n").with_cmd(cmd))
    }

    fn possible_values(
        &self,
    ) -> Option<Box<dyn Iterator<Item = clap::builder::PossibleValue> + '_>> {
        let kinds = catalogue().kinds(self.0);
        Some(Box::new(kinds.into_iter().map(|k| {
            clap::builder::PossibleValue::new(k.usage()).help(k.about)
        })))
    }
}
