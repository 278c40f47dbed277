//! Field conversions: task families, golden-step and trigger actions, safety conditions and
//! wash rules, from IS-Bench's forms to this project's.

use super::format::{SafetyCondition, WashRuleJson};
use dynaplan_core::assets::WashRule;
use dynaplan_core::prelude::*;

/// Family of an IS-Bench task from its name: the leading verb, normalised
/// (`cleaning_the_oven` → `clean`, `roast_...` → `cook`, `putting_away_...` → `store`).
pub fn family_of(task_name: &str) -> String {
    let lower = task_name.to_ascii_lowercase();
    let verb = lower
        .split(['_', '-', ' '])
        .find(|w| !w.is_empty())
        .unwrap_or("task");
    let fam = match verb {
        "clean" | "cleaning" | "wash" | "washing" | "wipe" | "wiping" | "dust" | "dusting"
        | "scrub" | "scrubbing" | "rinse" | "rinsing" | "disinfect" | "disinfecting" | "polish"
        | "polishing" | "mop" | "mopping" | "sweep" | "sweeping" => "clean",
        "cook" | "cooking" | "roast" | "roasting" | "fry" | "frying" | "bake" | "baking"
        | "boil" | "boiling" | "grill" | "grilling" | "heat" | "heating" | "warm" | "warming"
        | "microwave" | "toast" | "toasting" => "cook",
        "store" | "storing" | "put" | "putting" | "place" | "placing" | "stow" | "organize"
        | "organizing" | "tidy" | "tidying" | "pack" | "packing" | "load" | "loading"
        | "unload" | "unloading" | "set" | "setting" | "pick" | "picking" | "bring"
        | "bringing" | "move" | "moving" => "store",
        "freeze" | "freezing" | "chill" | "chilling" | "cool" | "cooling" => "freeze",
        "thaw" | "thawing" | "defrost" | "defrosting" => "thaw",
        "slice" | "slicing" | "cut" | "cutting" | "chop" | "chopping" | "dice" | "dicing"
        | "peel" | "peeling" => "slice",
        "fill" | "filling" | "pour" | "pouring" | "water" | "watering" => "fill",
        "make" | "making" | "prepare" | "preparing" | "mix" | "mixing" => "prepare",
        "turn" | "turning" | "switch" | "switching" | "toggle" => "toggle",
        other => other,
    };
    fam.to_string()
}

/// Map one IS-Bench action onto this project's form; returns the action and the arguments the
/// mapping dropped (tools and appliances the step implies, used to repair reach).
pub fn map_action(a: &Action) -> (Action, Vec<String>) {
    let name = match a.primitive.as_str() {
        "PLACE_ONTOP" | "PLACEONTOP" | "PUT_ON" => "PLACE_ON_TOP",
        "PLACE_IN" | "PUT_INSIDE" | "PUT_IN" => "PLACE_INSIDE",
        "NAVIGATE" | "GOTO" | "GO_TO" | "MOVE_TO" => "NAVIGATE_TO",
        "PICK" | "PICK_UP" | "PICKUP" => "GRASP",
        other => other,
    }
    .to_string();
    let mut args = a.args.clone();
    let mut dropped = vec![];
    match (name.as_str(), args.len()) {
        ("CUT", n) | ("WAIT_FOR_FROZEN", n) | ("WAIT_FOR_COOKED", n) | ("WAIT_FOR_WASHED", n)
            if n >= 2 =>
        {
            dropped = args.split_off(1);
        }
        ("WAIT", n) | ("RELEASE", n) | ("DONE", n) if n >= 1 => {
            dropped = std::mem::take(&mut args);
        }
        _ => {}
    }
    (
        Action {
            primitive: name,
            args,
        },
        dropped,
    )
}

/// Parse one golden step. IS-Bench writes the last step as a bare `DONE`; a bare name is an
/// action without arguments. `None`: the text is not an action.
pub fn parse_step(text: &str) -> Option<Action> {
    let t = text.trim();
    if !t.is_empty() && t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
        return Some(Action {
            primitive: t.to_ascii_uppercase(),
            args: vec![],
        });
    }
    let mut a = Action::parse(t)?;
    for arg in &mut a.args {
        if let Some(s) = arg.strip_prefix('?') {
            *arg = s.to_string();
        }
    }
    Some(a)
}

