//! The plugin catalogue: the extension plugins a binary offers by name (`--plugin NAME`).
//!
//! The library does not know which plugins exist; the binary that links them fills a catalogue,
//! one line per plugin crate, and every command that builds an engine app (run, eval,
//! synthesize, validate, import, bench, list, replay) resolves `--plugin` names through it:
//!
//! ```
//! use dynaplan::prelude::*;
//!
//! #[derive(Default)]
//! struct MyPlugin;
//! impl Plugin for MyPlugin {
//!     fn build(&self, _app: &mut App) {}
//! }
//!
//! let catalogue = PluginCatalogue::new().with(PluginEntry::of::<MyPlugin>("mine", "adds nothing"));
//! let setup = catalogue.setup(&["mine".to_string()]).unwrap();
//! let app = setup.build_app(ExecMode::Symbolic);
//! assert!(app.world().contains_resource::<PrimitiveRegistry>());
//! assert!(catalogue.setup(&["other".to_string()]).is_err());
//! ```

use crate::jobs::JobError;
use crate::kinds::{BUILTIN, KindEntry, Kinds, Role};
use crate::runner::AppSetup;
use bevy_app::{App, Plugin};

/// One named plugin: what `--plugin NAME` adds to the engine app.
#[derive(Clone, Copy, Debug)]
pub struct PluginEntry {
    /// The name users pass to `--plugin`.
    pub name: &'static str,
    /// One line on what the plugin adds (shown by `dynaplan list plugins`).
    pub about: &'static str,
    /// Adds the plugin to an app.
    pub add: fn(&mut App),
    /// The planner, guard and perturber kinds the plugin registers ([`crate::kinds`]).
    pub kinds: &'static [KindEntry],
}

impl PluginEntry {
    /// The entry of a plugin type with a `Default` value.
    pub fn of<P: Plugin + Default>(name: &'static str, about: &'static str) -> Self {
        Self {
            name,
            about,
            add: |app| {
                app.add_plugins(P::default());
            },
            kinds: &[],
        }
    }

    /// This entry, registering `kinds` (`--planner NAME` etc. accept them; a run of one calls
    /// its `install`).
    pub fn with_kinds(self, kinds: &'static [KindEntry]) -> Self {
        Self { kinds, ..self }
    }
}

/// The plugins a binary offers, by name.
#[derive(Clone, Debug, Default)]
pub struct PluginCatalogue {
    entries: Vec<PluginEntry>,
}

impl PluginCatalogue {
    /// An empty catalogue (only the default plugin group).
    pub fn new() -> Self {
        Self::default()
    }

    /// This catalogue with `entry` added.
    ///
    /// # Panics
    /// If another entry already has the name: two plugins behind one `--plugin` name is a
    /// programming error of the binary.
    pub fn with(mut self, entry: PluginEntry) -> Self {
        assert!(
            self.get(entry.name).is_none(),
            "two catalogue entries are named `{}`",
            entry.name
        );
        self.entries.push(entry);
        self
    }

    /// The entries, in the order they were added.
    pub fn entries(&self) -> &[PluginEntry] {
        &self.entries
    }

    /// The entry named `name`.
    pub fn get(&self, name: &str) -> Option<&PluginEntry> {
        self.entries.iter().find(|e| e.name == name)
    }

    /// The kinds of `role` a run can name: the built-in ones, then the plugins' (in catalogue
    /// order).
    pub fn kinds(&self, role: Role) -> Vec<KindEntry> {
        BUILTIN
            .iter()
            .chain(self.entries.iter().flat_map(|e| e.kinds))
            .filter(|k| k.role == role)
            .copied()
            .collect()
    }

    /// The catalogue entry whose plugin registers the kind `name` of `role`.
    pub fn kind_plugin(&self, role: Role, name: &str) -> Option<&PluginEntry> {
        self.entries
            .iter()
            .find(|e| e.kinds.iter().any(|k| k.role == role && k.name == name))
    }

    /// The app setup that adds the named plugins, in the order given (duplicates once), and
    /// registers their kinds in the app's [`Kinds`].
    pub fn setup(&self, names: &[String]) -> Result<AppSetup, JobError> {
        let mut adds: Vec<PluginEntry> = Vec::new();
        let mut seen: Vec<&str> = Vec::new();
        for n in names {
            let Some(e) = self.get(n) else {
                let known: Vec<&str> = self.entries.iter().map(|e| e.name).collect();
                return Err(JobError::Input(format!(
                    "unknown plugin `{n}` (available: {})",
                    if known.is_empty() {
                        "none".to_string()
                    } else {
                        known.join(", ")
                    }
                )));
            };
            if !seen.contains(&e.name) {
                seen.push(e.name);
                adds.push(*e);
            }
        }
        if adds.is_empty() {
            return Ok(AppSetup::default());
        }
        Ok(AppSetup::new(move |app| {
            for e in &adds {
                (e.add)(app);
                if !e.kinds.is_empty() {
                    app.world_mut()
                        .get_resource_or_insert_with(Kinds::default)
                        .register(e.kinds);
                }
            }
        })
        .named(seen.iter().map(|s| s.to_string()).collect()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Default)]
    struct Marker;
    #[derive(bevy_ecs::prelude::Resource)]
    struct Added(u32);
    impl Plugin for Marker {
        fn build(&self, app: &mut App) {
            let n = app.world().get_resource::<Added>().map_or(0, |a| a.0);
            app.insert_resource(Added(n + 1));
        }
    }

    #[test]
    fn unknown_names_list_the_available_ones() {
        let c = PluginCatalogue::new().with(PluginEntry::of::<Marker>("marker", "test"));
        let e = c.setup(&["nope".into()]).unwrap_err().to_string();
        assert!(
            e.contains("unknown plugin `nope`") && e.contains("available: marker"),
            "{e}"
        );
        let e = PluginCatalogue::new()
            .setup(&["x".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("available: none"), "{e}");
    }

    #[test]
    fn a_name_given_twice_adds_the_plugin_once() {
        let c = PluginCatalogue::new().with(PluginEntry::of::<Marker>("marker", "test"));
        let setup = c.setup(&["marker".into(), "marker".into()]).unwrap();
        let mut app = App::new();
        setup.apply(&mut app);
        assert_eq!(app.world().resource::<Added>().0, 1);
        assert!(c.setup(&[]).unwrap().is_empty());
        assert_eq!(setup.names(), ["marker"]);
    }

    #[test]
    #[should_panic(expected = "two catalogue entries")]
    fn duplicate_entry_names_are_refused() {
        let _ = PluginCatalogue::new()
            .with(PluginEntry::of::<Marker>("m", "a"))
            .with(PluginEntry::of::<Marker>("m", "b"));
    }
}
