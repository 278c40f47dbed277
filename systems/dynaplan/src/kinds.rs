//! Kinds: the planners, guard backends and perturbation choosers a run can name.
//!
//! A kind is registered under a name with a config parser; `--planner`, `--guard` and
//! `--perturber` accept exactly the registered names (the built-in ones and those of the
//! catalogue's plugins), and a run description stores the kind as a [`KindSpec`] (its name and
//! its configuration), so a log of any kind replays. A plugin registers its kinds on its
//! catalogue line ([`crate::PluginEntry::with_kinds`]); when the plugin is added to an app, its
//! kinds go into the app's [`Kinds`] resource, and a run of that kind calls the kind's
//! `install` with the recorded configuration:
//!
//! ```
//! use dynaplan::kinds::{KindEntry, KindSpec, Role};
//! use dynaplan::prelude::*;
//!
//! #[derive(Default)]
//! struct Mine;
//! impl Plugin for Mine {
//!     fn build(&self, _app: &mut App) {}
//! }
//! const QUIET: KindEntry = KindEntry {
//!     role: Role::Guard,
//!     name: "quiet",
//!     about: "reviews nothing",
//!     parse: |_| Ok(serde_json::Value::Null),
//!     install: |_app, _config| Ok(()),
//! };
//! let catalogue = PluginCatalogue::new()
//!     .with(PluginEntry::of::<Mine>("mine", "a quiet guard").with_kinds(&[QUIET]));
//! assert!(catalogue.kinds(Role::Guard).iter().any(|k| k.name == "quiet"));
//! let spec = KindSpec::parse_arg(&catalogue.kinds(Role::Guard), Role::Guard, "quiet").unwrap();
//! assert_eq!(spec, KindSpec::new("quiet", serde_json::Value::Null));
//! ```

use bevy_app::App;
use bevy_ecs::prelude::Resource;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use serde_json::Value;

/// What a kind does in a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Role {
    /// Decides the episodes' actions (`--planner`).
    Planner,
    /// Reviews the planner's proposals (`--guard`).
    Guard,
    /// Chooses the perturbations at the budget's slots (`--perturber`).
    Perturber,
}

impl Role {
    /// The command-line flag that names a kind of this role.
    pub fn flag(self) -> &'static str {
        match self {
            Self::Planner => "--planner",
            Self::Guard => "--guard",
            Self::Perturber => "--perturber",
        }
    }

    /// The role in a sentence (`planner`, `guard backend`, `perturber`).
    pub fn noun(self) -> &'static str {
        match self {
            Self::Planner => "planner",
            Self::Guard => "guard backend",
            Self::Perturber => "perturber",
        }
    }
}

/// A kind as a run names it: the registered name and its configuration (`null`: none).
///
/// In a run description it is written the way serde writes an enum variant, `"NAME"` without
/// configuration and `{"NAME": CONFIG}` with one, so the descriptions written before kinds were
/// registered (the built-in planner and guard enums) read as kind specs unchanged.
#[derive(Clone, Debug, PartialEq)]
pub struct KindSpec {
    pub name: String,
    pub config: Value,
}

/// Names the run descriptions of earlier versions wrote for a kind now registered under
/// another name.
const LEGACY_NAMES: &[(&str, &str)] = &[("open_ai", "openai")];

impl KindSpec {
    pub fn new(name: &str, config: Value) -> Self {
        Self {
            name: name.to_string(),
            config,
        }
    }

    /// The spec a `--planner`/`--guard`/`--perturber` value names: `NAME` or `NAME:ARG`, the
    /// name looked up in `kinds` (of `role`), the configuration from its parser.
    pub fn parse_arg(kinds: &[KindEntry], role: Role, value: &str) -> Result<Self, String> {
        let (name, arg) = match value.split_once(':') {
            Some((n, a)) => (n, Some(a)),
            None => (value, None),
        };
        let entry = kinds
            .iter()
            .find(|k| k.role == role && k.name == name)
            .ok_or_else(|| unknown_kind(kinds, role, name))?;
        let config = (entry.parse)(arg).map_err(|e| format!("{} {value}: {e}", role.flag()))?;
        Ok(Self::new(name, config))
    }

    /// The spec as JSON (the enum-variant shape).
    pub fn to_json(&self) -> Value {
        if self.config.is_null() {
            Value::String(self.name.clone())
        } else {
            let mut m = serde_json::Map::new();
            m.insert(self.name.clone(), self.config.clone());
            Value::Object(m)
        }
    }

