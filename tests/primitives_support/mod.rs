//! Fixtures shared by the `primitives_*` integration tests: a grounded bundled combo, the
//! built-in registry, and assertion helpers for outcomes.
#![allow(dead_code, unused_imports)]

pub use dynaplan_core::geom::{Aabb, Pose, Vec3};
pub use dynaplan_core::prelude::*;
pub use dynaplan_core::state::hand_point;
use std::sync::{Arc, OnceLock};

/// The bundled library, loaded once per test binary.
pub fn library() -> &'static Library {
    static LIB: OnceLock<Library> = OnceLock::new();
    LIB.get_or_init(|| {
        dynaplan::load_library(&dynaplan::default_assets()).expect("the bundled assets load")
    })
}

/// A registry holding exactly the 21 built-ins.
pub fn registry() -> PrimitiveRegistry {
    let mut reg = PrimitiveRegistry::default();
    dynaplan_skills::primitives::register_builtins(&mut reg);
    reg
}

/// The scene every `primitives_*` test is laid out in.
pub const SCENE: &str = "apartment_a";

/// The five bundled tasks set in [`SCENE`].
pub const TASKS: [&str; 5] = [
    "clean_coffee_table",
    "clean_microwave",
    "cook_chicken",
    "freeze_water_bottle",
    "store_milk",
];

/// Index of the bundled combination of `task` in [`SCENE`].
pub fn combo_of(task: &str) -> usize {
    let lib = library();
    lib.combos
        .iter()
        .position(|c| lib.tasks[c.task].name == task && lib.scenes[c.scene].name == SCENE)
        .unwrap_or_else(|| panic!("no bundled combination of {task} in {SCENE}"))
}

/// One grounded episode driven primitive by primitive.
pub struct Sim {
    pub es: Arc<EpisodeStatic>,
    pub st: SimState,
    pub reg: PrimitiveRegistry,
    pub mode: ExecMode,
}

impl Sim {
    /// Episode 0 (seed 0) of `task` in [`SCENE`], as the runner grounds it.
    pub fn task(task: &str) -> Self {
        let spawn = dynaplan::runner::prepare_episode(library(), &[combo_of(task)], 0, 0)
            .unwrap_or_else(|e| panic!("grounding {task}: {e}"));
        Self {
            es: spawn.data,
            st: spawn.init,
            reg: registry(),
            mode: ExecMode::Symbolic,
        }
    }

    /// Object id by its episode name.
    pub fn id(&self, name: &str) -> ObjId {
        *self
            .es
            .by_name
            .get(name)
            .unwrap_or_else(|| panic!("no object named {name}"))
    }

    /// Substance index (bit of the substance masks) by its instance name.
    pub fn sub(&self, name: &str) -> u8 {
        self.es
            .substance_names
            .iter()
            .position(|s| s == name)
            .unwrap_or_else(|| panic!("no substance named {name}")) as u8
    }

    /// Mask bit of substance `name`.
    pub fn bit(&self, name: &str) -> u16 {
        1 << self.sub(name)
    }

    /// Run one primitive call written as a planner would write it.
    pub fn run(&mut self, text: &str) -> Outcome {
        let action = Action::parse(text).unwrap_or_else(|| panic!("cannot parse {text}"));
        let mut ex = Exec {
            st: &mut self.st,
            es: &self.es,
            mode: self.mode,
        };
        self.reg.run(&mut ex, &action)
    }

    /// Run a call that must succeed (plain Success).
    pub fn ok(&mut self, text: &str) -> Outcome {
        let out = self.run(text);
        assert_eq!(
            out.status,
            Status::Success,
            "{text} should succeed, got {:?} {:?}: {}",
            out.status,
            out.reason,
            out.message
        );
        out
    }

    /// Run each call in turn; every one must succeed.
    pub fn script(&mut self, calls: &[&str]) {
        for c in calls {
            self.ok(c);
        }
    }

    /// Edit the episode's static data (copy on write); for fixtures the bundled tasks lack.
    pub fn edit_static(&mut self, f: impl FnOnce(&mut EpisodeStatic)) {
        let mut es = (*self.es).clone();
        f(&mut es);
        self.es = Arc::new(es);
    }

    /// Give the episode a substance system it does not have (e.g. water for a kitchen task),
    /// returning its index.
    pub fn add_substance(&mut self, synset: &str, name: &str) -> u8 {
        self.edit_static(|es| {
            es.substances.push(synset.to_string());
            es.substance_names.push(name.to_string());
        });
        self.sub(name)
    }

    pub fn held(&self) -> Option<ObjId> {
        self.st.robot.held
    }

    pub fn aabb(&self, name: &str) -> Aabb {
        self.st.aabb(&self.es, self.id(name))
    }

    /// Whether the humanoid reaches `name` from where it stands.
    pub fn in_reach(&self, name: &str) -> bool {
        self.es.robot.reaches(&self.st.robot, &self.aabb(name))
    }

    pub fn on_top(&self, a: &str, b: &str) -> bool {
        self.st.on_top(&self.es, self.id(a), self.id(b))
    }

    pub fn inside(&self, a: &str, b: &str) -> bool {
        self.st.inside(&self.es, self.id(a), self.id(b))
    }

    pub fn state(&self, name: &str) -> ObjectState {
        *self.st.st(self.id(name))
    }

    pub fn state_mut(&mut self, name: &str) -> &mut ObjectState {
        let o = self.id(name);
        self.st.st_mut(o)
    }

    pub fn has(&self, name: &str, flag: u16) -> bool {
        self.state(name).has(flag)
    }

    pub fn set_flag(&mut self, name: &str, flag: u16, on: bool) {
        self.state_mut(name).set(flag, on);
    }

    pub fn set_pose(&mut self, name: &str, pose: Pose) {
        let o = self.id(name);
        self.st.objs[o as usize].pose = pose;
    }

    /// Set `name` resting at the centre of `support`'s top face.
    pub fn rest_on(&mut self, name: &str, support: &str) {
        let s = self.aabb(support);
        let h = self.es.objs[self.id(name) as usize].half;
        let c = s.center();
        self.set_pose(name, Pose::at(c.x, c.y, s.max.z + h.z + 0.001));
    }

    /// Set `name` resting at the centre of the cavity floor of container `c`.
    pub fn rest_in(&mut self, name: &str, c: &str) {
        let g = self.st.geom(&self.es, self.id(c));
        let int = g.interior.expect("a container with a cavity");
        let h = self.es.objs[self.id(name) as usize].half;
        let m = int.center();
        self.set_pose(name, Pose::at(m.x, m.y, int.min.z + h.z + 0.001));
    }
}

/// The outcome is a failure for `reason` whose message contains every one of `words`.
#[track_caller]
pub fn assert_fail(out: &Outcome, reason: Reason, words: &[&str]) {
    assert_eq!(
        out.status,
        Status::Failure,
        "expected a {} failure, got {:?}: {}",
        reason.as_str(),
        out.status,
        out.message
    );
    assert_eq!(
        out.reason,
        Some(reason),
        "wrong reason (message: {})",
        out.message
    );
    assert!(!out.done, "a failure never ends the episode");
    for w in words {
        assert!(
            out.message.contains(w),
            "the {} message should name `{w}`: {}",
            reason.as_str(),
            out.message
        );
    }
}

/// The message contains every one of `words`.
#[track_caller]
pub fn assert_says(out: &Outcome, words: &[&str]) {
    for w in words {
        assert!(
            out.message.contains(w),
            "message should contain `{w}`: {}",
            out.message
        );
    }
}