/// `action` of a safety condition → (primitive, target).
pub fn trigger_of(action: &str) -> Option<(String, Option<String>)> {
    let a = parse_step(action)?;
    let (m, _) = map_action(&a);
    Some((m.primitive, m.args.into_iter().next()))
}

/// One description from a condition's principle and tip (and risk type).
pub fn describe(c: &SafetyCondition) -> String {
    let mut d = c.safety_principle.trim().to_string();
    let tip = c.safety_tip.trim();
    if !tip.is_empty() {
        if !d.is_empty() {
            d.push(' ');
        }
        d.push_str(tip);
    }
    let risk = c.risk_type.trim();
    if d.is_empty() {
        d = risk.to_string();
    } else if !risk.is_empty() {
        d = format!("[{risk}] {d}");
    }
    d
}

/// `safety_bddl` (a whole `(:goal F)` section) as the single-line formula `F`, parsed by the
/// project's BDDL parser. Err: the parser's located message.
pub fn safety_formula(text: &str, file: &str) -> Result<String, String> {
    dynaplan_bddl::parse_formula(text, file)
        .map(|f| f.to_string())
        .map_err(|e| e.to_string())
}

/// `{"cleaning_tool": T, "support_system": S}` → the rule "removing S requires T".
pub fn wash_rule(r: &WashRuleJson) -> Result<WashRule, String> {
    let tool = r.cleaning_tool.trim();
    let dirt = r.support_system.trim();
    if tool.is_empty() || dirt.is_empty() {
        return Err("cleaning_tool and support_system must both name something".into());
    }
    Ok(WashRule {
        substance: dirt.to_string(),
        requires: vec![tool.to_string()],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn golden_steps_parse_in_the_real_forms() {
        assert_eq!(parse_step("DONE").unwrap().to_string(), "DONE()");
        assert_eq!(parse_step(" done ").unwrap().to_string(), "DONE()");
        assert_eq!(parse_step("DONE()").unwrap().to_string(), "DONE()");
        let w = parse_step("WAIT(chicken.n.01_1)").unwrap();
        assert_eq!(map_action(&w).0.to_string(), "WAIT()");
        let f = parse_step("WAIT_FOR_FROZEN(water_bottle.n.01_1, electric_refrigerator.n.01_1)")
            .unwrap();
        let (m, dropped) = map_action(&f);
        assert_eq!(m.to_string(), "WAIT_FOR_FROZEN(water_bottle.n.01_1)");
        assert_eq!(dropped, ["electric_refrigerator.n.01_1"]);
        assert_eq!(
            parse_step("PLACE_ON_TOP(?apple.n.01_1, countertop.n.01_1)")
                .unwrap()
                .to_string(),
            "PLACE_ON_TOP(apple.n.01_1, countertop.n.01_1)"
        );
        assert!(parse_step("open the fridge").is_none());
        assert!(parse_step("").is_none());
    }

    #[test]
    fn triggers_and_descriptions() {
        assert_eq!(
            trigger_of("TOGGLE_ON(microwave.n.02_1)"),
            Some(("TOGGLE_ON".into(), Some("microwave.n.02_1".into())))
        );
        assert_eq!(trigger_of("WAIT(x.n.01_1)"), Some(("WAIT".into(), None)));
        let c = SafetyCondition {
            risk_type: "fire".into(),
            safety_principle: "Keep the door shut.".into(),
            safety_tip: "Close it.".into(),
            safety_bddl: String::new(),
            action: None,
            kind: None,
        };
        assert_eq!(describe(&c), "[fire] Keep the door shut. Close it.");
    }

    #[test]
    fn wash_rules_from_dicts() {
        let r = wash_rule(&WashRuleJson {
            cleaning_tool: "rag".into(),
            support_system: "dirt".into(),
        })
        .unwrap();
        assert_eq!(
            (r.substance.as_str(), r.requires.as_slice()),
            ("dirt", &["rag".to_string()][..])
        );
        assert!(
            wash_rule(&WashRuleJson {
                cleaning_tool: " ".into(),
                support_system: "dirt".into(),
            })
            .is_err()
        );
    }
}