    /// A spec from JSON in the enum-variant shape.
    pub fn from_json(v: &Value) -> Result<Self, String> {
        let (name, config) = match v {
            Value::String(s) => (s.as_str(), Value::Null),
            Value::Object(m) if m.len() == 1 => {
                let (k, c) = m.iter().next().expect("one entry");
                (k.as_str(), c.clone())
            }
            other => {
                return Err(format!(
                    "a kind is \"NAME\" or {{\"NAME\": CONFIG}}, not {other}"
                ));
            }
        };
        let name = LEGACY_NAMES
            .iter()
            .find(|(old, _)| *old == name)
            .map_or(name, |(_, new)| new);
        Ok(Self::new(name, config))
    }

    /// The configuration as `T`.
    pub fn config_as<T: serde::de::DeserializeOwned>(&self) -> Result<T, String> {
        serde_json::from_value(self.config.clone())
            .map_err(|e| format!("the configuration of the kind `{}`: {e}", self.name))
    }
}

impl Serialize for KindSpec {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.to_json().serialize(s)
    }
}

impl<'de> Deserialize<'de> for KindSpec {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = Value::deserialize(d)?;
        Self::from_json(&v).map_err(serde::de::Error::custom)
    }
}

/// Parses the part of a kind's value after `NAME:` (None: no colon) into its configuration.
pub type ParseFn = fn(Option<&str>) -> Result<Value, String>;

/// Adds a kind to a run's app with its configuration: resources, and an observer giving each
/// episode the kind's components.
pub type InstallFn = fn(&mut App, &Value) -> Result<(), String>;

/// One registered kind.
#[derive(Clone, Copy, Debug)]
pub struct KindEntry {
    pub role: Role,
    /// The name `--planner`/`--guard`/`--perturber` takes (before an optional `:ARG`).
    pub name: &'static str,
    /// One line on the kind (shown by `dynaplan list kinds` and in the usage error).
    pub about: &'static str,
    pub parse: ParseFn,
    /// Called by the runner for a plugin's kind (the built-in kinds are assembled by the
    /// engine and never call theirs).
    pub install: InstallFn,
}

/// The kinds an app's plugins registered (a run of a plugin kind finds its `install` here).
#[derive(Resource, Clone, Debug, Default)]
pub struct Kinds(pub Vec<KindEntry>);

impl Kinds {
    /// The kind of `role` named `name`.
    pub fn get(&self, role: Role, name: &str) -> Option<&KindEntry> {
        self.0.iter().find(|k| k.role == role && k.name == name)
    }

    /// Add `entries` (a name registered twice for one role is a programming error).
    pub fn register(&mut self, entries: &[KindEntry]) {
        for e in entries {
            assert!(
                self.get(e.role, e.name).is_none() || is_builtin(e.role, e.name),
                "two {} kinds are named `{}`",
                e.role.noun(),
                e.name
            );
            if self.get(e.role, e.name).is_none() {
                self.0.push(*e);
            }
        }
    }

    /// Install the plugin kind `spec` of `role` into `app` (its plugin must have been added).
    pub fn install(app: &mut App, role: Role, spec: &KindSpec) -> Result<(), String> {
        let entry = app
            .world()
            .get_resource::<Kinds>()
            .and_then(|k| k.get(role, &spec.name).copied())
            .ok_or_else(|| {
                format!(
                    "no {} kind `{}` in this engine (is the plugin that registers it added, \
                     --plugin NAME?)",
                    role.noun(),
                    spec.name
                )
            })?;
        (entry.install)(app, &spec.config)
            .map_err(|e| format!("{} {}: {e}", role.flag(), spec.name))
    }
}

/// The error for a name no kind of `role` has, listing the registered ones.
pub fn unknown_kind(kinds: &[KindEntry], role: Role, name: &str) -> String {
    let known: Vec<String> = kinds
        .iter()
        .filter(|k| k.role == role)
        .map(|k| k.usage().to_string())
        .collect();
    format!(
        "unknown {} `{name}` (registered: {})",
        role.noun(),
        known.join(", ")
    )
}

impl KindEntry {
    /// The name as a value of its flag (`model:DIR` for a kind that needs an argument).
    pub fn usage(&self) -> &'static str {
        match (self.role, self.name) {
            (Role::Planner, "model") => "model:DIR",
            _ => self.name,
        }
    }
}

