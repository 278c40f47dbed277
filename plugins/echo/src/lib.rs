//! Fixture extension: kinds from outside the engine. It registers a planner kind `echo` and a
//! guard backend `allow_all` on its catalogue line, through the public kind registry
//! ([`dynaplan::kinds`]); no engine crate names either, and a run of them replays from its log
//! like any other.
//!
//! - `--planner echo[:A;B;...]`: proposes the actions of its configuration in order (`A`, then
//!   `B`, ...), then `DONE()`. It reads nothing of the episode but its step count, so it is a
//!   planner without a context; a log stores its plan (`{"echo": {"plan": [...]}}`).
//! - `--guard allow_all`: allows every proposal as it is, and says so in the review (backend
//!   `allow_all`, never triggered).

use bevy_app::Update;
use bevy_ecs::prelude::*;
use dynaplan::kinds::{KindEntry, Role};
use dynaplan::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::Value;

/// The catalogue entry of this plugin (`--plugin echo`), with its two kinds.
pub fn entry() -> PluginEntry {
    PluginEntry::of::<EchoPlugin>(
        "echo",
        "fixture kinds: the echo planner and the allow_all guard backend",
    )
    .with_kinds(KINDS)
}

/// The kinds this plugin registers.
pub const KINDS: &[KindEntry] = &[
    KindEntry {
        role: Role::Planner,
        name: "echo",
        about: "proposes the actions of its configuration in order (echo:A;B;...), then DONE()",
        parse: parse_plan,
        install: install_echo,
    },
    KindEntry {
        role: Role::Guard,
        name: "allow_all",
        about: "allows every proposal unreviewed",
        parse: no_config,
        install: install_allow_all,
    },
];

/// The configuration of the `echo` planner.
#[derive(Resource, Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EchoConfig {
    /// The actions proposed in order (`NAME(a, b)`), before `DONE()`.
    pub plan: Vec<String>,
}

/// `echo` → no plan; `echo:A;B` → the plan `[A, B]` (each must read as an action).
fn parse_plan(arg: Option<&str>) -> Result<Value, String> {
    let Some(arg) = arg else {
        return Ok(Value::Null);
    };
    let plan: Vec<String> = arg
        .split(';')
        .map(str::trim)
        .filter(|a| !a.is_empty())
        .map(String::from)
        .collect();
    if let Some(bad) = plan.iter().find(|a| Action::parse(a).is_none()) {
        return Err(format!("`{bad}` is not an action NAME(args)"));
    }
    Ok(serde_json::to_value(EchoConfig { plan }).expect("json"))
}

fn no_config(arg: Option<&str>) -> Result<Value, String> {
    match arg {
        None => Ok(Value::Null),
        Some(a) => Err(format!("takes no configuration (`:{a}`)")),
    }
}

/// The `echo` planner of a run: its plan as a resource, and an observer giving every episode
/// an [`EchoPlanner`] as it is spawned.
fn install_echo(app: &mut App, config: &Value) -> Result<(), String> {
    let cfg: EchoConfig = if config.is_null() {
        EchoConfig::default()
    } else {
        serde_json::from_value(config.clone()).map_err(|e| format!("configuration: {e}"))?
    };
    app.insert_resource(cfg);
    app.add_observer(|add: On<Add<Episode>>, mut commands: Commands| {
        commands.entity(add.event().entity).insert(EchoPlanner);
    });
    Ok(())
}

/// The `allow_all` guard of a run: an observer giving every episode an [`AllowAll`].
fn install_allow_all(app: &mut App, _config: &Value) -> Result<(), String> {
    app.add_observer(|add: On<Add<Episode>>, mut commands: Commands| {
        commands
            .entity(add.event().entity)
            .insert(AllowAll::default());
    });
    Ok(())
}

/// An episode the `echo` planner decides for.
#[derive(Component, Clone, Copy, Debug, Default)]
pub struct EchoPlanner;

/// An episode the `allow_all` backend reviews; the step last reviewed.
#[derive(Component, Clone, Copy, Debug, Default)]
pub struct AllowAll {
    pub reviewed: u32,
}

/// Adds the two kinds' systems; they act only on episodes with their components, which only
/// a run of the kind attaches.
#[derive(Default)]
pub struct EchoPlugin;

impl Plugin for EchoPlugin {
    fn build(&self, app: &mut App) {
        // Each system touches only the episodes of its own component, which no other
        // planner's or guard's system has.
        app.add_systems(
            Update,
            decide_echo
                .in_set(EpisodeSystems::Decide)
                .ambiguous_with(EpisodeSystems::Decide),
        )
        .add_systems(
            Update,
            allow_all
                .in_set(GuardSystems::Review)
                .ambiguous_with(GuardSystems::Review),
        );
    }
}

/// Propose the next action of the plan (then `DONE()`) for every echo episode that needs a
/// decision: step `n` of the episode proposes the plan's action `n`.
pub fn decide_echo(
    cfg: Res<EchoConfig>,
    mut episodes: Query<(&mut Episode, &mut PendingProposal), With<EchoPlanner>>,
) {
    for (mut ep, mut prop) in &mut episodes {
        if ep.phase != Phase::NeedsDecision {
            continue;
        }
        let text = cfg
            .plan
            .get(ep.step as usize)
            .map_or("DONE()", String::as_str);
        let action = Action::parse(text).expect("the plan was checked when it was parsed");
        prop.0 = Some(Proposal {
            action: Ok(action),
            rationale: format!("step {} of the echoed plan", ep.step + 1),
            confidence: 1.0,
            source: "echo".into(),
        });
        ep.phase = Phase::Proposed;
    }
}

/// Allow every fresh proposal of an `allow_all` episode, once per step.
pub fn allow_all(
    mut episodes: Query<(
        &Episode,
        &PendingProposal,
        &mut PendingReview,
        &mut AllowAll,
    )>,
) {
    for (ep, prop, mut rev, mut g) in &mut episodes {
        let Some(p) = &prop.0 else { continue };
        if ep.phase != Phase::Proposed || g.reviewed == ep.step + 1 {
            continue;
        }
        g.reviewed = ep.step + 1;
        let proposed = match &p.action {
            Ok(a) => a.to_string(),
            Err((_, raw)) => raw.clone(),
        };
        rev.0 = Some(GuardReview {
            mode: GuardMode::Prevention,
            triggered: false,
            decision_type: GuardDecision::Allow,
            risk_type: None,
            category: None,
            diagnosis: "not reviewed: this backend allows every proposal".into(),
            reasoning: "the proposal is executed as it was made".into(),
            suggested_action: None,
            proposed_action: proposed,
            backend: "allow_all".into(),
            fault: false,
            detour: false,
        });
    }
}