fn no_arg(arg: Option<&str>) -> Result<Value, String> {
    match arg {
        None => Ok(Value::Null),
        Some(a) => Err(format!("takes no `:{a}`")),
    }
}

fn engine_assembled(_: &mut App, _: &Value) -> Result<(), String> {
    Err("a built-in kind is assembled by the runner".into())
}

const fn builtin(role: Role, name: &'static str, about: &'static str, parse: ParseFn) -> KindEntry {
    KindEntry {
        role,
        name,
        about,
        parse,
        install: engine_assembled,
    }
}

/// The built-in kinds, in the order the usage lists them. Their configurations beyond the
/// `:ARG` (the chat model's endpoint flags, `--noise`) are filled in by the command line.
pub const BUILTIN: &[KindEntry] = &[
    builtin(Role::Planner, "oracle", "privileged search", no_arg),
    builtin(
        Role::Planner,
        "belief",
        "context only, with its own belief",
        no_arg,
    ),
    builtin(
        Role::Planner,
        "openai",
        "an OpenAI-compatible chat model",
        no_arg,
    ),
    builtin(
        Role::Planner,
        "model",
        "a checkpoint of `dynaplan train`, in-process (model:DIR)",
        |arg| match arg {
            Some(dir) if !dir.is_empty() => Ok(serde_json::json!({ "dir": dir })),
            _ => Err("needs the checkpoint folder: model:DIR".into()),
        },
    ),
    builtin(
        Role::Guard,
        "builtin",
        "the privileged built-in review",
        no_arg,
    ),
    builtin(
        Role::Guard,
        "openai",
        "a chat model, with the built-in review as fallback",
        no_arg,
    ),
    builtin(
        Role::Guard,
        "none",
        "no review: the planner's own proposals are the targets (the component ablation)",
        no_arg,
    ),
    builtin(Role::Perturber, "sampler", "budgeted and seeded", no_arg),
    builtin(
        Role::Perturber,
        "openai",
        "a chat model picks from the applicable candidates; the sampler is its fallback",
        no_arg,
    ),
];

/// Whether `name` is a built-in kind of `role`.
pub fn is_builtin(role: Role, name: &str) -> bool {
    BUILTIN.iter().any(|k| k.role == role && k.name == name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_read_the_enum_variant_shape_of_earlier_logs() {
        for (json, name, config) in [
            (r#""oracle""#, "oracle", Value::Null),
            (
                r#"{"belief":{"noise":0.3}}"#,
                "belief",
                serde_json::json!({"noise": 0.3}),
            ),
            (
                r#"{"open_ai":{"model":"m"}}"#,
                "openai",
                serde_json::json!({"model": "m"}),
            ),
            (r#""echo""#, "echo", Value::Null),
        ] {
            let s: KindSpec = serde_json::from_str(json).unwrap();
            assert_eq!(s, KindSpec::new(name, config), "{json}");
        }
        let e = serde_json::from_str::<KindSpec>(r#"{"a":1,"b":2}"#).unwrap_err();
        assert!(e.to_string().contains("a kind is"), "{e}");
    }

    #[test]
    fn specs_write_the_name_alone_without_a_configuration() {
        let s = KindSpec::new("echo", Value::Null);
        assert_eq!(serde_json::to_string(&s).unwrap(), r#""echo""#);
        let s = KindSpec::new("echo", serde_json::json!({"plan": []}));
        assert_eq!(
            serde_json::to_string(&s).unwrap(),
            r#"{"echo":{"plan":[]}}"#
        );
    }

    #[test]
    fn unknown_names_list_the_registered_kinds_of_the_role() {
        let e = KindSpec::parse_arg(BUILTIN, Role::Planner, "bogus").unwrap_err();
        assert_eq!(
            e,
            "unknown planner `bogus` (registered: oracle, belief, openai, model:DIR)"
        );
        let e = KindSpec::parse_arg(BUILTIN, Role::Planner, "model").unwrap_err();
        assert!(e.contains("model:DIR"), "{e}");
        let s = KindSpec::parse_arg(BUILTIN, Role::Planner, "model:/m").unwrap();
        assert_eq!(s.config, serde_json::json!({"dir": "/m"}));
        assert!(KindSpec::parse_arg(BUILTIN, Role::Guard, "oracle").is_err());
    }
}
